"""Settings validators (config/settings.py): secrets refuse their placeholder and weak
values outside development, and development refuses the network with the public secret."""

from __future__ import annotations

import re

import pytest
from pydantic import ValidationError

from config.settings import DEV_SECRET, Settings, is_loopback

STRONG = "k" * 32


def test_outside_development_the_secret_key_needs_32_bytes() -> None:
    """Issue 13 item 8: TM_SECRET_KEY=a was accepted."""
    with pytest.raises(ValidationError, match=r"TM_SECRET_KEY is 1 bytes.*at least 32"):
        Settings(env="production", secret_key="a", admin_password="prod-password")
    with pytest.raises(ValidationError, match="public development value"):
        Settings(env="production", admin_password="prod-password")
    with pytest.raises(ValidationError, match="at least 32"):
        Settings(env="production", secret_key="k" * 31, admin_password="prod-password")
    assert Settings(env="production", secret_key=STRONG, admin_password="prod-password")


def test_outside_development_the_admin_password_is_not_the_development_one() -> None:
    with pytest.raises(ValidationError, match="TM_ADMIN_PASSWORD"):
        Settings(env="production", secret_key=STRONG)


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.168.1.20", "track-console", "[::]"])
def test_development_on_the_network_refuses_the_placeholder_secret(host: str) -> None:
    """Issue 13 item 8: development on 0.0.0.0 accepted the public placeholder secret."""
    with pytest.raises(ValidationError, match=re.escape(f"TM_API_HOST={host} is reachable")):
        Settings(api_host=host)
    assert Settings(api_host=host, secret_key=STRONG).secret_key == STRONG


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.2", "::1", "[::1]", "localhost"])
def test_development_on_loopback_keeps_the_defaults(host: str) -> None:
    assert is_loopback(host)
    assert Settings(api_host=host).secret_key == DEV_SECRET
