"""The ASAM Quality Checker's bundles, run as the framework runs them: an executable per bundle
that reads a configuration file and writes its result file (``.xqar``), read back here with
``qc_baselib``.

``qc_openscenario`` is in the project's environment (the dev extra); ``qc_opendrive`` pins
numpy < 2 and is in its own (``.venv-qc``, made by ``make setup``; ``TM_QC_VENV`` names another).
A missing checker fails the test: an export nobody validated is not a passing one.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from qc_baselib import Result, StatusType

ROOT = Path(__file__).resolve().parents[2]
QC_VENV = Path(os.environ.get("TM_QC_VENV", ROOT / ".venv-qc"))
BUNDLES = {
    "xosc": ("qc_openscenario", "xoscBundle"),
    "xodr": ("qc_opendrive", "xodrBundle"),
}


@dataclass(frozen=True)
class Checker:
    id: str
    status: StatusType
    summary: str
    issues: tuple[str, ...]
    """Each issue as ``level rule: description``."""


def executable(name: str) -> str:
    for folder in (Path(sys.executable).parent, QC_VENV / "bin"):
        candidate = folder / name
        if candidate.exists():
            return str(candidate)
    found = shutil.which(name)
    if found is None:
        raise AssertionError(
            f"{name} (the ASAM quality checker) is not installed: `make setup` puts "
            f"asam-qc-opendrive into {QC_VENV}, the dev extra has asam-qc-openscenarioxml"
        )
    return found


def check(kind: Literal["xosc", "xodr"], path: Path, workdir: Path) -> list[Checker]:
    """Every checker of the bundle for ``kind`` over ``path``, as it reported."""
    program, bundle = BUNDLES[kind]
    result_file = workdir / f"{path.stem}.{kind}.xqar"
    config = workdir / f"{path.stem}.{kind}.config.xml"
    config.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<Config>\n'
        f'  <Param name="InputFile" value="{path}"/>\n'
        f'  <CheckerBundle application="{bundle}">\n'
        f'    <Param name="resultFile" value="{result_file}"/>\n'
        "  </CheckerBundle>\n</Config>\n"
    )
    done = subprocess.run(
        [executable(program), "-c", str(config)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, f"{program} failed:\n{done.stderr[-2000:]}"
    result = Result()
    result.load_from_file(str(result_file))
    return [
        Checker(
            id=c.checker_id,
            status=c.status,
            summary=c.summary or "",
            issues=tuple(f"{i.level} {i.rule_uid}: {i.description}" for i in c.issues),
        )
        for b in result.get_checker_bundle_results()
        for c in b.checkers
    ]


def problems(checkers: list[Checker]) -> list[str]:
    """What keeps a file from passing: any issue, any checker that failed, and any checker
    skipped for another reason than the file's standard version (a precondition that failed
    skips the checks after it)."""
    found = []
    for c in checkers:
        found += [f"{c.id}: {issue}" for issue in c.issues]
        if c.status == StatusType.ERROR:
            found.append(f"{c.id}: internal error: {c.summary}")
        elif c.status == StatusType.SKIPPED and "Version" not in c.summary:
            found.append(f"{c.id}: skipped: {c.summary}")
    return found
