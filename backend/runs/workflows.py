"""What a command to a run does, whole: each route calls one of these and returns.

None of them tells the live hub: the run's change is announced in its transaction
(``backend/runs/events.py``).  The request's session commits before the reply
(``backend.deps.SessionDep``); a workflow commits itself only where something must follow the
commit (``start``: the worker's job reads the run).
"""

from __future__ import annotations

from sqlalchemy.orm import Session

from backend.campaigns import service as campaigns
from backend.context import AppContext
from backend.errors import Conflict, NotFound
from backend.queue import EXECUTE_RUN, RUN_QUEUE
from backend.runs import service as runs
from backend.runs.schemas import ParticipantStopOut
from db.models import Run
from solver.site import Site


def start(
    session: Session, ctx: AppContext, run_id: int, *, actor: str, site: Site | None = None
) -> Run:
    """An instructor's Start: readiness checked again, the run ``running`` with the field's
    ``site`` recorded, its job deferred."""
    run = runs.get_run(session, run_id)
    if run.state != "armed":
        raise Conflict(f"run {run_id} is {run.state}: only an armed run can start")
    ctx.supervisor.check_ready(run)
    run = runs.transition(
        session,
        run_id,
        "running",
        actor=actor,
        reason=f"started by {actor}",
        expect=("armed",),
    )
    # Decided here, under the run's lock, so that the live view shows what the worker aims at.
    run.psi_command_s = campaigns.psi_command(session, run)
    run.site = None if site is None else site.to_dict()
    # The job's worker reads the run: it must be running before the job exists.
    session.commit()
    ctx.queue.configure_task(EXECUTE_RUN, queue=RUN_QUEUE).defer(run_id=run_id)
    return run


def stop(session: Session, ctx: AppContext, run_id: int, *, actor: str, why: str | None) -> Run:
    """Controlled stop of every participant, then the run is aborted (the worker lets go)."""
    run = runs.get_run(session, run_id)
    reason = f"stopped by {actor}" + (f": {why}" if why else "")
    if run.state == "running":
        ctx.supervisor.stop_participants(list(ctx.supervisor.start_poses(run)), run_id)
        ctx.commander.run_control(run_id, "stop", reason=reason)
    # Should the commit fail (the database gone since the read above), the reply is a 503 and
    # the abort is not lost: the worker heard the stop and records the run aborted with this
    # reason through its outbox (backend/worker/executor.py).
    return runs.transition(
        session, run_id, "aborted", actor=actor, reason=reason, expect=("running",)
    )


def stop_participant(
    session: Session, ctx: AppContext, participant: str, *, actor: str
) -> ParticipantStopOut:
    """Controlled stop of one participant (no latch: not an emergency).  The others keep their
    state, except in the run it takes part in: a run cannot go on as planned with one of its
    participants braking to a halt (the plan and the conflict assume it moves), so that run is
    aborted as by the instructor's Stop, which brings its other participants to a controlled
    stop too rather than leave them driving on trajectories planned for a field that no longer
    exists.  An armed run it belongs to is sent back to the queue by the supervisor (the
    participant is no longer at its start pose and ready)."""
    supervisor = ctx.supervisor
    running = next(
        (r for r in runs.queue(session, field_id=supervisor.field_id) if r.state == "running"),
        None,
    )
    in_run = running is not None and participant in supervisor.start_poses(running)
    heard = participant in supervisor.view.participants or ctx.hub.link(participant) is not None
    if not (in_run or heard):
        raise NotFound(f"participant {participant!r} is not on this field")
    supervisor.stop_participants([participant], None)
    if running is None or not in_run:
        return ParticipantStopOut(participant=participant, aborted_run_id=None)
    stop(session, ctx, running.id, actor=actor, why=f"{participant} stopped by {actor}")
    return ParticipantStopOut(participant=participant, aborted_run_id=running.id)


def cancel(session: Session, run_id: int, *, actor: str) -> Run:
    """Take a queued or armed run out of the queue for good."""
    return runs.transition(
        session,
        run_id,
        "cancelled",
        actor=actor,
        reason=f"cancelled by {actor}",
        expect=("queued", "armed"),
    )
