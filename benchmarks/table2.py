"""The paper's Table II, reproduced in lockstep against each built-in VUT profile.

Per method and profile: a proposal-sampled campaign (for the severe-conflict rate under q and
the accuracy), and for the exposure comparison a naturalistic campaign of the same size.
Printed side by side with the paper's figures (measured on a track; ours in simulation).
"""

from __future__ import annotations

import time
from typing import Any

from engine.runner import CampaignSpec, run_campaign

PAPER = {
    "baseline": {
        "mean_min_pet_error_s": 2.1,
        "vut_max_jerk_mps3": 1.51,
        "velocity_hausdorff": 0.07,
    },
    "troublemaker": {
        "mean_min_pet_error_s": 0.73,
        "vut_max_jerk_mps3": 2.79,
        "velocity_hausdorff": 0.72,
    },
    "severe_conflict_rate": {"naturalistic": 0.2, "proposal": 0.9},
}
REPEAT_INVALID = 2
"""An invalid run's draw is run again up to twice (same ψ*), so that the table has its >= 30
valid runs per campaign without drawing anew."""
COLUMNS = (
    "valid_runs",
    "mean_min_pet_error_s",
    "vut_max_jerk_mps3",
    "velocity_hausdorff",
    "severe_conflict_rate",
    "collisions",
    "repeated_runs",
)


def _fmt(value: Any) -> str:
    if value is None:
        return "—"
    return f"{value:.2f}" if isinstance(value, float) else str(value)


def run_table2(*, runs: int, profiles: list[str], methods: list[str], seed: int) -> dict[str, Any]:
    rows: list[dict[str, Any]] = []
    for profile in profiles:
        for method in methods:
            for sampling in ("proposal", "naturalistic"):
                started = time.perf_counter()
                campaign = run_campaign(
                    CampaignSpec(
                        method=method,
                        sampling=sampling,  # type: ignore[arg-type]
                        runs=runs,
                        vut=profile,
                        seed=seed,
                        repeat_invalid=REPEAT_INVALID,
                    )
                )
                rows.append(
                    {
                        "vut": profile,
                        "method": method,
                        "sampling": sampling,
                        "wall_time_s": round(time.perf_counter() - started, 1),
                        **{k: (campaign.summary or {}).get(k) for k in COLUMNS},
                    }
                )
    lines = [
        "vut        method        sampling      "
        + "  ".join(f"{c:>22}" for c in COLUMNS)
        + "  wall s"
    ]
    for row in rows:
        lines.append(
            f"{row['vut']:<10} {row['method']:<13} {row['sampling']:<13} "
            + "  ".join(f"{_fmt(row[c]):>22}" for c in COLUMNS)
            + f"  {row['wall_time_s']:>6}"
        )
    lines.append(
        "paper (track): baseline error 2.1 s, jerk 1.51, Hausdorff 0.07; Troublemaker "
        "error 0.73 s, jerk 2.79, Hausdorff 0.72; severe rate 0.2 (naturalistic) vs "
        "0.9 (proposal)"
    )
    return {
        "benchmark": "table2",
        "runs_per_campaign": runs,
        "seed": seed,
        "paper": PAPER,
        "rows": rows,
        "table": "\n".join(lines),
    }
