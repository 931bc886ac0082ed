"""Building and sending cloud-side messages: the one place commands are put on the wire."""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable

from mqtt_bridge.link import Link
from mqtt_bridge.protocol import (
    Action,
    ControlMsg,
    PlannerMsg,
    Pose,
    RunControlMsg,
    TrajectoryMsg,
    TrajectoryPoint,
)
from mqtt_bridge.topics import field_topic, participant_topic

CLOUD_ID = "cloud"


class Commander:
    """Sends on any ``Link``; ``clock`` stamps ``t`` (the wall clock, or a simulated one)."""

    def __init__(self, link: Link, field_id: str, clock: Callable[[], float] = time.time) -> None:
        self.link = link
        self.field_id = field_id
        self.clock = clock

    def control(
        self,
        participant: str,
        action: Action,
        *,
        run_id: int | None = None,
        pose: Pose | None = None,
        place: bool = False,
        cruise_speed_mps: float | None = None,
    ) -> str:
        """Send a control command (QoS 1); returns its cmd_id, echoed in the participant's ack."""
        cmd_id = uuid.uuid4().hex
        message = ControlMsg(
            participant=participant,
            seq=self.link.next_seq(),
            t=self.clock(),
            cmd_id=cmd_id,
            action=action,
            run_id=run_id,
            pose=pose,
            place=place,
            cruise_speed_mps=cruise_speed_mps,
        )
        self.link.publish(participant_topic(self.field_id, participant, "cmd"), message, qos=1)
        return cmd_id

    def trajectory(
        self,
        participant: str,
        *,
        run_id: int | None,
        t0: float,
        dt_s: float,
        points: list[TrajectoryPoint],
    ) -> str:
        cmd_id = uuid.uuid4().hex
        message = TrajectoryMsg(
            participant=participant,
            seq=self.link.next_seq(),
            t=self.clock(),
            cmd_id=cmd_id,
            run_id=run_id,
            t0=t0,
            dt_s=dt_s,
            points=points,
        )
        # QoS 0: a newer trajectory follows within 100 ms; a stale retry would only do harm.
        self.link.publish(participant_topic(self.field_id, participant, "cmd"), message)
        return cmd_id

    def run_control(self, run_id: int, action: str, reason: str | None = None) -> None:
        """Tell the worker running ``run_id`` to stop or e-stop.  An e-stop is retained, so a
        worker that subscribes after it (one that was just claiming the run) still hears it; a
        retained e-stop of an older run names another run id and is ignored."""
        message = RunControlMsg(
            participant=CLOUD_ID,
            seq=self.link.next_seq(),
            t=self.clock(),
            run_id=run_id,
            action=action,  # type: ignore[arg-type]
            reason=reason,
        )
        self.link.publish(
            field_topic(self.field_id, "run_control"), message, qos=1, retain=action == "estop"
        )

    def planner(
        self,
        participant: str,
        *,
        run_id: int,
        predicted_pet_s: float | None,
        strategy: str | None,
        plan_xy: list[tuple[float, float]],
        cycle_ms: float | None,
        alarm: str | None = None,
        predicted_psi_s: float | None = None,
    ) -> None:
        """``alarm``: a text the operator must see now (e.g. a standoff at the conflict area);
        ``predicted_psi_s``: the predicted PET with its sign (> 0: the VUT first)."""
        message = PlannerMsg(
            participant=participant,
            seq=self.link.next_seq(),
            t=self.clock(),
            run_id=run_id,
            predicted_pet_s=predicted_pet_s,
            predicted_psi_s=predicted_psi_s,
            strategy=strategy,
            plan_xy=plan_xy,
            cycle_ms=cycle_ms,
            alarm=alarm,
        )
        self.link.publish(field_topic(self.field_id, "planner"), message)
