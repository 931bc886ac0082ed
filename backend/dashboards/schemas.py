from __future__ import annotations

from pydantic import BaseModel


class Dashboards(BaseModel):
    """Where the viewers of the live field are; None when one is not running."""

    viser_url: str | None
    rerun_url: str | None
