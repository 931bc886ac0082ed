"""A run's telemetry as the VUT fit sees it (solver/vut_fit.py): both participants' arc lengths
along their own routes, on the VUT's clock, with the conflict geometry of the pair."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from solver.closedloop import DEFAULT_VUT_CRUISE_MPS
from solver.game.types import ConflictGeometry
from solver.scenario import Scenario
from solver.vut_fit import RunTrace, VutFitError

Samples = Mapping[str, Mapping[str, Sequence[float]]]


def run_trace(
    scenario: Scenario,
    params: Mapping[str, float],
    samples: Samples,
    *,
    target_id: str | None = None,
) -> RunTrace:
    """The VUT and one target (the scenario's first by default) of a run, from its recorded
    states (keys t, x, y, speed_mps, accel_mps2 per participant; any clock shared by both).
    VutFitError when a participant has no usable telemetry."""
    vut = scenario.vut
    target = scenario.participant(target_id) if target_id else scenario.targets[0]
    for pid in (vut.id, target.id):
        if len(samples.get(pid, {}).get("t", ())) < 10:
            raise VutFitError(f"no telemetry of {pid} to learn from")
    vs = samples[vut.id]
    t = np.asarray(vs["t"], dtype=float)
    keep = np.r_[True, np.diff(t) > 0]
    t = t[keep]

    def column(pid: str, key: str) -> np.ndarray:
        s = samples[pid]
        own_t = np.asarray(s["t"], dtype=float)
        own = np.asarray(s[key], dtype=float)
        if pid == vut.id:
            return np.asarray(own[keep])
        return np.asarray(np.interp(t, own_t, own))

    def arc_length(pid: str) -> np.ndarray:
        s, _ = scenario.path(pid).to_frenet(column(pid, "x"), column(pid, "y"))
        # Projection noise must not make a vehicle reverse along its route.
        return np.maximum.accumulate(np.asarray(s, dtype=float))

    occ_vut, occ_target = scenario.occupancy(vut.id), scenario.occupancy(target.id)
    path = scenario.path(vut.id)
    return RunTrace(
        t_s=t - t[0],
        vut_s_m=arc_length(vut.id),
        vut_v_mps=column(vut.id, "speed_mps"),
        vut_a_mps2=column(vut.id, "accel_mps2"),
        target_s_m=arc_length(target.id),
        geometry=ConflictGeometry(
            follower_in_m=occ_vut.s_in_m,
            follower_out_m=occ_vut.s_out_m,
            leader_in_m=occ_target.s_in_m,
            leader_out_m=occ_target.s_out_m,
        ),
        set_speed_mps=float(params.get("vut_cruise_speed_mps", DEFAULT_VUT_CRUISE_MPS)),
        curvature_s_m=np.asarray(path.s, dtype=float),
        curvature=np.asarray(path.curvature, dtype=float),
    )
