"""The double integrator of paper Eq. 3-4, condensed, and crossing times along a plan.

Controls u_k act on [t_k, t_{k+1}), t_k = k·dt, k = 0..N-1; states at t_0..t_N.  Condensed, the
arc length and speed at the grid points are affine in the controls:

    s_k = s_0 + v_0 t_k + (G u)_k,  v_k = v_0 + (D u)_k,  G_kj = dt²(k - j - ½),  D_kj = dt (j < k)

and so is the arc length at any time T >= 0, the plan extended past t_N at its terminal speed:

    s(T) = s_0 + v_0 T + g(T)ᵀu,   g_j(T) = ½·clip(T - t_j, 0, dt)² + dt·max(T - t_{j+1}, 0)

with ds/dT = v(T) = v_0 + g'(T)ᵀu, g'_j(T) = clip(T - t_j, 0, dt).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.risk import FloatArray


@dataclass(frozen=True)
class Condensed:
    """G, D (N x N, rows = states 1..N) and the grid of one horizon."""

    n: int
    dt_s: float
    G: FloatArray
    D: FloatArray
    t: FloatArray
    """t_1..t_N (s)."""

    @classmethod
    def build(cls, n: int, dt_s: float) -> Condensed:
        k = np.arange(1, n + 1)[:, None]
        j = np.arange(n)[None, :]
        below = j < k
        G = np.where(below, dt_s * dt_s * (k - j - 0.5), 0.0)
        D = np.where(below, dt_s, 0.0)
        return cls(n=n, dt_s=dt_s, G=G, D=D, t=dt_s * np.arange(1, n + 1, dtype=float))

    def states(self, s0: float, v0: float, u: FloatArray) -> FloatArray:
        """(N+1) x 2 [s, v] at t_0..t_N under controls u."""
        out = np.empty((self.n + 1, 2))
        out[0] = s0, v0
        out[1:, 0] = s0 + v0 * self.t + self.G @ u
        out[1:, 1] = v0 + self.D @ u
        return out

    def g(self, T_s: float) -> tuple[FloatArray, FloatArray]:
        """g(T) and g'(T) of the module docstring (T >= 0, also beyond t_N)."""
        tj = self.dt_s * np.arange(self.n)
        into = np.clip(T_s - tj, 0.0, self.dt_s)
        return 0.5 * into * into + self.dt_s * np.maximum(T_s - tj - self.dt_s, 0.0), into


def crossing_in_horizon(
    s: FloatArray, v: FloatArray, u: FloatArray, dt_s: float, theta_m: float
) -> float | None:
    """First time (s from t_0) the plan reaches arc length θ inside the horizon, exact within the
    step (s is quadratic in time there); 0 if it starts at or past θ; None if it never does."""
    if s[0] >= theta_m:
        return 0.0
    reached = np.flatnonzero(s[1:] >= theta_m)
    if len(reached) == 0:
        return None
    k = int(reached[0])
    d = theta_m - s[k]
    disc = max(v[k] * v[k] + 2.0 * u[k] * d, 0.0)
    # The root of s_k + v_k τ + ½u_k τ² = θ written so that it is stable for u_k -> 0.
    tau = 2.0 * d / max(v[k] + np.sqrt(disc), 1e-12)
    return k * dt_s + min(tau, dt_s)


def plan_crossing_time(
    states: FloatArray, controls: FloatArray, dt_s: float, theta_m: float
) -> float:
    """When a leader plan ((N+1) x >=2 states [s, v, ...], N controls) reaches θ (s from its
    t_0): exactly inside the horizon, at its terminal speed beyond; inf if it stands before θ."""
    s, v = states[:, 0], states[:, 1]
    inside = crossing_in_horizon(s, v, controls, dt_s, theta_m)
    if inside is not None:
        return inside
    if v[-1] <= 1e-9:
        return float("inf")
    return float((len(s) - 1) * dt_s + (theta_m - s[-1]) / v[-1])
