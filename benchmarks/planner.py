"""Planner benchmark: full closed-loop cycles of the left-turn game at the worker's rate.

For each of ``conditions`` varied initial conditions (distances to the conflict area and its
size, speeds, the VUT's cruise speed, the requested ψ*), the target is planned by
``StackelbergPlanner`` and passed through motion planning and the safe output
(``solver.motion``), exactly what ``solver.closedloop.RunLoop`` does each cycle; the VUT is
simulated as a *different* driver than the planner's model (a gap-acceptance driver, see
``_vut_accel``), both as double integrators along their paths.  Each condition runs
``cycles_per_condition`` cycles every ``cycle_s`` (0.1 s, as the real-time worker), so the game
(dt = 0.2 s) is replanned between its own grid points as it is in the field.

    python -m benchmarks.planner --json FILE [--conditions 1000] [--horizon 25]

A cycle's time is the wall time of the whole cycle (game for both strategies, motion planning,
safe output), measured with a performance counter; the machine's load is recorded with it.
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
    StackelbergPlanner,
)
from solver.motion import MotionPlanner, SafeOutput, TrajectoryLimits
from solver.shield import Area, Shield, ShieldConfig, VutState

CYCLES_PER_CONDITION = 20
CYCLE_S = 0.1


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
    config = GameConfig(horizon=horizon, dt_s=dt_s)
    planner = StackelbergPlanner(config)
    lim = config.leader
    limits = TrajectoryLimits(
        a_min_mps2=lim.a_min_mps2, a_max_mps2=lim.a_max_mps2, v_max_mps=lim.v_max_mps
    )
    output = SafeOutput(MotionPlanner(limits, output_dt_s=CYCLE_S))
    shield = Shield(limits, ShieldConfig(vut_speed_max_mps=10.0))
    shield_actions = {"pass": 0, "stop": 0, "commit": 0}
    load_before = os.getloadavg()
    cycle_ms: list[float] = []
    first_ms: list[float] = []
    game_ms: list[float] = []
    per_strategy: dict[str, dict[str, list[float]]] = {
        s: {"solve_ms": [], "evaluations": [], "stationarity": [], "complementarity": []}
        for s in ("rush", "yield")
    }
    failed_solves = failed_cycles = fallbacks = solves = inconsistent = 0
    started = time.perf_counter()
    for _ in range(conditions):
        d_l, d_f = rng.uniform(5.0, 60.0), rng.uniform(10.0, 80.0)
        geo = ConflictGeometry(
            follower_in_m=d_f,
            follower_out_m=d_f + rng.uniform(6.0, 9.0),
            leader_in_m=d_l,
            leader_out_m=d_l + rng.uniform(6.0, 9.0),
            leader_l_max_m=0.5,
        )
        psi_target = float(rng.choice([-1.0, 1.0]) * rng.uniform(1.0, 5.0))
        v_cruise = float(rng.uniform(6.0, 10.0))
        xl = np.array([0.0, rng.uniform(0.0, 4.0)])
        xf = np.array([0.0, rng.uniform(4.0, 10.0)])
        a_f = a_sent = 0.0
        planner.reset()
        output.reset()
        for k in range(cycles_per_condition):
            t = k * CYCLE_S
            tic = time.perf_counter()
            try:
                plan = planner.plan(
                    leader=FrenetState(xl[0], xl[1]),
                    follower=FrenetState(xf[0], xf[1]),
                    geometry=geo,
                    psi_target_s=psi_target,
                    t_s=t,
                    interaction_elapsed_s=t,
                    follower_v_ref_mps=v_cruise,
                    follower_accel_mps2=a_f,
                )
                stats, game = plan.stats, plan
            except GameSolveError as err:
                stats, game = err.stats, None
                failed_cycles += 1
            toc = time.perf_counter()
            sent = output.accept(game, geo, t, "game failed", s_now_m=xl[0], v_now_mps=xl[1])
            # The safety shield, as RunLoop applies it to every trajectory (solver.shield).
            vut_state = VutState(t_s=t, s_m=float(xf[0]), speed_mps=float(xf[1]),
                                 s_in_m=geo.follower_in_m, s_out_m=geo.follower_out_m,
                                 accel_mps2=a_f)  # fmt: skip
            guarded = shield.apply(
                sent.trajectory, Area(geo.leader_in_m, geo.leader_out_m), vut_state, t,
                a_now_mps2=a_sent,
            )  # fmt: skip
            if guarded.action != "pass":
                output.override(guarded.trajectory)
            shield_actions[guarded.action] += 1
            elapsed_ms = 1e3 * (time.perf_counter() - tic)
            (first_ms if k == 0 else cycle_ms).append(elapsed_ms)
            game_ms.append(1e3 * (toc - tic))
            fallbacks += int(sent.fallback)
            for st in stats:
                solves += 1
                failed_solves += 0 if st.success else 1
                inconsistent += 0 if st.consistent else 1
                rec = per_strategy[st.strategy]
                rec["solve_ms"].append(st.solve_ms)
                rec["evaluations"].append(st.iterations)
                rec["stationarity"].append(st.stationarity)
                rec["complementarity"].append(st.complementarity)
            # The target follows what was sent; the VUT drives on its own.
            traj = guarded.trajectory
            a_l = float(np.interp(t, traj.t, traj.a))
            a_sent = float(np.interp(t + CYCLE_S, traj.t, traj.a))
            a_f = _vut_accel(xf[0], xf[1], xl[0], xl[1], geo)
            dt = CYCLE_S
            xl = np.array([xl[0] + dt * xl[1] + 0.5 * dt**2 * a_l, max(xl[1] + dt * a_l, 0.0)])
            xf = np.array([xf[0] + dt * xf[1] + 0.5 * dt**2 * a_f, max(xf[1] + dt * a_f, 0.0)])
    wall_s = time.perf_counter() - started
    all_ms = first_ms + cycle_ms
    return {
        "scenario": "left turn, closed loop at 10 Hz, VUT = gap-acceptance driver (not the "
        "planner's model)",
        "horizon": horizon,
        "dt_s": dt_s,
        "cycle_s": CYCLE_S,
        "conditions": conditions,
        "cycles_per_condition": cycles_per_condition,
        "cycles": len(all_ms),
        "cycle_ms": _percentiles(all_ms),
        "cycle_ms_after_first": _percentiles(cycle_ms),
        "first_cycle_ms": _percentiles(first_ms),
        "game_ms": _percentiles(game_ms),
        "solves": solves,
        "failed_solves": failed_solves,
        "failed_cycles": failed_cycles,
        "fallbacks": fallbacks,
        "inconsistent_solutions": inconsistent,
        "per_strategy": {
            s: {
                "solve_ms": _percentiles(rec["solve_ms"]),
                "evaluations": _percentiles(rec["evaluations"]),
                "kkt_stationarity": _percentiles(rec["stationarity"]),
                "kkt_complementarity": _percentiles(rec["complementarity"]),
            }
            for s, rec in per_strategy.items()
        },
        "solver": "one-dimensional search over the target's crossing time; leader and follower "
        "QPs exact (closed form or DAQP); docs/method.md §4",
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "load_avg_1_5_15_before": [round(x, 2) for x in load_before],
            "load_avg_1_5_15_after": [round(x, 2) for x in os.getloadavg()],
            "wall_s": round(wall_s, 1),
        },
        "shield_actions": shield_actions,
        "note": "cycle_ms = game (both strategies) + motion planning + safe output + safety"
        " shield, wall time",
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
    keys = ("cycles", "cycle_ms", "failed_solves", "fallbacks", "machine")
    print(json.dumps({k: report[k] for k in keys}, indent=2))


if __name__ == "__main__":
    main()
