"""MQTT topics of protocol v1, as validated value types.

Every topic lives under ``tm/v1/<field>/``.  Participants (the VUT and each object target) have
four topics of their own; the cloud side has two shared ones.  See docs/protocol.md.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Final, Literal

PROTOCOL_VERSION: Final = 1
ROOT = f"tm/v{PROTOCOL_VERSION}"
_ID = re.compile(r"^[a-z0-9][a-z0-9_-]{0,31}$")

ParticipantChannel = Literal["state", "status", "cmd", "ack"]
FieldChannel = Literal["planner", "run_control"]
PARTICIPANT_CHANNELS: tuple[ParticipantChannel, ...] = ("state", "status", "cmd", "ack")
FIELD_CHANNELS: tuple[FieldChannel, ...] = ("planner", "run_control")


class TopicError(ValueError):
    """A topic that is not part of the protocol."""


def check_id(kind: str, value: str) -> str:
    if not _ID.match(value):
        raise TopicError(
            f"{kind} id {value!r} is invalid: use 1-32 lowercase letters, digits, '_' or '-'"
        )
    return value


@dataclass(frozen=True)
class Topic:
    """A parsed topic: ``participant`` is None for the field-wide channels."""

    field: str
    channel: str
    participant: str | None = None

    def __post_init__(self) -> None:
        check_id("field", self.field)
        if self.participant is None:
            if self.channel not in FIELD_CHANNELS:
                raise TopicError(f"unknown field channel {self.channel!r}")
        else:
            check_id("participant", self.participant)
            if self.channel not in PARTICIPANT_CHANNELS:
                raise TopicError(f"unknown participant channel {self.channel!r}")

    def __str__(self) -> str:
        if self.participant is None:
            return f"{ROOT}/{self.field}/{self.channel}"
        return f"{ROOT}/{self.field}/{self.participant}/{self.channel}"

    @classmethod
    def parse(cls, topic: str) -> Topic:
        parts = topic.split("/")
        if len(parts) < 4 or f"{parts[0]}/{parts[1]}" != ROOT:
            raise TopicError(f"topic {topic!r} is not under {ROOT}/")
        if len(parts) == 4:
            return cls(field=parts[2], channel=parts[3])
        if len(parts) == 5:
            return cls(field=parts[2], participant=parts[3], channel=parts[4])
        raise TopicError(f"topic {topic!r} has too many levels")


def participant_topic(field: str, participant: str, channel: ParticipantChannel) -> str:
    return str(Topic(field=field, participant=participant, channel=channel))


def field_topic(field: str, channel: FieldChannel) -> str:
    return str(Topic(field=field, channel=channel))


def all_participants(field: str, channel: ParticipantChannel) -> str:
    """Subscription filter for one channel of every participant of a field."""
    check_id("field", field)
    return f"{ROOT}/{field}/+/{channel}"


def everything(field: str) -> str:
    check_id("field", field)
    return f"{ROOT}/{field}/#"
