from backend.runs.states import ACTIVE, TERMINAL, TRANSITIONS, allowed


def test_the_happy_path_is_allowed() -> None:
    for a, b in [("queued", "armed"), ("armed", "running"), ("running", "completed")]:
        assert allowed(a, b)


def test_no_shortcuts_and_no_way_back_from_the_end() -> None:
    assert not allowed("queued", "running")  # never run unarmed
    assert not allowed("running", "queued")
    for terminal in TERMINAL:
        assert TRANSITIONS[terminal] == frozenset()
    assert not allowed("completed", "aborted")


def test_every_state_is_either_active_or_terminal() -> None:
    assert set(TRANSITIONS) == set(ACTIVE) | set(TERMINAL)
