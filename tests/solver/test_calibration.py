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


def test_a_refused_gap_is_not_taken_for_a_bias_but_not_asked_for_again() -> None:
    """A residual of more than ``regime_s`` (a VUT that refused the gap and restarted) is no
    bias; the next request at or inside it is asked a step beyond the largest refused one."""
    cal = PetCalibration().observe(-1.5, -3.1).observe(-1.6, -3.2)
    assert cal.bias_s(-1.55) == 0.0
    assert cal.refusal_edge_s(-1.0) == 1.6
    assert cal.command_s(-1.55) == pytest.approx(-1.85)  # 1.6 + the 0.25 s step
    assert cal.command_s(-1.0) == pytest.approx(-1.85)  # also below the game's floor
    assert cal.command_s(-0.6) == pytest.approx(-1.85)
    assert cal.command_s(-2.3) == -2.3  # beyond the edge: as asked
    assert cal.command_s(1.5) == 1.5  # the other passing order knows of no refusal
    assert cal.refusal_edge_s(1.0) is None
    # Where the VUT passes first the target holds the gap: a late VUT there is no refusal.
    late_first = PetCalibration().observe(1.5, 2.6).observe(0.5, 1.6)
    assert late_first.refusal_edge_s(1.0) is None and late_first.command_s(1.2) == 1.2
    refused_again = cal.observe(-1.85, -3.3)
    assert refused_again.command_s(-1.55) == pytest.approx(-2.1)  # the edge moves on


def test_a_sequence_of_requests_against_a_vut_that_refuses_close_gaps() -> None:
    """A VUT that refuses every rush closer than 1.7 s (and restarts, 3 s) and realises the
    others as asked: after one refusal the campaign stops asking inside its margin."""

    def vut(command: float) -> float:
        return -3.0 if -1.7 < command < 0 else command

    rng = np.random.default_rng(1)
    requests = list(-rng.uniform(1.0, 2.3, 40))
    runs = _campaign(vut, requests, PetCalibration())
    refused = [psi for psi, _, realised in runs if realised == -3.0]
    assert 1 <= len(refused) <= 2, refused  # the first inside the margin, perhaps one more
    assert all(abs(realised - psi) < 0.9 for psi, _, realised in runs[20:])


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
