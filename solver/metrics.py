"""Run- and campaign-level metrics of a test campaign (paper Sec. V-A.3, Table II).

Pure functions over arrays; docs/metrics.md defines every metric, its unit and which runs it
counts.  In short, per run: the measured signed PET ψ and its error against the requested ψ*,
the VUT's maximum |jerk| (Savitzky-Golay derivative of its 20 Hz speed), the risk value and
whether the conflict was severe (r > 0.85), whether the footprints overlapped (a collision), and
validity with its reasons.  Per campaign: the mean PET error, the jerk, the velocity Hausdorff
distance of the targets across runs (mean pairwise symmetric Hausdorff of the (t, v) curves
over each pair's common window), the severe-conflict rate with a Wilson interval, the
collisions, and the invalid runs counted by reason: invalid runs are never dropped silently.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import combinations, pairwise

import numpy as np
from scipy.signal import savgol_filter
from scipy.spatial.distance import directed_hausdorff

from solver.conflict import VehicleSize
from solver.exposure.estimate import wilson_interval
from solver.pet import Overlap, Who
from solver.risk import RISK_M_S, RISK_N_S, SEVERE_RISK, FloatArray, risk_value


class MetricsError(ValueError):
    """Inputs a metric cannot be computed from (shapes, units, too few samples)."""


# -- accuracy: PET against ψ* ----------------------------------------------------------------


@dataclass(frozen=True)
class PetError:
    """How far a run's measured signed PET ψ landed from the requested ψ* (s)."""

    signed_error_s: float
    """ψ - ψ*."""
    abs_error_s: float
    """|ψ - ψ*|: the reported error (a run that swaps the passing order is far off)."""
    magnitude_error_s: float
    """| |ψ| - |ψ*| |: the error of the minimum PET alone, ignoring who passed first."""
    order_matches: bool
    """Whether the VUT passed first exactly when ψ* asked it to (ψ* = 0 matches either order)."""


def pet_error(signed_pet_s: float, psi_target_s: float) -> PetError:
    if not (math.isfinite(signed_pet_s) and math.isfinite(psi_target_s)):
        raise MetricsError(
            f"PET error needs finite values, got ψ = {signed_pet_s}, ψ* = {psi_target_s}"
        )
    d = signed_pet_s - psi_target_s
    order = psi_target_s == 0.0 or (signed_pet_s > 0.0) == (psi_target_s > 0.0)
    return PetError(d, abs(d), abs(abs(signed_pet_s) - abs(psi_target_s)), order)


# -- comfort: the VUT's jerk -------------------------------------------------------------------


@dataclass(frozen=True)
class JerkFilter:
    """Savitzky-Golay differentiation of a 20 Hz signal (docs/metrics.md "Jerk").

    A local cubic is fitted over ``window_s`` and differentiated: twice for a speed signal, once
    for an acceleration signal.  With 1.0 s at 20 Hz (21 samples), white speed noise σ_v becomes
    jerk noise of 5.3·σ_v s⁻² rms (0.16 m/s³ for a VBOX's 0.03 m/s), where plain second
    differences give 980·σ_v (29 m/s³).  The price is bandwidth: the second-derivative response
    is 3 dB down at 0.66 Hz, so a jerk held for 1 s or longer reads exactly and one of 6 m/s³
    held for 0.5 s reads 4.3 m/s³.  The signal is cut at gaps longer than ``max_gap_s``, each
    piece is resampled onto a uniform grid, and half a window at each end of a piece is dropped
    (there the fit extrapolates); pieces shorter than the window give nothing.
    """

    window_s: float = 1.0
    polyorder: int = 3
    max_gap_s: float = 0.15
    dt_s: float = 0.05

    def __post_init__(self) -> None:
        if not (self.dt_s > 0.0 and self.window_s >= 5 * self.dt_s):
            raise MetricsError(
                f"jerk filter: window {self.window_s} s too short for dt {self.dt_s} s"
            )
        if not 2 <= self.polyorder <= 5:
            raise MetricsError(f"jerk filter: polyorder {self.polyorder} outside 2..5")

    @property
    def window_samples(self) -> int:
        k = round(self.window_s / self.dt_s)
        return k if k % 2 == 1 else k + 1


def _segments(t: FloatArray, max_gap_s: float) -> list[slice]:
    cuts = np.flatnonzero(np.diff(t) > max_gap_s) + 1
    bounds = [0, *cuts.tolist(), len(t)]
    return [slice(a, b) for a, b in pairwise(bounds)]


def _check_series(t_s: FloatArray, *series: FloatArray) -> FloatArray:
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or any(np.asarray(s).shape != t.shape for s in series):
        raise MetricsError("time and signal arrays must be 1-D and of equal length")
    if t.size and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0)):
        raise MetricsError("times must be finite and strictly increasing")
    return t


def _sg_derivative(
    t: FloatArray, x: FloatArray, deriv: int, filt: JerkFilter
) -> tuple[FloatArray, FloatArray]:
    """Savitzky-Golay derivative of x(t), piece by piece between gaps, on a uniform grid."""
    times, values = [], []
    k = filt.window_samples
    for seg in _segments(t, filt.max_gap_s):
        grid = np.arange(t[seg][0], t[seg][-1] + 1e-9, filt.dt_s)
        if grid.size < k:
            continue
        resampled = np.interp(grid, t[seg], x[seg])
        d = savgol_filter(resampled, k, filt.polyorder, deriv=deriv, delta=filt.dt_s)
        # Within half a window of a piece's ends the fit extrapolates: noisier, so dropped.
        h = k // 2
        values.append(d[h : d.size - h])
        times.append(grid[h : grid.size - h])
    if not times:
        return np.empty(0), np.empty(0)
    return np.concatenate(times), np.concatenate(values)


def jerk_profile(
    t_s: FloatArray,
    *,
    speed_mps: FloatArray | None = None,
    accel_mps2: FloatArray | None = None,
    filt: JerkFilter = JerkFilter(),
) -> tuple[FloatArray, FloatArray]:
    """Filtered jerk (m/s³) on a uniform grid: (times, jerk).  Give speed or acceleration."""
    if (speed_mps is None) == (accel_mps2 is None):
        raise MetricsError("give exactly one of speed_mps and accel_mps2")
    signal = np.asarray(speed_mps if speed_mps is not None else accel_mps2, dtype=float)
    t = _check_series(t_s, signal)
    return _sg_derivative(t, signal, 2 if speed_mps is not None else 1, filt)


def max_abs_jerk(
    t_s: FloatArray,
    *,
    speed_mps: FloatArray | None = None,
    accel_mps2: FloatArray | None = None,
    filt: JerkFilter = JerkFilter(),
) -> float | None:
    """max |jerk| (m/s³) over the run; None when no piece of signal is as long as the window."""
    _, j = jerk_profile(t_s, speed_mps=speed_mps, accel_mps2=accel_mps2, filt=filt)
    return float(np.max(np.abs(j))) if j.size else None


# -- diversity: velocity Hausdorff distance ----------------------------------------------------


HAUSDORFF_STEP_S = 0.05
"""Grid step of the velocity curves compared (s): the field's 20 Hz period."""


def common_window_curves(
    a: tuple[FloatArray, FloatArray],
    b: tuple[FloatArray, FloatArray],
    *,
    step_s: float = HAUSDORFF_STEP_S,
) -> tuple[FloatArray, FloatArray]:
    """Two (t, v) curves as point sets (t - t0 in s, v in m/s) over the time both runs lasted.

    Each run's clock starts at its first sample (the run's start, both vehicles at their start
    poses); both curves are resampled on one uniform grid over [0, min(T_a, T_b)], so the point
    density does not depend on the sampling rate and the longer run's tail, which the other run
    has nothing to compare with, does not count.  Seconds and m/s are taken as they are plotted:
    a 1 s shift weighs as much as 1 m/s.
    """
    ta = _check_series(*a)
    tb = _check_series(*b)
    if ta.size < 2 or tb.size < 2:
        raise MetricsError("a velocity curve needs at least two samples")
    if step_s <= 0.0:
        raise MetricsError(f"the grid step must be positive, got {step_s}")
    window = min(ta[-1] - ta[0], tb[-1] - tb[0])
    grid = np.arange(0.0, window + 0.5 * step_s, step_s)

    def points(t: FloatArray, v: FloatArray) -> FloatArray:
        return np.column_stack([grid, np.interp(grid, t - t[0], np.asarray(v, dtype=float))])

    return points(ta, a[1]), points(tb, b[1])


def hausdorff(a: FloatArray, b: FloatArray) -> float:
    """Symmetric Hausdorff distance of two point sets (paper Eq. 21): the max of both directions.

    scipy's ``directed_hausdorff`` is one direction, h(A, B) = max_a min_b |a - b|.
    """
    return float(max(directed_hausdorff(a, b)[0], directed_hausdorff(b, a)[0]))


@dataclass(frozen=True)
class HausdorffSummary:
    """Pairwise symmetric Hausdorff distances between curves of different runs (m/s)."""

    mean: float
    """Mean over all pairs: the reported diversity (the expected distance between two runs)."""
    median: float
    max: float
    n_curves: int
    n_pairs: int


def velocity_hausdorff(
    curves: Sequence[tuple[FloatArray, FloatArray]], *, step_s: float = HAUSDORFF_STEP_S
) -> HausdorffSummary | None:
    """Diversity of (t, v) curves across runs: every pair compared over its common window
    (``common_window_curves``); None for fewer than two curves."""
    if len(curves) < 2:
        return None
    d = np.array(
        [hausdorff(*common_window_curves(a, b, step_s=step_s)) for a, b in combinations(curves, 2)]
    )
    return HausdorffSummary(
        float(d.mean()), float(np.median(d)), float(d.max()), len(curves), int(d.size)
    )


# -- exposure: severe conflicts ----------------------------------------------------------------


def is_severe(signed_pet_s: float, *, m_s: float = RISK_M_S, n_s: float = RISK_N_S) -> bool:
    """r(ψ) > 0.85 (paper Sec. V; |ψ| < 2.32 s for m = n = 6 s)."""
    return bool(risk_value(signed_pet_s, m_s, n_s) > SEVERE_RISK)


@dataclass(frozen=True)
class Rate:
    """A proportion k/n with its Wilson score interval."""

    k: int
    n: int
    rate: float
    ci_low: float
    ci_high: float
    confidence: float


def rate(k: int, n: int, *, confidence: float = 0.95) -> Rate | None:
    if n == 0:
        return None
    lo, hi = wilson_interval(k, n, confidence)
    return Rate(k, n, k / n, lo, hi, confidence)


# -- safety: collisions ------------------------------------------------------------------------


def footprint_overlap(
    pose_a: FloatArray, size_a: VehicleSize, pose_b: FloatArray, size_b: VehicleSize
) -> np.ndarray:
    """Per sample, whether two rectangular footprints overlap (separating-axis test).

    Poses are n x 3 [x, y, yaw] of each footprint's centre (m, rad) on a common clock; touching
    edges count as overlap.
    """
    a, b = np.atleast_2d(np.asarray(pose_a, float)), np.atleast_2d(np.asarray(pose_b, float))
    if a.shape != b.shape or a.shape[1] != 3:
        raise MetricsError(f"poses must both be n x 3 on one clock, got {a.shape} and {b.shape}")

    def axes(yaw: FloatArray) -> tuple[FloatArray, FloatArray]:
        return np.stack([np.cos(yaw), np.sin(yaw)], -1), np.stack([-np.sin(yaw), np.cos(yaw)], -1)

    ua, va = axes(a[:, 2])
    ub, vb = axes(b[:, 2])
    ha = (size_a.length_m / 2, size_a.width_m / 2)
    hb = (size_b.length_m / 2, size_b.width_m / 2)
    d = b[:, :2] - a[:, :2]

    def dot(u: FloatArray, w: FloatArray) -> FloatArray:
        return np.asarray(np.abs(np.einsum("ij,ij->i", u, w)))

    separated = np.zeros(len(a), dtype=bool)
    for axis in (ua, va, ub, vb):
        reach_a = ha[0] * dot(ua, axis) + ha[1] * dot(va, axis)
        reach_b = hb[0] * dot(ub, axis) + hb[1] * dot(vb, axis)
        separated |= dot(d, axis) > reach_a + reach_b
    return ~separated


def first_collision(
    t_s: FloatArray,
    pose_a: FloatArray,
    size_a: VehicleSize,
    pose_b: FloatArray,
    size_b: VehicleSize,
) -> float | None:
    """Time (s) of the first sample at which the footprints overlap; None if they never do."""
    t = np.asarray(t_s, dtype=float)
    hit = footprint_overlap(pose_a, size_a, pose_b, size_b)
    if hit.shape != t.shape:
        raise MetricsError("poses and times differ in length")
    return float(t[np.argmax(hit)]) if hit.any() else None


def collision_started_by(
    t_s: FloatArray,
    pose_vut: FloatArray,
    size_vut: VehicleSize,
    pose_target: FloatArray,
    size_target: VehicleSize,
) -> Who | None:
    """Whose footprint moved into the other's at the first contact: the one whose velocity
    (from the poses just before) points more towards the other's centre; None: no contact.
    For a contact in the first sample, the VUT (nothing is known of the motion before)."""
    t = np.asarray(t_s, dtype=float)
    hit = footprint_overlap(pose_vut, size_vut, pose_target, size_target)
    if not hit.any():
        return None
    k = int(np.argmax(hit))
    if k == 0:
        return "vut"
    a, b = np.asarray(pose_vut, float), np.asarray(pose_target, float)
    dt = max(float(t[k] - t[k - 1]), 1e-6)
    d = b[k, :2] - a[k, :2]
    d = d / max(float(np.hypot(*d)), 1e-9)
    towards_vut = float(np.dot((a[k, :2] - a[k - 1, :2]) / dt, d))
    towards_target = float(np.dot((b[k, :2] - b[k - 1, :2]) / dt, -d))
    return "vut" if towards_vut >= towards_target else "target"


# -- validity ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class TargetLimits:
    """What an object target may do (its platform's envelope: the game's leader limits of
    solver/game/types.py, whose planned a_max of 2 m/s² is the simulated chassis's drive and
    lies inside the 3 m/s² allowed here) plus the tolerances for tracking error and noise."""

    v_max_mps: float = 8.0
    a_min_mps2: float = -3.0
    a_max_mps2: float = 3.0
    l_max_m: float = 1.0
    """Largest |lateral offset| from its reference path (m): the lane half-width less margin."""
    speed_tolerance_mps: float = 0.3
    accel_tolerance_mps2: float = 0.5


def target_limit_violations(
    target_id: str,
    t_s: FloatArray,
    speed_mps: FloatArray,
    *,
    lateral_offset_m: FloatArray | None = None,
    limits: TargetLimits = TargetLimits(),
    filt: JerkFilter = JerkFilter(),
) -> tuple[str, ...]:
    """Each limit a target broke, as a sentence a field engineer can read (empty: none).

    Acceleration is the Savitzky-Golay first derivative of speed (the same filter as the jerk).
    """
    t = _check_series(t_s, np.asarray(speed_mps))
    v = np.asarray(speed_mps, dtype=float)
    out: list[str] = []
    k = int(np.argmax(v))
    if v.size and v[k] > limits.v_max_mps + limits.speed_tolerance_mps:
        out.append(
            f"{target_id}: speed {v[k]:.2f} m/s above its {limits.v_max_mps:.1f} m/s limit "
            f"at t = {t[k]:.2f} s"
        )
    grid, accel = _sg_derivative(t, v, 1, filt)
    if accel.size:
        lo, hi = int(np.argmin(accel)), int(np.argmax(accel))
        if accel[hi] > limits.a_max_mps2 + limits.accel_tolerance_mps2:
            out.append(
                f"{target_id}: acceleration {accel[hi]:.2f} m/s² above its "
                f"{limits.a_max_mps2:.1f} m/s² limit at t = {grid[hi]:.2f} s"
            )
        if accel[lo] < limits.a_min_mps2 - limits.accel_tolerance_mps2:
            out.append(
                f"{target_id}: deceleration {-accel[lo]:.2f} m/s² beyond its "
                f"{-limits.a_min_mps2:.1f} m/s² limit at t = {grid[lo]:.2f} s"
            )
    if lateral_offset_m is not None:
        l = np.abs(np.asarray(lateral_offset_m, dtype=float))
        if l.shape != t.shape:
            raise MetricsError("lateral offsets and times differ in length")
        j = int(np.argmax(l))
        if l.size and l[j] > limits.l_max_m:
            out.append(
                f"{target_id}: {l[j]:.2f} m off its path (limit {limits.l_max_m:.2f} m) "
                f"at t = {t[j]:.2f} s"
            )
    return tuple(out)


INVALID_NO_VUT = "vut-never-reached-conflict"
INVALID_NO_PET = "no-pet"
NO_PET_TEXT = "a vehicle never passed through the conflict area: no PET"
"""The one wording of a run without a PET: the run's own result says it as the campaign does."""
INVALID_DELTA = "game-hit-delta"
INVALID_LIMITS = "target-limits"
INVALID_STANDOFF = "standoff"
INVALID_OVERLAP = "overlap"


@dataclass(frozen=True)
class Validity:
    valid: bool
    reasons: tuple[tuple[str, str], ...]
    """(kind, sentence) for each reason the run is invalid; kinds are the INVALID_* constants."""


def run_validity(
    *,
    vut_entered_conflict: bool,
    signed_pet_s: float | None,
    delta_reached: bool,
    delta_s: float = 10.0,
    limit_violations: Sequence[str] = (),
    standoff: bool = False,
    overlap: Overlap | None = None,
) -> Validity:
    """A run is invalid when the VUT never reached the conflict area, both vehicles were in
    it at once (an overlap: no PET), no PET was measured (a vehicle never passed through it),
    the game hit its rationality limit δ, a standoff at the conflict area was resolved by the
    target's standoff rule (solver/standoff.py), or a target broke its limits.  Every reason
    that applies is listed."""
    reasons: list[tuple[str, str]] = []
    if not vut_entered_conflict:
        reasons.append((INVALID_NO_VUT, "the VUT never reached the conflict area"))
    elif overlap is not None:
        reasons.append(
            (
                INVALID_OVERLAP,
                f"both were in the conflict area at once from t = {overlap.t_start_s:.2f} s, "
                f"started by the {overlap.started_by} entering it: no PET",
            )
        )
    elif signed_pet_s is None:
        reasons.append((INVALID_NO_PET, NO_PET_TEXT))
    if delta_reached:
        reasons.append(
            (INVALID_DELTA, f"the game reached δ = {delta_s:.0f} s before the conflict resolved")
        )
    if standoff:
        reasons.append(
            (
                INVALID_STANDOFF,
                "a standoff at the conflict area was resolved by the target's standoff rule,"
                " not by the game",
            )
        )
    reasons.extend((INVALID_LIMITS, v) for v in limit_violations)
    return Validity(not reasons, tuple(reasons))


# -- one run, one campaign ---------------------------------------------------------------------


@dataclass(frozen=True)
class TargetTrack:
    """One target's 20 Hz record on the run's clock."""

    speed_mps: FloatArray
    pose: FloatArray
    """n x 3 [x, y, yaw] of the footprint's centre (m, rad)."""
    size: VehicleSize
    lateral_offset_m: FloatArray | None = None


@dataclass(frozen=True)
class RunRecord:
    """Everything the metrics need from one run, on one clock ``t_s`` (s, strictly increasing).

    ``signed_pet_s`` is the measured conflict-area PET of solver/pet.py (None when a vehicle
    never passed through the area); ``vut_entered_conflict`` whether the VUT ever entered it;
    ``delta_reached`` whether the game's rationality check fired (the run result's
    ``rationality_check_fired``, solver/result.py); ``standoff`` whether a
    standoff at the conflict area happened (the run's result has a ``standoff``); ``overlap``
    when both were in the conflict area at once (solver.pet.overlap; then ``signed_pet_s`` is
    None).
    """

    run_id: str
    t_s: FloatArray
    vut_speed_mps: FloatArray
    vut_pose: FloatArray
    vut_size: VehicleSize
    targets: Mapping[str, TargetTrack]
    signed_pet_s: float | None
    vut_entered_conflict: bool
    delta_reached: bool = False
    psi_target_s: float | None = None
    weight: float | None = None
    """p/q of the run's ψ* (exposure campaigns), for the importance-sampling estimates."""
    standoff: bool = False
    overlap: Overlap | None = None


@dataclass(frozen=True)
class RunMetrics:
    run_id: str
    validity: Validity
    psi_target_s: float | None
    signed_pet_s: float | None
    min_pet_s: float | None
    """|ψ|: the run's minimum PET over the conflict area (s)."""
    pet_error: PetError | None
    """Against ψ*; None without ψ* or without a measured PET."""
    risk: float | None
    severe: bool | None
    max_abs_jerk_mps3: float | None
    collision_t_s: float | None
    """First overlap of the VUT's footprint with any target's (s); None: no collision."""
    collided_with: tuple[str, ...]
    weight: float | None
    overlap: Overlap | None = None
    """Both in the conflict area at once (then no PET), and who entered while the other was in."""
    collision_started_by: Who | None = None
    """Who started the collision: whoever started the area's overlap, else whose footprint
    moved into the other's (``collision_started_by``); None: no collision."""

    @property
    def valid(self) -> bool:
        return self.validity.valid

    @property
    def collided(self) -> bool:
        return self.collision_t_s is not None


def run_metrics(
    record: RunRecord,
    *,
    limits: TargetLimits = TargetLimits(),
    filt: JerkFilter = JerkFilter(),
    m_s: float = RISK_M_S,
    n_s: float = RISK_N_S,
    delta_s: float = 10.0,
) -> RunMetrics:
    t = _check_series(record.t_s, np.asarray(record.vut_speed_mps))
    violations: list[str] = []
    collisions: list[tuple[float, str]] = []
    for tid, track in record.targets.items():
        violations += target_limit_violations(
            tid,
            t,
            track.speed_mps,
            lateral_offset_m=track.lateral_offset_m,
            limits=limits,
            filt=filt,
        )
        hit = first_collision(t, record.vut_pose, record.vut_size, track.pose, track.size)
        if hit is not None:
            collisions.append((hit, tid))
    started_by: Who | None = None
    if collisions:
        first_tid = min(collisions)[1]
        tr = record.targets[first_tid]
        started_by = (
            record.overlap.started_by
            if record.overlap is not None
            else collision_started_by(t, record.vut_pose, record.vut_size, tr.pose, tr.size)
        )
    validity = run_validity(
        vut_entered_conflict=record.vut_entered_conflict,
        signed_pet_s=record.signed_pet_s,
        delta_reached=record.delta_reached,
        delta_s=delta_s,
        limit_violations=violations,
        standoff=record.standoff,
        overlap=record.overlap,
    )
    psi = None if record.overlap is not None else record.signed_pet_s
    err = None
    if psi is not None and record.psi_target_s is not None:
        err = pet_error(psi, record.psi_target_s)
    return RunMetrics(
        run_id=record.run_id,
        validity=validity,
        psi_target_s=record.psi_target_s,
        signed_pet_s=psi,
        min_pet_s=None if psi is None else abs(psi),
        pet_error=err,
        risk=None if psi is None else float(risk_value(psi, m_s, n_s)),
        severe=None if psi is None else is_severe(psi, m_s=m_s, n_s=n_s),
        max_abs_jerk_mps3=max_abs_jerk(t, speed_mps=record.vut_speed_mps, filt=filt),
        collision_t_s=min(collisions)[0] if collisions else None,
        collided_with=tuple(sorted(tid for _, tid in collisions)),
        weight=record.weight,
        overlap=record.overlap,
        collision_started_by=started_by,
    )


@dataclass(frozen=True)
class Mean:
    """Mean of a per-run value over the runs that have it, with its standard error."""

    mean: float
    std_error: float | None
    n: int


def _mean(values: Sequence[float]) -> Mean | None:
    if not values:
        return None
    x = np.asarray(values, dtype=float)
    se = float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else None
    return Mean(float(x.mean()), se, int(x.size))


@dataclass(frozen=True)
class CampaignMetrics:
    """Table II's metrics over a campaign's runs (docs/metrics.md says which runs count)."""

    runs: tuple[RunMetrics, ...]
    n_runs: int
    n_valid: int
    invalid_by_reason: Mapping[str, int]
    """Invalid runs per reason kind (a run with two reasons counts under both)."""
    pet_error_s: Mean | None
    """Mean |ψ - ψ*| over valid runs with a ψ* (Table II's "mean error of minimum PET")."""
    pet_magnitude_error_s: Mean | None
    order_match: Rate | None
    max_jerk_mean_mps3: Mean | None
    """Mean over valid runs of each run's max |jerk|."""
    max_jerk_max_mps3: float | None
    """Largest max |jerk| of any valid run."""
    velocity_hausdorff: Mapping[str, HausdorffSummary] = field(default_factory=dict)
    """Per target id, across valid runs."""
    velocity_hausdorff_mean: float | None = None
    """Mean over targets of the mean pairwise distance (the one number in Table II)."""
    severe: Rate | None = None
    """Severe conflicts among valid runs."""
    collisions: int = 0
    """Runs (valid or not) in which the VUT's footprint overlapped a target's."""
    collisions_started_by: Mapping[str, int] = field(default_factory=dict)
    """Those collisions by who started them ("target", "vut")."""
    overlaps: int = 0
    """Runs (valid or not) in which both were in the conflict area at once (collisions or not)."""
    overlaps_started_by: Mapping[str, int] = field(default_factory=dict)


def campaign_metrics(
    records: Sequence[RunRecord],
    *,
    limits: TargetLimits = TargetLimits(),
    filt: JerkFilter = JerkFilter(),
    m_s: float = RISK_M_S,
    n_s: float = RISK_N_S,
    delta_s: float = 10.0,
    hausdorff_step_s: float = HAUSDORFF_STEP_S,
) -> CampaignMetrics:
    runs = tuple(
        run_metrics(r, limits=limits, filt=filt, m_s=m_s, n_s=n_s, delta_s=delta_s) for r in records
    )
    valid = [(rec, run) for rec, run in zip(records, runs, strict=True) if run.valid]
    reasons: Counter[str] = Counter()
    for run in runs:
        reasons.update({kind for kind, _ in run.validity.reasons})
    errors = [run.pet_error for _, run in valid if run.pet_error is not None]
    jerks = [run.max_abs_jerk_mps3 for _, run in valid if run.max_abs_jerk_mps3 is not None]
    target_ids = sorted({tid for rec, _ in valid for tid in rec.targets})
    diversity: dict[str, HausdorffSummary] = {}
    for tid in target_ids:
        curves = [(rec.t_s, rec.targets[tid].speed_mps) for rec, _ in valid if tid in rec.targets]
        summary = velocity_hausdorff(curves, step_s=hausdorff_step_s)
        if summary is not None:
            diversity[tid] = summary
    severe = [run.severe for _, run in valid if run.severe is not None]
    return CampaignMetrics(
        runs=runs,
        n_runs=len(runs),
        n_valid=len(valid),
        invalid_by_reason=dict(sorted(reasons.items())),
        pet_error_s=_mean([e.abs_error_s for e in errors]),
        pet_magnitude_error_s=_mean([e.magnitude_error_s for e in errors]),
        order_match=rate(sum(e.order_matches for e in errors), len(errors)),
        max_jerk_mean_mps3=_mean(jerks),
        max_jerk_max_mps3=max(jerks) if jerks else None,
        velocity_hausdorff=diversity,
        velocity_hausdorff_mean=(
            float(np.mean([s.mean for s in diversity.values()])) if diversity else None
        ),
        severe=rate(sum(severe), len(severe)),
        collisions=sum(run.collided for run in runs),
        collisions_started_by=dict(
            Counter(r.collision_started_by for r in runs if r.collision_started_by is not None)
        ),
        overlaps=sum(r.overlap is not None for r in runs),
        overlaps_started_by=dict(Counter(r.overlap.started_by for r in runs if r.overlap)),
    )
