"""Run-to-run calibration of the commanded PET (solver/calibration.py)."""

from __future__ import annotations

import numpy as np
import pytest

from solver.calibration import CalibrationConfig, CalibrationError, PetCalibration


def _campaign(plant, requests, calibration: PetCalibration) -> list[tuple[float, float, float]]:
    """(request, command, realised) per run, learning from each."""
    out = []
    for psi in requests:
        command = calibration.command_s(psi)
        realised = plant(command)
        calibration = calibration.observe(command, realised)
        out.append((psi, command, realised))
    return out


def test_without_history_the_command_is_the_request() -> None:
    cal = PetCalibration()
    assert cal.command_s(-1.7) == -1.7
    assert cal.command_s(2.2) == 2.2
    assert cal.bias_s(-1.7) == 0.0


def test_learns_a_repeated_rush_side_bias() -> None:
    """A VUT that arrives 0.4 s later than the model says on the rush side (ψ more negative)
    and is exact on the yield side: the calibrated error falls well below the uncalibrated."""
    rng = np.random.default_rng(0)

    def plant(c: float) -> float:
        return c - 0.4 + rng.normal(0.0, 0.03) if c < 0 else c + rng.normal(0.0, 0.03)

    requests = list(rng.uniform(-2.6, -1.6, 20) * rng.choice([-1.0, 1.0], 20))
    runs = _campaign(plant, requests, PetCalibration())
    late = [abs(r - psi) for psi, _, r in runs[10:] if psi < 0]
    assert late and np.mean(late) < 0.1, late  # uncalibrated, every one of these is 0.4 s off
    yield_side = [abs(c - psi) for psi, c, _ in runs if psi > 0]
    assert max(yield_side) < 0.05  # the rush side's bias is not carried over to the other order


def test_a_refused_gap_is_not_taken_for_a_bias() -> None:
    """A residual of more than ``regime_s`` (a VUT that refused and restarted) moves nothing."""
    cal = PetCalibration().observe(-1.5, -3.1).observe(-1.6, -3.2)
    assert cal.bias_s(-1.55) == 0.0
    assert cal.command_s(-1.55) == -1.55


def test_the_command_keeps_its_sign_the_floor_and_the_largest_shift() -> None:
    cfg = CalibrationConfig(floor_s=1.0, regime_s=0.75)
    cal = PetCalibration(cfg)
    for _ in range(20):  # a consistent 0.7 s late arrival at the floor
        cal = cal.observe(-1.0, -1.7)
    command = cal.command_s(-1.2)
    assert command == -1.0  # the planner is never asked below its floor, nor across zero
    assert cal.command_s(-0.6) == -0.6  # below the floor the request is passed on as it is
    cal = PetCalibration(cfg)
    for _ in range(50):
        cal = cal.observe(-3.0, -3.7)
    assert cal.command_s(-3.0) >= -3.0 + 0.6
    assert cal.command_s(-3.0) <= -3.0 + 0.75 + 1e-12


def test_the_prior_halves_the_first_correction() -> None:
    cal = PetCalibration().observe(-2.0, -2.3)
    assert cal.bias_s(-2.0) == pytest.approx(-0.15)


@pytest.mark.parametrize(
    "kwargs",
    [{"bandwidth_s": 0.0}, {"prior_runs": 0.0}, {"regime_s": -1.0}, {"floor_s": float("nan")}],
)
def test_bad_settings_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(CalibrationError):
        CalibrationConfig(**kwargs)


def test_bad_observations_are_refused() -> None:
    with pytest.raises(CalibrationError, match="finite"):
        PetCalibration().observe(-2.0, float("nan"))
    with pytest.raises(CalibrationError, match="finite"):
        PetCalibration().command_s(float("inf"))
