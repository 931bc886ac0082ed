"""The single-level NLP of one strategy σ: the leader's problem with the follower's QP replaced by
its KKT conditions (paper Eq. 16), complementarity smoothed with Fischer-Burmeister.

Built once per (config, strategy) as a parametric CasADi function; every cycle only numbers
change.  Decision variables are declared stage by stage so fatrop can exploit the OCP structure:

    X_k = [s_L, v_L, s_F, v_F, λs_{k-1}, λv_{k-1}, T_L, T_F]      k = 0..N
    U_k = [a_L, a_F, λs_k, λv_k, μ1_k, μ2_k, e_k, μ3_k, μ4_k]      k = 0..N
          (stage 0 has no e, μ3, μ4: x_0 is fixed; stage N has only e, μ3, μ4)

λ are the costates of the follower's dynamics (copied into the next stage's state so that every
stationarity condition involves one stage only), μ1/μ2 the multipliers of its acceleration
bounds, μ3 of its softened safety constraint, μ4 of slack ≥ 0; T_L, T_F accumulate the leader's
and follower's crossing times of the strategy's thresholds.

Only the longitudinal motion is in the NLP: the leader's lateral motion enters neither the
follower's problem nor the hazard, so its part of J_L is a separate convex QP
(``solver.game.lateral``) and the split is exact.

Follower's QP (Eq. 14, longitudinal; its lateral motion does not couple to the leader):
    min (1/N) Σ_k [Q_s (s_F,k - s_ref,k)² + Q_v (v_F,k - v_ref)² + R_s a_F,k²]
        + Σ_k (ρ1 e_k + ρ2 e_k²)
    s.t. double integrator, a_min <= a_F <= a_max, g3_k(x_L) = safety_k + e_k >= 0, e_k >= 0
    rush  (leader first):  s_F,k <= s_F_in - s_safe + κ·smax(s_L,k - s_L_out - s_safe)
    yield (follower first): s_F,k >= s_F_out + s_safe - κ·smax(s_L_in - s_safe - s_L,k)
The bounds are affine in the follower's variables for a given leader plan, so the follower's
problem is a convex QP and its KKT conditions are necessary and sufficient.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from solver.game.types import GameConfig, Strategy
from solver.risk import FloatArray

X_NAMES = ("sL", "vL", "sF", "vF", "lamSp", "lamVp", "TL", "TF")
U_FIRST = ("aL", "aF", "lamS", "lamV", "mu1", "mu2")
U_STATE = ("e", "mu3", "mu4")

# Parameter vector p: name -> (offset, size).
P_LAYOUT: dict[str, tuple[int, int]] = {}
for _name, _size in (
    ("xL0", 4),
    ("xF0", 2),
    ("F_in", 1),
    ("F_out", 1),
    ("L_in", 1),
    ("L_out", 1),
    ("l_max", 1),
    ("psi_target", 1),
    ("hazard_on", 1),
    ("vref_F", 1),
    ("passed_L", 1),
    ("tau_L", 1),
    ("passed_F", 1),
    ("tau_F", 1),
):
    P_LAYOUT[_name] = (sum(s for _, s in P_LAYOUT.values()), _size)
P_SIZE = sum(s for _, s in P_LAYOUT.values())
BOX = 1e4
"""Magnitude bound on every NLP variable (m, m/s, s, multipliers): inactive at any solution."""


def pack_params(**values: float | FloatArray) -> FloatArray:
    """The parameter vector from named values (every name of ``P_LAYOUT`` is required)."""
    missing = set(P_LAYOUT) - set(values)
    if missing:
        raise KeyError(f"missing NLP parameters: {sorted(missing)}")
    p = np.zeros(P_SIZE)
    for name, (off, size) in P_LAYOUT.items():
        p[off : off + size] = np.ravel(np.asarray(values[name], dtype=float))
    return p


def smax(x: ca.SX, width: float) -> ca.SX:
    """Smooth max(0, x) = (x + sqrt(x² + w²))/2: algebraic, so it never overflows."""
    return 0.5 * (x + ca.sqrt(x * x + width * width))


def softclip(x: ca.SX, width: float) -> ca.SX:
    """Smooth clip of x to [0, 1]."""
    return smax(x, width) - smax(x - 1.0, width)


def fischer_burmeister(a: ca.SX, b: ca.SX, eps: float) -> ca.SX:
    """φ_ε(a, b) = a + b - sqrt(a² + b² + 2ε); φ_ε = 0 ⇔ a > 0, b > 0, a·b = ε."""
    return a + b - ca.sqrt(a * a + b * b + 2.0 * eps)


def safety_bound(
    config: GameConfig,
    strategy: Strategy,
    s_leader: ca.SX,
    *,
    f_in: ca.SX,
    f_out: ca.SX,
    l_in: ca.SX,
    l_out: ca.SX,
) -> ca.SX:
    """The follower's safety bound on s_F given the leader's s_L (Eq. 14, as built).

    rush: an upper bound (stay s_safe before the area until the leader is s_safe past it, then
    released at κ times the leader's progress); yield: a lower bound (be s_safe past the area
    before the leader is within s_safe of it).
    """
    kappa, s_safe, w = config.release_gain, config.s_safe_m, config.solver.ramp_width_m
    if strategy == "rush":
        return f_in - s_safe + kappa * smax(s_leader - l_out - s_safe, w)
    return f_out + s_safe - kappa * smax(l_in - s_safe - s_leader, w)


@dataclass(frozen=True)
class Layout:
    """Where each named quantity of each stage sits in a flat vector (variables or constraints)."""

    stages: tuple[dict[str, slice], ...]
    size: int

    def get(self, vec: FloatArray, name: str, fill: float = np.nan) -> FloatArray:
        """The named quantity over all stages (NaN where a stage does not have it)."""
        out = np.full(len(self.stages), fill)
        for k, st in enumerate(self.stages):
            if name in st:
                out[k] = vec[st[name]][0]
        return out

    def set(self, vec: FloatArray, name: str, values: FloatArray) -> None:
        for k, st in enumerate(self.stages):
            if name in st:
                vec[st[name]] = values[k]

    def shift(self, vec: FloatArray, steps: int) -> FloatArray:
        """The vector moved ``steps`` stages earlier; the tail repeats the last stage's values."""
        out = vec.copy()
        last = len(self.stages) - 1
        for k, st in enumerate(self.stages):
            src = self.stages[min(k + steps, last)]
            for name, sl in st.items():
                if name in src and src[name].stop - src[name].start == sl.stop - sl.start:
                    out[sl] = vec[src[name]]
        return out


class _Builder:
    """Collects stage-wise variables or constraints with names, keeping their order."""

    def __init__(self, n_stages: int) -> None:
        self.items: list[ca.SX] = []
        self.stages: list[dict[str, slice]] = [{} for _ in range(n_stages)]
        self.offset = 0
        self.lower: list[float] = []
        self.upper: list[float] = []

    def add(self, k: int, name: str, expr: ca.SX, lower: float = 0.0, upper: float = 0.0) -> None:
        n = expr.numel()
        self.items.append(expr)
        self.stages[k][name] = slice(self.offset, self.offset + n)
        self.offset += n
        self.lower += [lower] * n
        self.upper += [upper] * n

    def layout(self) -> Layout:
        return Layout(tuple(self.stages), self.offset)


@dataclass(frozen=True)
class StrategyNlp:
    """One strategy's parametric NLP: solvers plus the layouts to read and shift results."""

    strategy: Strategy
    solver_warm: ca.Function
    solver_cold: ca.Function
    diagnostics: ca.Function
    """(w, p) -> (stationarity residuals, complementarity pairs g (rows) and μ (rows), J_L, ψ)."""
    step: ca.Function
    """(X_k, [a_L, a_F, λs_k, λv_k], p) -> X_{k+1}."""
    w_layout: Layout
    g_layout: Layout
    lbx: FloatArray
    ubx: FloatArray
    lbg: FloatArray
    ubg: FloatArray


def build_strategy_nlp(config: GameConfig, strategy: Strategy) -> StrategyNlp:
    """Build the KKT-reformulated NLP of one strategy (done once; takes ~0.1-1 s)."""
    n, dt = config.horizon, config.dt_s
    wts, so = config.weights, config.solver
    lim_l, lim_f = config.leader, config.follower
    q_s, q_v = wts.q_diag[0], wts.q_diag[1]
    r_s = wts.r_diag[0]
    rho1, rho2 = config.slack_linear, config.slack_quadratic
    eps = so.fb_epsilon
    rush = strategy == "rush"
    # Safety constraint g3 = sign·(bound - s_F) + e, so d g3 / d s_F = -sign.
    sign = 1.0 if rush else -1.0

    p = ca.SX.sym("p", P_SIZE)

    def par(name: str) -> ca.SX:
        off, size = P_LAYOUT[name]
        return p[off : off + size]

    xL0, xF0 = par("xL0"), par("xF0")
    f_in, f_out, l_in, l_out = par("F_in"), par("F_out"), par("L_in"), par("L_out")
    vref_f = par("vref_F")
    theta_l = l_out if rush else l_in
    theta_f = f_in if rush else f_out

    wb = _Builder(n + 1)
    gb = _Builder(n + 1)
    X = [ca.SX.sym(f"X{k}", len(X_NAMES)) for k in range(n + 1)]
    U: list[ca.SX] = []
    u_names: list[tuple[str, ...]] = []
    bounds = {
        "aL": (lim_l.a_min_mps2, lim_l.a_max_mps2),
        "vL": (0.0, lim_l.v_max_mps),
    }
    # Every variable is boxed: far from any solution, but an interior-point iterate then can never
    # overflow (fatrop loops forever on a NaN Hessian instead of failing).
    big = (-BOX, BOX)
    for k in range(n + 1):
        names = (U_FIRST if k < n else ()) + (U_STATE if k > 0 else ())
        u_names.append(names)
        U.append(ca.SX.sym(f"U{k}", len(names)))
        for i, name in enumerate(X_NAMES):
            lo, up = bounds.get(name, big) if k > 0 else big
            wb.add(k, name, X[k][i], lo, up)
        for i, name in enumerate(names):
            lo, up = bounds.get(name, big)
            wb.add(k, name, U[k][i], lo, up)

    def xv(k: int, name: str) -> ca.SX:
        return X[k][X_NAMES.index(name)]

    def uv(k: int, name: str) -> ca.SX:
        return U[k][u_names[k].index(name)]

    def crossing_fraction(s: ca.SX, ds: ca.SX, theta: ca.SX) -> ca.SX:
        # Fraction of the step spent before s reaches theta (linear interpolation in the step).
        return softclip((theta - s) / ca.sqrt(ds * ds + 1e-6), so.time_smoothing)

    def tail_time(s: ca.SX, v: ca.SX, theta: ca.SX) -> ca.SX:
        # Beyond the horizon the crossing is extrapolated at the terminal speed (floored).
        return smax(theta - s, 0.1) / floored_speed(v)

    def floored_speed(v: ca.SX) -> ca.SX:
        return so.speed_floor_mps + smax(v - so.speed_floor_mps, 0.1)

    step_in: list[ca.SX] = []
    step_out: list[ca.SX] = []
    j_smooth: ca.SX = ca.SX(0)
    j_comp: ca.SX = ca.SX(0)
    stat_rows: list[ca.SX] = []
    g_pairs: list[ca.SX] = []
    mu_pairs: list[ca.SX] = []
    for k in range(n + 1):
        if k < n:
            aL, aF = uv(k, "aL"), uv(k, "aF")
            lamS, lamV = uv(k, "lamS"), uv(k, "lamV")
            mu1, mu2 = uv(k, "mu1"), uv(k, "mu2")
            dsL = dt * xv(k, "vL") + 0.5 * dt * dt * aL
            dsF = dt * xv(k, "vF") + 0.5 * dt * dt * aF
            nxt = ca.vertcat(
                xv(k, "sL") + dsL,
                xv(k, "vL") + dt * aL,
                xv(k, "sF") + dsF,
                xv(k, "vF") + dt * aF,
                lamS,
                lamV,
                xv(k, "TL") + dt * crossing_fraction(xv(k, "sL"), dsL, theta_l),
                xv(k, "TF") + dt * crossing_fraction(xv(k, "sF"), dsF, theta_f),
            )
            if k == 0:
                step_in, step_out = [X[0], U[0][0:4], p], [nxt]
            # Fatrop's stage layout: the dynamics of stage k first, then its path constraints.
            gb.add(k, "dyn", X[k + 1] - nxt)
            if k == 0:
                gb.add(0, "init", X[0][0:4] - ca.vertcat(xL0[0:2], xF0))
                gb.add(0, "init0", X[0][4:8])
            # Follower stationarity in a_F,k.
            st_u = 2.0 / n * r_s * aF + 0.5 * dt * dt * lamS + dt * lamV - mu1 + mu2
            g1, g2 = aF - lim_f.a_min_mps2, lim_f.a_max_mps2 - aF
            gb.add(k, "stat_u", st_u)
            gb.add(k, "fb1", fischer_burmeister(g1, mu1, eps))
            gb.add(k, "fb2", fischer_burmeister(g2, mu2, eps))
            stat_rows.append(st_u)
            g_pairs += [g1, g2]
            mu_pairs += [mu1, mu2]
            j_smooth += r_s * aL * aL
        if k > 0:
            e, mu3, mu4 = uv(k, "e"), uv(k, "mu3"), uv(k, "mu4")
            sF, vF = xv(k, "sF"), xv(k, "vF")
            lamS_n = uv(k, "lamS") if k < n else 0
            lamV_n = uv(k, "lamV") if k < n else 0
            s_ref_f = xF0[0] + vref_f * k * dt
            st_s = 2.0 / n * q_s * (sF - s_ref_f) + lamS_n - xv(k, "lamSp") + sign * mu3
            st_v = 2.0 / n * q_v * (vF - vref_f) + dt * lamS_n + lamV_n - xv(k, "lamVp")
            # Divided by ρ1 to keep the multipliers' scale; a unit coefficient on μ4 would also
            # make fatrop's automatic structure detection mistake this row for dynamics.
            st_e = 1.0 + (2.0 * rho2 * e - mu3 - mu4) / rho1
            bound = safety_bound(
                config, strategy, xv(k, "sL"), f_in=f_in, f_out=f_out, l_in=l_in, l_out=l_out
            )
            g3 = sign * (bound - sF) + e
            gb.add(k, "stat_s", st_s)
            gb.add(k, "stat_v", st_v)
            gb.add(k, "stat_e", st_e)
            gb.add(k, "fb3", fischer_burmeister(g3, mu3, eps))
            gb.add(k, "fb4", fischer_burmeister(e, mu4, eps))
            stat_rows += [st_s, st_v, st_e]
            g_pairs += [g3, e]
            mu_pairs += [mu3, mu4]
            ds_ref = xv(k, "sL") - (xL0[0] + lim_l.v_ref_mps * k * dt)
            dv_ref = xv(k, "vL") - lim_l.v_ref_mps
            j_comp += q_s * ds_ref**2 + q_v * dv_ref**2

    t_l = par("passed_L") * par("tau_L") + (1 - par("passed_L")) * (
        xv(n, "TL") + tail_time(xv(n, "sL"), xv(n, "vL"), theta_l)
    )
    t_f_own = xv(n, "TF") + tail_time(xv(n, "sF"), xv(n, "vF"), theta_f)
    if rush:
        # Beyond the horizon a waiting follower stays gated by its safety constraint: it can
        # enter only after the leader has cleared by s_safe, and it starts from its stop point.
        gap_f = smax(theta_f - xv(n, "sF"), 0.1)
        t_gate = (
            t_l
            + config.s_safe_m / floored_speed(xv(n, "vL"))
            + ca.sqrt(2.0 * gap_f / lim_f.a_max_mps2 + 1e-2)
        )
        t_f_own = t_f_own + smax(t_gate - t_f_own, 0.1)
    t_f = par("passed_F") * par("tau_F") + (1 - par("passed_F")) * t_f_own
    psi = t_l - t_f
    j_hazard = ((psi - par("psi_target")) / wts.psi_scale_s) ** 2
    cost = (
        wts.w_smooth * j_smooth / n
        + wts.w_compliance * j_comp / n
        + par("hazard_on") * wts.w_hazard * j_hazard
    )

    w = ca.vertcat(*wb.items)
    g = ca.vertcat(*gb.items)
    nlp = {"x": w, "p": p, "f": cost, "g": g}
    lbg, ubg = np.array(gb.lower), np.array(gb.upper)
    structure = {
        "nx": [len(X_NAMES)] * (n + 1),
        "nu": [U[k].numel() for k in range(n + 1)],
        "ng": [
            sum(sl.stop - sl.start for name, sl in st.items() if name != "dyn") for st in gb.stages
        ],
    }
    solvers = [_make_solver(nlp, config, lbg, ubg, structure, warm) for warm in (True, False)]
    # One stage of the dynamics, (X_k, [a_L, a_F, λs_k, λv_k], p) -> X_{k+1}: stages differ only
    # in which variables they read, so stage 0's expression serves all.
    step = ca.Function("step", step_in, step_out).expand()
    diagnostics = ca.Function(
        "diag",
        [w, p],
        [ca.vertcat(*stat_rows), ca.vertcat(*g_pairs), ca.vertcat(*mu_pairs), cost, psi],
        {"cse": True},
    ).expand()
    return StrategyNlp(
        strategy=strategy,
        solver_warm=solvers[0],
        solver_cold=solvers[1],
        diagnostics=diagnostics,
        step=step,
        w_layout=wb.layout(),
        g_layout=gb.layout(),
        lbx=np.array(wb.lower),
        ubx=np.array(wb.upper),
        lbg=lbg,
        ubg=ubg,
    )


def rollout(nlp: StrategyNlp, w: FloatArray, p: FloatArray) -> FloatArray:
    """``w`` with every state re-simulated from p's initial state under w's controls.

    Makes a (shifted) initial guess dynamically consistent, so the solver starts with only the
    optimality conditions to fix.  λ_{-1} (unused) is set to zero.
    """
    lay = nlp.w_layout
    out = w.copy()
    n = len(lay.stages) - 1
    x = np.zeros(len(X_NAMES))
    x[0:2] = p[P_LAYOUT["xL0"][0] : P_LAYOUT["xL0"][0] + 2]
    x[2:4] = p[P_LAYOUT["xF0"][0] : P_LAYOUT["xF0"][0] + 2]
    for k in range(n + 1):
        st = lay.stages[k]
        for i, name in enumerate(X_NAMES):
            out[st[name]] = x[i]
        if k < n:
            u = [out[st[name]][0] for name in ("aL", "aF", "lamS", "lamV")]
            x = np.asarray(nlp.step(x, u, p)).ravel()
    return out


def _make_solver(
    nlp: dict[str, ca.SX],
    config: GameConfig,
    lbg: FloatArray,
    ubg: FloatArray,
    structure: dict[str, list[int]],
    warm: bool,
) -> ca.Function:
    so = config.solver
    common: dict[str, Any] = {
        "print_time": False,
        "record_time": True,
        "expand": True,
        "error_on_fail": False,
    }
    if warm and so.warm_plugin == "fatrop":
        opts: dict[str, Any] = {
            **common,
            "structure_detection": "manual",
            "N": config.horizon,
            **structure,
            "equality": [bool(lo == up) for lo, up in zip(lbg, ubg, strict=True)],
            "fatrop": {
                "print_level": 0,
                "max_iter": so.max_iter_warm,
                "tol": so.tol,
                "mu_init": so.mu_init_warm,
                "bound_push": 1e-8,
            },
        }
        return ca.nlpsol("kkt_nlp_warm", "fatrop", nlp, opts)
    ipopt: dict[str, Any] = {
        "print_level": 0,
        "sb": "yes",
        "tol": so.tol,
        "mu_strategy": "monotone",
        "max_iter": so.max_iter_warm if warm else so.max_iter_cold,
        "max_wall_time": so.max_wall_s if warm else so.max_wall_cold_s,
        "mu_init": so.mu_init_warm if warm else so.mu_init_cold,
    }
    if warm:
        ipopt |= {
            "warm_start_init_point": "yes",
            "warm_start_bound_push": 1e-8,
            "warm_start_mult_bound_push": 1e-8,
        }
    return ca.nlpsol(
        "kkt_nlp_warm" if warm else "kkt_nlp_cold", "ipopt", nlp, {**common, "ipopt": ipopt}
    )
