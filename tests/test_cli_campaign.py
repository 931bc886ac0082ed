"""``troublemaker campaign --workers N``: the campaign on the job queue, from the command line,
with its own worker processes, writes the file the in-process campaign writes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.campaign import per_run_results

ROOT = Path(__file__).resolve().parents[1]
ARGS = ["--method", "baseline", "--sampling", "proposal", "--runs", "2", "--round-size", "2"]


def _campaign(tmp_path: Path, name: str, *extra: str, database_url: str | None = None) -> dict:
    out = tmp_path / f"{name}.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TM_DATA_DIR": str(tmp_path / name)}
    if database_url is not None:
        env["DATABASE_URL"] = database_url
    done = subprocess.run(
        [sys.executable, "-m", "troublemaker.cli", "campaign", *ARGS, "--json", str(out), *extra],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(out.read_text())


@pytest.mark.slow
@pytest.mark.database
def test_workers_write_the_in_process_file(database_url: str, tmp_path: Path) -> None:
    alone = _campaign(tmp_path, "alone")
    queued = _campaign(tmp_path, "queued", "--workers", "2", database_url=database_url)
    assert per_run_results(queued) == per_run_results(alone)
    assert queued["summary"] == alone["summary"] and queued["summary"]["round_size"] == 2


def test_workers_and_queue_exclude_each_other(tmp_path: Path) -> None:
    out = tmp_path / "x.json"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "troublemaker.cli",
            "campaign",
            *ARGS,
            "--json",
            str(out),
            "--workers",
            "2",
            "--queue",
        ],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode != 0 and "--queue" in done.stderr and not out.exists()
