"""A lockstep campaign on the job queue at 1, 2, ... local workers (``troublemaker bench
campaign``): wall time, runs per minute, simulated seconds per wall second per worker, the
speed-up over the first worker count, and whether every count gave the same runs.

Each worker count runs the same campaign (same spec, same seed) in a database of its own on
the server of DATABASE_URL (or the embedded Postgres), so no job of one is taken by another.
"""

from __future__ import annotations

import time
import uuid
from typing import Any

import psycopg

from db.session import libpq_url
from engine.runner import CampaignSpec
from troublemaker import queued
from troublemaker.services import resolved_settings

ROUND_SIZE = 10
WALL_CLOCK_KEYS = ("solve_ms", "cycle_ms")
"""The planner's own timings in a run's result (``result.planner``): measured on the wall
clock, so they differ from process to process; nothing else in a run does."""


def per_run_results(campaign: dict[str, Any]) -> list[dict[str, Any]]:
    """A campaign file's runs without the planner's wall-clock timings: what must be the
    same, to the bit, however many workers ran the campaign."""
    out = []
    for run in campaign["runs"]:
        result = dict(run.get("result") or {})
        if isinstance(result.get("planner"), dict):
            planner = result["planner"]
            result["planner"] = {k: v for k, v in planner.items() if k not in WALL_CLOCK_KEYS}
        out.append({**run, "result": result})
    return out


def _database(server_url: str, name: str) -> str:
    base, _, query = libpq_url(server_url).partition("?")
    return f"{base.rsplit('/', 1)[0]}/{name}" + (f"?{query}" if query else "")


def _simulated_s(campaign: dict[str, Any]) -> float:
    """The simulated time of every run (each attempt), from its first sample to its last."""
    return float(sum(run["t_s"][-1] - run["t_s"][0] for run in campaign["runs"] if run["t_s"]))


def run_campaign_bench(
    *, runs: int, workers: list[int], method: str, seed: int, log_dir: Any
) -> dict[str, Any]:
    server = resolved_settings().database_url
    assert server is not None
    spec = CampaignSpec(
        method=method, sampling="proposal", runs=runs, seed=seed, round_size=ROUND_SIZE
    )
    rows: list[dict[str, Any]] = []
    per_run: dict[int, list[Any]] = {}
    for n in workers:
        name = f"tm_bench_{uuid.uuid4().hex[:10]}"
        with psycopg.connect(libpq_url(server), autocommit=True) as conn:
            conn.execute(f'create database "{name}"')
        url = _database(server, name)
        try:
            started = time.perf_counter()
            _, file = queued.run_queued(
                spec, database_url=url, workers=n, log_dir=log_dir / f"workers-{n}"
            )
            wall_s = time.perf_counter() - started
        finally:
            with psycopg.connect(libpq_url(server), autocommit=True) as conn:
                conn.execute(f'drop database if exists "{name}" with (force)')
        campaign = file.to_json()
        per_run[n] = per_run_results(campaign)
        simulated = _simulated_s(campaign)
        rows.append(
            {
                "workers": n,
                "wall_s": round(wall_s, 2),
                "runs": len(campaign["runs"]),
                "runs_per_min": round(60.0 * len(campaign["runs"]) / wall_s, 1),
                "simulated_s": round(simulated, 1),
                "simulated_s_per_wall_s_per_worker": round(simulated / wall_s / n, 2),
            }
        )
    base = rows[0]
    for row in rows:
        row["speed_up"] = round(base["wall_s"] / row["wall_s"], 2)
    first = per_run[workers[0]]
    return {
        "runs": runs,
        "method": method,
        "round_size": ROUND_SIZE,
        "seed": seed,
        "rows": rows,
        "identical_runs": all(per_run[n] == first for n in workers),
        "note": "wall time includes starting the workers (imports) and the queue's hand-offs",
    }
