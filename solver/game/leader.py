"""The leader's longitudinal plan for a given crossing time: its share of J_L as a convex QP.

With the hazard fixed by when the target crosses its strategy's threshold θ (the follower reacts to
nothing else, solver.game.follower), the rest of J_L (Eq. 11-12, longitudinal part) is

    C(T) = min_u  w_s/N Σ_k u_k² + w_c/N Σ_k [Q_s (s_k - s_ref,k)² + Q_v (v_k - v_ref)²]
           s.t.   s(T) = θ,  a_min <= u <= a_max,  0 <= v_k <= v_max

where s(T) = θ is linear in u for any T, also beyond the horizon (solver.game.kinematics).  By the
envelope theorem dC/dT = λ·v(T), λ the multiplier of the crossing equality (CasADi's sign:
∇C + λ∇(s(T) - θ) = 0).
Without active bounds the QP is solved in closed form from a factorisation made once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.game.kinematics import Condensed, plan_crossing_time
from solver.game.qp import DenseQP
from solver.game.types import GameConfig
from solver.risk import FloatArray


@dataclass(frozen=True)
class LeaderPlan:
    """The leader's longitudinal plan over the horizon."""

    controls: FloatArray
    """N accelerations (m/s²)."""
    states: FloatArray
    """(N+1) x 2 [s, s_dot] (m, m/s)."""
    cost: float
    """C: its smoothness and compliance terms of J_L (weighted, longitudinal)."""
    dcost_dT: float
    """dC/dT (1/s) when the plan was constrained to a crossing time, else 0."""
    success: bool


class LeaderQP:
    """The leader's QP of one configuration, built once."""

    def __init__(self, config: GameConfig) -> None:
        self.config = config
        n, dt = config.horizon, config.dt_s
        self._c = Condensed.build(n, dt)
        w = config.weights
        q_s, q_v, r_s = w.q_diag[0], w.q_diag[1], w.r_diag[0]
        G, D, t = self._c.G, self._c.D, self._c.t
        self._h = (
            2.0
            / n
            * (w.w_smooth * r_s * np.eye(n) + w.w_compliance * (q_s * G.T @ G + q_v * D.T @ D))
        )
        # Gradient at u = 0 is (v0 - v_ref)·_w_grad (reference re-anchored at the current state).
        self._w_grad = 2.0 / n * w.w_compliance * (q_s * G.T @ t + q_v * D.T @ np.ones(n))
        self._h_inv = np.linalg.inv(self._h)
        self._u_unit = self._h_inv @ self._w_grad
        # Rows: the speeds v_1..v_N, the crossing s(T) = θ, and s(T - Δ) <= θ_s (the standoff).
        self._a = np.vstack([D, np.zeros((2, n))])
        self._qp = DenseQP("leader", n, n + 2, h=self._h, a=self._a)
        lim = config.leader
        self._lbx, self._ubx = np.full(n, lim.a_min_mps2), np.full(n, lim.a_max_mps2)
        self._lba, self._uba = np.zeros(n + 2), np.zeros(n + 2)
        self._cross, self._enter = n, n + 1

    def cost(self, s0_m: float, v0_mps: float, u: FloatArray) -> float:
        """C of a plan: its smoothness and compliance terms of J_L (longitudinal)."""
        return self._cost(self._c.states(s0_m, v0_mps, u), u)

    def _cost(self, states: FloatArray, u: FloatArray) -> float:
        w, n, v_ref = self.config.weights, self.config.horizon, self.config.leader.v_ref_mps
        ds = states[1:, 0] - states[0, 0] - v_ref * self._c.t
        dv = states[1:, 1] - v_ref
        comp = w.q_diag[0] * ds @ ds + w.q_diag[1] * dv @ dv
        return float((w.w_smooth * w.r_diag[0] * u @ u + w.w_compliance * comp) / n)

    def _feasible(self, v0: float, u: FloatArray, v_end_min: float = 0.0) -> bool:
        lim, tol = self.config.leader, 1e-9
        if np.any(u < lim.a_min_mps2 - tol) or np.any(u > lim.a_max_mps2 + tol):
            return False
        v = v0 + self._c.D @ u
        return bool(
            np.all(v >= -tol) and np.all(v <= lim.v_max_mps + tol) and v[-1] >= v_end_min - tol
        )

    def _plan(self, s0: float, v0: float, u: FloatArray, dcost: float, ok: bool) -> LeaderPlan:
        states = self._c.states(s0, v0, u)
        return LeaderPlan(
            controls=u, states=states, cost=self._cost(states, u), dcost_dT=dcost, success=ok
        )

    def free(self, *, s_m: float, v_mps: float) -> LeaderPlan:
        """The compliance-optimal plan, crossing whenever it does."""
        v0 = max(v_mps, 0.0)
        n = self._c.n
        u = (self.config.leader.v_ref_mps - v0) * self._u_unit
        if self._feasible(v0, u):
            return self._plan(s_m, v0, u, 0.0, True)
        self._a[n:] = 0.0
        self._set_speed_rows(v0, 0.0)
        self._lba[n:], self._uba[n:] = -np.inf, np.inf
        sol = self._qp.solve(
            g=(v0 - self.config.leader.v_ref_mps) * self._w_grad,
            lbx=self._lbx,
            ubx=self._ubx,
            lba=self._lba,
            uba=self._uba,
            a=self._a,
        )
        return self._plan(s_m, v0, sol.x, 0.0, sol.success)

    def _set_speed_rows(self, v0: float, v_end_min: float) -> None:
        n = self._c.n
        self._lba[:n] = -v0
        self._lba[n - 1] = v_end_min - v0
        self._uba[:n] = self.config.leader.v_max_mps - v0

    def crossing(
        self,
        *,
        s_m: float,
        v_mps: float,
        theta_m: float,
        T_s: float,
        standoff: tuple[float, float] | None = None,
    ) -> LeaderPlan:
        """The cheapest plan that reaches θ at time T (s from t_0).

        ``standoff`` = (θ_s, Δ): the plan is not past θ_s before T - Δ (it covers θ_s..θ in at
        most Δ).  When T - Δ lies beyond the horizon the plan only has to stay behind θ_s until
        the horizon's end (it waits there; the crossing itself is planned once it comes into
        the horizon), and dC/dT = 0.  Otherwise T may still lie beyond the horizon, the plan
        then continuing at its terminal speed (at least the speed floor, so that it does not
        stand short of θ), or at ``leader_approach_accel_mps2`` when it launches from the
        standoff inside the horizon.
        """
        v0 = max(v_mps, 0.0)
        cfg, lim = self.config, self.config.leader
        t_end = cfg.horizon * cfg.dt_s
        if standoff is not None and T_s - standoff[1] > t_end:
            return self._behind(s_m, v0, standoff[0])
        g, g_dot = self._c.g(T_s)
        rhs = theta_m - s_m - v0 * T_s
        # Past the horizon the plan continues at its terminal speed, or, when it launches from
        # the standoff inside the horizon, at the approach acceleration (as Δ assumes).
        tau = max(T_s - t_end, 0.0)
        launch = standoff is not None and tau > 0.0
        accel = cfg.leader_approach_accel_mps2 if launch else 0.0
        rhs -= 0.5 * accel * tau * tau
        v_end_min = cfg.solver.speed_floor_mps if tau > 1e-9 and not launch else 0.0
        u_c = (lim.v_ref_mps - v0) * self._u_unit
        hg = self._h_inv @ g
        ghg = float(g @ hg)
        g_in = None
        if standoff is not None and T_s - standoff[1] > 0.0:
            t_in = T_s - standoff[1]
            g_in, g_in_dot = self._c.g(t_in)
            rhs_in = standoff[0] - s_m - v0 * t_in
        if ghg > 1e-12:
            lam = (float(g @ u_c) - rhs) / ghg
            u = u_c - lam * hg
            entered = g_in is not None and float(g_in @ u) > rhs_in + 1e-9
            if not entered and self._feasible(v0, u, v_end_min):
                return self._plan(s_m, v0, u, lam * (v0 + float(g_dot @ u) + accel * tau), True)
        cross, enter = self._cross, self._enter
        self._a[cross] = g
        self._set_speed_rows(v0, v_end_min)
        self._lba[cross] = self._uba[cross] = rhs
        self._lba[enter] = -np.inf
        if g_in is None:
            self._a[enter] = 0.0
            self._uba[enter] = np.inf
        else:
            self._a[enter] = g_in
            self._uba[enter] = rhs_in
        sol = self._qp.solve(
            g=(v0 - lim.v_ref_mps) * self._w_grad,
            lbx=self._lbx,
            ubx=self._ubx,
            lba=self._lba,
            uba=self._uba,
            a=self._a,
        )
        u = sol.x
        # The envelope theorem; the standoff row moves with T too.
        dcost = float(sol.lam_a[cross]) * (v0 + float(g_dot @ u) + accel * tau)
        if g_in is not None:
            dcost += float(sol.lam_a[enter]) * (v0 + float(g_in_dot @ u))
        return self._plan(s_m, v0, u, dcost, sol.success)

    def _behind(self, s_m: float, v0: float, theta_s: float) -> LeaderPlan:
        """The cheapest plan that is still behind θ_s at the horizon's end."""
        n, lim = self._c.n, self.config.leader
        u = (lim.v_ref_mps - v0) * self._u_unit
        s_end = s_m + v0 * self._c.t[-1] + float(self._c.G[-1] @ u)
        if s_end <= theta_s + 1e-9 and self._feasible(v0, u):
            return self._plan(s_m, v0, u, 0.0, True)
        cross, enter = self._cross, self._enter
        self._a[cross] = 0.0
        self._a[enter] = self._c.G[-1]
        self._set_speed_rows(v0, 0.0)
        self._lba[cross], self._uba[cross] = -np.inf, np.inf
        self._lba[enter], self._uba[enter] = -np.inf, theta_s - s_m - v0 * self._c.t[-1]
        sol = self._qp.solve(
            g=(v0 - lim.v_ref_mps) * self._w_grad,
            lbx=self._lbx,
            ubx=self._ubx,
            lba=self._lba,
            uba=self._uba,
            a=self._a,
        )
        assert n == len(sol.x)
        return self._plan(s_m, v0, sol.x, 0.0, sol.success)

    def stop_position(self, *, s_m: float, v_mps: float) -> float:
        """Where braking at a_min from now brings the leader to a standstill (m), on the grid."""
        dt, a_min = self.config.dt_s, self.config.leader.a_min_mps2
        v0 = max(v_mps, 0.0)
        steps = int(np.ceil(v0 / (abs(a_min) * dt))) + 1
        v = np.maximum(v0 + a_min * dt * np.arange(steps + 1), 0.0)
        return float(s_m + np.sum(0.5 * (v[:-1] + v[1:])) * dt)

    def crossing_time(self, plan: LeaderPlan, theta_m: float) -> float:
        """When the plan reaches θ (s from t_0): exact inside the horizon, at the terminal speed
        beyond it; inf if it stands before θ at the end."""
        return plan_crossing_time(plan.states, plan.controls, self._c.dt_s, theta_m)

    def window(self, *, s_m: float, v_mps: float, theta_m: float) -> tuple[float, float]:
        """[T_lo, T_hi]: the earliest crossing time of θ (full acceleration) and the latest (full
        braking; when that stops short of θ, crawling on from there at the speed floor, capped)."""
        cfg, lim = self.config, self.config.leader
        dt = cfg.dt_s
        v0 = max(v_mps, 0.0)
        t = dt * np.arange(cfg.horizon + 1)
        bounds = []
        for v in (
            np.minimum(v0 + lim.a_max_mps2 * t, max(lim.v_max_mps, v0)),
            np.maximum(v0 + lim.a_min_mps2 * t, 0.0),
        ):
            u = np.diff(v) / dt
            plan = self._plan(s_m, v0, u, 0.0, True)
            bounds.append(self.crossing_time(plan, theta_m))
        t_lo, t_hi = bounds
        if not np.isfinite(t_hi):
            t_hi = t[-1] + (theta_m - plan.states[-1, 0]) / cfg.solver.speed_floor_mps
        return t_lo, min(t_hi, cfg.solver.max_crossing_s)
