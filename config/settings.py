"""The one settings object every Troublemaker process reads.

Environment variables use the prefix ``TM_``; the two connection strings a newcomer is most
likely to set keep their conventional names, ``DATABASE_URL`` and ``MQTT_URL``.  Defaults run out
of the box on a laptop (embedded Postgres and broker, loopback only); secrets refuse their
placeholder value outside development.
"""

from __future__ import annotations

import ipaddress
from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import AliasChoices, Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

DEV_SECRET = "development-only-secret-change-me"
DEV_ADMIN_PASSWORD = "admin"
EMBEDDED_MQTT_PORT = 18830
MIN_SECRET_BYTES = 32


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` keeps a server on this machine (127.0.0.0/8, ::1, localhost)."""
    if host.casefold() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a name: it may resolve to anything


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="TM_", extra="ignore", populate_by_name=True)

    env: Literal["development", "production"] = "development"
    data_dir: Path = Field(default=Path(".troublemaker"), description="embedded Postgres, logs")
    database_url: str | None = Field(
        default=None, validation_alias=AliasChoices("DATABASE_URL", "TM_DATABASE_URL")
    )
    mqtt_url: str | None = Field(
        default=None, validation_alias=AliasChoices("MQTT_URL", "TM_MQTT_URL")
    )
    mqtt_username: str | None = None
    mqtt_password: str | None = None
    # Accounts of the authenticated broker (written by `up`, or `troublemaker mqtt-credentials`);
    # each process takes its own from here unless TM_MQTT_USERNAME/PASSWORD are given.
    mqtt_credentials: Path | None = None
    embedded_mqtt_port: int = EMBEDDED_MQTT_PORT
    field_id: str = "field1"
    # The test site (docs/site.md): where the map frame lies on Earth, and its geofences.  None:
    # the map frame is the simulated field's own.
    site: Path | None = None
    # While running, a participant without an RTK fix for longer than this ends the run as an
    # emergency (s).
    rtk_loss_s: float = Field(default=1.0, gt=0.0)
    api_host: str = "127.0.0.1"
    api_port: int = 8000
    secret_key: str = DEV_SECRET
    token_ttl_s: int = 12 * 3600
    admin_username: str = "admin"
    admin_password: str = DEV_ADMIN_PASSWORD
    # Ready check: a participant counts as present when its last state is younger than this.
    fresh_state_s: float = 0.5
    # A participant is at its start pose when within these tolerances.
    start_pose_tolerance_m: float = 1.0
    start_pose_tolerance_rad: float = 0.2
    # How participants return to their start poses: "place" teleports (simulated field only),
    # "drive" has each one drive back along a safe path.
    reset_mode: Literal["place", "drive"] = "place"
    # Arming waits for an instructor's confirmation of the current go/no-go (docs/safety.md).
    # Off only for test stacks that exercise something else and arm unattended.
    arm_needs_go: bool = True
    # The live 3D scene (viser), on loopback; 0 turns it off.
    viser_port: int = 8081
    # The live Rerun stream of the running run: Rerun's web viewer (served to browsers through
    # the API at /rerun/) and its gRPC server, both on loopback; TM_RERUN_WEB_PORT=0 turns it off.
    rerun_web_port: int = 8082
    rerun_grpc_port: int = 8083
    frontend_dist: Path = Field(default=Path("frontend/dist"))

    @model_validator(mode="after")
    def _refuse_placeholder_secrets(self) -> Settings:
        if self.env != "development":
            if self.secret_key == DEV_SECRET:
                raise ValueError(
                    f"TM_ENV={self.env}: TM_SECRET_KEY still has the public development value; "
                    f"set it to {MIN_SECRET_BYTES} or more random bytes, e.g. "
                    "`python -c 'import secrets; print(secrets.token_urlsafe(48))'`"
                )
            if len(self.secret_key.encode()) < MIN_SECRET_BYTES:
                raise ValueError(
                    f"TM_ENV={self.env}: TM_SECRET_KEY is {len(self.secret_key.encode())} bytes; "
                    f"it signs every login token and needs at least {MIN_SECRET_BYTES} random "
                    "bytes, e.g. `python -c 'import secrets; print(secrets.token_urlsafe(48))'`"
                )
            if self.admin_password == DEV_ADMIN_PASSWORD:
                raise ValueError(
                    f"TM_ENV={self.env}: TM_ADMIN_PASSWORD must not be the development "
                    f"password {DEV_ADMIN_PASSWORD!r}"
                )
        elif self.secret_key == DEV_SECRET and not is_loopback(self.api_host):
            raise ValueError(
                f"TM_API_HOST={self.api_host} is reachable from the network, but TM_SECRET_KEY "
                "is the public development value: anyone could sign an admin token.  Set "
                f"TM_SECRET_KEY ({MIN_SECRET_BYTES}+ random bytes), or keep the API on "
                "127.0.0.1 in development"
            )
        return self

    @property
    def effective_mqtt_url(self) -> str:
        """The broker to use: ``MQTT_URL`` or the embedded broker's loopback address."""
        return self.mqtt_url or f"mqtt://127.0.0.1:{self.embedded_mqtt_port}"

    def mqtt_account(self, username: str) -> tuple[str | None, str | None]:
        """(username, password) for this process's MQTT connection as ``username``."""
        if self.mqtt_username:
            return self.mqtt_username, self.mqtt_password
        if self.mqtt_credentials is None:
            return None, None
        import json

        accounts = json.loads(self.mqtt_credentials.read_text())
        if username not in accounts:
            raise ValueError(f"{self.mqtt_credentials} has no MQTT account {username!r}")
        return username, accounts[username]["password"]


@lru_cache
def get_settings() -> Settings:
    return Settings()
