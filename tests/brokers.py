"""The broker for tests: Debian's Mosquitto on a free loopback port, configured as the one
`troublemaker up` starts (mqtt_bridge/access.py), but taking anonymous clients so a test needs
no accounts (tests/mqtt_bridge/test_access.py covers the authenticated one)."""

from __future__ import annotations

import subprocess
from pathlib import Path

from troublemaker.services import EmbeddedBroker, free_port


class BrokerProcess(EmbeddedBroker):
    """``start()`` / ``stop()`` may alternate (a broker restart on the same port)."""

    def __init__(self, port: int | None = None, *, directory: Path | None = None) -> None:
        super().__init__(port or free_port(), directory=directory, log=subprocess.DEVNULL)
