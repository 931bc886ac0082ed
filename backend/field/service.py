"""The field as the operator sees it, and the commands that act on every participant."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from backend.context import AppContext
from backend.errors import Conflict
from backend.field import safety
from backend.field.estop import Estop
from backend.field.gonogo import GoNoGo, StaleGoNoGo
from backend.field.records import EstopAbort, FieldLatch
from backend.field.schemas import (
    EstopOut,
    EstopParticipantOut,
    FieldStatus,
    GoCheckOut,
    GoNoGoOut,
    ParticipantGoOut,
    ParticipantOut,
    ServiceOut,
)
from backend.field.supervisor import known_participants
from backend.field.writer import RecordFeeder
from backend.scenarios.service import get_scenario
from db.records import EstopRow
from db.session import session_scope
from solver.scenario import Role

log = logging.getLogger(__name__)


def status(ctx: AppContext) -> FieldStatus:
    view = ctx.supervisor.view
    state = ctx.supervisor.safety
    return FieldStatus(
        field_id=ctx.supervisor.field_id,
        state=view.state,
        reason=view.reason,
        active_run_id=view.active_run_id,
        estop_latched=state.latched,
        hold_reason=state.hold_reason,
        hold_allows_reset=state.hold_allows_reset,
        estop=None if (estop := ctx.estops.snapshot()) is None else estop_out(estop),
        database_ok=ctx.supervisor.database_ok,
        records_waiting=ctx.outbox.state().describe(),
        participants=[
            _with_clock(ctx, ParticipantOut(**p)) for p in ctx.hub.snapshot(view.participants)
        ],
        services=[ServiceOut(**s) for s in ctx.hub.services()],
        gonogo=gonogo_out(ctx.supervisor.gonogo.current, required=ctx.supervisor.arm_needs_go),
    )


def gonogo_out(go: GoNoGo, *, required: bool) -> GoNoGoOut:
    return GoNoGoOut(
        run_id=go.run_id,
        generation=go.generation,
        go=go.go,
        reason=go.reason,
        required=required,
        confirmed=go.confirmed,
        confirmed_by=go.confirmed_by,
        confirmed_at=go.confirmed_at,
        participants=[
            ParticipantGoOut(
                id=p.id,
                ok=p.ok,
                reason=p.reason,
                checks=[GoCheckOut(name=c.name, ok=c.ok, reason=c.reason) for c in p.checks],
            )
            for p in go.participants
        ],
    )


def confirm_gonogo(ctx: AppContext, *, run_id: int, generation: int, actor: str) -> GoNoGoOut:
    """The instructor's confirmation of the go/no-go they saw (run and generation): the
    supervisor arms the run at its next tick if it is still that go/no-go.  Audited as the
    request (``POST /api/field/gonogo/{run_id}/confirm``) and logged."""
    try:
        confirmed = ctx.supervisor.gonogo.confirm(
            run_id=run_id, generation=generation, actor=actor, at=time.time()
        )
    except StaleGoNoGo as exc:
        raise Conflict(str(exc)) from None
    log.warning("go/no-go of run %s (generation %s) confirmed by %s", run_id, generation, actor)
    return gonogo_out(confirmed, required=ctx.supervisor.arm_needs_go)


def estop_out(estop: Estop) -> EstopOut:
    return EstopOut(
        key=estop.key,
        at=estop.at,
        actor=estop.actor,
        role=estop.role,
        confirmed=estop.confirmed,
        confirmed_at=estop.confirmed_at,
        alarm=estop.alarm,
        active=estop.active,
        participants=[
            EstopParticipantOut(
                id=p.participant,
                sent_at=p.first_sent_at,
                sends=p.sends,
                acked_at=p.acked_at,
                refused=p.refused,
            )
            for p in estop.participants.values()
        ],
    )


def _with_clock(ctx: AppContext, participant: ParticipantOut) -> ParticipantOut:
    estimate = ctx.supervisor.clocks.estimate(participant.id)
    if estimate is None:
        return participant
    return participant.model_copy(
        update={
            "clock_offset_s": estimate.offset_s,
            "clock_offset_uncertainty_s": estimate.uncertainty_s,
        }
    )


def emergency_stop(ctx: AppContext, *, actor: str, role: str) -> EstopOut:
    """E-stop every participant and latch the field: the wire first, the database after.

    Nothing here waits on the database or on a thread: the participants are told, the worker
    is told to abort the running run, the latch is set in memory, and the reply goes out.  The
    latch, the run's abort and the e-stop's record go to the outbox afterwards, which writes
    them in order once the database takes them (``backend/field/records.py``).
    """
    supervisor = ctx.supervisor
    estop = ctx.estops.trigger(known_participants(supervisor.view, ctx.hub), actor=actor, role=role)
    supervisor.safety = supervisor.safety.latch(actor=actor, at=estop.at)
    reason = f"emergency stop by {actor}"
    running = supervisor.view.active_run_id if supervisor.view.state == "running" else None
    if running is not None:
        ctx.commander.run_control(running, "estop", reason=reason)
    supervisor.view.state, supervisor.view.reason = "estopped", reason
    ctx.records.submit(FieldLatch(field_id=supervisor.field_id, actor=actor, at=estop.at))
    ctx.records.submit(
        EstopAbort(field_id=supervisor.field_id, actor=actor, reason=reason, at=estop.at)
    )
    return estop_out(estop)


def record_estop(records: RecordFeeder, field_id: str) -> Callable[[Estop], None]:
    """The e-stop dispatcher's ``on_record``: every change of an e-stop, one ``estops`` row
    upserted by its key."""

    def on_record(estop: Estop) -> None:
        records.submit(
            EstopRow(
                estop=estop.key,
                field_id=field_id,
                actor=estop.actor,
                role=estop.role,
                at=estop.at,
                participants=list(estop.participants),
                acked_at={
                    p.participant: p.acked_at
                    for p in estop.participants.values()
                    if p.acked_at is not None
                },
                sends=sum(p.sends for p in estop.participants.values()),
                confirmed_at=estop.confirmed_at,
                alarm=estop.alarm,
            )
        )

    return on_record


def reset_estop(ctx: AppContext, *, actor: str) -> FieldStatus:
    """Clear the latch (written to the database first): participants may be brought back to
    their start poses; nothing arms until an instructor confirms (``confirm_go``).  The field
    as it is then."""
    supervisor = ctx.supervisor
    if not supervisor.safety.latched:
        raise Conflict("no emergency stop is latched")
    new = supervisor.safety.reset()
    with session_scope(supervisor.database_url) as session:
        safety.save(session, supervisor.field_id, new)
    supervisor.safety = new
    ctx.estops.release()
    log.warning("emergency stop latch cleared by %s; re-arm needs an instructor's go", actor)
    return status(ctx)


def confirm_go(ctx: AppContext, *, actor: str) -> FieldStatus:
    """The instructor's go/no-go: lift the hold, so the field may arm (and reset) again.  The
    field as it is then."""
    supervisor = ctx.supervisor
    if supervisor.safety.latched:
        raise Conflict("emergency stop latched: reset it first")
    if supervisor.safety.hold_reason is None:
        raise Conflict("the field is not on hold")
    new = supervisor.safety.confirm()
    with session_scope(supervisor.database_url) as session:
        safety.save(session, supervisor.field_id, new)
    supervisor.safety = new
    log.warning("field hold lifted by %s", actor)
    return status(ctx)


def roles_of_all_scenarios(keys: list[str]) -> dict[str, Role]:
    roles: dict[str, Role] = {}
    for key in keys:
        for p in get_scenario(key).participants:
            roles[p.id] = p.role
    return roles
