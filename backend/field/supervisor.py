"""The test field's supervisor: arms the next run only when the field is ready, and manages
resets after every run.  Runs in the API process, ticking at 5 Hz.

Field states: idle, resetting, armed, running, estopped (latched until an instructor resets),
hold (nothing arms, and after a crash nothing resets, until an instructor confirms the go:
``backend/field/safety.py``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from sqlalchemy import select
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session

from backend.field.estop import EstopDispatcher
from backend.field.gonogo import GoNoGoBook, assess, geofence_problem
from backend.field.readiness import Tolerances, pose_problem, presence_problem
from backend.field.safety import SafetyState
from backend.field.schemas import FieldState
from backend.live.hub import LiveHub
from backend.runs import service as runs
from backend.runs.states import TERMINAL
from backend.scenarios.service import get_scenario
from db.models import Run
from db.session import session_scope
from mqtt_bridge.commands import Commander
from mqtt_bridge.health import SERVICE_IDS
from mqtt_bridge.protocol import Pose as WirePose
from solver.clocksync import ClockBook
from solver.scenario import Pose
from solver.site import Site

log = logging.getLogger(__name__)

TICK_S = 0.2
# A reset that has not brought everyone to their start pose is ordered again after this long.
RESET_RETRY_S = 15.0
# A running run whose worker has said nothing for this long is aborted (worker died or none).
WORKER_SILENCE_S = 3.0
WORKER_CLAIM_S = 10.0
RESTOP_S = 2.0


@dataclass
class FieldView:
    state: FieldState = "idle"
    reason: str | None = None
    active_run_id: int | None = None
    participants: list[str] = field(default_factory=list)


class FieldSupervisor:
    def __init__(
        self,
        *,
        database_url: str,
        field_id: str,
        hub: LiveHub,
        commander: Commander,
        tolerances: Tolerances,
        estops: EstopDispatcher | None = None,
        place_on_reset: bool = False,
        on_participant_estop: Callable[[str, str], None] | None = None,
        site: Callable[[], Site | None] = lambda: None,
        arm_needs_go: bool = True,
    ) -> None:
        self.database_url = database_url
        self.field_id = field_id
        self.hub = hub
        self.commander = commander
        self.tol = tolerances
        self.place_on_reset = place_on_reset
        self.estops = estops
        self.on_participant_estop = on_participant_estop
        """Called with (participant, why) when a participant goes into ``estopped`` while the
        field is not latched: the field then e-stops and latches as for the operator's."""
        self._site = site
        """The field's site (read again when its file changes): its geofences are checked
        before arming."""
        self.arm_needs_go = arm_needs_go
        self.gonogo = GoNoGoBook()
        """The current go/no-go and its confirmation (backend/field/gonogo.py)."""
        self.seen_modes: dict[str, str | None] = {}
        """The mode each participant was in at the last tick."""
        self.view = FieldView()
        self.safety = SafetyState()
        """The latch and the hold (kept in Postgres by backend/field/service.py)."""
        self.database_ok = True
        self._database_back_at = 0.0
        """When the database answered again after an outage (unix s; 0: no outage seen)."""
        self._reset_target: dict[str, Pose] | None = None
        self._reset_sent_at = 0.0
        self._restop_sent_at = 0.0
        self._stopping = asyncio.Event()
        self.clocks = ClockBook()
        """Every participant's clock offset, from the hub's latest state at each tick."""
        self._clocked: dict[str, tuple[int, float]] = {}

    # -- the loop --------------------------------------------------------------------------
    async def run(self) -> None:
        while not self._stopping.is_set():
            try:
                await asyncio.to_thread(self.tick)
                self.database_ok = True
            except OperationalError as exc:
                if self.database_ok:
                    log.error("database unreachable: %s", str(exc).splitlines()[0])
                self.database_ok = False
                self.view.reason = "database unreachable: nothing arms until it is back"
            except Exception:  # the supervisor must survive whatever one tick does
                log.exception("field supervisor tick failed")
                self.view.reason = "supervisor error (see the API log)"
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._stopping.wait(), TICK_S)

    def stop(self) -> None:
        self._stopping.set()

    @property
    def site(self) -> Site | None:
        return self._site()

    @property
    def estop_latched(self) -> bool:
        return self.safety.latched

    # -- decisions -------------------------------------------------------------------------
    def start_poses(self, run: Run) -> dict[str, Pose]:
        concrete = get_scenario(run.scenario_key).concrete(dict(run.params))
        return {pid: concrete.start_pose(pid) for pid in concrete.start_s}

    def problems(self, poses: dict[str, Pose], *, now: float) -> tuple[list[str], list[str]]:
        """(presence problems, pose problems) of the participants that ``poses`` name."""
        presence, placement = [], []
        site = self.site
        for pid, pose in poses.items():
            link = self.hub.link(pid)
            problem = presence_problem(
                pid, link, now, self.tol, clock_offset_s=self.clocks.offset_s(pid)
            )
            if problem:
                presence.append(problem)
                continue
            assert link is not None and link.state is not None
            fenced = geofence_problem(pid, link.state.x_m, link.state.y_m, site)
            problem = f"{pid}: {fenced}" if fenced else pose_problem(pid, link, pose, self.tol)
            if problem:
                placement.append(problem)
        return presence, placement

    def assess_go(self, run_id: int, poses: dict[str, Pose], *, now: float) -> None:
        """The go/no-go of ``run_id``'s participants, every check, into ``self.gonogo``."""
        site = self.site
        self.gonogo.update(
            run_id,
            tuple(
                assess(
                    pid,
                    self.hub.link(pid),
                    pose,
                    now=now,
                    tol=self.tol,
                    clock=self.clocks.estimate(pid),
                    site=site,
                )
                for pid, pose in poses.items()
            ),
        )

    def observe_clocks(self) -> None:
        """Feed each participant's latest state into its clock-offset estimate.

        A sample of the 20 Hz stream, one per tick: the hub keeps only the latest state.  Each
        is still a true (send, receive) pair, so the minimum over the window holds; it is
        merely found among fewer candidates.
        """
        for pid, link in self.hub.links().items():
            state, received = link.state, link.state_received_at
            if state is None or received is None or self._clocked.get(pid) == (state.seq, state.t):
                continue
            self._clocked[pid] = (state.seq, state.t)
            self.clocks.observe(pid, state.t, received)

    def watch_modes(self) -> None:
        """A participant that e-stopped by itself or was e-stopped by another (the worker on a
        geofence breach, a hand-held remote at the track, the chassis's own safety) latches the
        field: an e-stop must never be forgotten because the operator did not press it.  Only
        the change into ``estopped`` counts, so participants still e-stopped after an
        instructor's reset do not latch the field again."""
        for pid, link in self.hub.links().items():
            mode = link.status.mode if link.status is not None else None
            before = self.seen_modes.get(pid)
            self.seen_modes[pid] = mode
            if (
                mode == "estopped"
                and before != "estopped"
                and before is not None
                and not self.safety.latched
                and self.on_participant_estop is not None
            ):
                detail = link.status.detail if link.status is not None else None
                why = f"{pid} reports an emergency stop" + (f" ({detail})" if detail else "")
                log.warning("%s: the field latches", why)
                self.on_participant_estop(pid, why)

    def tick(self, now: float | None = None) -> None:
        """One decision; ``now`` (unix s) defaults to the wall clock (a test's lockstep field
        gives its own)."""
        now = time.time() if now is None else now
        self.observe_clocks()
        self.watch_modes()
        with session_scope(self.database_url) as session:
            active = runs.queue(session, field_id=self.field_id)
            running = next((r for r in active if r.state == "running"), None)
            armed = next((r for r in active if r.state == "armed"), None)
            head = next((r for r in active if r.state == "queued"), None)
            if running is not None:
                self.gonogo.clear()
                self._watch_running(session, running, now)
                return
            self.view.active_run_id = None
            if not self.safety.may_arm and armed is not None:
                runs.transition(
                    session,
                    armed.id,
                    "queued",
                    actor="supervisor",
                    reason="emergency stop latched" if self.safety.latched else "field on hold",
                )
                armed = None
            if self.safety.latched:
                self.gonogo.clear()
                if self.estops is not None:
                    self.estops.extend(known_participants(self.view, self.hub))
                self._set("estopped", "emergency stop latched: an instructor must reset the field")
                return
            if not self.safety.may_reset:
                self.gonogo.clear()
                self._set("hold", self.safety.hold_reason)
                return
            basis = (
                armed
                or head
                or session.scalar(
                    select(Run)
                    .where(Run.field_id == self.field_id, Run.state.in_(TERMINAL))
                    .order_by(Run.id.desc())
                    .limit(1)
                )
            )
            if basis is None:
                self.gonogo.clear()
                self._set_idle()
                return
            poses = self.start_poses(basis)
            self.view.participants = list(poses)
            presence, placement = self.problems(poses, now=now)
            waiting = armed or head
            if waiting is None:
                self.gonogo.clear()
            else:
                self.assess_go(waiting.id, poses, now=now)
            if armed is not None:
                if presence or placement:
                    reason = (presence + placement)[0]
                    runs.transition(session, armed.id, "queued", actor="supervisor", reason=reason)
                    self._set("idle", reason)
                else:
                    self._set("armed", None, armed.id)
                return
            if presence:
                self._set("idle", f"cannot arm: {presence[0]}")
                return
            if placement:
                moving = self._moving(poses)
                if moving:
                    # A participant is refused a reset while it is still braking.  One still
                    # "running" with no run running missed its stop (e.g. the broker was away
                    # when it was sent): tell it again.
                    self._restop_orphans(poses, now)
                    self._set("resetting", f"waiting for {moving} to come to rest")
                    return
                self._order_reset(poses, now)
                self._set("resetting", f"waiting for {placement[0]}")
                return
            self._reset_target = None
            if not self.safety.may_arm:
                self._set("hold", self.safety.hold_reason)
                return
            if head is not None:
                go = self.gonogo.current
                if self.arm_needs_go and not self.gonogo.confirmed_for(head.id):
                    self._set(
                        "idle",
                        f"go/no-go: {go.reason}"
                        if not go.go
                        else f"go for run {head.id}: waiting for an instructor to confirm it",
                    )
                    return
                confirmed = f", go/no-go confirmed by {go.confirmed_by}" if go.confirmed else ""
                runs.transition(
                    session,
                    head.id,
                    "armed",
                    actor="supervisor",
                    reason=f"every participant ready at its start pose{confirmed}",
                )
                self._set("armed", None, head.id)
            else:
                self._set_idle()

    def _watch_running(self, session: Session, run: Run, now: float) -> None:
        self._set("running", None, run.id)
        planner = self.hub.last_planner
        heard = planner is not None and planner.run_id == run.id
        started = run.started_at or now
        silent_since = planner.t if heard and planner else started
        limit = WORKER_SILENCE_S if heard else WORKER_CLAIM_S
        if not self.database_ok:  # the first look after an outage (set true after this tick)
            self._database_back_at = now
        if silent_since < self._database_back_at:
            # The run may have ended during the outage: its worker's outcome then waits in the
            # worker's outbox (db/outbox.py), written within its back-off (<= 5 s) of the
            # database's return.  Silence counts from then, with a claim's allowance.
            silent_since, limit = self._database_back_at, WORKER_CLAIM_S
        silent_for = now - silent_since
        if silent_for > limit:
            reason = (
                f"no solver worker output for {silent_for:.1f} s: run aborted, targets stopped"
                if heard
                else f"no solver worker claimed the run within {WORKER_CLAIM_S:.0f} s"
            )
            self.stop_participants(list(self.start_poses(run)), run.id)
            runs.transition(session, run.id, "aborted", actor="supervisor", reason=reason)
            log.warning("run %s: %s", run.id, reason)

    def _restop_orphans(self, poses: dict[str, Pose], now: float) -> None:
        if now - self._restop_sent_at < RESTOP_S:
            return
        orphans = [
            pid
            for pid in poses
            if (link := self.hub.link(pid)) is not None
            and link.status is not None
            and link.status.mode == "running"
        ]
        if orphans:
            log.warning("no run is running but %s still is: stopping it", ", ".join(orphans))
            self.stop_participants(orphans, None)
            self._restop_sent_at = now

    def _moving(self, poses: dict[str, Pose]) -> str | None:
        for pid in poses:
            link = self.hub.link(pid)
            state = link.state if link else None
            status = link.status if link else None
            if state is not None and abs(state.speed_mps) > self.tol.speed_mps:
                return pid
            if status is not None and status.mode in ("running", "stopping"):
                return pid
        return None

    def _order_reset(self, poses: dict[str, Pose], now: float) -> None:
        if self._reset_target == poses and now - self._reset_sent_at < RESET_RETRY_S:
            return
        for pid, pose in poses.items():
            self.commander.control(
                pid,
                "reset",
                pose=WirePose(x_m=pose.x_m, y_m=pose.y_m, yaw_rad=pose.yaw_rad),
                place=self.place_on_reset,
            )
        self._reset_target, self._reset_sent_at = dict(poses), now
        log.info("reset ordered for %s", ", ".join(poses))

    def _set_idle(self) -> None:
        if self.safety.hold_reason is not None:
            self._set("hold", self.safety.hold_reason)
        else:
            self._set("idle", "nothing scheduled")

    def _set(self, state: FieldState, reason: str | None, run_id: int | None = None) -> None:
        self.view.state, self.view.reason, self.view.active_run_id = state, reason, run_id

    # -- commands from the API -------------------------------------------------------------
    def stop_participants(
        self, participants: list[str], run_id: int | None, *, emergency: bool = False
    ) -> None:
        action = "estop" if emergency else "stop"
        for pid in participants:
            self.commander.control(pid, action, run_id=run_id)  # type: ignore[arg-type]

    def check_ready(self, run: Run) -> None:
        """Raise Conflict unless every participant is ready at the run's start poses."""
        from backend.errors import Conflict

        if self.safety.latched:
            raise Conflict("emergency stop latched: reset the field first")
        if self.safety.hold_reason is not None:
            raise Conflict(f"field on hold: {self.safety.hold_reason}")
        presence, placement = self.problems(self.start_poses(run), now=time.time())
        if presence or placement:
            raise Conflict(f"field not ready: {(presence + placement)[0]}")


def known_participants(view: FieldView, hub: LiveHub) -> list[str]:
    """Everyone an e-stop must reach: the current run's participants and every participant
    heard on the wire (not the cloud services that report there too, such as the bridge)."""
    heard = [pid for pid in hub.links() if pid not in SERVICE_IDS]
    return list(dict.fromkeys([*view.participants, *heard]))
