"""Validated input types shared by the API's schemas (Postgres text cannot hold NUL bytes)."""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator, Field


def _no_nul(value: str) -> str:
    if "\x00" in value:
        raise ValueError("NUL characters are not allowed")
    return value


Key = Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9_-]{0,63}$")]
"""An identifier such as a scenario key or a method name."""
Username = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.@-]+$")]
Text = Annotated[str, Field(max_length=300), AfterValidator(_no_nul)]
"""Free text (reasons, notes)."""
LongText = Annotated[str, Field(max_length=4000), AfterValidator(_no_nul)]
"""Free text an operator writes at length (a run's comment)."""
