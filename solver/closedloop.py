"""One run's closed loop, free of transport and clock: observe states, step, read the outcome.

The real-time worker (over MQTT) and the lockstep simulator feed the same object, so a
scenario behaves identically on both clocks.  Each ``step(t)`` returns the trajectories to send
to the targets and what the planner decided; ``done`` says when the interaction is over.

Methods: ``baseline`` (the paper's predefined trigger, solver.baseline) and ``troublemaker``
(the Stackelberg game, solver.game, then motion planning and the safe-output gate,
solver.motion).  The computation time of a troublemaker cycle is measured with a performance
counter and only reported (``result().planner``); no decision depends on it.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from solver.baseline import BaselineTrigger
from solver.game import (
    ConflictGeometry,
    FrenetState,
    GameConfig,
    GamePlan,
    GameSolveError,
    StackelbergPlanner,
)
from solver.game.reference import RouteSpeed
from solver.metrics import NO_PET_TEXT, pet_error
from solver.motion import MotionPlanner, SafeOutput
from solver.pet import Passage, PetResult, passage, pet, predicted_passage, time_to_point
from solver.result import PlannerSummary, RunResult, ShieldSummary, Spread, StandoffSummary
from solver.scenario import ConcreteScenario, ParticipantSpec
from solver.shield import Area, Shield, ShieldConfig, ShieldResult, VutState
from solver.standoff import CLEAR_ACCEL_MPS2, CLEAR_SPEED_MPS, Approach, Standoff, StandoffMonitor
from solver.trajectory import Trajectory, TrajectoryLimits, speed_profile
from solver.vut_fit import FollowerParams

METHODS = ("baseline", "troublemaker")
HORIZON_S = 3.0
TRAJECTORY_DT_S = 0.1
TARGET_ACCEL_MPS2 = 1.5
TARGET_DECEL_MPS2 = 3.0
# After both vehicles have left the conflict area, keep recording this long.
SETTLE_S = 1.5
DEFAULT_TARGET_PET_S = -1.5
"""ψ* when a scenario has no ``target_pet_s`` parameter (s; < 0: the target passes first)."""
DEFAULT_VUT_CRUISE_MPS = 8.0
TARGET_L_MAX_M = 0.5
"""Largest lateral offset a target plan may use (m), within its lane."""
SHIELD_COUNT_WITHIN_S = 0.5
"""A shield intervention is counted when the trajectory sent departs from the plan within this
long (s): the target's drive responds in 0.3 s, so a later departure is still replanned."""
ACCEL_WINDOW_S = 0.3
"""A participant's acceleration is the slope of its speed over this last stretch (s)."""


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

    def accel(self, window_s: float = ACCEL_WINDOW_S) -> float:
        """Least-squares slope of the speed over the last ``window_s`` (m/s²; 0 if too few)."""
        if len(self.t) < 3:
            return 0.0
        t = np.asarray(self.t[-64:])
        keep = t >= t[-1] - window_s
        if keep.sum() < 3:
            return 0.0
        tt, v = t[keep] - t[-1], np.asarray(self.speed[-64:])[keep]
        return float(np.polyfit(tt, v, 1)[0])


@dataclass(frozen=True)
class StepOutput:
    trajectories: dict[str, Trajectory]
    predicted_pet_s: float | None
    strategy: str | None
    done: bool
    done_reason: str | None
    predicted_signed_pet_s: float | None = None
    """ψ predicted by the game (s; > 0: the VUT first); None for the baseline."""
    fallback: bool = False
    """True when a target was sent its previous trajectory shifted (solver or motion failure)."""
    alarm: str | None = None
    """Something the operator must see now (a standoff at the conflict area), else None."""
    shield: dict[str, ShieldResult] = field(default_factory=dict)
    """Per target, what the safety shield did with this cycle's trajectory (solver.shield)."""


@dataclass
class _PlannerLog:
    """What the troublemaker loop did, for ``result()``."""

    cycles: int = 0
    failed_solves: int = 0
    solve_ms: list[float] = field(default_factory=list)
    cycle_ms: list[float] = field(default_factory=list)
    strategies: list[str] = field(default_factory=list)
    interaction_start_s: float | None = None
    delta_fired_s: float | None = None
    last_failure: str | None = None


class _TargetGame:
    """The game, motion planner and safe output for one target against the VUT."""

    def __init__(self, loop: RunLoop, target: ParticipantSpec, config: GameConfig) -> None:
        scenario = loop.scenario
        self.target = target
        self.planner = StackelbergPlanner(config)
        occ_vut = scenario.occupancy(scenario.vut.id, target.id)
        occ_target = scenario.occupancy(target.id)
        lane_half = scenario.map.lane_width_m / 2.0 - target.size.width_m / 2.0
        l_max = max(0.0, min(TARGET_L_MAX_M, lane_half))
        self.geometry = ConflictGeometry(
            follower_in_m=occ_vut.s_in_m,
            follower_out_m=occ_vut.s_out_m,
            leader_in_m=occ_target.s_in_m,
            leader_out_m=occ_target.s_out_m,
            leader_l_max_m=l_max,
        )
        lim = config.leader
        self.limits = TrajectoryLimits(
            a_min_mps2=lim.a_min_mps2,
            a_max_mps2=lim.a_max_mps2,
            v_max_mps=lim.v_max_mps,
            l_max_m=l_max,
        )
        self.output = SafeOutput(MotionPlanner(self.limits, output_dt_s=TRAJECTORY_DT_S))
        path = scenario.path(scenario.vut.id)
        self.route = RouteSpeed.build(
            path.s, path.curvature, cruise_mps=loop.model_cruise_mps, config=config
        )
        self.last: Trajectory | None = None
        self.last_plan: GamePlan | None = None


class RunLoop:
    def __init__(
        self,
        concrete: ConcreteScenario,
        *,
        method: str,
        t_start_s: float,
        game_config: GameConfig | None = None,
        psi_command_s: float | None = None,
        vut_model: FollowerParams | None = None,
        shield_config: ShieldConfig | None = None,
    ) -> None:
        """``psi_command_s``: the ψ the game aims at when it is not the run's ψ* (a campaign's
        run-to-run calibration, solver.calibration); the PET error is always against ψ*.
        ``vut_model``: what a campaign has learnt of this VUT (solver.vut_fit); the game's
        follower is built from it instead of the paper's driver.
        ``shield_config``: the safety shield's assumptions about the VUT (solver.shield); every
        trajectory of every method passes it."""
        if method not in METHODS:
            raise ValueError(f"method {method!r} is not one of {', '.join(METHODS)}")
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
        # The signed ψ of each prediction, beside its PET: the operator reads who passes first.
        self.predicted_psis: list[tuple[float, float]] = []
        self.target_pet_s = float(params.get("target_pet_s", DEFAULT_TARGET_PET_S))
        self.psi_command_s = self.target_pet_s if psi_command_s is None else float(psi_command_s)
        if not np.isfinite(self.psi_command_s):
            raise ValueError(f"psi_command_s must be finite, got {psi_command_s}")
        self.vut_cruise_mps = float(params.get("vut_cruise_speed_mps", DEFAULT_VUT_CRUISE_MPS))
        """The set speed the VUT is sent."""
        self.vut_model = vut_model
        self.model_cruise_mps = self.vut_cruise_mps * (
            1.0 if vut_model is None else vut_model.cruise_scale
        )
        """The speed the game expects the VUT to drive at (its own, where it was learnt)."""
        self._games: dict[str, _TargetGame] = {}
        self._log = _PlannerLog()
        self._standoffs = {t.id: StandoffMonitor(t.id) for t in self.scenario.targets}
        config = game_config or GameConfig()
        if method == "troublemaker":
            if vut_model is not None:
                config = vut_model.config(config)
            self._games = {t.id: _TargetGame(self, t, config) for t in self.scenario.targets}
        # The target's own limits, whichever method plans for it.
        lim = config.leader
        self._shield = Shield(
            TrajectoryLimits(
                a_min_mps2=lim.a_min_mps2, a_max_mps2=lim.a_max_mps2, v_max_mps=lim.v_max_mps
            ),
            shield_config or ShieldConfig(vut_speed_max_mps=max(self.vut_cruise_mps, 0.0)),
        )
        self._shield_log: list[tuple[float, str, ShieldResult]] = []
        self._sent: dict[str, Trajectory] = {}
        """The trajectory each target was sent last."""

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
        if self.method == "troublemaker":
            return self._step_troublemaker(t_s)
        vut = self.scenario.vut
        vut_latest = self.tracks[vut.id].latest
        trajectories: dict[str, Trajectory] = {}
        prediction: PetResult | None = None
        shielded: dict[str, ShieldResult] = {}
        for target in self.scenario.targets:
            latest = self.tracks[target.id].latest
            if latest is None or vut_latest is None:
                continue
            occupancy_vut = self.scenario.occupancy(vut.id, target.id)
            ttc = time_to_point(
                s_m=vut_latest[1], speed_mps=vut_latest[2], s_point_m=occupancy_vut.s_point_m
            )
            if ttc is not None:
                # The VUT's state is as old as its link made it: count down to now.
                ttc -= max(t_s - vut_latest[0], 0.0)
            v_goal = self.triggers[target.id].desired_speed(t_s=t_s, vut_time_to_conflict_s=ttc)
            # The profile starts now, from where the target is now: its state moved on at its
            # speed by the state's age (a 20 Hz state is 0-50 ms old at a 10 Hz cycle, plus
            # latency).  From the stale position, the chassis's station correction would pull
            # the target back by speed x age every cycle.
            age = float(np.clip(t_s - latest[0], 0.0, 0.5))
            trajectories[target.id] = speed_profile(
                t0_s=t_s,
                s0_m=latest[1] + max(latest[2], 0.0) * age,
                v0_mps=latest[2],
                v_goal_mps=v_goal,
                accel_max_mps2=TARGET_ACCEL_MPS2,
                decel_max_mps2=TARGET_DECEL_MPS2,
                dt_s=TRAJECTORY_DT_S,
                steps=int(HORIZON_S / TRAJECTORY_DT_S) + 1,
            )
            prediction = self._predicted_pet(target.id, t_s)
            standoff = self._standoff_trajectory(target.id, t_s)
            if standoff is not None:
                trajectories[target.id] = standoff
            shielded[target.id] = self._shielded(target.id, trajectories[target.id], t_s)
            trajectories[target.id] = shielded[target.id].trajectory
        predicted = None if prediction is None else prediction.pet_s
        psi = None if prediction is None else prediction.signed_pet_s
        if prediction is not None:
            self.predicted_pets.append((t_s, prediction.pet_s))
            self.predicted_psis.append((t_s, prediction.signed_pet_s))
        done, reason = self._finished(t_s)
        return StepOutput(
            trajectories,
            predicted,
            "baseline",
            done,
            reason,
            predicted_signed_pet_s=psi,
            alarm=self._alarm(t_s),
            shield=shielded,
        )

    def _frenet(self, participant: str, t_s: float) -> FrenetState | None:
        """The latest observed state, moved on to t_s at its speed (s, s_dot, l; l_dot = 0)."""
        track = self.tracks[participant]
        if not track.t:
            return None
        speed = max(track.speed[-1], 0.0)
        ahead = float(np.clip(t_s - track.t[-1], 0.0, 0.5))
        return FrenetState(track.s[-1] + speed * ahead, speed, track.l[-1], 0.0)

    def _step_troublemaker(self, t_s: float) -> StepOutput:
        vut = self._frenet(self.scenario.vut.id, t_s)
        trajectories: dict[str, Trajectory] = {}
        shielded: dict[str, ShieldResult] = {}
        strategy: str | None = None
        psi: float | None = None
        fallback = False
        log = self._log
        for target_id, game in self._games.items():
            leader = self._frenet(target_id, t_s)
            if leader is None or vut is None:
                continue
            started = time.perf_counter()
            elapsed = self._interaction_elapsed(t_s, game)
            plan: GamePlan | None = None
            reason: str | None = None
            try:
                plan = game.planner.plan(
                    leader=leader,
                    follower=FrenetState(vut.s_m, vut.s_dot_mps),
                    geometry=game.geometry,
                    psi_target_s=self.psi_command_s,
                    t_s=t_s,
                    interaction_elapsed_s=elapsed,
                    follower_v_ref_mps=self.model_cruise_mps,
                    follower_route=game.route,
                    follower_accel_mps2=self.tracks[self.scenario.vut.id].accel(),
                )
            except GameSolveError as err:
                log.failed_solves += 1
                log.last_failure = reason = str(err)
            solved = time.perf_counter()
            a0 = self._planned_accel(game.last, t_s)
            result = game.output.accept(
                plan,
                game.geometry,
                t_s,
                reason,
                a0_mps2=a0,
                s_now_m=leader.s_m,
                v_now_mps=leader.s_dot_mps,
            )
            done_ms = time.perf_counter()
            log.cycles += 1
            log.solve_ms.append(1e3 * (solved - started))
            log.cycle_ms.append(1e3 * (done_ms - started))
            traj = result.trajectory
            held = self._standoff_trajectory(target_id, t_s)
            if held is not None:
                traj = game.output.override(held)
            shield = shielded[target_id] = self._shielded(target_id, traj, t_s)
            if shield.action != "pass":
                # What a later failure falls back to must be what was sent, not the plan the
                # shield refused.
                traj = game.output.override(shield.trajectory)
            game.last = traj
            fallback = fallback or result.fallback
            trajectories[target_id] = traj
            if plan is not None:
                game.last_plan = plan
                if plan.terminated and log.delta_fired_s is None:
                    log.delta_fired_s = t_s
            shown = plan or game.last_plan
            standoff = self._standoffs[target_id].standoff
            if held is not None and standoff is not None and strategy is None:
                # The planner's strategy and ψ mean nothing while the standoff decides.
                strategy, psi = f"standoff: {standoff.action}", None
                log.strategies.append(strategy)
            elif shown is not None and strategy is None:
                strategy, psi = shown.strategy, shown.psi_s
                log.strategies.append(strategy)
        predicted = None if psi is None else abs(psi)
        if predicted is not None and psi is not None:
            self.predicted_pets.append((t_s, predicted))
            self.predicted_psis.append((t_s, psi))
        done, reason_done = self._finished(t_s)
        return StepOutput(
            trajectories,
            predicted,
            strategy,
            done,
            reason_done,
            predicted_signed_pet_s=psi,
            fallback=fallback,
            alarm=self._alarm(t_s),
            shield=shielded,
        )

    # -- the safety shield (solver.shield) -----------------------------------------------------
    def _shielded(self, target_id: str, traj: Trajectory, t_s: float) -> ShieldResult:
        """``traj`` through the shield, against the VUT's latest measured state (not moved on:
        the shield counts its age as reaction time); a stop ramps from the acceleration the
        target is executing (that of the trajectory sent last)."""
        vut_id = self.scenario.vut.id
        track = self.tracks[vut_id]
        vut: VutState | None = None
        if track.t:
            occ_vut = self.scenario.occupancy(vut_id, target_id)
            vut = VutState(
                t_s=track.t[-1],
                # Its furthest measured arc length: a noisy sample never moves it back.
                s_m=max(track.s[-16:]),
                speed_mps=track.speed[-1],
                s_in_m=occ_vut.s_in_m,
                s_out_m=occ_vut.s_out_m,
                accel_mps2=track.accel(),
            )
        occ = self.scenario.occupancy(target_id)
        out = self._shield.apply(
            traj,
            Area(occ.s_in_m, occ.s_out_m),
            vut,
            t_s,
            a_now_mps2=self._planned_accel(self._sent.get(target_id), t_s),
        )
        self._sent[target_id] = out.trajectory
        # Counted when what the target does next changes, not when only a far end is cut.
        if out.departs_s is not None and out.departs_s <= t_s + SHIELD_COUNT_WITHIN_S:
            self._shield_log.append((t_s, target_id, out))
        return out

    # -- standoff (solver.standoff) ----------------------------------------------------------
    def _approach(self, participant: str, t_s: float, target: str) -> Approach | None:
        state = self._frenet(participant, t_s)
        if state is None:
            return None
        occupancy = self.scenario.occupancy(participant, None if participant == target else target)
        return Approach(state.s_m, state.s_dot_mps, occupancy.s_in_m, occupancy.s_out_m)

    def _standoff_trajectory(self, target_id: str, t_s: float) -> Trajectory | None:
        """Update the target's standoff monitor; while a standoff controls the target, the
        trajectory that carries out its action (a hold at rest, or a creep out of the area),
        which replaces the planner's.  None otherwise."""
        target = self._approach(target_id, t_s, target_id)
        vut = self._approach(self.scenario.vut.id, t_s, target_id)
        if target is None or vut is None:
            return None
        standoff = self._standoffs[target_id].update(t_s, target, vut)
        if standoff is None or not standoff.controls_target:
            return None
        clearing = standoff.action == "clear" and not standoff.ends_run
        return speed_profile(
            t0_s=t_s,
            s0_m=target.s_m,
            v0_mps=target.speed_mps,
            v_goal_mps=CLEAR_SPEED_MPS if clearing else 0.0,
            accel_max_mps2=CLEAR_ACCEL_MPS2,
            decel_max_mps2=TARGET_DECEL_MPS2,
            dt_s=TRAJECTORY_DT_S,
            steps=int(HORIZON_S / TRAJECTORY_DT_S) + 1,
        )

    def _alarm(self, t_s: float) -> str | None:
        for monitor in self._standoffs.values():
            if monitor.standoff is not None and (text := monitor.standoff.alarm(t_s)):
                return text
        return None

    @property
    def shield_events(self) -> tuple[tuple[float, str, ShieldResult], ...]:
        """Every cycle in which the shield changed what a target does next: (t, target,
        what it did)."""
        return tuple(self._shield_log)

    @property
    def standoffs(self) -> dict[str, Standoff]:
        """The standoff of each target that had one (solver.standoff)."""
        return {k: m.standoff for k, m in self._standoffs.items() if m.standoff is not None}

    def _interaction_elapsed(self, t_s: float, game: _TargetGame) -> float:
        """Algorithm 1's game duration, checked against δ: from the first cycle whose plan had
        the VUT cross its threshold inside the game's horizon, until a vehicle has left the
        conflict area (after that the two cannot deadlock any more)."""
        log, cfg = self._log, game.planner.config
        plan = game.last_plan
        if (
            log.interaction_start_s is None
            and plan is not None
            and plan.chosen.follower_crossing_s <= cfg.horizon * cfg.dt_s
        ):
            log.interaction_start_s = t_s
        if log.interaction_start_s is None:
            return 0.0
        exits = [
            e
            for e in (
                self.passage_of(self.scenario.vut.id, game.target.id).t_out_s,
                self.passage_of(game.target.id).t_out_s,
            )
            if e is not None
        ]
        until = min([t_s, *exits])
        return max(until - log.interaction_start_s, 0.0)

    @staticmethod
    def _planned_accel(traj: Trajectory | None, t_s: float) -> float:
        """The acceleration the previous trajectory commands at t_s (0 without one), so that a
        new plan continues the one the target is executing."""
        if traj is None or t_s > traj.t[-1]:
            return 0.0
        return float(np.interp(t_s, traj.t, traj.a))

    def _predicted_pet(self, target_id: str, t_s: float) -> PetResult | None:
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
        return pet(out[0], out[1])

    def _closest_predicted_psi(self) -> float | None:
        """The predicted ψ of the cycle whose predicted PET was smallest (s, signed: > 0 the VUT
        first), so that the run's closest prediction is read with who was to pass first."""
        if not self.predicted_psis:
            return None
        k = min(range(len(self.predicted_pets)), key=lambda i: self.predicted_pets[i][1])
        return round(self.predicted_psis[k][1], 3)

    def _finished(self, t_s: float) -> tuple[bool, str | None]:
        for standoff in self.standoffs.values():
            if standoff.ends_run:
                return True, standoff.alarm(t_s)
        if t_s - self.t_start_s > self.scenario.max_duration_s:
            return True, f"time limit of {self.scenario.max_duration_s:.0f} s reached"
        exits = [self.passage_of(p.id).t_out_s for p in self.scenario.participants]
        done = [e for e in exits if e is not None]
        if len(done) == len(exits) and t_s - max(done) > SETTLE_S:
            return True, "every participant has left the conflict area"
        return False, None

    # -- outcome ---------------------------------------------------------------------------
    def result(self) -> RunResult:
        """The run's measured outcome (PET over the conflict area with the first target)."""
        target = self.scenario.targets[0].id
        measured = pet(self.passage_of(self.scenario.vut.id, target), self.passage_of(target))
        predicted = [p for _, p in self.predicted_pets]
        standoffs = self.standoffs
        invalid_reason = None
        if standoffs:
            # Ended by the target's standoff rule, not by the game: a PET, if any, is no
            # realisation of ψ* (docs/method.md §10).
            what = ", ".join(
                f"{tid} {s.action}" + ("" if s.resolved_at_s is not None else ", unresolved")
                for tid, s in standoffs.items()
            )
            invalid_reason = f"standoff at the conflict area ({what})"
        elif measured is None:
            invalid_reason = NO_PET_TEXT
        out = RunResult(
            min_pet_s=None if measured is None else round(measured.pet_s, 3),
            signed_pet_s=None if measured is None else round(measured.signed_pet_s, 3),
            first=None if measured is None else measured.first,
            min_predicted_pet_s=round(min(predicted), 3) if predicted else None,
            min_predicted_psi_s=self._closest_predicted_psi(),
            valid=invalid_reason is None,
            invalid_reason=invalid_reason,
            standoff={tid: self._standoff_summary(s) for tid, s in standoffs.items()} or None,
            standoff_resolved_at_s=min(
                (
                    round(s.resolved_at_s - self.t_start_s, 3)
                    for s in standoffs.values()
                    if s.resolved_at_s is not None
                ),
                default=None,
            ),
            trigger_t_s=self.triggers[target].triggered_at_s if self.method == "baseline" else None,
            samples={pid: len(track.t) for pid, track in self.tracks.items()},
            shield=ShieldSummary(
                stops=sum(1 for _, _, r in self._shield_log if r.action == "stop"),
                commits=sum(1 for _, _, r in self._shield_log if r.action == "commit"),
                first_at_s=round(self._shield_log[0][0] - self.t_start_s, 3)
                if self._shield_log
                else None,
            ),
        )
        if self.method == "troublemaker":
            out = self._troublemaker_result(out)
        return out

    def _standoff_summary(self, s: Standoff) -> StandoffSummary:
        """A standoff for the result: its action, and its times in s since the run's start."""

        def rel(t: float | None) -> float | None:
            return None if t is None else round(t - self.t_start_s, 3)

        return StandoffSummary(
            action=s.action,
            began_at_s=rel(s.began_at_s),
            decided_at_s=rel(s.decided_at_s),
            resolved_at_s=rel(s.resolved_at_s),
            unresolved_at_s=rel(s.unresolved_at_s),
            released_at_s=rel(s.released_at_s),
        )

    def _troublemaker_result(self, result: RunResult) -> RunResult:
        """``result`` with the troublemaker's part filled in: ψ*, the error, the planner."""
        log = self._log

        def ms(values: list[float]) -> Spread:
            if not values:
                return Spread()
            a = np.asarray(values)
            return Spread(
                median=round(float(np.median(a)), 3),
                p99=round(float(np.percentile(a, 99)), 3),
                max=round(float(np.max(a)), 3),
            )

        signed = result.signed_pet_s
        return dataclasses.replace(
            result,
            target_pet_s=self.target_pet_s,
            psi_command_s=self.psi_command_s,
            pet_error_s=None
            if signed is None
            else round(pet_error(signed, self.target_pet_s).abs_error_s, 3),
            planner=PlannerSummary(
                cycles=log.cycles,
                failed_solves=log.failed_solves,
                fallbacks=sum(g.output.fallbacks for g in self._games.values()),
                solve_ms=ms(log.solve_ms),
                cycle_ms=ms(log.cycle_ms),
                strategies={s: log.strategies.count(s) for s in sorted(set(log.strategies))},
                final_strategy=log.strategies[-1] if log.strategies else None,
                last_failure=log.last_failure,
            ),
            interaction_start_s=log.interaction_start_s,
            rationality_check_fired=log.delta_fired_s is not None,
            rationality_check_t_s=log.delta_fired_s,
        )
