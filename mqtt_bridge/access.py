"""Who may publish and subscribe to what: MQTT accounts, the ACL, and the broker's configuration.

One definition for every Mosquitto: the one ``troublemaker up`` starts, a track's own
(``troublemaker mqtt-credentials``) and docker-compose's get the same config, password file and
ACL file.  A participant may publish only its own state, status and acks and read only its own
commands; each cloud service gets just what it needs.  Mosquitto applies the ACL to retained
messages too (a participant subscribing to ``#`` gets nothing it may not read) and drops a client
that is silent for 1.5 x its keepalive, publishing its last will.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from mqtt_bridge.topics import ROOT, check_id

Role = Literal["participant", "api", "worker", "bridge"]
CLOUD_ROLES: tuple[Role, ...] = ("api", "worker", "bridge")
# Mosquitto's own default.  Key stretching buys nothing for 192-bit random passwords, and the
# broker hashes on its only thread for every CONNECT: at 10,000 iterations a burst of connections
# (a run start, a thousand participants coming back after a broker restart) held every message
# up (tests/mqtt_bridge/test_broker.py).
_PBKDF2_ITERATIONS = 101


@dataclass(frozen=True)
class Account:
    username: str
    password: str
    role: Role

    def __post_init__(self) -> None:
        check_id("username", self.username)
        if len(self.password) < 16:
            raise ValueError(f"the password of {self.username} is too short (< 16 characters)")


@dataclass(frozen=True)
class Rules:
    read: tuple[str, ...]
    write: tuple[str, ...]


def rules_for(account: Account, field_id: str) -> Rules:
    # Every account may probe its own link's liveness (QoS 1, acknowledged, no subscriber).
    from mqtt_bridge.client import liveness_topic  # defined with the probe

    base = f"{ROOT}/{field_id}"
    probe = liveness_topic(account.username)
    match account.role:
        case "participant":
            me = f"{base}/{account.username}"
            return Rules(
                read=(f"{me}/cmd",), write=(f"{me}/state", f"{me}/status", f"{me}/ack", probe)
            )
        case "api":
            return Rules(read=(f"{base}/#",), write=(f"{base}/+/cmd", f"{base}/run_control", probe))
        case "worker":
            return Rules(
                read=(
                    f"{base}/+/state",
                    f"{base}/+/status",
                    f"{base}/+/ack",
                    f"{base}/run_control",
                ),
                write=(f"{base}/+/cmd", f"{base}/planner", probe),
            )
        case "bridge":
            return Rules(read=(f"{base}/#",), write=(f"{base}/bridge/status", probe))


def generate_accounts(participants: list[str]) -> list[Account]:
    """Fresh random passwords for every participant and cloud service."""
    accounts = [Account(p, secrets.token_urlsafe(24), "participant") for p in participants]
    accounts += [Account(f"cloud-{r}", secrets.token_urlsafe(24), r) for r in CLOUD_ROLES]
    return accounts


def mosquitto_hash(password: str, *, salt: bytes | None = None) -> str:
    """Mosquitto 2's password-file hash: ``$7$<iterations>$<salt b64>$<PBKDF2-SHA512 b64>``."""
    salt = salt if salt is not None else os.urandom(12)
    digest = hashlib.pbkdf2_hmac("sha512", password.encode(), salt, _PBKDF2_ITERATIONS)
    return (
        f"$7${_PBKDF2_ITERATIONS}${base64.b64encode(salt).decode()}$"
        f"{base64.b64encode(digest).decode()}"
    )


@dataclass(frozen=True)
class BrokerLimits:
    """Mosquitto's limits, the same for every client (Mosquitto has no per-client ones).

    Sized for the bridge's persistent session (``clean_session=False``, QoS 1 states, each
    PUBACK sent once its row is committed): while the bridge is away or the database is, the
    broker holds its backlog.  ``max_queued_*``: a 60 s bridge outage of 1,000 participants at
    20 Hz is 1.2 M states of ~200 bytes (240 MB of payload, some 500 MB of broker memory);
    beyond either bound the broker drops the newest, which the bridge sees as ``seq`` gaps
    (``lost``).  ``max_inflight_messages``: un-acknowledged messages on their way to one client;
    the bridge acknowledges a flush (0.1 s) after receipt, so at 20,000 states/s some 4,000 are
    in flight, and 40,000 leaves room for a slow COPY without throttling it.
    ``max_keepalive_s`` only binds MQTT 5 clients (Mosquitto 2.0 tells them to use it).
    """

    max_keepalive_s: int = 15
    max_inflight_messages: int = 40_000
    max_queued_messages: int = 1_500_000
    max_queued_bytes: int = 384 * 2**20


DEFAULT_LIMITS = BrokerLimits()


def mosquitto_conf(
    *,
    host: str,
    port: int,
    directory: Path | None,
    limits: BrokerLimits = DEFAULT_LIMITS,
) -> str:
    """mosquitto.conf for a listener on ``host:port``.  ``directory``: where ``passwd`` and
    ``acl`` are (every client authenticates, every topic per account); ``None`` only for a test
    broker on loopback, which then takes anonymous clients and applies no ACL."""
    if directory is None and host != "127.0.0.1":
        raise ValueError("an anonymous broker listens on 127.0.0.1 only")
    access = (
        ["allow_anonymous true"]
        if directory is None
        else [
            "allow_anonymous false",
            f"password_file {directory / 'passwd'}",
            f"acl_file {directory / 'acl'}",
        ]
    )
    return "\n".join(
        [
            "# Generated by Troublemaker (mqtt_bridge/access.py): every client authenticates,",
            "# every topic is allowed per account; loopback unless told otherwise.",
            "per_listener_settings false",
            f"listener {port} {host}",
            *access,
            # Sessions live as long as the broker: a broker restart is a new start for all.
            "persistence false",
            # E-stops and acks are small messages that must not wait for Nagle's algorithm.
            "set_tcp_nodelay true",
            f"max_keepalive {limits.max_keepalive_s}",
            f"max_inflight_messages {limits.max_inflight_messages}",
            f"max_queued_messages {limits.max_queued_messages}",
            f"max_queued_bytes {limits.max_queued_bytes}",
            "log_dest stderr",
            "log_type error",
            "log_type warning",
            "log_type notice",
            "log_timestamp_format %H:%M:%S",
            "",
        ]
    )


def mosquitto_files(
    accounts: list[Account],
    field_id: str,
    *,
    host: str = "127.0.0.1",
    port: int = 1883,
    directory: Path,
    limits: BrokerLimits = DEFAULT_LIMITS,
) -> dict[str, str]:
    """Text of mosquitto.conf, passwd and acl for ``directory`` (where they will be written)."""
    passwd = "".join(f"{a.username}:{mosquitto_hash(a.password)}\n" for a in accounts)
    acl = []
    for a in accounts:
        rules = rules_for(a, field_id)
        acl.append(f"user {a.username}")
        acl += [f"topic read {t}" for t in rules.read if t not in rules.write]
        acl += [f"topic write {t}" for t in rules.write if t not in rules.read]
        acl += [f"topic readwrite {t}" for t in rules.write if t in rules.read]
        acl.append("")
    conf = mosquitto_conf(host=host, port=port, directory=directory, limits=limits)
    return {"mosquitto.conf": conf, "passwd": passwd, "acl": "\n".join(acl)}


def write_credentials(accounts: list[Account], path: Path) -> None:
    """The secrets, for the processes and field devices that need them (mode 0600)."""
    path.write_text(
        json.dumps(
            {a.username: {"password": a.password, "role": a.role} for a in accounts}, indent=2
        )
    )
    path.chmod(0o600)


def read_credentials(path: Path) -> list[Account]:
    data = json.loads(path.read_text())
    return [Account(u, v["password"], v["role"]) for u, v in data.items()]
