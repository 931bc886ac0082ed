"""The Stackelberg planner: both strategies' KKT NLPs each cycle, the better one taken.

State kept between calls (all cleared by ``reset()``): the warm start of each strategy, the
strategy chosen last, and the times at which each vehicle crossed the conflict area's edges
(the signed PET needs the first vehicle's exit after it has happened).  Nothing else: no clock is
read (solve times come from CasADi's own statistics), no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from solver.game.follower import FollowerQP
from solver.game.lateral import LateralPlan, LateralQP
from solver.game.nlp import P_LAYOUT, StrategyNlp, build_strategy_nlp, pack_params, rollout
from solver.game.types import (
    STRATEGIES,
    ConflictGeometry,
    FrenetState,
    GameConfig,
    GameError,
    GamePlan,
    Strategy,
    StrategyStats,
)
from solver.risk import FloatArray, hazard_cost, risk_value

_ACCEPTED_STATUS = {"Solve_Succeeded", "Solved_To_Acceptable_Level", "0"}


class GameSolveError(RuntimeError):
    """Neither strategy's NLP produced a usable solution this cycle."""

    def __init__(self, t_s: float, stats: tuple[StrategyStats, ...]) -> None:
        detail = ", ".join(f"{s.strategy}: {s.status} after {s.solve_ms:.1f} ms" for s in stats)
        super().__init__(f"game at t = {t_s:.2f} s: no strategy solved ({detail})")
        self.t_s = t_s
        self.stats = stats


@dataclass(frozen=True)
class StrategySolution:
    """One strategy's solution, kept for warm-starting the next cycle."""

    stats: StrategyStats
    w: FloatArray
    lam_g: FloatArray
    t_s: float


@dataclass
class _CrossingLog:
    """When each vehicle crossed each edge of the conflict area (s on the caller's clock)."""

    geometry: ConflictGeometry | None = None
    last: tuple[float, float, float] | None = None
    """(t, s_leader, s_follower) of the previous call."""
    times: dict[str, float] = field(default_factory=dict)

    def update(self, t_s: float, s_l: float, s_f: float, geometry: ConflictGeometry) -> None:
        if geometry != self.geometry:
            self.geometry, self.last, self.times = geometry, None, {}
        marks = {
            "L_in": (geometry.leader_in_m, 1),
            "L_out": (geometry.leader_out_m, 1),
            "F_in": (geometry.follower_in_m, 2),
            "F_out": (geometry.follower_out_m, 2),
        }
        for name, (mark, idx) in marks.items():
            if name in self.times:
                continue
            s_now = s_l if idx == 1 else s_f
            if s_now < mark:
                continue
            if self.last is None or self.last[idx] >= mark or t_s <= self.last[0]:
                # Already past when first seen: the crossing time is unknown, take now.
                self.times[name] = t_s
            else:
                t0, s0 = self.last[0], self.last[idx]
                self.times[name] = t0 + (mark - s0) / (s_now - s0) * (t_s - t0)
        self.last = (t_s, s_l, s_f)


class StackelbergPlanner:
    """Leader = the object target, follower = the planner's model of the VUT (paper Eq. 13-17).

    Build once (the NLPs are compiled here, ~1 s); call ``plan`` every cycle.
    """

    def __init__(self, config: GameConfig | None = None) -> None:
        self.config = config or GameConfig()
        self._nlps: dict[Strategy, StrategyNlp] = {
            s: build_strategy_nlp(self.config, s) for s in STRATEGIES
        }
        self._follower_qp = {s: FollowerQP(self.config, s) for s in STRATEGIES}
        self._lateral = LateralQP(self.config)
        self.reset()

    def reset(self) -> None:
        """Forget warm starts, the previous strategy and the crossing log (start of a run)."""
        self._warm: dict[Strategy, StrategySolution] = {}
        self._previous: Strategy | None = None
        self._log = _CrossingLog()

    @property
    def crossing_times(self) -> dict[str, float]:
        """Recorded crossing times of the area's edges: keys L_in, L_out, F_in, F_out."""
        return dict(self._log.times)

    def plan(
        self,
        *,
        leader: FrenetState,
        follower: FrenetState,
        geometry: ConflictGeometry,
        psi_target_s: float,
        t_s: float,
        interaction_elapsed_s: float,
        follower_v_ref_mps: float | None = None,
    ) -> GamePlan:
        """One cycle of the game.

        ``t_s`` is the time of the states (any clock, s), ``interaction_elapsed_s`` the time since
        the interaction began (the δ check), ``psi_target_s`` the run's requested signed PET ψ*.
        ``follower_v_ref_mps`` overrides the VUT model's cruise speed.
        Raises ``GameSolveError`` when neither strategy solves (the caller falls back).
        """
        if not np.isfinite(psi_target_s) or not np.isfinite(t_s):
            raise GameError(f"game: non-finite psi_target_s = {psi_target_s} or t_s = {t_s}")
        if geometry != self._log.geometry:
            self._warm.clear()
        self._log.update(t_s, leader.s_m, follower.s_m, geometry)
        terminated = interaction_elapsed_s >= self.config.delta_s
        v_ref_f = (
            self.config.follower.v_ref_mps if follower_v_ref_mps is None else follower_v_ref_mps
        )
        results: dict[Strategy, StrategySolution] = {}
        for strategy in self._applicable():
            results[strategy] = self._solve(
                strategy, leader, follower, geometry, psi_target_s, t_s, terminated, v_ref_f
            )
        stats = tuple(results[s].stats for s in STRATEGIES if s in results)
        ok = [s for s in results if results[s].stats.success]
        if not ok:
            self._previous = None
            raise GameSolveError(t_s, stats)
        best = min(ok, key=lambda s: results[s].stats.selection_cost)
        prev = self._previous
        if prev in ok and prev != best:
            c_prev = results[prev].stats.selection_cost
            c_best = results[best].stats.selection_cost
            if c_prev <= c_best + self.config.switch_margin * max(abs(c_best), 1e-3):
                best = prev
        self._previous = best
        lateral = self._lateral.solve(
            l_m=leader.l_m, l_dot_mps=leader.l_dot_mps, l_max_m=geometry.leader_l_max_m
        )
        return self._to_plan(results[best], lateral, stats, t_s, terminated)

    def _applicable(self) -> tuple[Strategy, ...]:
        """The strategies whose passing order is still possible.

        Once the VUT has entered the area the target can no longer pass first (rush), and once
        the target has entered it the VUT can no longer (yield); if both have entered with
        overlapping occupancy, both are kept so that a plan still comes out.
        """
        times = self._log.times
        rush_gone = "F_in" in times and times.get("L_out", np.inf) > times["F_in"]
        yield_gone = "L_in" in times and times.get("F_out", np.inf) > times["L_in"]
        if rush_gone and not yield_gone:
            return ("yield",)
        if yield_gone and not rush_gone:
            return ("rush",)
        return STRATEGIES

    def _params(
        self,
        strategy: Strategy,
        leader: FrenetState,
        follower: FrenetState,
        geometry: ConflictGeometry,
        psi_target_s: float,
        t_s: float,
        terminated: bool,
        v_ref_f: float,
    ) -> FloatArray:
        times = self._log.times
        key_l, key_f = ("L_out", "F_in") if strategy == "rush" else ("L_in", "F_out")
        psi_min = self.config.psi_min_s
        psi_goal = min(psi_target_s, -psi_min) if strategy == "rush" else max(psi_target_s, psi_min)
        return pack_params(
            xL0=leader.as_array(),
            xF0=np.array([follower.s_m, follower.s_dot_mps]),
            F_in=geometry.follower_in_m,
            F_out=geometry.follower_out_m,
            L_in=geometry.leader_in_m,
            L_out=geometry.leader_out_m,
            l_max=geometry.leader_l_max_m,
            psi_target=psi_goal,
            hazard_on=0.0 if terminated else 1.0,
            vref_F=v_ref_f,
            passed_L=float(key_l in times),
            tau_L=times.get(key_l, t_s) - t_s,
            passed_F=float(key_f in times),
            tau_F=times.get(key_f, t_s) - t_s,
        )

    def _solve(
        self,
        strategy: Strategy,
        leader: FrenetState,
        follower: FrenetState,
        geometry: ConflictGeometry,
        psi_target_s: float,
        t_s: float,
        terminated: bool,
        v_ref_f: float,
    ) -> StrategySolution:
        nlp = self._nlps[strategy]
        p = self._params(
            strategy, leader, follower, geometry, psi_target_s, t_s, terminated, v_ref_f
        )
        shifted = self._warm_guess(strategy, leader, follower, t_s)
        so = self.config.solver
        attempts: list[tuple[Any, float, FloatArray, FloatArray | None]] = []
        if shifted is not None:
            prev = self._warm[strategy]
            steps = round((t_s - prev.t_s) / self.config.dt_s)
            a_shifted = nlp.w_layout.get(shifted, "aL")[:-1]
            attempts.append(
                (nlp.solver_warm, so.max_wall_s, a_shifted, nlp.g_layout.shift(prev.lam_g, steps))
            )
            # A failed warm start is retried from the same plan by the robust cold solver.
            attempts.append((nlp.solver_cold, so.max_wall_cold_s, a_shifted, None))
        else:
            attempts.append(
                (nlp.solver_cold, so.max_wall_cold_s, np.zeros(self.config.horizon), None)
            )
        solve_ms, iters, statuses = 0.0, 0, []
        for solver, budget_s, a_leader, lam0 in attempts:
            w0 = self._guess(strategy, a_leader, leader, follower, geometry, v_ref_f, p)
            sol = solver(
                x0=w0,
                p=p,
                lbx=nlp.lbx,
                ubx=nlp.ubx,
                lbg=nlp.lbg,
                ubg=nlp.ubg,
                lam_g0=np.zeros(nlp.g_layout.size) if lam0 is None else lam0,
            )
            st = solver.stats()
            attempt_ms = 1e3 * float(st.get("t_wall_total", np.nan))
            solve_ms += attempt_ms
            iters += int(st.get("iter_count", 0))
            status = str(st.get("return_status", st.get("success")))
            if attempt_ms > 1e3 * budget_s:
                status = f"timeout ({status})"
            statuses.append(status)
            converged = bool(st.get("success", False)) and not status.startswith("timeout")
            if converged:
                break
        status = " -> ".join(statuses)
        w = np.asarray(sol["x"]).ravel()
        diag = nlp.diagnostics(w, p)
        stat_res = np.asarray(diag[0], dtype=float).ravel()
        g_pairs = np.asarray(diag[1], dtype=float).ravel()
        mu_pairs = np.asarray(diag[2], dtype=float).ravel()
        cost, psi = float(diag[3]), float(diag[4])
        selection = cost
        if not terminated:
            wts = self.config.weights
            psi_goal = float(p[P_LAYOUT["psi_target"][0]])
            selection += wts.w_hazard * (
                hazard_cost(psi, psi_target_s, wts.psi_scale_s)
                - hazard_cost(psi, psi_goal, wts.psi_scale_s)
            )
        compl = float(np.max(np.abs(np.minimum(g_pairs, mu_pairs))))
        stationarity = float(np.max(np.abs(stat_res)))
        success = converged and np.all(np.isfinite(w)) and stationarity < 1e-3 and compl < 1e-2
        stats = StrategyStats(
            strategy=strategy,
            status=status,
            success=bool(success),
            solve_ms=solve_ms,
            iterations=iters,
            cost=cost if success else float("inf"),
            selection_cost=selection if success else float("inf"),
            complementarity=compl,
            stationarity=stationarity,
            psi_s=psi,
        )
        out = StrategySolution(stats=stats, w=w, lam_g=np.asarray(sol["lam_g"]).ravel(), t_s=t_s)
        if success:
            self._warm[strategy] = out
        else:
            self._warm.pop(strategy, None)
        return out

    def _warm_guess(
        self, strategy: Strategy, leader: FrenetState, follower: FrenetState, t_s: float
    ) -> FloatArray | None:
        """The previous solution shifted to t_s, or None when it no longer fits the situation."""
        prev = self._warm.get(strategy)
        if prev is None or t_s < prev.t_s:
            return None
        steps = round((t_s - prev.t_s) / self.config.dt_s)
        if steps > self.config.horizon // 2:
            return None
        lay, so = self._nlps[strategy].w_layout, self.config.solver
        w0 = lay.shift(prev.w, steps)
        guess = np.array([lay.get(w0, k)[0] for k in ("sL", "vL", "sF", "vF")])
        jump = np.abs(guess - [leader.s_m, leader.s_dot_mps, follower.s_m, follower.s_dot_mps])
        if max(jump[0], jump[2]) > so.warm_start_max_jump_m or max(jump[1], jump[3]) > (
            so.warm_start_max_jump_mps
        ):
            return None
        return w0

    def _guess(
        self,
        strategy: Strategy,
        a_leader: FloatArray,
        leader: FrenetState,
        follower: FrenetState,
        geometry: ConflictGeometry,
        v_ref_f: float,
        p: FloatArray,
    ) -> FloatArray:
        """An initial point: the leader's controls rolled out, and the follower's exact QP
        response to that plan (primal and dual), so only the leader's optimality is off."""
        cfg, nlp = self.config, self._nlps[strategy]
        n, dt = cfg.horizon, cfg.dt_s
        lay = nlp.w_layout
        w = np.zeros(lay.size)
        s_l = np.empty(n + 1)
        s_l[0], v = leader.s_m, float(np.clip(leader.s_dot_mps, 0.0, cfg.leader.v_max_mps))
        a = np.array(a_leader, dtype=float)
        for k in range(n):
            # Keep the rolled-out speed inside [0, v_max] by trimming the control.
            a[k] = np.clip(a[k], -v / dt, (cfg.leader.v_max_mps - v) / dt)
            s_l[k + 1] = s_l[k] + dt * v + 0.5 * dt * dt * a[k]
            v += dt * a[k]
        lay.set(w, "aL", np.r_[a, 0.0])
        resp = self._follower_qp[strategy].respond(
            follower_s_m=follower.s_m,
            follower_v_mps=follower.s_dot_mps,
            leader_s_plan_m=s_l,
            geometry=geometry,
            v_ref_mps=v_ref_f,
        )
        floor = np.sqrt(cfg.solver.fb_epsilon)
        lay.set(w, "aF", np.r_[resp.controls, 0.0])
        lay.set(w, "lamS", np.r_[resp.costates[:, 0], 0.0])
        lay.set(w, "lamV", np.r_[resp.costates[:, 1], 0.0])
        lay.set(w, "mu1", np.r_[np.maximum(resp.mu_accel[:, 0], floor), 0.0])
        lay.set(w, "mu2", np.r_[np.maximum(resp.mu_accel[:, 1], floor), 0.0])
        lay.set(w, "e", np.r_[0.0, np.maximum(resp.slack, floor)])
        lay.set(w, "mu3", np.r_[0.0, np.maximum(resp.mu_safety, floor)])
        lay.set(w, "mu4", np.r_[0.0, np.maximum(resp.mu_slack, floor)])
        return rollout(nlp, w, p)

    def _to_plan(
        self,
        sol: StrategySolution,
        lateral: LateralPlan,
        stats: tuple[StrategyStats, ...],
        t_s: float,
        terminated: bool,
    ) -> GamePlan:
        lay = self._nlps[sol.stats.strategy].w_layout
        w = sol.w
        leader_states = np.column_stack(
            [lay.get(w, "sL"), lay.get(w, "vL"), lateral.states[:, 0], lateral.states[:, 1]]
        )
        leader_controls = np.column_stack([lay.get(w, "aL")[:-1], lateral.controls])
        follower_states = np.column_stack([lay.get(w, k) for k in ("sF", "vF")])
        follower_controls = lay.get(w, "aF")[:-1]
        w_cfg = self.config.weights
        return GamePlan(
            t_s=t_s,
            dt_s=self.config.dt_s,
            strategy=sol.stats.strategy,
            leader_states=leader_states,
            leader_controls=leader_controls,
            follower_states=follower_states,
            follower_controls=follower_controls,
            psi_s=sol.stats.psi_s,
            risk=float(risk_value(sol.stats.psi_s, w_cfg.m_s, w_cfg.n_s)),
            stats=stats,
            terminated=terminated,
        )
