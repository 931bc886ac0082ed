"""The ACL, enforced by the embedded Mosquitto: a target may publish only its own state and read
only its own commands; nobody gets in without a password."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from mqtt_bridge.access import Account, generate_accounts
from mqtt_bridge.client import LinkError, MqttLink
from mqtt_bridge.protocol import Message, StateMsg
from mqtt_bridge.topics import Topic, participant_topic
from troublemaker.services import EmbeddedBroker, free_port

pytestmark = pytest.mark.broker
FIELD = "acl"


def _state(pid: str) -> StateMsg:
    return StateMsg(
        participant=pid, seq=1, t=time.time(), x_m=0, y_m=0, yaw_rad=0, speed_mps=0, accel_mps2=0
    )


@pytest.fixture
def accounts() -> list[Account]:
    return generate_accounts(["vut", "t1", "t2"])


@pytest.fixture
def broker_url(accounts: list[Account], tmp_path: Path) -> Iterator[str]:
    """The broker `troublemaker up` starts: Mosquitto with accounts and ACL, files 0600 in a
    folder of their own (handed to the mosquitto user when started as root)."""
    broker = EmbeddedBroker(
        free_port(), accounts=accounts, field_id=FIELD, directory=tmp_path / "broker"
    ).start()
    yield broker.url
    broker.stop()


def _link(url: str, account: Account) -> MqttLink:
    return MqttLink(
        url, client_id=account.username, username=account.username, password=account.password
    )


def test_participants_are_confined_to_their_own_topics(
    broker_url: str, accounts: list[Account]
) -> None:
    by_name = {a.username: a for a in accounts}
    heard: list[tuple[str, str]] = []

    def record(topic: Topic, message: Message, received: float) -> None:
        heard.append((str(topic), message.participant))

    api = _link(broker_url, by_name["cloud-api"])
    api.subscribe(f"tm/v1/{FIELD}/#", record)
    api.connect()
    t1 = _link(broker_url, by_name["t1"])
    t1_cmds: list[str] = []
    t1.subscribe(
        participant_topic(FIELD, "t1", "cmd"),
        lambda topic, message, received: t1_cmds.append(str(topic)),
    )
    t1.subscribe(
        participant_topic(FIELD, "t2", "cmd"),  # not allowed: must never deliver
        lambda topic, message, received: t1_cmds.append(str(topic)),
    )
    t1.connect()
    try:
        time.sleep(0.5)
        t1.publish(participant_topic(FIELD, "t1", "state"), _state("t1"), qos=1)
        t1.publish(participant_topic(FIELD, "vut", "state"), _state("vut"), qos=1)  # forged
        from mqtt_bridge.commands import Commander

        commander = Commander(api, FIELD)
        commander.control("t1", "stop")
        commander.control("t2", "stop")
        time.sleep(1.5)
    finally:
        t1.close()
        api.close()
    assert (participant_topic(FIELD, "t1", "state"), "t1") in heard
    assert (participant_topic(FIELD, "vut", "state"), "vut") not in heard
    assert t1_cmds == [participant_topic(FIELD, "t1", "cmd")]


def test_no_entry_without_the_right_password(broker_url: str, accounts: list[Account]) -> None:
    with pytest.raises(LinkError):
        MqttLink(broker_url, client_id="anon").connect(timeout_s=2)
    impostor = Account("t1", "wrong-password-of-some-length", "participant")
    with pytest.raises(LinkError):
        _link(broker_url, impostor).connect(timeout_s=2)
