import numpy as np
import pytest

from solver.conflict import Occupancy
from solver.pet import Passage, passage, pet, predicted_passage, time_to_point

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


def test_overlapping_occupancy_gives_negative_pet() -> None:
    vut = Passage(4.0, 6.0)
    target = Passage(5.0, 7.0)
    result = pet(vut, target)
    assert result is not None and result.pet_s == pytest.approx(-1.0)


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
