"""Tables of the command centre.  Times are unix seconds (double precision), as on the wire.

Telemetry is not keyed by run: a real VBOX knows nothing of runs.  A run's telemetry is the
field's samples between the run's ``started_at`` and ``ended_at``.
"""

from __future__ import annotations

from typing import Any, ClassVar

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    CheckConstraint,
    Double,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    UniqueConstraint,
    false,
    text,
)
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


class Base(DeclarativeBase):
    type_annotation_map: ClassVar = {dict[str, Any]: JSONB}


class User(Base):
    __tablename__ = "users"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(Text)
    role: Mapped[str] = mapped_column(String(16))
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[float] = mapped_column(Double)
    token_version: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    """Carried by every token issued to the user; bumped on a role or password change and on
    deactivation, so the tokens issued before are refused at once (backend/auth/tokens.py)."""


class ScenarioRow(Base):
    __tablename__ = "scenarios"

    key: Mapped[str] = mapped_column(String(64), primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    description: Mapped[str] = mapped_column(Text)
    definition: Mapped[dict[str, Any]]
    updated_at: Mapped[float] = mapped_column(Double)


class Campaign(Base):
    """Many concrete scenarios drawn from one logical scenario (docs/exposure.md), queued as runs.

    ``draws`` holds each run's sample as drawn (``SampledScenario.to_dict()``: ψ*, weight,
    densities, start distance, clipping), in campaign order; the runs carry ``campaign_id``.
    """

    __tablename__ = "campaigns"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    field_id: Mapped[str] = mapped_column(String(32))
    scenario_key: Mapped[str] = mapped_column(ForeignKey("scenarios.key"))
    method: Mapped[str] = mapped_column(String(32))
    sampling: Mapped[str] = mapped_column(String(16))
    n_runs: Mapped[int] = mapped_column(Integer)
    seed: Mapped[int] = mapped_column(BigInteger)
    pet_s: Mapped[float | None] = mapped_column(Double)
    """ψ* of every run in fixed mode (s)."""
    proposal_mean_s: Mapped[float | None] = mapped_column(Double)
    proposal_std_s: Mapped[float | None] = mapped_column(Double)
    calibrate: Mapped[bool] = mapped_column(Boolean, server_default=false())
    """Whether each run's ψ commanded to the planner is corrected by what the campaign's
    earlier runs realised (solver.calibration); ψ* stays the request."""
    start_spread_m: Mapped[float] = mapped_column(Double, server_default=text("0"))
    """Half-width of the uniform offset of each target start around the one ψ* asks for (m);
    each draw records its own ``start_offset_m``."""
    data_source: Mapped[str] = mapped_column(String(200))
    data_provenance: Mapped[str] = mapped_column(String(16))
    draws: Mapped[list[dict[str, Any]]] = mapped_column(JSONB)
    created_by: Mapped[str | None] = mapped_column(String(64))
    created_at: Mapped[float] = mapped_column(Double, index=True)
    kind: Mapped[str] = mapped_column(String(16), server_default="field")
    """``field`` (its runs are rows of ``runs``, on the real-time field) or ``lockstep`` (its
    draws are rows of ``campaign_draws``, simulated by queue workers)."""
    vut: Mapped[str | None] = mapped_column(String(200))
    """The simulated VUT of a lockstep campaign (sim.vut)."""
    repeat_invalid: Mapped[int] = mapped_column(Integer, server_default=text("0"))
    round_size: Mapped[int] = mapped_column(Integer, server_default=text("1"))
    """Draws per calibration round (engine.runner.CampaignSpec.round_size)."""
    status: Mapped[str | None] = mapped_column(String(16))
    """A lockstep campaign's: running, paused, cancelled or finished (None on the field)."""
    round: Mapped[int] = mapped_column(Integer, server_default=text("0"))
    """The round being run (0-based); its draws are commanded with ``calibration_state``."""
    calibration_state: Mapped[dict[str, Any] | None] = mapped_column(JSONB)
    """What rounds < ``round`` taught: {commands_s, realised_s} (solver.calibration)."""
    finished_at: Mapped[float | None] = mapped_column(Double)


class CampaignDraw(Base):
    """One draw of a lockstep campaign, run as one queue job (backend/campaigns/lockstep.py).

    ``status``: waiting (its round has not begun), queued (a job is deferred), parked (the job
    found the campaign paused; resuming defers it again), running, done, cancelled.  ``result``
    is the draw's ``engine.runner.DrawResult`` (JSON, not JSONB: its floats come back as they
    were written, so the file measured from it is the in-process one).
    """

    __tablename__ = "campaign_draws"
    __table_args__ = (
        UniqueConstraint("campaign_id", "index", name="uq_campaign_draws_index"),
        Index("ix_campaign_draws_status", "campaign_id", "status"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    campaign_id: Mapped[int] = mapped_column(ForeignKey("campaigns.id", ondelete="CASCADE"))
    index: Mapped[int] = mapped_column(Integer)
    """0-based, the draw's index in the campaign's samples."""
    round: Mapped[int] = mapped_column(Integer)
    status: Mapped[str] = mapped_column(String(16))
    psi_command_s: Mapped[float | None] = mapped_column(Double)
    """The ψ commanded, fixed when the draw's round began (None outside calibration)."""
    tries: Mapped[int] = mapped_column(Integer, server_default=text("0"))
    """How many jobs started it (more than one: a worker died with it)."""
    worker: Mapped[str | None] = mapped_column(String(64))
    started_at: Mapped[float | None] = mapped_column(Double)
    finished_at: Mapped[float | None] = mapped_column(Double)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON)


class Run(Base):
    __tablename__ = "runs"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    field_id: Mapped[str] = mapped_column(String(32))
    scenario_key: Mapped[str] = mapped_column(ForeignKey("scenarios.key"))
    method: Mapped[str] = mapped_column(String(32))
    params: Mapped[dict[str, Any]]
    state: Mapped[str] = mapped_column(String(16), index=True)
    queue_position: Mapped[int | None] = mapped_column(Integer)
    created_by: Mapped[str | None] = mapped_column(String(64))
    created_at: Mapped[float] = mapped_column(Double)
    armed_at: Mapped[float | None] = mapped_column(Double)
    started_at: Mapped[float | None] = mapped_column(Double)
    ended_at: Mapped[float | None] = mapped_column(Double)
    result: Mapped[dict[str, Any] | None]
    abort_reason: Mapped[str | None] = mapped_column(Text)
    campaign_id: Mapped[int | None] = mapped_column(
        ForeignKey("campaigns.id", ondelete="SET NULL"), index=True
    )
    psi_target_s: Mapped[float | None] = mapped_column(Double)
    """ψ*: the signed PET the run was asked for (s; > 0: the VUT first), campaigns only."""
    weight: Mapped[float | None] = mapped_column(Double)
    """p(ψ*)/q(ψ*) of the run's draw (1 naturalistic, None fixed), campaigns only."""
    psi_command_s: Mapped[float | None] = mapped_column(Double)
    """The ψ the planner is told (s), decided when the run starts: ψ* corrected by its
    campaign's calibration; None when nothing corrects it (the planner then aims at ψ*)."""
    site: Mapped[dict[str, Any] | None]
    """The field's site when the run started (docs/site.md; areas in the map frame), None on
    a field without one: where on Earth the run's map frame was."""
    verdict: Mapped[str | None] = mapped_column(String(8))
    """An operator's judgement of the run: ``pass``, ``fail``, or None (not judged)."""
    verdict_comment: Mapped[str | None] = mapped_column(Text)
    verdict_by: Mapped[str | None] = mapped_column(String(64))
    verdict_at: Mapped[float | None] = mapped_column(Double)
    """When the verdict or comment was last set (unix s)."""

    __table_args__ = (
        CheckConstraint("verdict IS NULL OR verdict IN ('pass', 'fail')", name="ck_runs_verdict"),
    )

    events: Mapped[list[RunEvent]] = relationship(
        back_populates="run", order_by="RunEvent.id", cascade="all, delete-orphan"
    )


class RunEvent(Base):
    """One state transition of a run: who moved it, from where to where, and why."""

    __tablename__ = "run_events"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    at: Mapped[float] = mapped_column(Double)
    from_state: Mapped[str | None] = mapped_column(String(16))
    to_state: Mapped[str] = mapped_column(String(16))
    actor: Mapped[str] = mapped_column(String(64))
    reason: Mapped[str | None] = mapped_column(Text)
    record_key: Mapped[str | None] = mapped_column(String(32), unique=True)
    """The outbox record that made the transition (db/outbox.py), so a replay adds no second
    event; None for a transition committed directly."""

    run: Mapped[Run] = relationship(back_populates="events")


class TelemetrySample(Base):
    """One state message of a participant, as received by the bridge."""

    __tablename__ = "telemetry"
    __table_args__ = (
        # (field, time) first rather than (field, participant, time): a run's telemetry is a
        # time range of its field, and an index in arrival order doubles COPY throughput
        # (benchmarks/bridge).  Unique with the rest of a message's identity: the bridge
        # stores a redelivered state once (migration 0011).
        Index("ux_telemetry_message", "field_id", "t_sent", "participant", "seq", unique=True),
    )

    id: Mapped[int] = mapped_column(BigInteger, primary_key=True)
    field_id: Mapped[str] = mapped_column(String(32))
    participant: Mapped[str] = mapped_column(String(32))
    seq: Mapped[int] = mapped_column(BigInteger)
    t_sent: Mapped[float] = mapped_column(Double)
    t_recv: Mapped[float] = mapped_column(Double)
    x_m: Mapped[float] = mapped_column(Double)
    y_m: Mapped[float] = mapped_column(Double)
    yaw_rad: Mapped[float] = mapped_column(Double)
    speed_mps: Mapped[float] = mapped_column(Double)
    accel_mps2: Mapped[float] = mapped_column(Double)
    fix: Mapped[str] = mapped_column(String(16))


class CommandRecord(Base):
    """Every non-state message on the wire: commands, acks, statuses, planner output."""

    __tablename__ = "commands"
    __table_args__ = (
        # One row per message, however often the broker delivers it (migration 0011).
        Index(
            "ux_commands_message",
            "field_id",
            "t_sent",
            "participant",
            "channel",
            "kind",
            "seq",
            unique=True,
        ),
    )

    id: Mapped[int] = mapped_column(BigInteger, primary_key=True)
    field_id: Mapped[str] = mapped_column(String(32))
    participant: Mapped[str] = mapped_column(String(32))
    channel: Mapped[str] = mapped_column(String(16))
    kind: Mapped[str] = mapped_column(String(16))
    cmd_id: Mapped[str | None] = mapped_column(String(64))
    run_id: Mapped[int | None] = mapped_column(Integer)
    seq: Mapped[int] = mapped_column(BigInteger)
    t_sent: Mapped[float] = mapped_column(Double)
    t_recv: Mapped[float] = mapped_column(Double)
    payload: Mapped[dict[str, Any]]


class Metric(Base):
    """A named measurement of a run, with what was expected where that applies."""

    __tablename__ = "metrics"
    __table_args__ = (UniqueConstraint("run_id", "name"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(64))
    value: Mapped[float | None] = mapped_column(Double)
    expected: Mapped[float | None] = mapped_column(Double)
    units: Mapped[str] = mapped_column(String(16))


class AuditEntry(Base):
    """One command (any write request) to the API: who, what, from where, and the outcome."""

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(BigInteger, primary_key=True)
    at: Mapped[float] = mapped_column(Double, index=True)
    actor: Mapped[str | None] = mapped_column(String(64))
    role: Mapped[str | None] = mapped_column(String(16))
    method: Mapped[str] = mapped_column(String(8))
    path: Mapped[str] = mapped_column(String(300))
    status: Mapped[int] = mapped_column(Integer)
    client: Mapped[str | None] = mapped_column(String(64))
    duration_ms: Mapped[float] = mapped_column(Double)
    record_key: Mapped[str | None] = mapped_column(String(32), unique=True)
    """The outbox record it came from (db/outbox.py), so a replay adds no second row."""


class LinkStat(Base):
    """Per-link statistics the bridge measures every second (counters since it started)."""

    __tablename__ = "link_stats"
    __table_args__ = (Index("ix_link_stats_field_participant_t", "field_id", "participant", "t"),)

    id: Mapped[int] = mapped_column(BigInteger, primary_key=True)
    field_id: Mapped[str] = mapped_column(String(32))
    participant: Mapped[str] = mapped_column(String(32))
    t: Mapped[float] = mapped_column(Double)
    rate_hz: Mapped[float] = mapped_column(Double)
    latency_ms_p50: Mapped[float | None] = mapped_column(Double)
    latency_ms_p99: Mapped[float | None] = mapped_column(Double)
    states: Mapped[int] = mapped_column(BigInteger)
    lost: Mapped[int] = mapped_column(BigInteger)
    duplicates: Mapped[int] = mapped_column(BigInteger)
    restarts: Mapped[int] = mapped_column(BigInteger)
    commands: Mapped[int] = mapped_column(BigInteger)
    unacked: Mapped[int] = mapped_column(BigInteger)
    rtt_ms_p50: Mapped[float | None] = mapped_column(Double)
    rtt_ms_max: Mapped[float | None] = mapped_column(Double)


class FieldSafety(Base):
    """The field's safety state, which must survive any restart of the API (docs/safety.md).

    ``estop_latched``: an emergency stop holds until an instructor resets it.  ``hold_reason``:
    while set, nothing arms (and, unless ``hold_allows_reset``, nothing is reset) until an
    instructor confirms the go: after an e-stop reset, or after the API died without shutting
    down.  ``api_instance`` names the running API; found set at start-up, it means the last one
    did not stop cleanly.
    """

    __tablename__ = "field_safety"

    field_id: Mapped[str] = mapped_column(String(32), primary_key=True)
    estop_latched: Mapped[bool] = mapped_column(Boolean, server_default=false())
    latched_at: Mapped[float | None] = mapped_column(Double)
    latched_by: Mapped[str | None] = mapped_column(String(64))
    hold_reason: Mapped[str | None] = mapped_column(Text)
    hold_allows_reset: Mapped[bool] = mapped_column(Boolean, server_default=false())
    api_instance: Mapped[str | None] = mapped_column(String(64))
    updated_at: Mapped[float] = mapped_column(Double)


class EstopRecord(Base):
    """One emergency stop as it went out: who, to whom, and when each participant acknowledged."""

    __tablename__ = "estops"
    __table_args__ = (Index("ix_estops_field_at", "field_id", "at"),)

    id: Mapped[int] = mapped_column(BigInteger, primary_key=True)
    key: Mapped[str] = mapped_column(String(32), unique=True)
    """The e-stop's id in the API (hex), so that writing it again updates the one row."""
    field_id: Mapped[str] = mapped_column(String(32))
    actor: Mapped[str] = mapped_column(String(64))
    role: Mapped[str] = mapped_column(String(16))
    at: Mapped[float] = mapped_column(Double)
    participants: Mapped[list[str]] = mapped_column(JSONB)
    acked_at: Mapped[dict[str, Any]] = mapped_column(JSONB)
    """Participant id → unix s of its acknowledgement (absent: never acknowledged)."""
    sends: Mapped[int] = mapped_column(Integer)
    confirmed_at: Mapped[float | None] = mapped_column(Double)
    alarm: Mapped[str | None] = mapped_column(Text)
