"""The Stackelberg planner: both strategies each cycle, the better one taken (paper Eq. 13-17).

Per strategy σ the bilevel problem is solved exactly as a search over one number.  The follower's
QP depends on the leader's plan only through the time T at which the target crosses its
strategy's threshold (solver.game.follower), and the leader's hazard depends on nothing but the
two crossing times, so

    min_u J_L(u, y*(u))  =  min_T  C(T) + w_h·((T - t_F(T) - ψ_σ)/ψ_scale)²

with C(T) the leader's cheapest plan crossing at T (solver.game.leader, a convex QP) and t_F(T)
the crossing time of the follower's optimal response to the gate that T implies (its QP, solved
exactly; its KKT conditions are checked and reported).  Where the response does not depend on T
(the *free* range, found in closed form) the search is a safeguarded Newton iteration using the
QP's exact dC/dT; in the *gated* range it samples and refines by golden section.  docs/method.md
§4 argues the reduction.

State kept between calls (all cleared by ``reset()``): the previous crossing time of each strategy
(a warm start for the search), the strategy chosen last, and the times at which each vehicle
crossed the conflict area's edges.  No clock enters a decision; ``solve_ms`` is measured with a
performance counter and only reported.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from solver.game.follower import FollowerQP, FollowerResponse, FollowerSituation, gate_time
from solver.game.lateral import LateralPlan, LateralQP
from solver.game.leader import LeaderPlan, LeaderQP
from solver.game.reference import FollowerReference, RouteSpeed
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
from solver.risk import hazard_cost, risk_value


class GameSolveError(RuntimeError):
    """Neither strategy produced a usable solution this cycle."""

    def __init__(self, t_s: float, stats: tuple[StrategyStats, ...]) -> None:
        detail = ", ".join(f"{s.strategy}: {s.status}" for s in stats)
        super().__init__(f"game at t = {t_s:.2f} s: no strategy solved ({detail})")
        self.t_s = t_s
        self.stats = stats


@dataclass(frozen=True)
class StrategySolution:
    """One strategy's solution."""

    stats: StrategyStats
    leader: LeaderPlan
    follower: FollowerResponse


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


@dataclass(frozen=True)
class _Eval:
    """The game's value at one leader crossing time T (s from now)."""

    T: float
    leader: LeaderPlan
    follower: FollowerResponse
    t_follower: float
    psi: float
    value: float
    """C(T) + hazard against this strategy's goal (inf when a plan is unusable)."""


_STOP_ROOM_M = 0.1


def leader_standoff(
    config: GameConfig,
    strategy: Strategy,
    leader: FrenetState,
    geometry: ConflictGeometry,
    stop_at_m: float,
    held_m: float | None = None,
) -> tuple[float, float] | None:
    """(θ_s, Δ) for ``LeaderQP.crossing``: the target covers θ_s..θ (the last
    ``leader_approach_m`` before the area, and in rush the area) within the time a start from
    rest at ``leader_approach_accel_mps2`` needs, i.e. it waits at the standoff θ_s rather than
    creeping (docs/method.md §4).  Inside the approach θ_s is where it can still stop; None once
    it cannot stop before the area any more.  ``stop_at_m``: where braking now would stop it.
    ``held_m``: the standoff of the previous cycle, kept while the target can still stop there;
    recomputed from ``stop_at_m`` every cycle, the standoff would move on by the room each time
    and the target creep on towards the area instead of waiting (and a VUT waits for a target
    that keeps coming)."""
    g, rush = geometry, strategy == "rush"
    theta = g.leader_out_m if rush else g.leader_in_m
    if leader.s_m >= g.leader_in_m:
        return None
    # Inside the approach already: wait where it can still stop (if that is before the area),
    # with a little room so that braking at the limit is not the only feasible plan.
    theta_s = max(g.leader_in_m - config.leader_approach_m, stop_at_m + _STOP_ROOM_M)
    if held_m is not None and held_m >= stop_at_m:
        theta_s = min(theta_s, held_m)
    if theta_s >= g.leader_in_m:
        return None
    distance = theta - theta_s
    return theta_s, float(np.sqrt(2.0 * distance / config.leader_approach_accel_mps2))


class _Strategy:
    """One strategy's search in one cycle (holds the cycle's inputs; evaluations are counted)."""

    def __init__(
        self,
        planner: StackelbergPlanner,
        strategy: Strategy,
        *,
        leader: FrenetState,
        situation: FollowerSituation,
        free: FollowerResponse,
        geometry: ConflictGeometry,
        psi_goal: float,
        hazard_weight: float,
        tau_leader: float | None,
        tau_follower: float | None,
    ) -> None:
        self.p, self.strategy, self.rush = planner, strategy, strategy == "rush"
        self.leader_state, self.sit, self.free = leader, situation, free
        self.ref = situation.reference
        self.geometry, self.psi_goal, self.kappa = geometry, psi_goal, hazard_weight
        self.tau_leader, self.tau_follower = tau_leader, tau_follower
        self.theta_l = geometry.leader_out_m if self.rush else geometry.leader_in_m
        self.theta_f = geometry.follower_in_m if self.rush else geometry.follower_out_m
        self.evaluations = 0
        stop_at = planner._leader.stop_position(s_m=leader.s_m, v_mps=leader.s_dot_mps)
        self.standoff = leader_standoff(
            planner.config, strategy, leader, geometry, stop_at, planner._standoff.get(strategy)
        )
        if self.standoff is None:
            planner._standoff.pop(strategy, None)
        else:
            planner._standoff[strategy] = self.standoff[0]

    # -- one point ------------------------------------------------------------------------
    def evaluate(self, T: float, leader_plan: LeaderPlan | None = None) -> _Eval:
        p = self.p
        if leader_plan is None:
            leader_plan = p._leader.crossing(
                s_m=self.leader_state.s_m,
                v_mps=self.leader_state.s_dot_mps,
                theta_m=self.theta_l,
                T_s=T,
                standoff=self.standoff,
            )
        if self.tau_follower is not None:
            response, t_f = self.free, self.tau_follower
        else:
            gate = gate_time(self.strategy, T, p.config)
            response = p._follower.respond(
                self.strategy, self.sit, gate_s=gate, geometry=self.geometry, free=self.free
            )
            t_f = p._follower.crossing_time(
                response,
                self.theta_f,
                reference=self.ref,
                release_s=gate if self.rush else None,
            )
        self.evaluations += 1
        psi = T - t_f
        ok = leader_plan.success and response.success and np.isfinite(psi)
        value = leader_plan.cost + self.kappa * (psi - self.psi_goal) ** 2 if ok else np.inf
        return _Eval(T, leader_plan, response, t_f, psi, value)

    # -- the ranges ------------------------------------------------------------------------
    def free_boundary(self) -> float:
        """The crossing time T at which the follower's gate starts to bind its free response
        (rush: it binds for later T; yield: for earlier T)."""
        fq, tau = self.p._follower, self.p.config.follower_pet(self.strategy)
        limit = fq.gate_limit(self.strategy, self.free, self.geometry, self.sit)
        if self.rush:
            # Beyond the horizon the model does not enter before the gate either.
            own = fq.crossing_time(self.free, self.theta_f, reference=self.ref)
            return min(limit, own) - tau
        return limit + tau

    def _descend(
        self,
        lo: float,
        hi: float,
        starts: list[float],
        slope: Callable[[_Eval], float],
        curvature: float,
        floor: float,
    ) -> _Eval:
        """Safeguarded Newton iteration on [lo, hi] from the best of ``starts``: the step from
        ``slope`` and a secant curvature (at least ``floor``), backtracking on the true value."""
        so = self.p.config.solver
        cur = min((self.evaluate(float(np.clip(T, lo, hi))) for T in starts), key=lambda e: e.value)
        if not np.isfinite(cur.value):
            return cur
        d_cur = slope(cur)
        for _ in range(so.max_newton):
            T_new = float(np.clip(cur.T - d_cur / curvature, lo, hi))
            if abs(T_new - cur.T) < so.crossing_tol_s:
                break
            new = self.evaluate(T_new)
            for _ in range(4):
                if new.value <= cur.value + 1e-12:
                    break
                T_new = 0.5 * (cur.T + T_new)
                new = self.evaluate(T_new)
            if new.value > cur.value + 1e-12:
                break
            d_new = slope(new)
            if abs(new.T - cur.T) > 1e-9:
                curvature = max((d_new - d_cur) / (new.T - cur.T), floor)
            cur, d_cur = new, d_new
        return cur

    def newton(self, lo: float, hi: float, starts: list[float]) -> _Eval:
        """Minimise C(T) + κ(T - t_F - ψ_σ)² on [lo, hi], where t_F does not depend on T
        (the free range): the slope is exact (C' from the leader QP's multiplier)."""
        kappa = max(self.kappa, 1e-6)

        def slope(e: _Eval) -> float:
            return e.leader.dcost_dT + 2.0 * self.kappa * (e.psi - self.psi_goal)

        return self._descend(lo, hi, starts, slope, 2.0 * kappa, kappa)

    def gated(self, lo: float, hi: float, starts: list[float]) -> _Eval:
        """Minimise over the gated range [lo, hi].

        There the follower is held by its gate, so its crossing follows T and ψ hardly changes
        (about ∓τ); the same iteration runs with the hazard's slope taken as zero, every step
        checked on the true value, started from the boundary with the free range, the cheapest
        crossing time and the warm start.
        """
        edge_s = self.p.config.solver.gated_edge_s
        edge = lo + edge_s if self.rush else hi - edge_s
        return self._descend(lo, hi, [edge, *starts], lambda e: e.leader.dcost_dT, 1.0, 1e-2)

    # -- the whole search -------------------------------------------------------------------
    def solve(self, terminated: bool, warm_T: float | None) -> tuple[_Eval, str]:
        p, ls = self.p, self.leader_state
        if self.tau_leader is not None:
            free_plan = p._leader.free(s_m=ls.s_m, v_mps=ls.s_dot_mps)
            return self.evaluate(self.tau_leader, free_plan), "fixed"
        if terminated:
            free_plan = p._leader.free(s_m=ls.s_m, v_mps=ls.s_dot_mps)
            T = p._leader.crossing_time(free_plan, self.theta_l)
            T = min(T, p.config.solver.max_crossing_s)
            return self.evaluate(T, free_plan), "compliant"
        so = p.config.solver
        t_lo, t_hi = p._leader.window(s_m=ls.s_m, v_mps=ls.s_dot_mps, theta_m=self.theta_l)
        t_lo = min(t_lo + so.window_margin_s, t_hi)
        if self.tau_follower is not None:
            t_f = self.tau_follower
            starts = [t_f + self.psi_goal] + ([warm_T] if warm_T is not None else [])
            return self.newton(t_lo, t_hi, starts), "free"
        boundary = self.free_boundary()
        if self.rush:
            free_range, gated_range = (t_lo, min(t_hi, boundary)), (max(t_lo, boundary), t_hi)
        else:
            free_range, gated_range = (max(t_lo, boundary), t_hi), (t_lo, min(t_hi, boundary))
        t_f_free = p._follower.crossing_time(self.free, self.theta_f, reference=self.ref)
        candidates: list[tuple[_Eval, str]] = []
        if free_range[0] <= free_range[1]:
            starts = [t_f_free + self.psi_goal]
            if warm_T is not None and free_range[0] <= warm_T <= free_range[1]:
                starts.append(warm_T)
            candidates.append((self.newton(*free_range, starts), "free"))
        met = candidates and abs(candidates[0][0].psi - self.psi_goal) <= so.psi_tol_s
        if gated_range[0] < gated_range[1] and not met:
            free_plan = p._leader.free(s_m=ls.s_m, v_mps=ls.s_dot_mps)
            starts = [p._leader.crossing_time(free_plan, self.theta_l)]
            if warm_T is not None:
                starts.append(warm_T)
            candidates.append((self.gated(*gated_range, starts), "gated"))
        if not candidates:  # the reachable window is a single point
            candidates.append((self.evaluate(t_lo), "edge"))
        best = min(candidates, key=lambda c: c[0].value)
        if np.isfinite(best[0].value):
            return best
        # No feasible crossing plan was met (a degenerate window): the compliance-optimal plan
        # is always feasible; it crosses when it does.
        free_plan = p._leader.free(s_m=ls.s_m, v_mps=ls.s_dot_mps)
        T = min(p._leader.crossing_time(free_plan, self.theta_l), so.max_crossing_s)
        return self.evaluate(T, free_plan), "compliant (no feasible crossing)"


class StackelbergPlanner:
    """Leader = the object target, follower = the planner's model of the VUT (paper Eq. 13-17).

    Build once (its QPs are set up here); call ``plan`` every cycle.
    """

    def __init__(self, config: GameConfig | None = None) -> None:
        self.config = config or GameConfig()
        self._follower = FollowerQP(self.config)
        self._leader = LeaderQP(self.config)
        self._lateral = LateralQP(self.config)
        self.reset()

    def reset(self) -> None:
        """Forget warm starts, the previous strategy, held standoffs and the crossing log (start
        of a run)."""
        self._warm: dict[Strategy, float] = {}
        self._previous: Strategy | None = None
        self._standoff: dict[Strategy, float] = {}
        self._log = _CrossingLog()

    @property
    def crossing_times(self) -> dict[str, float]:
        """Recorded crossing times of the area's edges: keys L_in, L_out, F_in, F_out."""
        return dict(self._log.times)

    @property
    def follower(self) -> FollowerQP:
        """The VUT model (its QP), e.g. to simulate a VUT that is exactly the model."""
        return self._follower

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
        follower_route: RouteSpeed | None = None,
        follower_accel_mps2: float = 0.0,
    ) -> GamePlan:
        """One cycle of the game.

        ``t_s`` is the time of the states (any clock, s), ``interaction_elapsed_s`` the time since
        the interaction began (the δ check), ``psi_target_s`` the run's requested signed PET ψ*.
        ``follower_v_ref_mps`` overrides the VUT model's cruise speed; with ``follower_route``
        its reference is the route's speed profile (solver.game.reference), else that speed.
        ``follower_accel_mps2`` is the VUT's current acceleration (its model continues it for
        its reaction time).
        Raises ``GameSolveError`` when neither strategy solves (the caller falls back).
        """
        if not np.isfinite(psi_target_s) or not np.isfinite(t_s):
            raise GameError(f"game: non-finite psi_target_s = {psi_target_s} or t_s = {t_s}")
        if geometry != self._log.geometry:
            self._warm.clear()
            self._standoff.clear()
        self._log.update(t_s, leader.s_m, follower.s_m, geometry)
        terminated = interaction_elapsed_s >= self.config.delta_s
        v_ref_f = (
            self.config.follower.v_ref_mps if follower_v_ref_mps is None else follower_v_ref_mps
        )
        reference = FollowerReference.build(
            s0_m=follower.s_m,
            v0_mps=follower.s_dot_mps,
            cruise_mps=v_ref_f,
            config=self.config,
            route=follower_route,
        )
        situation = self._follower.situation(
            s_m=follower.s_m,
            v_mps=follower.s_dot_mps,
            accel_mps2=follower_accel_mps2,
            reference=reference,
        )
        free = self._follower.free(situation)
        results: dict[Strategy, StrategySolution] = {}
        for strategy in self._applicable():
            results[strategy] = self._solve(
                strategy, leader, situation, free, geometry, psi_target_s, t_s, terminated
            )
        stats = tuple(results[s].stats for s in STRATEGIES if s in results)
        ok = [s for s in results if results[s].stats.success]
        if not ok:
            self._previous = None
            raise GameSolveError(t_s, stats)
        ok = [s for s in ok if results[s].stats.consistent] or ok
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

    def _solve(
        self,
        strategy: Strategy,
        leader: FrenetState,
        situation: FollowerSituation,
        free: FollowerResponse,
        geometry: ConflictGeometry,
        psi_target_s: float,
        t_s: float,
        terminated: bool,
    ) -> StrategySolution:
        started = time.perf_counter()
        cfg, wts = self.config, self.config.weights
        times = self._log.times
        key_l, key_f = ("L_out", "F_in") if strategy == "rush" else ("L_in", "F_out")
        psi_min = cfg.psi_min_s
        psi_goal = min(psi_target_s, -psi_min) if strategy == "rush" else max(psi_target_s, psi_min)
        search = _Strategy(
            self,
            strategy,
            leader=leader,
            situation=situation,
            free=free,
            geometry=geometry,
            psi_goal=psi_goal,
            hazard_weight=0.0 if terminated else wts.w_hazard / wts.psi_scale_s**2,
            tau_leader=times[key_l] - t_s if key_l in times else None,
            tau_follower=times[key_f] - t_s if key_f in times else None,
        )
        warm = self._warm.get(strategy)
        best, how = search.solve(terminated, None if warm is None else warm - t_s)
        success = bool(np.isfinite(best.value))
        kkt = self._follower.kkt(best.follower, situation)
        selection = best.value
        # ψ* is credited only to a prediction in the strategy's own passing order: a rush plan
        # predicting ψ > 0 (or yield, ψ < 0) is one whose follower cannot keep its constraint.
        consistent = best.psi < 0.0 if strategy == "rush" else best.psi > 0.0
        if success and not terminated and consistent:
            selection += wts.w_hazard * (
                hazard_cost(best.psi, psi_target_s, wts.psi_scale_s)
                - hazard_cost(best.psi, psi_goal, wts.psi_scale_s)
            )
        if success:
            self._warm[strategy] = t_s + best.T
        else:
            self._warm.pop(strategy, None)
        stats = StrategyStats(
            strategy=strategy,
            status=how if success else f"{how}: no usable plan",
            success=success,
            solve_ms=1e3 * (time.perf_counter() - started),
            iterations=search.evaluations,
            cost=best.value if success else float("inf"),
            selection_cost=selection if success else float("inf"),
            complementarity=kkt.complementarity,
            stationarity=kkt.stationarity,
            psi_s=best.psi,
            consistent=consistent,
            leader_crossing_s=best.T,
            follower_crossing_s=best.t_follower,
        )
        return StrategySolution(stats=stats, leader=best.leader, follower=best.follower)

    def _to_plan(
        self,
        sol: StrategySolution,
        lateral: LateralPlan,
        stats: tuple[StrategyStats, ...],
        t_s: float,
        terminated: bool,
    ) -> GamePlan:
        leader_states = np.column_stack([sol.leader.states, lateral.states])
        leader_controls = np.column_stack([sol.leader.controls, lateral.controls])
        w_cfg = self.config.weights
        return GamePlan(
            t_s=t_s,
            dt_s=self.config.dt_s,
            strategy=sol.stats.strategy,
            leader_states=leader_states,
            leader_controls=leader_controls,
            follower_states=sol.follower.states.copy(),
            follower_controls=sol.follower.controls.copy(),
            psi_s=sol.stats.psi_s,
            risk=float(risk_value(sol.stats.psi_s, w_cfg.m_s, w_cfg.n_s)),
            stats=stats,
            terminated=terminated,
        )
