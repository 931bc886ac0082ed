"""Robustness against VUTs the planner was not built around (issue 14): one proposal campaign
per VUT model of the zoo (sim.vuts) and per built-in profile, in lockstep, one table.

Per model: mean min-PET error (s), severe-conflict rate, collisions started by a target (and by
the VUT), runs that broke a target limit, valid runs.  The goals are the issue's; the table
says for each figure whether it meets its goal.  Runs through ``engine.runner.run_campaign``,
as ``troublemaker campaign --sampling proposal --repeat-invalid 2 --vut MODEL`` does.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from engine.runner import CampaignSpec, run_campaign
from sim.vut import PROFILES
from sim.vuts import ZOO

METHOD = "troublemaker"
REPEAT_INVALID = 2
MODELS: tuple[str, ...] = (*ZOO, *PROFILES)


@dataclass(frozen=True)
class Goals:
    mean_min_pet_error_s: float = 0.3
    """At most (s)."""
    severe_conflict_rate: float = 0.9
    """At least."""
    collisions_started_by_target: int = 0
    target_limit_runs: int = 0
    valid_runs: int = 25
    """At least, of 30 draws (scaled to the draws of a shorter run: 25/30 of them)."""


@dataclass(frozen=True)
class Row:
    vut: str
    draws: int
    runs: int
    valid_runs: int
    mean_min_pet_error_s: float | None
    severe_conflict_rate: float | None
    collisions: int
    collisions_started_by_target: int
    collisions_started_by_vut: int
    overlaps: int
    target_limit_runs: int
    invalid_by_reason: dict[str, int]
    wall_time_s: float
    meets: dict[str, bool]


def _meets(row: dict[str, Any], goals: Goals, draws: int) -> dict[str, bool]:
    err, severe = row["mean_min_pet_error_s"], row["severe_conflict_rate"]
    return {
        "mean_min_pet_error_s": err is not None and err <= goals.mean_min_pet_error_s,
        "severe_conflict_rate": severe is not None and severe >= goals.severe_conflict_rate,
        "collisions_started_by_target": row["collisions_started_by_target"]
        <= goals.collisions_started_by_target,
        "target_limit_runs": row["target_limit_runs"] <= goals.target_limit_runs,
        "valid_runs": row["valid_runs"] >= goals.valid_runs * draws / 30,
    }


def check_models(models: Sequence[str]) -> list[str]:
    """The models asked for, each a zoo name, a profile or a PATH.py:Class / module:Class."""
    out = [m.strip() for m in models if m.strip()]
    if not out:
        raise ValueError("no VUT model given")
    return out


def run_robustness(
    *,
    runs: int = 30,
    models: Sequence[str] = MODELS,
    seed: int = 0,
    goals: Goals = Goals(),
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    rows: list[Row] = []
    for vut in check_models(models):
        started = time.perf_counter()
        campaign = run_campaign(
            CampaignSpec(
                method=METHOD,
                sampling="proposal",
                runs=runs,
                vut=vut,
                seed=seed,
                repeat_invalid=REPEAT_INVALID,
            )
        )
        s = campaign.summary or {}
        err, severe = s.get("mean_min_pet_error_s"), s.get("severe_conflict_rate")
        by_target = int(s.get("collisions_started_by_target", 0))
        limits, valid = int(s.get("target_limit_runs", 0)), int(s.get("valid_runs", 0))
        values: dict[str, Any] = {
            "mean_min_pet_error_s": err,
            "severe_conflict_rate": severe,
            "collisions_started_by_target": by_target,
            "target_limit_runs": limits,
            "valid_runs": valid,
        }
        row = Row(
            vut=vut,
            draws=runs,
            runs=int(s.get("runs", 0)),
            valid_runs=valid,
            mean_min_pet_error_s=err,
            severe_conflict_rate=severe,
            collisions=int(s.get("collisions", 0)),
            collisions_started_by_target=by_target,
            collisions_started_by_vut=int(s.get("collisions_started_by_vut", 0)),
            overlaps=int(s.get("overlaps", 0)),
            target_limit_runs=limits,
            invalid_by_reason=dict(s.get("invalid_by_reason") or {}),
            wall_time_s=round(time.perf_counter() - started, 1),
            meets=_meets(values, goals, runs),
        )
        rows.append(row)
        if progress is not None:
            progress(_line(row))
    return {
        "benchmark": "robustness",
        "method": METHOD,
        "sampling": "proposal",
        "draws_per_model": runs,
        "repeat_invalid": REPEAT_INVALID,
        "seed": seed,
        "goals": asdict(goals),
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "load_average_at_end": list(os.getloadavg()),
        },
        "rows": [asdict(r) for r in rows],
        "table": table(rows),
    }


HEADER = (
    "| VUT | mean min-PET error (s) | severe rate | collisions started by target (by VUT) "
    "| target-limit breaks | valid runs / draws (runs) |"
)


def _fmt(value: float | int | None, ok: bool) -> str:
    text = "—" if value is None else f"{value:.2f}" if isinstance(value, float) else str(value)
    return text if ok else f"**{text}**"


def _line(r: Row) -> str:
    m = r.meets
    return (
        f"| {r.vut} | {_fmt(r.mean_min_pet_error_s, m['mean_min_pet_error_s'])} "
        f"| {_fmt(r.severe_conflict_rate, m['severe_conflict_rate'])} "
        f"| {_fmt(r.collisions_started_by_target, m['collisions_started_by_target'])}"
        f" ({r.collisions_started_by_vut}) "
        f"| {_fmt(r.target_limit_runs, m['target_limit_runs'])} "
        f"| {_fmt(r.valid_runs, m['valid_runs'])} / {r.draws} ({r.runs}) |"
    )


def table(rows: Sequence[Row]) -> str:
    """A Markdown table; a figure that misses its goal is in bold."""
    return "\n".join([HEADER, "| --- | --- | --- | --- | --- | --- |", *(_line(r) for r in rows)])
