import numpy as np
import pytest

from solver.conflict import Occupancy
from solver.pet import (
    Overlap,
    Passage,
    PetResult,
    encounter,
    overlap,
    passage,
    pet,
    predicted_passage,
    time_to_point,
)

OCC = Occupancy(s_in_m=47.0, s_out_m=53.0, s_point_m=50.0)


def _constant(speed: float, s0: float = 0.0, dt: float = 0.05, t_end: float = 30.0):  # type: ignore[no-untyped-def]
    t = np.arange(0.0, t_end, dt)
    return t, s0 + speed * t


def test_passage_interpolates_between_samples() -> None:
    t, s = _constant(10.0, dt=0.3)  # coarse samples: the crossings fall between them
    p = passage(t, s, OCC)
    assert p.t_in_s == pytest.approx(4.7) and p.t_out_s == pytest.approx(5.3)


def test_pet_vut_first_is_positive() -> None:
    # VUT at 10 m/s: in 4.7, out 5.3.  Target at 5 m/s: in 9.4.  PET = 9.4 - 5.3 = 4.1 s.
    vut = passage(*_constant(10.0), OCC)
    target = passage(*_constant(5.0), OCC)
    result = pet(vut, target)
    assert result is not None
    assert result.first == "vut"
    assert result.pet_s == pytest.approx(4.1, abs=1e-6)
    assert result.signed_pet_s == pytest.approx(4.1, abs=1e-6)


def test_pet_target_first_is_negative() -> None:
    vut = passage(*_constant(5.0), OCC)
    target = passage(*_constant(10.0), OCC)
    result = pet(vut, target)
    assert result is not None
    assert result.first == "target"
    assert result.signed_pet_s == pytest.approx(-4.1, abs=1e-6)


def test_no_passage_gives_undefined_pet_not_zero() -> None:
    stopped_t, stopped_s = _constant(0.0, s0=40.0)
    vut = passage(stopped_t, stopped_s, OCC)
    assert vut.t_in_s is None
    assert pet(vut, passage(*_constant(10.0), OCC)) is None


def test_an_overlap_is_no_pet_and_is_started_by_the_later_entry() -> None:
    # The VUT in 4-6 s, the target enters at 5 while it is there: the target started it.
    vut, target = Passage(4.0, 6.0), Passage(5.0, 7.0)
    assert pet(vut, target) is None
    found = encounter(vut, target)
    assert found == Overlap(started_by="target", t_start_s=5.0, t_end_s=6.0)
    assert found.duration_s == pytest.approx(1.0)
    assert overlap(target, vut) == Overlap(started_by="vut", t_start_s=5.0, t_end_s=6.0)


def test_a_vut_standing_in_the_area_while_the_target_passes_is_an_overlap_not_vut_first() -> None:
    # Once read as "VUT first by 5 s, not severe": the target left first, so the old rule
    # took vut.t_in - target.t_out = -5 and flipped its sign.
    vut, target = Passage(0.0, 10.0), Passage(2.0, 5.0)
    assert pet(vut, target) is None
    assert encounter(vut, target) == Overlap("target", 2.0, 5.0)


def test_one_still_in_the_area_at_the_end_overlaps_whoever_came_later() -> None:
    # The target entered at 3 and is still in at the end (stopped there); the VUT drove in.
    assert encounter(Passage(4.0, 6.0), Passage(3.0, None)) == Overlap("vut", 4.0, 6.0)
    assert encounter(Passage(4.0, None), Passage(3.0, None)) == Overlap("vut", 4.0, None)
    # Left before the other came: no overlap, and no PET either (one never left).
    assert encounter(Passage(1.0, 2.0), Passage(3.0, None)) is None


def test_touching_passages_are_a_zero_pet_not_an_overlap() -> None:
    found = encounter(Passage(1.0, 2.0), Passage(2.0, 3.0))
    assert isinstance(found, PetResult) and found.signed_pet_s == 0.0 and found.first == "vut"


def test_prediction_extrapolates_at_constant_speed_and_keeps_the_past() -> None:
    p = predicted_passage(
        t_s=10.0, s_m=27.0, speed_mps=10.0, occupancy=OCC, past=Passage(None, None)
    )
    assert p.t_in_s == pytest.approx(12.0) and p.t_out_s == pytest.approx(12.6)
    kept = predicted_passage(
        t_s=10.0, s_m=50.0, speed_mps=10.0, occupancy=OCC, past=Passage(9.7, None)
    )
    assert kept.t_in_s == pytest.approx(9.7) and kept.t_out_s == pytest.approx(10.3)
    assert (
        predicted_passage(
            t_s=0, s_m=0, speed_mps=0.0, occupancy=OCC, past=Passage(None, None)
        ).t_in_s
        is None
    )


def test_time_to_point() -> None:
    assert time_to_point(s_m=10.0, speed_mps=5.0, s_point_m=50.0) == pytest.approx(8.0)
    assert time_to_point(s_m=60.0, speed_mps=5.0, s_point_m=50.0) is None
    assert time_to_point(s_m=10.0, speed_mps=0.0, s_point_m=50.0) is None


def test_the_nominal_separation_runs_through_an_overlap_for_root_finding() -> None:
    from solver.pet import signed_separation_s

    assert signed_separation_s(Passage(4.0, 6.0), Passage(5.0, 7.0)) == pytest.approx(-1.0)
    assert signed_separation_s(Passage(1.0, 2.0), Passage(3.0, 4.0)) == pytest.approx(1.0)
    assert signed_separation_s(Passage(3.0, 4.0), Passage(1.0, 2.0)) == pytest.approx(-1.0)
    assert signed_separation_s(Passage(None, None), Passage(1.0, 2.0)) is None
