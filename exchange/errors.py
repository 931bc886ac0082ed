"""The one error of the exporters."""

from __future__ import annotations


class ExportError(ValueError):
    """Something that cannot be exported as asked; the message says what and why, e.g.
    ``run 12: no telemetry of t1``."""
