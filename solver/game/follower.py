"""The follower's QP (paper Eq. 14, as built): the planner's model of the VUT.

Condensed over its accelerations a (the states are eliminated by the dynamics) plus the safety
slacks e, for one strategy and a *gate time* T_g that comes from the leader's plan:

    min (1/N) Σ_k [Q_s (s_k - s_ref,k)² + Q_v (v_k - v_ref,k)² + R_s a_k² + R_j (a_k - a_k-1)²]
        + Σ_k (ρ1 e_k + ρ2 e_k²)
    s.t. a_min <= a <= a_max, a_k = a_now for t_k < t_react, e >= 0, and at t_k, k = 1..N, and
    once more after the horizon
    rush : s_k <= w(t_k) + e_k,  w(t) = F_in - s_safe + V·max(0, t - T_g + s_safe/V)
    yield: s_k >= w(t_k) - e_k,  w(t) = F_out + s_safe - V·max(0, T_g - t + s_safe/V)

with T_g = T_L,out + τ (rush) or T_L,in - τ (yield): a minimum post-encroachment time τ with the
target (docs/method.md §3).  In rush a wall s_safe before the area keeps the VUT out until T_g and
then recedes at V; in yield a wall approaching at V from behind makes it leave the area by T_g.
V exceeds the VUT's top speed, so the gate acts at its time.  The row after the horizon is
s_N + c'·v_N against w(t_N + c'): the VUT continued at its terminal speed for c' (rush: until the
wall would open, at most the time c = v̄/(2|a_min|) in which it could stop, v̄ = max(v_0, v_ref),
since v_N²/(2|a_min|) <= c·v_N for v_N <= v̄; yield: until the wall reaches the area's exit).
Without it the model races to its stop point and brakes beyond the horizon, or is not pushed by a
gate that closes just after it.  The VUT model is a driver, not a robot: for its
reaction time it continues its current acceleration a_now (a_-1 = a_now in the jerk term), and
R_j smooths its changes of acceleration; s_ref, v_ref are its route's speed profile
(solver.game.reference).

The bounds are affine in the follower's variables for a given gate time, so the problem is a
strictly convex QP: its KKT conditions are necessary and sufficient and its solution is unique.
It is solved exactly by DAQP (an active-set method), first with hard safety rows and, only when
those are infeasible or need a multiplier above ρ1, with the slacks (the exact ℓ1 penalty then
uses them); when the response without the safety rows already satisfies them it *is* the
solution and no safety QP is solved.

The leader enters the follower's problem only through the scalar gate time T_g, which is what
lets the planner solve the bilevel game as a one-dimensional search (solver.game.planner).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.game.kinematics import Condensed, crossing_in_horizon
from solver.game.qp import DenseQP
from solver.game.reference import FollowerReference
from solver.game.types import ConflictGeometry, GameConfig, GameError, Strategy
from solver.risk import FloatArray


@dataclass(frozen=True)
class FollowerSituation:
    """One cycle's data of the follower's QP: its state, current acceleration and reference,
    and what follows from them (the motion under the fixed reaction-time controls alone)."""

    s_m: float
    v_mps: float
    accel_mps2: float
    """a_now, clipped to the model's bounds (m/s²)."""
    reference: FollowerReference
    s_drift: FloatArray
    """s_1..s_N with the free controls at zero (m)."""
    v_drift: FloatArray
    grad: FloatArray
    """The cost's gradient in the free controls at zero."""


@dataclass(frozen=True)
class FollowerResponse:
    """The follower's optimal response on its own path, with the QP's multipliers (all >= 0)."""

    states: FloatArray
    """(N+1) x 2 [s, s_dot] (m, m/s); row 0 is the initial state."""
    controls: FloatArray
    """N accelerations (m/s²), the reaction-time ones first."""
    slack: FloatArray
    """N safety slacks e_1..e_N (m); zero when the safety constraint is satisfiable."""
    mu_safety: FloatArray
    """N+1 multipliers of the safety rows (states 1..N, then the row after the horizon)."""
    mu_accel: FloatArray
    """(N - k) x 2 [lower, upper] multipliers of the free controls' bounds."""
    mu_slack: FloatArray
    """N multipliers of e >= 0."""
    bound: FloatArray | None
    """The N+1 safety bounds it responded to (None: no safety constraint)."""
    strategy: Strategy | None
    terminal_s: float
    """c' of the row after the horizon (s)."""
    success: bool

    @property
    def gated(self) -> bool:
        """True when the safety constraint shapes the response."""
        return bool(np.any(self.mu_safety > 1e-9) or np.any(self.slack > 1e-9))


@dataclass(frozen=True)
class KktResiduals:
    stationarity: float
    """max-norm of the QP's Lagrangian gradient."""
    complementarity: float
    """max |min(g, μ)| over its inequality/multiplier pairs (negative parts included)."""


class FollowerQP:
    """The follower's QP of one configuration, both strategies, built once."""

    def __init__(self, config: GameConfig) -> None:
        self.config = config
        n, dt = config.horizon, config.dt_s
        self._c = Condensed.build(n, dt)
        k = self._k = min(n - 1, round(config.follower_reaction_s / dt))
        m = n - k  # free controls
        w = config.weights
        q_s, q_v, r_s, r_j = w.q_diag[0], w.q_diag[1], w.r_diag[0], config.follower_jerk_weight
        G, D = self._c.G, self._c.D
        self._G_fix, self._D_fix = G[:, :k], D[:, :k]
        self._G, self._D = G[:, k:], D[:, k:]
        diff = np.eye(m) - np.eye(m, k=-1)  # rows: a_k - a_k-1, the first against a_now
        self._h_a = (
            2.0 / n * (q_s * self._G.T @ self._G + q_v * self._D.T @ self._D + r_s * np.eye(m))
            + 2.0 / n * r_j * diff.T @ diff
        )
        self._h_inv = np.linalg.inv(self._h_a)
        self._gs, self._gv = 2.0 / n * q_s * self._G.T, 2.0 / n * q_v * self._D.T
        self._g_now = 2.0 / n * r_j  # times -a_now, on the first free control
        h_soft = np.block(
            [
                [self._h_a, np.zeros((m, n))],
                [np.zeros((n, m)), 2.0 * config.slack_quadratic * np.eye(n)],
            ]
        )
        self._box_qp = DenseQP("follower_box", m, 0, h=self._h_a)
        # Row -> slack: the state rows use their own slack, the row after the horizon e_N.
        self._slack_map = np.vstack([np.eye(n), np.eye(n)[-1:]])
        self._sign: dict[Strategy, float] = {"rush": 1.0, "yield": -1.0}
        self._hard: dict[Strategy, DenseQP] = {}
        self._soft: dict[Strategy, DenseQP] = {}
        for s, sign in self._sign.items():
            rows = sign * self._rows(0.0)
            self._hard[s] = DenseQP(f"follower_{s}", m, n + 1, h=self._h_a, a=rows)
            self._soft[s] = DenseQP(
                f"follower_{s}_soft", m + n, n + 1, h=h_soft, a=np.hstack([rows, -self._slack_map])
            )
        lim = config.follower
        self._a_lo, self._a_hi = np.full(m, lim.a_min_mps2), np.full(m, lim.a_max_mps2)
        self._lbx = np.concatenate([self._a_lo, np.zeros(n)])
        self._ubx = np.concatenate([self._a_hi, np.full(n, np.inf)])
        self._g_soft = np.zeros(m + n)

    @property
    def n(self) -> int:
        return self._c.n

    @property
    def reaction_steps(self) -> int:
        """k: controls fixed to the current acceleration."""
        return self._k

    # -- the cycle's data ------------------------------------------------------------------
    def situation(
        self, *, s_m: float, v_mps: float, accel_mps2: float, reference: FollowerReference
    ) -> FollowerSituation:
        if not (np.isfinite(s_m) and np.isfinite(v_mps) and np.isfinite(accel_mps2)):
            raise GameError(
                f"follower QP: non-finite state s = {s_m}, v = {v_mps}, a = {accel_mps2}"
            )
        lim = self.config.follower
        a_now = float(np.clip(accel_mps2, lim.a_min_mps2, lim.a_max_mps2))
        fixed = np.full(self._k, a_now)
        s_drift = s_m + v_mps * self._c.t + self._G_fix @ fixed
        v_drift = v_mps + self._D_fix @ fixed
        grad = self._gs @ (s_drift - reference.s_m) + self._gv @ (v_drift - reference.v_mps)
        grad[0] -= self._g_now * a_now
        return FollowerSituation(s_m, v_mps, a_now, reference, s_drift, v_drift, grad)

    # -- the safety rows --------------------------------------------------------------------
    def _rows(self, c: float) -> FloatArray:
        """P: the constrained s_1..s_N and s_N + c'·v_N are P·a_free + drift."""
        return np.vstack([self._G, self._G[-1:] + c * self._D[-1:]])

    def _positions(self, states: FloatArray, c: float) -> FloatArray:
        s = states[1:, 0]
        return np.append(s, s[-1] + c * states[-1, 1])

    def wall(
        self, strategy: Strategy, gate_s: float, t_s: FloatArray, geo: ConflictGeometry
    ) -> FloatArray:
        """w(t) of the module docstring (m) at times t (s from t_0)."""
        v_gate, s_safe = self.config.gate_speed_mps, self.config.s_safe_m
        if strategy == "rush":
            return (
                geo.follower_in_m
                - s_safe
                + v_gate * np.maximum(0.0, t_s - gate_s + s_safe / v_gate)
            )
        return (
            geo.follower_out_m + s_safe - v_gate * np.maximum(0.0, gate_s - t_s + s_safe / v_gate)
        )

    def stop_time(self, sit: FollowerSituation) -> float:
        """c = v̄/(2|a_min|), v̄ = the largest of v_0 and the reference speeds (s)."""
        v_bar = max(sit.v_mps, float(np.max(sit.reference.v_mps)), 0.0)
        return v_bar / (2.0 * abs(self.config.follower.a_min_mps2))

    def terminal_time(self, strategy: Strategy, gate_s: float, sit: FollowerSituation) -> float:
        """c' of the row after the horizon for a gate time (s)."""
        cfg = self.config
        shift = cfg.s_safe_m / cfg.gate_speed_mps
        t_end = cfg.horizon * cfg.dt_s
        if strategy == "rush":
            return float(np.clip(gate_s - shift - t_end, 0.0, self.stop_time(sit)))
        return max(gate_s + shift - t_end, 0.0)

    def bound(
        self, strategy: Strategy, gate_s: float, geo: ConflictGeometry, terminal_s: float
    ) -> FloatArray:
        """The N+1 safety bounds for a gate time (s from t_0)."""
        t = self._c.t
        return self.wall(strategy, gate_s, np.append(t, t[-1] + terminal_s), geo)

    def gate_limit(
        self,
        strategy: Strategy,
        free: FollowerResponse,
        geo: ConflictGeometry,
        sit: FollowerSituation,
    ) -> float:
        """The gate times at which the response without safety rows satisfies them all: rush,
        every T_g up to the returned one; yield, every T_g from the returned one on."""
        cfg = self.config
        v_gate, s_safe = cfg.gate_speed_mps, cfg.s_safe_m
        shift = s_safe / v_gate
        s, t = free.states[1:, 0], self._c.t
        s_n, v_n = free.states[-1]
        t_end = t[-1]
        if strategy == "rush":
            near = s > geo.follower_in_m - s_safe
            limit = (
                float(np.min(t[near] - (s[near] - geo.follower_in_m) / v_gate))
                if near.any()
                else np.inf
            )
            room = geo.follower_in_m - s_safe - s_n
            if s_n + self.stop_time(sit) * v_n > geo.follower_in_m - s_safe:
                limit = min(limit, t_end + shift + max(room, 0.0) / max(v_n, 1e-9))
            return limit
        behind = s < geo.follower_out_m + s_safe
        limit = (
            float(np.max(t[behind] + (geo.follower_out_m - s[behind]) / v_gate))
            if behind.any()
            else -np.inf
        )
        need = geo.follower_out_m + s_safe - s_n
        if need > 0.0:
            limit = max(limit, t_end - shift + need / v_n if v_n > 1e-9 else np.inf)
        return limit

    # -- responses ----------------------------------------------------------------------------
    def free(self, sit: FollowerSituation) -> FollowerResponse:
        """The response without the safety constraint (only the acceleration bounds)."""
        n, m = self.n, self.n - self._k
        a: FloatArray = -self._h_inv @ sit.grad
        lam = np.zeros(m)
        ok = True
        if np.any(a < self._a_lo) or np.any(a > self._a_hi):
            sol = self._box_qp.solve(g=sit.grad, lbx=self._a_lo, ubx=self._a_hi)
            a, lam, ok = sol.x, sol.lam_x, sol.success
        return self._response(
            sit,
            a,
            np.zeros(n),
            np.zeros(n + 1),
            lam,
            np.full(n, self.config.slack_linear),
            None,
            None,
            0.0,
            ok,
        )

    def respond(
        self,
        strategy: Strategy,
        sit: FollowerSituation,
        *,
        gate_s: float,
        geometry: ConflictGeometry,
        free: FollowerResponse | None = None,
    ) -> FollowerResponse:
        """The optimal response to a gate time (s from t_0); ``free`` may pass the precomputed
        response without safety constraint (it is returned when it satisfies the gate)."""
        if not np.isfinite(gate_s):
            raise GameError(f"follower QP: non-finite gate time {gate_s}")
        free = free or self.free(sit)
        c = self.terminal_time(strategy, gate_s, sit)
        b = self.bound(strategy, gate_s, geometry, c)
        sign = self._sign[strategy]
        n, k = self.n, self._k
        if free.success and np.all(sign * (b - self._positions(free.states, c)) >= -1e-9):
            lam = free.mu_accel[:, 1] - free.mu_accel[:, 0]
            return self._response(
                sit,
                free.controls[k:],
                free.slack,
                free.mu_safety,
                lam,
                free.mu_slack,
                b,
                strategy,
                c,
                True,
            )
        rho1, m = self.config.slack_linear, n - k
        last = sign * (self._G[-1] + c * self._D[-1])
        self._hard[strategy].set_a_row(n, last)
        self._soft[strategy].set_a_row(n, np.append(last, -self._slack_map[n]))
        drift = np.append(sit.s_drift, sit.s_drift[-1] + c * sit.v_drift[-1])
        rhs = sign * (b - drift)
        hard = self._hard[strategy].solve(g=sit.grad, lbx=self._a_lo, ubx=self._a_hi, uba=rhs)
        mu_s = np.maximum(hard.lam_a, 0.0)
        per_slack = self._slack_map.T @ mu_s
        if hard.success and float(np.max(per_slack)) <= rho1:
            return self._response(
                sit,
                hard.x,
                np.zeros(n),
                mu_s,
                hard.lam_x,
                rho1 - per_slack,
                b,
                strategy,
                c,
                True,
            )
        self._g_soft[:m] = sit.grad
        self._g_soft[m:] = rho1
        sol = self._soft[strategy].solve(g=self._g_soft, lbx=self._lbx, ubx=self._ubx, uba=rhs)
        return self._response(
            sit,
            sol.x[:m],
            sol.x[m:],
            np.maximum(sol.lam_a, 0.0),
            sol.lam_x[:m],
            np.maximum(-sol.lam_x[m:], 0.0),
            b,
            strategy,
            c,
            sol.success,
        )

    def _response(
        self,
        sit: FollowerSituation,
        a_free: FloatArray,
        e: FloatArray,
        mu_s: FloatArray,
        lam_a: FloatArray,
        mu_e: FloatArray,
        b: FloatArray | None,
        strategy: Strategy | None,
        c: float,
        success: bool,
    ) -> FollowerResponse:
        mu_accel = np.empty((len(a_free), 2))
        mu_accel[:, 0] = np.maximum(-lam_a, 0.0)
        mu_accel[:, 1] = np.maximum(lam_a, 0.0)
        states = np.empty((self.n + 1, 2))
        states[0] = sit.s_m, sit.v_mps
        states[1:, 0] = sit.s_drift + self._G @ a_free
        states[1:, 1] = sit.v_drift + self._D @ a_free
        return FollowerResponse(
            states=states,
            controls=np.concatenate([np.full(self._k, sit.accel_mps2), a_free]),
            slack=e,
            mu_safety=mu_s,
            mu_accel=mu_accel,
            mu_slack=mu_e,
            bound=b,
            strategy=strategy,
            terminal_s=c,
            success=success,
        )

    def kkt(self, response: FollowerResponse, sit: FollowerSituation) -> KktResiduals:
        """The KKT residuals of a response in its QP (the slack form, Eq. 14 as built)."""
        cfg, r = self.config, response
        a, e = r.controls[self._k :], r.slack
        grad_a = self._h_a @ a + sit.grad + r.mu_accel[:, 1] - r.mu_accel[:, 0]
        grad_e = 2.0 * cfg.slack_quadratic * e + cfg.slack_linear - r.mu_slack
        pairs = [
            (a - self._a_lo, r.mu_accel[:, 0]),
            (self._a_hi - a, r.mu_accel[:, 1]),
            (e, r.mu_slack),
        ]
        if r.bound is not None and r.strategy is not None:
            sign = self._sign[r.strategy]
            grad_a += sign * self._rows(r.terminal_s).T @ r.mu_safety
            grad_e -= self._slack_map.T @ r.mu_safety
            y = self._positions(r.states, r.terminal_s)
            pairs.append((sign * (r.bound - y) + self._slack_map @ e, r.mu_safety))
        compl = max(float(np.max(np.abs(np.minimum(g, mu)))) for g, mu in pairs)
        return KktResiduals(
            stationarity=float(max(np.max(np.abs(grad_a)), np.max(np.abs(grad_e)))),
            complementarity=compl,
        )

    def crossing_time(
        self,
        response: FollowerResponse,
        theta_m: float,
        *,
        reference: FollowerReference,
        release_s: float | None = None,
    ) -> float:
        """When the response reaches arc length θ (s from t_0).

        Inside the horizon exactly; beyond it the VUT model follows its reference (the route's
        speed profile, reached at a comfortable acceleration), and does not enter before
        ``release_s`` (the rush gate) when that lies beyond the horizon.
        """
        s, v = response.states[:, 0], response.states[:, 1]
        inside = crossing_in_horizon(s, v, response.controls, self._c.dt_s, theta_m)
        if inside is not None:
            return inside
        t_end = self.config.horizon * self.config.dt_s
        t = t_end + reference.time_after(s[-1], v[-1], theta_m)
        return t if release_s is None else max(t, release_s)


def gate_time(strategy: Strategy, leader_crossing_s: float, config: GameConfig) -> float:
    """The follower's gate time from the leader's crossing time of its strategy threshold."""
    if strategy == "rush":
        return leader_crossing_s + config.follower_pet("rush")
    return leader_crossing_s - config.follower_pet("yield")
