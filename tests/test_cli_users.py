"""`troublemaker users`: accounts from the command line, passwords from stdin, never argv."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from typer.testing import CliRunner

from backend.auth import passwords, service
from config.settings import get_settings
from troublemaker.cli import app


@pytest.fixture
def database(database_url: str, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    monkeypatch.setenv("DATABASE_URL", database_url)
    get_settings.cache_clear()
    yield database_url
    get_settings.cache_clear()


def _users(runner: CliRunner, *args: str, stdin: str | None = None) -> tuple[int, str]:
    result = runner.invoke(app, ["users", *args], input=stdin)
    return result.exit_code, result.output


def _account(database_url: str, username: str) -> service.AccountState:
    state = service.account_state(database_url, username)
    assert state is not None
    return state


def test_add_list_role_passwd_disable_enable(database: str) -> None:
    runner = CliRunner()
    code, out = _users(runner, "add", "ivy", "--role", "instructor", stdin="ivy-password\n")
    assert code == 0, out
    assert "ivy: instructor, active" in out
    assert _users(runner, "list") == (0, "ivy\tinstructor\tactive\n")
    hashes = service.list_users(database)
    assert passwords.verify_blocking(hashes[0].password_hash, "ivy-password")

    versions = [_account(database, "ivy").version]
    assert _users(runner, "role", "ivy", "viewer")[0] == 0
    versions.append(_account(database, "ivy").version)
    assert _users(runner, "passwd", "ivy", stdin="another-password\n")[0] == 0
    versions.append(_account(database, "ivy").version)
    assert _users(runner, "disable", "ivy")[0] == 0
    versions.append(_account(database, "ivy").version)
    assert _users(runner, "list")[1] == "ivy\tviewer\tdisabled\n"
    assert _users(runner, "enable", "ivy")[0] == 0
    # Each change ends the tokens issued before it (backend/auth/tokens.py).
    assert versions == sorted(set(versions)) and len(versions) == 4
    user = service.list_users(database)[0]
    assert user.active and passwords.verify_blocking(user.password_hash, "another-password")


def test_refusals_are_errors_with_a_reason(database: str) -> None:
    runner = CliRunner()
    code, out = _users(runner, "add", "pat", stdin="short\n")
    assert code == 1 and "at least 8 characters" in out
    assert _users(runner, "add", "pat", stdin="long-enough\n")[0] == 0
    code, out = _users(runner, "add", "pat", stdin="long-enough\n")
    assert code == 1 and "exists already" in out
    code, out = _users(runner, "role", "pat", "root")
    assert code == 1 and "unknown role" in out
    code, out = _users(runner, "disable", "nobody")
    assert code == 1 and "no user 'nobody'" in out


def test_a_password_is_never_taken_from_the_command_line(database: str) -> None:
    code, out = _users(CliRunner(), "add", "pat", "--password", "long-enough")
    assert code != 0 and "No such option" in out
    assert service.list_users(database) == []
