"""Concrete scenarios from the exposure model: ψ*, its weight p/q and the start that places it.

``draw_concrete`` draws the requested signed PET ψ* of each run

* ``"naturalistic"``: ψ* ~ p (the KDE); weight 1 (plain Monte Carlo under p);
* ``"proposal"``: ψ* ~ q; weight p(ψ*)/q(ψ*) (importance sampling, paper Eq. 20);
* ``"fixed"``: ψ* = ``psi_fixed`` for every run; no weight (a point mass is not a density, so a
  fixed campaign measures accuracy, not exposure),

and turns it into the left-turn scenario's parameters.  ψ* itself goes to the planner as the
run's target; the start only has to make the requested conflict reachable.  With the VUT at its
catalogue start (70 m before the conflict point) and both vehicles following ``NominalMotion``
(from their start speed, constant acceleration up to a cruise speed: the VUT's
``vut_cruise_speed_mps``, the target's ``target_speed_mps``, 3 m/s in Table I), the target's start
distance to the conflict point is chosen so that the conflict-area PET (solver/pet.py) is ψ*:

* ψ* >= 0 (the VUT first): the target enters the area ψ* after the VUT leaves it;
* ψ* < 0 (the VUT yields): the target leaves the area -ψ* before the VUT enters it.

A campaign may then spread the starts: each run's start moves by an offset drawn uniformly
from ±``start_spread_m``, so that the nominal motion alone no longer gives ψ* and the game, not
the start, has to create the conflict (rushing from a start too far out, holding back from one
too close).  The offset is drawn from its own random stream, independently of ψ* and the same
under p and q, so it cancels from the weight: the joint density ratio of (ψ*, offset) is
p(ψ*)/q(ψ*), and the same seed draws the same ψ* whatever the spread.

The distance is then clipped to the scenario's range (``target_start_distance_m``, catalogue
6-60 m); ``clipped`` records when it was, and ``psi_nominal_s`` the ψ that the (offset, clipped)
start gives under the nominal motion.  The weight is that of ψ*, clipped or not: clipping moves
the start, not what was sampled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from solver import catalog
from solver.exposure.kde import NaturalisticDensity
from solver.exposure.proposal import Proposal
from solver.pet import Passage, signed_separation_s
from solver.scenario import ConcreteScenario, Scenario, ScenarioError

SamplingMode = Literal["naturalistic", "proposal", "fixed"]
MODES: tuple[SamplingMode, ...] = ("naturalistic", "proposal", "fixed")
START_PARAMETER = "target_start_distance_m"
START_SPREAD_MAX_M = 30.0
"""Largest start spread a campaign may ask for: half the catalogue's start range (6-60 m)."""
_OFFSET_STREAM = 0x57A27
"""Second entropy word of the offsets' random stream (the ψ* stream is the bare seed)."""


class SamplingError(ValueError):
    """A sampling request that cannot be carried out."""


@dataclass(frozen=True)
class Kinematics:
    """Start speed, acceleration and cruise speed of one vehicle's nominal motion (SI)."""

    start_speed_mps: float
    accel_mps2: float
    cruise_speed_mps: float

    def __post_init__(self) -> None:
        if not (
            self.accel_mps2 > 0.0
            and self.cruise_speed_mps > 0.0
            and 0.0 <= self.start_speed_mps <= self.cruise_speed_mps
        ):
            raise SamplingError(
                f"nominal motion needs accel > 0 and 0 <= start speed <= cruise speed, got {self}"
            )

    @property
    def _ramp_s(self) -> float:
        return (self.cruise_speed_mps - self.start_speed_mps) / self.accel_mps2

    @property
    def _ramp_m(self) -> float:
        v0, v = self.start_speed_mps, self.cruise_speed_mps
        return (v * v - v0 * v0) / (2.0 * self.accel_mps2)

    def time_to_cover(self, distance_m: float) -> float:
        """Time (s) to travel ``distance_m`` >= 0 from the start."""
        if distance_m < 0.0:
            raise SamplingError(f"cannot travel a negative distance ({distance_m} m)")
        v0, a = self.start_speed_mps, self.accel_mps2
        if distance_m <= self._ramp_m:
            return (-v0 + math.sqrt(v0 * v0 + 2.0 * a * distance_m)) / a
        return self._ramp_s + (distance_m - self._ramp_m) / self.cruise_speed_mps

    def distance_after(self, t_s: float) -> float:
        """Distance (m) travelled after ``t_s`` >= 0 s."""
        if t_s <= self._ramp_s:
            return self.start_speed_mps * t_s + 0.5 * self.accel_mps2 * t_s * t_s
        return self._ramp_m + self.cruise_speed_mps * (t_s - self._ramp_s)


@dataclass(frozen=True)
class NominalMotion:
    """How the starts are placed: both vehicles from rest by default.

    The VUT's 2 m/s² is the generic driver's normal acceleration (sim/generic_driver.py); the
    target's 1.5 m/s² is the closed loop's target acceleration (solver/closedloop.py).  The VUT
    slowing for the turn is not modelled: the planner closes the loop on the real motion, and the
    measured error against ψ* (docs/metrics.md) shows what the approximation costs.
    """

    vut_start_speed_mps: float = 0.0
    vut_accel_mps2: float = 2.0
    target_start_speed_mps: float = 0.0
    target_accel_mps2: float = 1.5

    def vut(self, cruise_speed_mps: float) -> Kinematics:
        return Kinematics(self.vut_start_speed_mps, self.vut_accel_mps2, cruise_speed_mps)

    def target(self, cruise_speed_mps: float) -> Kinematics:
        return Kinematics(self.target_start_speed_mps, self.target_accel_mps2, cruise_speed_mps)


@dataclass(frozen=True)
class SampledScenario:
    """One concrete run of a campaign as drawn from the exposure model."""

    index: int
    mode: SamplingMode
    psi_target_s: float
    """ψ*: the requested signed PET handed to the planner (s; > 0: the VUT first)."""
    weight: float | None
    """p(ψ*)/q(ψ*) for ``proposal``, 1 for ``naturalistic``, None for ``fixed``."""
    p_density: float
    """p(ψ*) under the naturalistic KDE (1/s)."""
    q_density: float | None
    """q(ψ*) under the proposal (1/s); None unless the mode is ``proposal``."""
    params: dict[str, float]
    """Validated scenario parameters, ``target_start_distance_m`` included."""
    clipped: bool
    """True when the start distance for ψ* fell outside its range and was clipped."""
    unclipped_start_distance_m: float
    """The start distance that ψ* and the offset ask for before clipping (m; may be outside the
    range)."""
    psi_nominal_s: float
    """ψ that the (offset, clipped) start gives under the nominal motion (s)."""
    start_offset_m: float = 0.0
    """Offset of the start from the one ψ* asks for, drawn from ±``start_spread_m`` (m; > 0:
    farther out), before clipping."""

    def concrete(self, scenario: Scenario) -> ConcreteScenario:
        return scenario.concrete(self.params)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (campaign files, reports)."""
        return {
            "index": self.index,
            "mode": self.mode,
            "psi_target_s": self.psi_target_s,
            "weight": self.weight,
            "p_density": self.p_density,
            "q_density": self.q_density,
            "params": dict(self.params),
            "clipped": self.clipped,
            "unclipped_start_distance_m": (
                self.unclipped_start_distance_m
                if math.isfinite(self.unclipped_start_distance_m)
                else None
            ),
            "psi_nominal_s": self.psi_nominal_s,
            "start_offset_m": self.start_offset_m,
        }


@dataclass(frozen=True)
class _Timing:
    vut_in_s: float
    vut_out_s: float
    target_entry_offset_m: float
    """Distance from the target's conflict point back to where it enters the area (m)."""
    target_exit_offset_m: float
    """Distance from the conflict point on to where it leaves the area (m)."""
    target: Kinematics


def _timing(
    scenario: Scenario, params: dict[str, float], motion: NominalMotion, target_id: str
) -> _Timing:
    vut = scenario.vut
    occ_vut = scenario.occupancy(vut.id, target_id)
    occ_target = scenario.occupancy(target_id)
    s0 = occ_vut.s_point_m - vut.start_distance_to_conflict_m
    if s0 > occ_vut.s_in_m:
        raise SamplingError("the VUT starts inside the conflict area: no conflict to place")
    kin_vut = motion.vut(params["vut_cruise_speed_mps"])
    return _Timing(
        vut_in_s=kin_vut.time_to_cover(occ_vut.s_in_m - s0),
        vut_out_s=kin_vut.time_to_cover(occ_vut.s_out_m - s0),
        target_entry_offset_m=occ_target.s_point_m - occ_target.s_in_m,
        target_exit_offset_m=occ_target.s_out_m - occ_target.s_point_m,
        target=motion.target(params["target_speed_mps"]),
    )


def start_distance_for(
    psi_s: float,
    *,
    scenario: Scenario,
    params: dict[str, float],
    motion: NominalMotion = NominalMotion(),
    target_id: str | None = None,
) -> float:
    """Target start distance to the conflict point (m) that gives ψ under the nominal motion.

    Unclipped; ``-inf`` when ψ < 0 asks the target to have left the area before t = 0.
    """
    tm = _timing(scenario, params, motion, target_id or scenario.targets[0].id)
    if psi_s >= 0.0:
        return tm.target_entry_offset_m + tm.target.distance_after(tm.vut_out_s + psi_s)
    t_leave = tm.vut_in_s + psi_s
    if t_leave < 0.0:
        return -math.inf
    return tm.target.distance_after(t_leave) - tm.target_exit_offset_m


def nominal_psi(
    start_distance_m: float,
    *,
    scenario: Scenario,
    params: dict[str, float],
    motion: NominalMotion = NominalMotion(),
    target_id: str | None = None,
) -> float:
    """Signed PET (s) of the nominal motion with the target starting ``start_distance_m`` out."""
    tm = _timing(scenario, params, motion, target_id or scenario.targets[0].id)
    to_entry = start_distance_m - tm.target_entry_offset_m
    if to_entry < 0.0:
        raise SamplingError(
            f"a target {start_distance_m:.1f} m from the conflict point starts inside the area"
        )
    target = Passage(
        tm.target.time_to_cover(to_entry),
        tm.target.time_to_cover(start_distance_m + tm.target_exit_offset_m),
    )
    # Nominal motions pass through the area, and the root finding needs ψ across overlaps too.
    psi = signed_separation_s(Passage(tm.vut_in_s, tm.vut_out_s), target)
    assert psi is not None
    return psi


def check_start_spread(start_spread_m: float) -> None:
    """SamplingError unless 0 <= ``start_spread_m`` <= ``START_SPREAD_MAX_M``."""
    if not (math.isfinite(start_spread_m) and 0.0 <= start_spread_m <= START_SPREAD_MAX_M):
        raise SamplingError(
            f"start spread must be 0..{START_SPREAD_MAX_M:g} m, got {start_spread_m!r}"
        )


def draw_concrete(
    *,
    density: NaturalisticDensity,
    proposal: Proposal,
    mode: SamplingMode,
    n: int,
    seed: int,
    psi_fixed: float | None = None,
    scenario: Scenario | None = None,
    base_params: dict[str, float] | None = None,
    motion: NominalMotion = NominalMotion(),
    start_spread_m: float = 0.0,
) -> list[SampledScenario]:
    """``n`` concrete left-turn runs with their ψ*, weights and start distances.

    ``scenario`` defaults to the catalogue's ``left-turn``; ``base_params`` override its
    defaults (the start distance is always set here).  Each start moves by an offset uniform in
    ±``start_spread_m`` (module docstring).  Same arguments and seed, same draws.
    Raises SamplingError for an unknown mode, n < 1, a missing or non-finite ``psi_fixed`` in
    ``fixed`` mode (or one given in another mode), a start spread outside
    0..``START_SPREAD_MAX_M``, and ScenarioError for bad parameters.
    """
    if mode not in MODES:
        raise SamplingError(f"sampling mode {mode!r} is not one of {', '.join(MODES)}")
    if n < 1:
        raise SamplingError(f"a campaign needs at least one run, got n = {n}")
    if mode == "fixed":
        if psi_fixed is None or not math.isfinite(psi_fixed):
            raise SamplingError(f"fixed mode needs a finite psi_fixed, got {psi_fixed!r}")
    elif psi_fixed is not None:
        raise SamplingError(f"psi_fixed is only used in fixed mode, not in {mode} mode")
    check_start_spread(start_spread_m)
    scenario = scenario or catalog.get("left-turn")
    if START_PARAMETER not in {p.name for p in scenario.parameters}:
        raise ScenarioError(f"scenario {scenario.key} has no parameter {START_PARAMETER}")
    params = scenario.validate_params(dict(base_params or {}))
    start_range = next(p for p in scenario.parameters if p.name == START_PARAMETER)

    rng = np.random.default_rng(seed)
    if mode == "naturalistic":
        psi = density.sample(n, rng)
    elif mode == "proposal":
        psi = np.asarray(proposal.sample(n, rng), dtype=float)
    else:
        assert psi_fixed is not None
        psi = np.full(n, float(psi_fixed))
    offsets = np.random.default_rng([seed, _OFFSET_STREAM]).uniform(
        -start_spread_m, start_spread_m, n
    )
    p_dens = density.pdf(psi)
    q_dens = proposal.pdf(psi) if mode == "proposal" else None

    out: list[SampledScenario] = []
    for i, psi_i in enumerate(psi):
        wanted = start_distance_for(
            float(psi_i), scenario=scenario, params=params, motion=motion
        ) + float(offsets[i])
        distance = float(np.clip(wanted, start_range.min, start_range.max))
        run_params = scenario.validate_params({**params, START_PARAMETER: distance})
        if mode == "proposal":
            assert q_dens is not None
            q_i: float | None = float(q_dens[i])
            weight: float | None = float(p_dens[i] / q_dens[i])
        else:
            q_i, weight = None, (1.0 if mode == "naturalistic" else None)
        out.append(
            SampledScenario(
                index=i,
                mode=mode,
                psi_target_s=float(psi_i),
                weight=weight,
                p_density=float(p_dens[i]),
                q_density=q_i,
                params=run_params,
                clipped=distance != wanted,
                unclipped_start_distance_m=float(wanted),
                psi_nominal_s=nominal_psi(
                    distance, scenario=scenario, params=run_params, motion=motion
                ),
                start_offset_m=float(offsets[i]),
            )
        )
    return out
