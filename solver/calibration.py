"""Run-to-run calibration of the requested PET over a campaign (docs/method.md §9).

The game's model of the VUT is a generic driver; a real VUT differs from it in ways that repeat
from run to run (its reaction, its powertrain, how slowly it takes the turn), and once the target
has left the conflict area it has no lever left on when the VUT arrives.  What repeats can be
learnt from the runs already made, as iterative learning control does on a repeated task: each
valid run gives a pair (command ψ_c sent to the planner, realised ψ), and the next run with
request ψ* is commanded

    ψ_c = ψ* - b(ψ_c),   b(c) = Σ_i K(c - c_i) (ψ_i - c_i) / (Σ_i K(c - c_i) + n₀)

a kernel-weighted mean of the residuals of earlier runs of the same passing order near that
command (Gaussian K of ``bandwidth_s``), shrunk towards no correction by ``prior_runs`` runs' worth
of "no bias", solved by fixed-point iteration.  Residuals larger than ``regime_s`` are not a bias
but a different outcome (a VUT that refused the gap and restarted), which no shift of the command
repairs; they are left out of b.  The command keeps the request's sign and the planner's floor
``floor_s`` (the game's τ: a target never plans to be within 1 s of the VUT in the area), and the
bias moves it at most ``regime_s`` from the request.

What a refusal teaches instead is where this VUT's clearance margin lies.  Where the target
passes first (ψ < 0) the VUT, passing second, picks its own gap: a request at or inside the
largest command it refused would be refused again (a 1-2 s error and a conflict that is not
severe), so it is asked ``refusal_step_s`` beyond that command; a refusal there moves the edge
on.  This applies below the floor too.  Where the VUT passes first the target holds the gap, and a
late VUT is a bias, not a refusal.

The campaign records both ψ* and ψ_c for every run; errors, severity and importance weights are
those of ψ*, the request, never of the command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class CalibrationError(ValueError):
    """A calibration setting or observation outside its domain."""


@dataclass(frozen=True)
class CalibrationConfig:
    bandwidth_s: float = 0.5
    """Width of the kernel over commands (s): runs this close inform each other most."""
    prior_runs: float = 1.0
    """Weight of the prior "no bias", in runs: the first run's residual is halved."""
    regime_s: float = 0.75
    """Residuals beyond this (s) are a different outcome, not a bias; also the largest shift."""
    floor_s: float = 1.0
    """Smallest |ψ_c| (s) commanded for a request at or above it (the game's τ)."""
    refusal_step_s: float = 0.25
    """How far beyond the largest refused |command| of a passing order the next command goes."""
    iterations: int = 4

    def __post_init__(self) -> None:
        values = (self.bandwidth_s, self.prior_runs, self.regime_s, self.floor_s)
        if not all(math.isfinite(v) for v in values):
            raise CalibrationError(f"calibration settings must be finite, got {values}")
        if self.bandwidth_s <= 0.0 or self.regime_s <= 0.0:
            raise CalibrationError(
                f"calibration needs a positive bandwidth and regime, got "
                f"{self.bandwidth_s} s and {self.regime_s} s"
            )
        if self.refusal_step_s <= 0.0 or not math.isfinite(self.refusal_step_s):
            raise CalibrationError(
                f"calibration needs a positive refusal step, got {self.refusal_step_s} s"
            )
        if self.prior_runs <= 0.0 or self.floor_s < 0.0 or self.iterations < 1:
            raise CalibrationError(
                f"calibration needs prior_runs > 0, floor_s >= 0 and iterations >= 1, got "
                f"{self.prior_runs}, {self.floor_s} s, {self.iterations}"
            )


@dataclass(frozen=True)
class PetCalibration:
    """The learnt correction: immutable; ``observe`` returns the updated calibration."""

    config: CalibrationConfig = CalibrationConfig()
    commands_s: tuple[float, ...] = ()
    realised_s: tuple[float, ...] = ()

    def observe(self, command_s: float, realised_s: float) -> PetCalibration:
        """Add one valid run's (command, measured signed PET)."""
        if not (math.isfinite(command_s) and math.isfinite(realised_s)):
            raise CalibrationError(
                f"calibration observation must be finite, got command {command_s} s, "
                f"realised {realised_s} s"
            )
        return PetCalibration(
            self.config, (*self.commands_s, command_s), (*self.realised_s, realised_s)
        )

    def bias_s(self, command_s: float) -> float:
        """b(c): the expected realised minus commanded ψ for command c, from the same passing
        order's runs (0 without any)."""
        c = np.asarray(self.commands_s, dtype=float)
        r = np.asarray(self.realised_s, dtype=float)
        residual = r - c
        cfg = self.config
        same = (np.sign(c) == np.sign(command_s)) & (np.abs(residual) <= cfg.regime_s)
        if not same.any():
            return 0.0
        k = np.exp(-0.5 * ((c[same] - command_s) / cfg.bandwidth_s) ** 2)
        return float((k * residual[same]).sum() / (k.sum() + cfg.prior_runs))

    def refusal_edge_s(self, side: float) -> float | None:
        """The largest |command| of this passing order (sign ``side``) that the VUT refused:
        the target went first as asked, but the VUT came more than ``regime_s`` later than
        commanded (it yielded and restarted).  None if it refused none, and always where the
        VUT passes first (``side`` > 0)."""
        if side > 0.0:
            return None
        c = np.asarray(self.commands_s, dtype=float)
        r = np.asarray(self.realised_s, dtype=float)
        refused = (
            (np.sign(c) == side) & (np.sign(r) == side) & (side * (r - c) > self.config.regime_s)
        )
        return float(np.max(side * c[refused])) if refused.any() else None

    def command_s(self, psi_target_s: float) -> float:
        """ψ_c for the request ψ*: ψ* itself without history.  Below the floor the bias is not
        applied (the planner aims at the floor there whatever it is told); a refusal edge is."""
        cfg = self.config
        if not math.isfinite(psi_target_s):
            raise CalibrationError(f"requested PET must be finite, got {psi_target_s}")
        if psi_target_s == 0.0 or not self.commands_s:
            return psi_target_s
        side = 1.0 if psi_target_s > 0.0 else -1.0
        command = psi_target_s
        if abs(psi_target_s) >= cfg.floor_s:
            for _ in range(cfg.iterations):
                shift = float(np.clip(-self.bias_s(command), -cfg.regime_s, cfg.regime_s))
                command = side * max(side * (psi_target_s + shift), cfg.floor_s)
        edge = self.refusal_edge_s(side)
        if edge is not None:
            # Asked for again, a gap it refused would be refused again: ask a step beyond the
            # largest one it refused (a refusal there moves the edge on).
            command = side * max(side * command, edge + cfg.refusal_step_s)
        return command

    def describe(self) -> dict[str, float | str]:
        """Kind and settings, for the campaign file."""
        cfg = self.config
        return {
            "kind": "kernel-run-to-run",
            "bandwidth_s": cfg.bandwidth_s,
            "prior_runs": cfg.prior_runs,
            "regime_s": cfg.regime_s,
            "floor_s": cfg.floor_s,
            "refusal_step_s": cfg.refusal_step_s,
        }
