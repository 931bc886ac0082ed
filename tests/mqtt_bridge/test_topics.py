import pytest

from mqtt_bridge.topics import Topic, TopicError, all_participants, participant_topic


def test_participant_topic_round_trips() -> None:
    text = participant_topic("field1", "t1", "cmd")
    assert text == "tm/v1/field1/t1/cmd"
    assert Topic.parse(text) == Topic(field="field1", participant="t1", channel="cmd")


def test_field_channel_parses_without_participant() -> None:
    assert Topic.parse("tm/v1/field1/planner").participant is None


@pytest.mark.parametrize(
    "bad",
    [
        "tm/v1/field1/t1/teleport",
        "tm/v1/field1/t1/state/x",
        "x/v1/field1/t1/cmd",
        "tm/v1/Field 1/t1/cmd",
        "tm/v1/field1/nonsense",
    ],
)
def test_bad_topics_are_refused(bad: str) -> None:
    with pytest.raises(TopicError):
        Topic.parse(bad)


def test_subscription_filter_uses_single_level_wildcard() -> None:
    assert all_participants("field1", "state") == "tm/v1/field1/+/state"
