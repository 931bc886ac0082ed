"""Planner benchmark: warm-started closed-loop replanning of the left-turn scenario.

For each of ``conditions`` varied initial conditions (distances to the conflict area, speeds, the
requested ψ*), the target is planned by ``StackelbergPlanner`` and the VUT is simulated as a
*different* driver than the planner's model (a gap-acceptance driver, see ``_vut_accel``), both
as double integrators along their paths.  Each condition runs ``cycles_per_condition`` cycles of
dt; the first cycle of a condition is a cold start and is reported separately.

    python -m benchmarks.planner --json FILE [--conditions 1000] [--horizon 25]

Timing comes from CasADi's own solver statistics plus the measured wall time of the whole
``plan`` call (Python overhead included).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from typing import Any

import numpy as np

from solver.game import (
    ConflictGeometry,
    FrenetState,
    GameConfig,
    GameSolveError,
    SolverOptions,
    StackelbergPlanner,
)

CYCLES_PER_CONDITION = 10


def _vut_accel(s_f: float, v_f: float, s_l: float, v_l: float, geo: ConflictGeometry) -> float:
    """A gap-acceptance VUT: cruise at 8 m/s, stop before the area unless the gap is >= 3 s."""
    v_cruise, a_max, b_comf = 8.0, 2.0, 3.0
    d_f = geo.follower_in_m - 1.0 - s_f
    t_l_in = (geo.leader_in_m - s_l) / max(v_l, 0.1) if s_l < geo.leader_in_m else 0.0
    t_l_out = (geo.leader_out_m - s_l) / max(v_l, 0.1) if s_l < geo.leader_out_m else -1.0
    t_f_out = (geo.follower_out_m - s_f) / max(v_f, 0.1)
    must_wait = t_l_out > 0.0 and t_f_out + 3.0 > t_l_in and d_f > 0.0
    if must_wait:
        return float(np.clip(-(v_f**2) / (2.0 * max(d_f, 0.5)), -b_comf * 2, 0.0))
    return float(np.clip(0.8 * (v_cruise - v_f), -b_comf, a_max))


def _percentiles(values: list[float]) -> dict[str, float]:
    if not values:
        return {"median": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    a = np.asarray(values, dtype=float)
    return {
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "max": float(np.max(a)),
        "n": len(values),
    }


def run_planner_bench(
    *,
    conditions: int = 1000,
    horizon: int = 25,
    dt_s: float = 0.2,
    seed: int = 0,
    cycles_per_condition: int = CYCLES_PER_CONDITION,
) -> dict[str, Any]:
    """Run the benchmark and return its JSON-able report (see the module docstring)."""
    rng = np.random.default_rng(seed)
    config = GameConfig(horizon=horizon, dt_s=dt_s, solver=SolverOptions())
    planner = StackelbergPlanner(config)
    cycle_ms: list[float] = []
    cold_ms: list[float] = []
    per_strategy: dict[str, dict[str, list[float]]] = {
        s: {"solve_ms": [], "iterations": [], "stationarity": [], "complementarity": []}
        for s in ("rush", "yield")
    }
    failed_solves = 0
    failed_cycles = 0
    solves = 0
    for _ in range(conditions):
        d_l, d_f = rng.uniform(10.0, 60.0, size=2)
        geo = ConflictGeometry(
            follower_in_m=d_f,
            follower_out_m=d_f + rng.uniform(6.0, 9.0),
            leader_in_m=d_l,
            leader_out_m=d_l + rng.uniform(6.0, 9.0),
            leader_l_max_m=0.5,
        )
        psi_target = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.8, 3.0))
        xl = np.array([0.0, rng.uniform(2.0, 4.0)])
        xf = np.array([0.0, rng.uniform(6.0, 10.0)])
        planner.reset()
        for k in range(cycles_per_condition):
            t = k * dt_s
            start = time.perf_counter()
            try:
                plan = planner.plan(
                    leader=FrenetState(xl[0], xl[1]),
                    follower=FrenetState(xf[0], xf[1]),
                    geometry=geo,
                    psi_target_s=psi_target,
                    t_s=t,
                    interaction_elapsed_s=t,
                )
                stats = plan.stats
                a_l = float(plan.leader_controls[0, 0])
            except GameSolveError as err:
                stats = err.stats
                failed_cycles += 1
                a_l = 0.0
            elapsed_ms = 1e3 * (time.perf_counter() - start)
            (cold_ms if k == 0 else cycle_ms).append(elapsed_ms)
            for st in stats:
                solves += 1
                failed_solves += 0 if st.success else 1
                if k > 0:
                    rec = per_strategy[st.strategy]
                    rec["solve_ms"].append(st.solve_ms)
                    rec["iterations"].append(st.iterations)
                    rec["stationarity"].append(st.stationarity)
                    rec["complementarity"].append(st.complementarity)
            a_f = _vut_accel(xf[0], xf[1], xl[0], xl[1], geo)
            xl = np.array(
                [xl[0] + dt_s * xl[1] + 0.5 * dt_s**2 * a_l, max(xl[1] + dt_s * a_l, 0.0)]
            )
            xf = np.array(
                [xf[0] + dt_s * xf[1] + 0.5 * dt_s**2 * a_f, max(xf[1] + dt_s * a_f, 0.0)]
            )
    return {
        "scenario": "left turn, closed loop, VUT = gap-acceptance driver (not the planner's model)",
        "horizon": horizon,
        "dt_s": dt_s,
        "conditions": conditions,
        "cycles_per_condition": cycles_per_condition,
        "cycles": len(cycle_ms),
        "cycle_ms": _percentiles(cycle_ms),
        "cold_cycle_ms": _percentiles(cold_ms),
        "solves": solves,
        "failed_solves": failed_solves,
        "failed_cycles": failed_cycles,
        "per_strategy": {
            s: {
                "solve_ms": _percentiles(rec["solve_ms"]),
                "iterations": _percentiles(rec["iterations"]),
                "kkt_stationarity": _percentiles(rec["stationarity"]),
                "complementarity": _percentiles(rec["complementarity"]),
            }
            for s, rec in per_strategy.items()
        },
        "solver": {"warm": config.solver.warm_plugin, "cold": "ipopt"},
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "load_avg_1min": os.getloadavg()[0],
        },
        "note": "cycle_ms covers plan() only (both strategies); motion planning not included",
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", required=True, help="write the report to this file")
    parser.add_argument("--conditions", type=int, default=1000)
    parser.add_argument("--horizon", type=int, default=25)
    parser.add_argument("--dt", type=float, default=0.2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cycles-per-condition", type=int, default=CYCLES_PER_CONDITION)
    args = parser.parse_args(argv)
    report = run_planner_bench(
        conditions=args.conditions,
        horizon=args.horizon,
        dt_s=args.dt,
        seed=args.seed,
        cycles_per_condition=args.cycles_per_condition,
    )
    with open(args.json, "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=2)
    print(json.dumps({k: report[k] for k in ("cycles", "cycle_ms", "failed_solves")}, indent=2))


if __name__ == "__main__":
    main()
