"""Run- and campaign-level metrics on hand-computed cases (docs/metrics.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from solver.conflict import VehicleSize
from solver.metrics import (
    INVALID_DELTA,
    INVALID_LIMITS,
    INVALID_NO_PET,
    INVALID_NO_VUT,
    INVALID_STANDOFF,
    JerkFilter,
    MetricsError,
    RunRecord,
    TargetLimits,
    TargetTrack,
    campaign_metrics,
    common_window_curves,
    first_collision,
    footprint_overlap,
    hausdorff,
    is_severe,
    jerk_profile,
    max_abs_jerk,
    pet_error,
    rate,
    run_validity,
    target_limit_violations,
    velocity_hausdorff,
)

T = np.arange(0.0, 12.0, 0.05)  # 20 Hz


# -- PET error -----------------------------------------------------------------------------


def test_pet_error_by_hand() -> None:
    e = pet_error(1.2, 1.0)
    assert e.signed_error_s == pytest.approx(0.2) and e.abs_error_s == pytest.approx(0.2)
    assert e.magnitude_error_s == pytest.approx(0.2) and e.order_matches
    swapped = pet_error(-1.0, 1.5)  # the VUT yielded where it was asked to go first
    assert swapped.abs_error_s == pytest.approx(2.5)
    assert swapped.magnitude_error_s == pytest.approx(0.5)
    assert not swapped.order_matches
    assert pet_error(-0.3, 0.0).order_matches
    with pytest.raises(MetricsError):
        pet_error(float("nan"), 1.0)


# -- jerk ------------------------------------------------------------------------------------


def test_constant_jerk_is_recovered_exactly() -> None:
    j = -1.8
    v = 8.0 + 0.5 * T + 0.5 * j * T**2
    t_out, jerk = jerk_profile(T, speed_mps=v)
    np.testing.assert_allclose(jerk, j, atol=1e-9)
    half = JerkFilter().window_samples // 2
    assert t_out[0] == pytest.approx(T[half]) and t_out[-1] == pytest.approx(T[-1 - half])
    assert max_abs_jerk(T, accel_mps2=0.5 + j * T) == pytest.approx(1.8)


def test_filter_suppresses_gnss_noise() -> None:
    rng = np.random.default_rng(0)
    v = 6.0 + 0.03 * rng.standard_normal(T.size)  # a VBOX's speed noise, no real jerk
    raw = np.max(np.abs(np.diff(v, 2))) / 0.05**2
    assert raw > 50.0  # plain differentiation is pure noise
    assert max_abs_jerk(T, speed_mps=v) < 0.8


def test_jerk_handles_gaps_and_short_records() -> None:
    keep = (T < 4.0) | (T > 6.0)  # a 2 s dropout
    v = 3.0 + 0.25 * T**2  # jerk 0.5 m/s³
    t_out, jerk = jerk_profile(T[keep], speed_mps=v[keep])
    assert not np.any((t_out > 4.0) & (t_out < 6.0))  # nothing invented across the gap
    np.testing.assert_allclose(jerk, 0.5, atol=1e-9)
    assert max_abs_jerk(T[:10], speed_mps=v[:10]) is None  # shorter than the 1 s window
    with pytest.raises(MetricsError):
        jerk_profile(T, speed_mps=v, accel_mps2=v)
    with pytest.raises(MetricsError):
        jerk_profile(T[::-1], speed_mps=v)


# -- Hausdorff -------------------------------------------------------------------------------


def test_symmetric_hausdorff_by_hand() -> None:
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.0, 1.0], [1.0, 3.0]])
    # h(A, B) = max(1, sqrt 2) = sqrt 2; h(B, A) = max(1, 3) = 3.
    assert hausdorff(a, b) == pytest.approx(3.0)
    assert hausdorff(b, a) == pytest.approx(3.0)


def test_common_window_curves() -> None:
    # A run from t = 10 s to 20 s against one of 5 s: compared over their first 5 s each.
    a, b = common_window_curves(
        (np.array([10.0, 20.0]), np.array([0.0, 4.0])),
        (np.arange(0.0, 5.01, 0.5), np.full(11, 2.0)),
        step_s=1.0,
    )
    np.testing.assert_allclose(a, [[0, 0], [1, 0.4], [2, 0.8], [3, 1.2], [4, 1.6], [5, 2.0]])
    np.testing.assert_allclose(b, np.column_stack([np.arange(6.0), np.full(6, 2.0)]))
    with pytest.raises(MetricsError, match="two samples"):
        common_window_curves((T[:1], T[:1]), (T, T))
    with pytest.raises(MetricsError, match="step"):
        common_window_curves((T, T), (T, T), step_s=0.0)


def test_velocity_hausdorff_is_the_mean_over_pairs() -> None:
    flat = [(T, np.full(T.size, v)) for v in (1.0, 2.0, 4.0)]
    s = velocity_hausdorff(flat)
    assert s is not None
    assert (s.mean, s.median, s.max, s.n_pairs) == pytest.approx((2.0, 2.0, 3.0, 3))
    # The same curve, one run lasting twice as long: its tail has nothing to compare with.
    ramp = np.minimum(T, 3.0)
    longer = np.arange(0.0, 24.0, 0.05)
    same = velocity_hausdorff([(T, ramp), (longer, np.minimum(longer, 3.0))])
    assert same is not None and same.mean == pytest.approx(0.0, abs=1e-12)
    # A 1 m/s² ramp started 1 s later: a ramp point lies 1/√2 from the other's ramp.
    late = velocity_hausdorff([(T, ramp), (T, np.clip(T - 1.0, 0.0, 3.0))])
    assert late is not None and late.mean == pytest.approx(1.0 / math.sqrt(2.0), abs=0.03)
    assert velocity_hausdorff(flat[:1]) is None


def _baseline_target(trigger_s: float, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, duration_s, 0.05)
    return t, np.clip(1.5 * (t - trigger_s), 0.0, 3.0)


def _game_target(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, 12.0, 0.05)
    v_mid = rng.uniform(0.5, 5.5)  # rush or yield: the target's mid-run speed varies
    t_mid = rng.uniform(4.0, 8.0)
    v = np.interp(t, [0.0, 2.0, t_mid, t_mid + 2.0, 12.0], [0.0, 3.0, v_mid, 3.0, 3.0])
    return t, v


def test_paper_scale_repetitive_versus_diverse() -> None:
    """Table II's scale: a fixed trigger with ±0.1 s timing jitter gives a few hundredths
    (paper: 0.07), targets that change speed and timing by strategy more than one (paper: 0.72)."""
    rng = np.random.default_rng(5)
    baseline = [_baseline_target(rng.uniform(3.9, 4.1), rng.uniform(11.8, 12.2)) for _ in range(30)]
    game = [_game_target(rng) for _ in range(30)]
    low, high = velocity_hausdorff(baseline), velocity_hausdorff(game)
    assert low is not None and high is not None
    assert low.mean < 0.1 < 1.0 < high.mean


# -- severity, rates -------------------------------------------------------------------------


def test_severe_threshold() -> None:
    assert is_severe(2.3) and is_severe(-2.3) and is_severe(0.0)
    assert not is_severe(2.35) and not is_severe(-6.0)
    r = rate(18, 20)
    assert r is not None and r.rate == 0.9 and r.ci_low < 0.9 < r.ci_high <= 1.0
    assert rate(0, 0) is None


# -- collisions ------------------------------------------------------------------------------


CAR = VehicleSize(4.0, 2.0)


def _polygon(pose: np.ndarray, size: VehicleSize) -> Polygon:
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    hl, hw = size.length_m / 2, size.width_m / 2
    return Polygon(
        [
            (x + c * u - s * v, y + s * u + c * v)
            for u, v in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))
        ]
    )


def test_overlap_by_hand() -> None:
    a = np.array([[0.0, 0.0, 0.0]] * 4)
    b = np.array([[3.9, 0.0, 0.0], [4.1, 0.0, 0.0], [3.0, 0.0, np.pi / 2], [3.01, 0.0, np.pi / 2]])
    assert footprint_overlap(a, CAR, b, CAR).tolist() == [True, False, True, False]


def test_overlap_agrees_with_shapely() -> None:
    rng = np.random.default_rng(1)
    n = 2000
    a = np.column_stack(
        [rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-np.pi, np.pi, n)]
    )
    b = np.column_stack(
        [rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(-np.pi, np.pi, n)]
    )
    small = VehicleSize(3.65, 1.55)
    got = footprint_overlap(a, CAR, b, small)
    expected = [_polygon(p, CAR).intersects(_polygon(q, small)) for p, q in zip(a, b, strict=True)]
    assert got.tolist() == expected
    assert 0.1 < got.mean() < 0.9  # both outcomes exercised


def test_first_collision_time() -> None:
    t = np.array([0.0, 0.05, 0.1, 0.15])
    a = np.zeros((4, 3))
    b = np.array([[6.0, 0, 0], [5.0, 0, 0], [3.5, 0, 0], [3.0, 0, 0]])
    assert first_collision(t, a, CAR, b, CAR) == 0.1
    assert first_collision(t, a, CAR, b + np.array([10.0, 0.0, 0.0]), CAR) is None


# -- validity --------------------------------------------------------------------------------


def test_limit_violations_read_like_sentences() -> None:
    fine = np.clip(2.5 * T, 0.0, 6.0)
    assert target_limit_violations("t1", T, fine) == ()
    fast = np.clip(2.0 * T, 0.0, 9.0)
    (msg,) = target_limit_violations("t1", T, fast)
    assert msg.startswith("t1: speed 9.00 m/s above its 8.0 m/s limit at t = 4.50 s")
    hard = np.clip(7.0 - 5.0 * np.maximum(T - 2.0, 0.0), 0.0, None)  # 5 m/s² braking
    msgs = target_limit_violations("t1", T, hard)
    assert len(msgs) == 1 and "deceleration 5." in msgs[0] and "3.0 m/s² limit" in msgs[0]
    off = target_limit_violations("t1", T, fine, lateral_offset_m=np.where(T > 5, 1.4, 0.1))
    assert off == ("t1: 1.40 m off its path (limit 1.00 m) at t = 5.05 s",)
    assert target_limit_violations("t1", T, fast, limits=TargetLimits(v_max_mps=9.0)) == ()


def test_validity_lists_every_reason() -> None:
    assert run_validity(vut_entered_conflict=True, signed_pet_s=1.0, delta_reached=False).valid
    v = run_validity(
        vut_entered_conflict=False,
        signed_pet_s=None,
        delta_reached=True,
        limit_violations=["t1: speed 9 m/s"],
    )
    assert not v.valid
    assert [k for k, _ in v.reasons] == [INVALID_NO_VUT, INVALID_DELTA, INVALID_LIMITS]
    no_pet = run_validity(vut_entered_conflict=True, signed_pet_s=None, delta_reached=False)
    assert [k for k, _ in no_pet.reasons] == [INVALID_NO_PET]
    standoff = run_validity(
        vut_entered_conflict=True, signed_pet_s=2.5, delta_reached=False, standoff=True
    )
    assert [k for k, _ in standoff.reasons] == [INVALID_STANDOFF]


# -- one campaign ----------------------------------------------------------------------------


def _record(
    run_id: str,
    *,
    psi: float | None,
    psi_target: float,
    target_speed: float = 3.0,
    entered: bool = True,
    collide: bool = False,
    jerk: float = 1.0,
) -> RunRecord:
    vut_speed = 8.0 - 0.5 * jerk * np.maximum(T - 2.0, 0.0) ** 2 / 10.0
    vut_pose = np.column_stack([np.zeros(T.size), -30.0 + 2.0 * T, np.full(T.size, np.pi / 2)])
    target_y = (
        np.full(T.size, 50.0) if not collide else -30.0 + 2.0 * T + np.where(T > 6, 0.0, 20.0)
    )
    target_pose = np.column_stack([np.zeros(T.size), target_y, np.full(T.size, -np.pi / 2)])
    track = TargetTrack(np.full(T.size, target_speed), target_pose, VehicleSize(3.65, 1.55))
    return RunRecord(
        run_id=run_id,
        t_s=T,
        vut_speed_mps=vut_speed,
        vut_pose=vut_pose,
        vut_size=VehicleSize(4.76, 1.85),
        targets={"t1": track},
        signed_pet_s=psi,
        vut_entered_conflict=entered,
        psi_target_s=psi_target,
    )


def test_campaign_by_hand() -> None:
    records = [
        _record("a", psi=1.0, psi_target=1.5, target_speed=2.0, jerk=1.0),  # severe, error 0.5
        _record("b", psi=-3.0, psi_target=-2.0, target_speed=3.0, jerk=2.0),  # not severe, 1.0
        _record("c", psi=None, psi_target=1.0, entered=False),  # invalid
        _record("d", psi=0.4, psi_target=-1.0, target_speed=4.5, collide=True),  # severe, 1.4
    ]
    m = campaign_metrics(records)
    assert (m.n_runs, m.n_valid) == (4, 3)
    assert m.invalid_by_reason == {INVALID_NO_VUT: 1}
    assert m.runs[2].validity.reasons[0][1] == "the VUT never reached the conflict area"
    assert m.pet_error_s is not None and m.pet_error_s.mean == pytest.approx((0.5 + 1.0 + 1.4) / 3)
    assert m.pet_magnitude_error_s.mean == pytest.approx((0.5 + 1.0 + 0.6) / 3)  # type: ignore[union-attr]
    assert m.order_match.k == 2  # type: ignore[union-attr]
    assert m.severe is not None and (m.severe.k, m.severe.n) == (2, 3)
    assert m.collisions == 1 and m.runs[3].collided_with == ("t1",)
    assert m.runs[3].collision_t_s == pytest.approx(6.0, abs=0.051)
    # Constant target speeds 2, 3 and 4.5 m/s: pairwise 1.0, 2.5, 1.5 -> mean 5/3.
    assert m.velocity_hausdorff_mean == pytest.approx(5.0 / 3.0)
    # VUT jerk of the records: -jerk/10 after t = 2 s (a constant).
    assert m.max_jerk_max_mps3 == pytest.approx(0.2, abs=1e-6)
    assert m.max_jerk_mean_mps3.mean == pytest.approx((0.1 + 0.2 + 0.1) / 3, abs=0.02)  # type: ignore[union-attr]


def test_who_moved_into_whom_at_the_first_contact() -> None:
    from solver.metrics import collision_started_by

    size = VehicleSize(4.0, 2.0)
    t = np.arange(0.0, 3.0, 0.05)
    standing = np.column_stack([np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)])
    # Coming from the south at 5 m/s, heading north, into the side of the one standing.
    moving = np.column_stack([np.zeros_like(t), -10.0 + 5.0 * t, np.full_like(t, np.pi / 2)])
    assert collision_started_by(t, standing, size, moving, size) == "target"
    assert collision_started_by(t, moving, size, standing, size) == "vut"
    apart = moving + np.array([50.0, 0.0, 0.0])
    assert collision_started_by(t, standing, size, apart, size) is None


def test_an_overlap_makes_a_run_invalid_and_is_no_pet() -> None:
    from solver.metrics import INVALID_OVERLAP
    from solver.pet import Overlap

    validity = run_validity(
        vut_entered_conflict=True,
        signed_pet_s=None,
        delta_reached=False,
        overlap=Overlap("target", 3.0, 4.0),
    )
    assert not validity.valid
    (kind, sentence), *_ = validity.reasons
    assert kind == INVALID_OVERLAP and "started by the target" in sentence
