"""One run's closed loop, free of transport and clock: observe states, step, read the outcome.

The real-time worker (over MQTT) and the lockstep simulator feed the same object, so a
scenario behaves identically on both clocks.  Each ``step(t)`` returns the trajectories to send
to the targets and what the planner decided; ``done`` says when the interaction is over.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from solver.baseline import BaselineTrigger
from solver.pet import Passage, passage, pet, predicted_passage, time_to_point
from solver.scenario import ConcreteScenario
from solver.trajectory import PathTrajectory, speed_profile

HORIZON_S = 3.0
TRAJECTORY_DT_S = 0.1
TARGET_ACCEL_MPS2 = 1.5
TARGET_DECEL_MPS2 = 3.0
# After both vehicles have left the conflict area, keep recording this long.
SETTLE_S = 1.5


@dataclass
class Track:
    """Arc-length history of one participant on its own path."""

    t: list[float] = field(default_factory=list)
    s: list[float] = field(default_factory=list)
    l: list[float] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)

    @property
    def latest(self) -> tuple[float, float, float] | None:
        return (self.t[-1], self.s[-1], self.speed[-1]) if self.t else None


@dataclass(frozen=True)
class StepOutput:
    trajectories: dict[str, PathTrajectory]
    predicted_pet_s: float | None
    strategy: str | None
    done: bool
    done_reason: str | None


class RunLoop:
    def __init__(self, concrete: ConcreteScenario, *, method: str, t_start_s: float) -> None:
        if method != "baseline":
            raise ValueError(f"method {method!r} is not implemented in the closed loop yet")
        self.concrete = concrete
        self.scenario = concrete.scenario
        self.method = method
        self.t_start_s = t_start_s
        self.tracks: dict[str, Track] = {p.id: Track() for p in self.scenario.participants}
        params = concrete.params
        self.triggers = {
            t.id: BaselineTrigger(
                ttc_min_s=params.get("trigger_ttc_min_s", 4.5),
                ttc_max_s=params.get("trigger_ttc_max_s", 5.5),
                target_speed_mps=params.get("target_speed_mps", 3.0),
            )
            for t in self.scenario.targets
        }
        self.predicted_pets: list[tuple[float, float]] = []

    # -- input -----------------------------------------------------------------------------
    def observe(
        self, participant: str, *, t_s: float, x_m: float, y_m: float, speed_mps: float
    ) -> None:
        track = self.tracks.get(participant)
        if track is None or (track.t and t_s <= track.t[-1]):
            return  # unknown participant or out-of-order sample
        s, l = self.scenario.path(participant).to_frenet(x_m, y_m)
        track.t.append(t_s)
        track.s.append(float(s))
        track.l.append(float(l))
        track.speed.append(speed_mps)

    # -- the cycle -------------------------------------------------------------------------
    def passage_of(self, participant: str, target: str | None = None) -> Passage:
        track = self.tracks[participant]
        return passage(
            np.array(track.t), np.array(track.s), self.scenario.occupancy(participant, target)
        )

    def step(self, t_s: float) -> StepOutput:
        vut = self.scenario.vut
        vut_latest = self.tracks[vut.id].latest
        trajectories: dict[str, PathTrajectory] = {}
        predicted: float | None = None
        for target in self.scenario.targets:
            latest = self.tracks[target.id].latest
            if latest is None or vut_latest is None:
                continue
            occupancy_vut = self.scenario.occupancy(vut.id, target.id)
            ttc = time_to_point(
                s_m=vut_latest[1], speed_mps=vut_latest[2], s_point_m=occupancy_vut.s_point_m
            )
            v_goal = self.triggers[target.id].desired_speed(t_s=t_s, vut_time_to_conflict_s=ttc)
            trajectories[target.id] = speed_profile(
                t0_s=t_s,
                s0_m=latest[1],
                v0_mps=latest[2],
                v_goal_mps=v_goal,
                accel_max_mps2=TARGET_ACCEL_MPS2,
                decel_max_mps2=TARGET_DECEL_MPS2,
                dt_s=TRAJECTORY_DT_S,
                steps=int(HORIZON_S / TRAJECTORY_DT_S) + 1,
            )
            predicted = self._predicted_pet(target.id, t_s)
        if predicted is not None:
            self.predicted_pets.append((t_s, predicted))
        done, reason = self._finished(t_s)
        return StepOutput(trajectories, predicted, "baseline", done, reason)

    def _predicted_pet(self, target_id: str, t_s: float) -> float | None:
        out = []
        for pid in (self.scenario.vut.id, target_id):
            latest = self.tracks[pid].latest
            assert latest is not None
            out.append(
                predicted_passage(
                    t_s=t_s,
                    s_m=latest[1],
                    speed_mps=latest[2],
                    occupancy=self.scenario.occupancy(pid, target_id),
                    past=self.passage_of(pid, target_id),
                )
            )
        result = pet(out[0], out[1])
        return None if result is None else result.pet_s

    def _finished(self, t_s: float) -> tuple[bool, str | None]:
        if t_s - self.t_start_s > self.scenario.max_duration_s:
            return True, f"time limit of {self.scenario.max_duration_s:.0f} s reached"
        exits = [self.passage_of(p.id).t_out_s for p in self.scenario.participants]
        done = [e for e in exits if e is not None]
        if len(done) == len(exits) and t_s - max(done) > SETTLE_S:
            return True, "every participant has left the conflict area"
        return False, None

    # -- outcome ---------------------------------------------------------------------------
    def result(self) -> dict[str, object]:
        """The run's measured outcome (PET over the conflict area with the first target)."""
        target = self.scenario.targets[0].id
        measured = pet(self.passage_of(self.scenario.vut.id, target), self.passage_of(target))
        predicted = [p for _, p in self.predicted_pets]
        valid = measured is not None
        return {
            "min_pet_s": None if measured is None else round(measured.pet_s, 3),
            "signed_pet_s": None if measured is None else round(measured.signed_pet_s, 3),
            "first": None if measured is None else measured.first,
            "min_predicted_pet_s": round(min(predicted), 3) if predicted else None,
            "valid": valid,
            "invalid_reason": None if valid else "a vehicle never passed through the conflict area",
            "trigger_t_s": self.triggers[target].triggered_at_s,
            "samples": {pid: len(track.t) for pid, track in self.tracks.items()},
        }
