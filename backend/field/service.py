"""The field as the operator sees it, and the commands that act on every participant."""

from __future__ import annotations

import logging

from backend.context import AppContext
from backend.field.schemas import FieldStatus, ParticipantOut, ServiceOut
from backend.runs import service as runs
from backend.scenarios.service import get_scenario
from db.session import session_scope

log = logging.getLogger(__name__)


def known_participants(ctx: AppContext) -> list[str]:
    return list(dict.fromkeys([*ctx.supervisor.view.participants, *ctx.hub.links()]))


def status(ctx: AppContext) -> FieldStatus:
    view = ctx.supervisor.view
    return FieldStatus(
        field_id=ctx.supervisor.field_id,
        state=view.state,
        reason=view.reason,
        active_run_id=view.active_run_id,
        estop_latched=ctx.supervisor.estop_latched,
        database_ok=ctx.supervisor.database_ok,
        participants=[
            _with_clock(ctx, ParticipantOut(**p)) for p in ctx.hub.snapshot(view.participants)
        ],
        services=[ServiceOut(**s) for s in ctx.hub.services()],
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


def broadcast_estop(ctx: AppContext, *, actor: str) -> None:
    """E-stop every participant and latch the field: the wire first, before any database work."""
    participants = known_participants(ctx)
    ctx.supervisor.estop_latched = True
    ctx.supervisor.stop_participants(participants, None, emergency=True)
    log.warning("EMERGENCY STOP by %s (%d participants)", actor, len(participants))


def abort_for_estop(ctx: AppContext, *, database_url: str, actor: str) -> int | None:
    """After the broadcast: tell the worker, and abort the running run."""
    with session_scope(database_url) as session:
        running = runs.active_run(session, field_id=ctx.supervisor.field_id, states=("running",))
        if running is None:
            return None
        reason = f"emergency stop by {actor}"
        ctx.commander.run_control(running.id, "estop", reason=reason)
        runs.transition(session, running.id, "aborted", actor=actor, reason=reason)
        return running.id


def clear_estop(ctx: AppContext, *, actor: str) -> None:
    ctx.supervisor.estop_latched = False
    log.warning("emergency stop latch cleared by %s", actor)


def roles_of_all_scenarios(keys: list[str]) -> dict[str, str]:
    roles: dict[str, str] = {}
    for key in keys:
        for p in get_scenario(key).participants:
            roles[p.id] = p.role
    return roles
