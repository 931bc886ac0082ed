"""A synthetic campaign for the report tests: made up here, and labelled as made up.

ψ* are drawn from the default proposal over the shipped naturalistic data; each run follows the
nominal motion of solver/exposure/sampling.py along the catalogue's left-turn paths, with the
target's cruise speed perturbed so that the measured PET misses ψ*, and the measured PET is
computed by solver/pet.py.  One run's VUT stops short of the conflict area (an invalid run).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from solver import catalog
from solver.exposure.io import load_pet_csv
from solver.exposure.kde import NaturalisticDensity
from solver.exposure.proposal import NormalProposal
from solver.exposure.sampling import NominalMotion, draw_concrete
from solver.pet import Passage, passage, pet, predicted_passage

DATA = Path(__file__).resolve().parents[2] / "data" / "naturalistic" / "left_turn_pet.csv"
DT = 0.05


def _profile(kin: Any, t: np.ndarray, stop_at_m: float | None = None) -> tuple[np.ndarray, ...]:
    v = np.minimum(kin.start_speed_mps + kin.accel_mps2 * t, kin.cruise_speed_mps)
    s = np.r_[0.0, np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)]
    if stop_at_m is not None:
        s = np.minimum(s, stop_at_m)
        v = np.where(s >= stop_at_m, 0.0, v)
    return s, v


def synthetic_campaign(n: int = 8, seed: int = 3) -> dict[str, Any]:
    scenario = catalog.get("left-turn")
    obs = load_pet_csv(DATA)
    density = NaturalisticDensity.fit(obs.signed_pet_s)
    proposal = NormalProposal()
    draws = draw_concrete(density=density, proposal=proposal, mode="proposal", n=n, seed=seed)
    rng = np.random.default_rng(seed)
    motion = NominalMotion()
    vut, target = scenario.vut, scenario.targets[0]
    runs = []
    for k, d in enumerate(draws):
        cs = d.concrete(scenario)
        t = np.arange(0.0, 24.0, DT)
        stop = 10.0 if k == n - 1 else None  # the last VUT never reaches the area
        s_v, v_v = _profile(motion.vut(d.params["vut_cruise_speed_mps"]), t, stop)
        tkin = motion.target(d.params["target_speed_mps"] * rng.uniform(0.85, 1.15))
        s_t, v_t = _profile(tkin, t)
        s_v, s_t = s_v + cs.start_s[vut.id], s_t + cs.start_s[target.id]
        occ_v, occ_t = scenario.occupancy(vut.id, target.id), scenario.occupancy(target.id)
        pv, pt = passage(t, s_v, occ_v), passage(t, s_t, occ_t)
        measured = pet(pv, pt)
        predicted = []
        for i in range(0, t.size, 2):
            past_v, past_t = (
                passage(t[: i + 1], s_v[: i + 1], occ_v),
                passage(t[: i + 1], s_t[: i + 1], occ_t),
            )
            guess = pet(
                predicted_passage(
                    t_s=t[i], s_m=s_v[i], speed_mps=v_v[i], occupancy=occ_v, past=past_v
                ),
                predicted_passage(
                    t_s=t[i], s_m=s_t[i], speed_mps=v_t[i], occupancy=occ_t, past=past_t
                ),
            )
            if guess is not None:
                predicted.append((float(t[i]), guess.pet_s))

        def pose(pid: str, s: np.ndarray) -> list[list[float]]:
            path = scenario.path(pid)
            xy, yaw = path.point_at(s), path.yaw_at(s)
            return np.column_stack([xy, yaw]).tolist()

        runs.append(
            {
                "run_id": f"r{k:02d}",
                "psi_target_s": d.psi_target_s,
                "weight": d.weight,
                "signed_pet_s": None if measured is None else measured.signed_pet_s,
                "vut_entered_conflict": isinstance(pv, Passage) and pv.t_in_s is not None,
                "delta_reached": False,
                "t_s": t.tolist(),
                "vut": {
                    "speed_mps": v_v.tolist(),
                    "pose": pose(vut.id, s_v),
                    "length_m": vut.size.length_m,
                    "width_m": vut.size.width_m,
                },
                "targets": {
                    target.id: {
                        "speed_mps": v_t.tolist(),
                        "pose": pose(target.id, s_t),
                        "length_m": target.size.length_m,
                        "width_m": target.size.width_m,
                    }
                },
                "predicted_pet": {
                    "t_s": [p[0] for p in predicted],
                    "pet_s": [p[1] for p in predicted],
                },
                "sample": d.to_dict(),
            }
        )
    return {
        "campaign_id": "synthetic-demo",
        "method": "nominal-kinematics",
        "mode": "proposal",
        "scenario": "left-turn",
        "seed": seed,
        "synthetic_runs": True,
        "exposure": {
            "naturalistic": {
                "source": str(DATA.name),
                "provenance": obs.provenance,
                "signed_pet_s": obs.signed_pet_s.tolist(),
            },
            "proposal": proposal.describe(),
        },
        "risk": {"m_s": 6.0, "n_s": 6.0},
        "runs": runs,
    }


@pytest.fixture(scope="session")
def campaign() -> dict[str, Any]:
    return synthetic_campaign()
