"""An ACL plugin for the embedded amqtt broker with Mosquitto's semantics: "read" allows
subscribing and receiving, "write" allows publishing, per username; everything else is denied.

(amqtt's own TopicAccessControlListPlugin allows publishing when no publish list is given and
has no single place for read rights; the rules must not depend on which broker runs.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

from amqtt.contexts import Action
from amqtt.plugins.base import BaseTopicPlugin
from amqtt.session import Session
from paho.mqtt.client import topic_matches_sub


def _covered(requested: str, allowed: str, action: Action) -> bool:
    if action == Action.SUBSCRIBE:
        # A subscription filter is allowed only if every topic it matches is allowed.
        req, alw = requested.split("/"), allowed.split("/")
        for i, part in enumerate(req):
            if i >= len(alw):
                return False
            if alw[i] == "#":
                return True
            if part == "#" or (part == "+" and alw[i] != "+"):
                return False
            if alw[i] not in ("+", part):
                return False
        return len(req) == len(alw)
    return topic_matches_sub(allowed, requested)


class ReadWriteAcl(BaseTopicPlugin):
    @dataclass
    class Config:
        read: dict[str, list[str]] = field(default_factory=dict)
        write: dict[str, list[str]] = field(default_factory=dict)

    async def topic_filtering(
        self,
        *,
        session: Session | None = None,
        topic: str | None = None,
        action: Action | None = None,
    ) -> bool | None:
        if not topic or session is None or session.username is None or action is None:
            return False
        rules = self.context.config.write if action == Action.PUBLISH else self.context.config.read
        return any(_covered(topic, allowed, action) for allowed in rules.get(session.username, []))
