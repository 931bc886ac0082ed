"""Simulate permissive unprotected left turns in Eclipse SUMO and record the signed PET of each.

This makes ``data/naturalistic/left_turn_pet.csv``, the default naturalistic PET data set of the
exposure model (docs/exposure.md).  The data are *simulated* (SUMO microsimulation with
heterogeneous drivers), not observed on a road: the CSV says so in its header and the loader
carries it through to every report.

The scene mirrors the catalogue's left-turn map (solver/maps/left_turn.json): a cross of two
bidirectional 5-lane roads (3 inbound lanes with a dedicated left-turn lane, 2 outbound), lanes
3.5 m wide, arms 90 m long beyond the box, 50 km/h.  The north-south road has priority and the
junction is unsignalised, so a left turner from the south must find a gap in the opposing
through traffic from the north (SUMO's gap acceptance: ``jmTimegapMinor``, ``impatience``).
Those are the only two movements simulated: they are vehicle A and vehicle B of the paper.

PET is measured exactly as on the track (solver/conflict.py, solver/pet.py): over the conflict
*area* of the two vehicles' footprints, entry of the second minus exit of the first, signed
positive when the left turner (the VUT's role) passes first.  Each left turner is paired with
the opposing vehicle (either through lane) of smallest |PET|; it is recorded when that |PET| is at
most ``--window`` s, otherwise it met no one and is not an interaction.

Run from the repository root (needs ``eclipse-sumo``, ``libsumo``, ``sumolib`` from PyPI):

    .venv/bin/python scripts/naturalistic/make_left_turn_pet.py \
        --out data/naturalistic/left_turn_pet.csv

Everything random comes from ``--seed``: demand, driver parameters and SUMO's own ``--seed``
(one per replication), so the same arguments and SUMO version give the same file.
"""

from __future__ import annotations

import argparse
import csv
import math
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from solver.conflict import Occupancy, VehicleSize, conflict_area
from solver.geometry import ReferencePath
from solver.pet import passage, pet

LANE_WIDTH_M = 3.5
ARM_M = 90.0
BOX_HALF_M = 10.5  # max(3 inbound, 2 outbound) lanes x 3.5 m, as in the catalogue's map
SPEED_LIMIT_MPS = 13.89  # 50 km/h
# Footprints in the simulation: (length, width) m.  A small set, so the conflict areas can be
# computed once per pair of sizes.
SIZES: tuple[tuple[float, float], ...] = ((4.3, 1.75), (4.76, 1.85), (5.2, 1.95))
RECORD_RADIUS_M = 45.0  # only positions this close to the centre matter for the conflict area
TURNER_ROUTE = ("S2C", "C2W")
OPPOSING_ROUTE = ("N2C", "C2S")


@dataclass(frozen=True)
class Parameters:
    """Everything that shapes the data set (written into the CSV's header)."""

    seed: int = 20240501
    replications: int = 12
    duration_s: float = 3600.0
    """Simulated time per replication; demand stops at the end, the network then empties."""
    step_s: float = 0.1
    opposing_flow_veh_h: tuple[float, ...] = (300.0, 450.0, 600.0, 750.0, 900.0, 1050.0)
    """Opposing through demand (both lanes together) of the replications, used in turn."""
    turner_flow_veh_h: float = 250.0
    window_s: float = 12.0
    gap_minor_median_s: float = 1.2
    """Median of the left turners' ``jmTimegapMinor`` (log-normal across drivers)."""
    gap_minor_log_sd: float = 0.45
    impatience_max: float = 0.4
    """Left turners' ``impatience`` is uniform on [0, impatience_max]."""
    sigma: float = 0.5
    """Krauss driver imperfection of every driver."""
    speed_factor_sd: float = 0.1
    action_step_range_s: tuple[float, float] = (0.3, 1.0)
    """Every driver's ``actionStepLength`` (how often it decides: its reaction time), uniform on
    this range in steps of ``step_s``.  SUMO's default (one simulation step) reacts within 0.1 s."""
    driver_types: int = 40
    """Distinct parameter sets per vehicle kind drawn from the distributions above."""

    @property
    def description(self) -> dict[str, str]:
        return {k: str(v) for k, v in asdict(self).items()}


@dataclass
class Trace:
    """What was recorded of one vehicle near the junction."""

    route: tuple[str, str]
    size: int
    lane: int = -1
    """Through lane it enters the junction from (SUMO numbering, 0 = rightmost); -1 for turners."""
    t: list[float] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    angle: list[float] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)


def _sumo_binary(name: str) -> str:
    import sumolib

    return str(sumolib.checkBinary(name))


def build_network(workdir: Path) -> Path:
    """The catalogue's cross as a SUMO network (priority junction, north-south major)."""
    far = BOX_HALF_M + ARM_M
    (workdir / "n.nod.xml").write_text(
        "<nodes>\n"
        '  <node id="C" x="0" y="0" type="priority"/>\n'
        f'  <node id="N" x="0" y="{far}" type="dead_end"/>\n'
        f'  <node id="S" x="0" y="{-far}" type="dead_end"/>\n'
        f'  <node id="E" x="{far}" y="0" type="dead_end"/>\n'
        f'  <node id="W" x="{-far}" y="0" type="dead_end"/>\n'
        "</nodes>\n"
    )
    edges = []
    for arm, prio in (("N", 2), ("S", 2), ("E", 1), ("W", 1)):
        for eid, a, b, lanes in ((f"{arm}2C", arm, "C", 3), (f"C2{arm}", "C", arm, 2)):
            edges.append(
                f'  <edge id="{eid}" from="{a}" to="{b}" numLanes="{lanes}" '
                f'speed="{SPEED_LIMIT_MPS}" priority="{prio}" width="{LANE_WIDTH_M}"/>'
            )
    (workdir / "n.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    # Lane 2 (leftmost) turns left into the innermost outbound lane; lanes 0 and 1 go straight.
    left_of = {"S": "W", "N": "E", "E": "S", "W": "N"}
    ahead_of = {"S": "N", "N": "S", "E": "W", "W": "E"}
    conns = []
    for arm in "NSEW":
        conns.append(
            f'  <connection from="{arm}2C" to="C2{left_of[arm]}" fromLane="2" toLane="1"/>'
        )
        for lane in (0, 1):
            conns.append(
                f'  <connection from="{arm}2C" to="C2{ahead_of[arm]}" '
                f'fromLane="{lane}" toLane="{lane}"/>'
            )
    (workdir / "n.con.xml").write_text("<connections>\n" + "\n".join(conns) + "\n</connections>\n")
    net = workdir / "cross.net.xml"
    subprocess.run(
        [
            _sumo_binary("netconvert"),
            "-n", str(workdir / "n.nod.xml"),
            "-e", str(workdir / "n.edg.xml"),
            "-x", str(workdir / "n.con.xml"),
            "-o", str(net),
            "--no-turnarounds", "true",
            "--offset.disable-normalization", "true",
        ],
        check=True,
        capture_output=True,
    )  # fmt: skip
    return net


def movement_paths(net_file: Path) -> dict[tuple[str, int], ReferencePath]:
    """Centre lines of the recorded movements from the network's lane shapes.

    Keys: ("turner", 2) for the left turn from the south, ("opposing", 0|1) for the two through
    lanes from the north (SUMO lane index).
    """
    import sumolib

    net = sumolib.net.readNet(str(net_file), withInternal=True)
    paths: dict[tuple[str, int], ReferencePath] = {}

    def chain(from_edge: str, lane: int, to_edge: str) -> ReferencePath:
        start = net.getEdge(from_edge).getLane(lane)
        for conn in start.getOutgoing():
            if conn.getToLane().getEdge().getID() == to_edge:
                points = list(start.getShape())
                via = conn.getViaLaneID()
                while via:
                    internal = net.getLane(via)
                    points += list(internal.getShape())
                    nxt = internal.getOutgoing()
                    via = nxt[0].getViaLaneID() if nxt else ""
                points += list(conn.getToLane().getShape())
                return ReferencePath.from_points(np.array(points))
        raise RuntimeError(f"no connection {from_edge}_{lane} -> {to_edge}")

    paths[("turner", 2)] = chain("S2C", 2, "C2W")
    for lane in (0, 1):
        paths[("opposing", lane)] = chain("N2C", lane, "C2S")
    return paths


def write_routes(workdir: Path, params: Parameters, rng: np.random.Generator, flow: float) -> Path:
    """Explicit vehicles (Poisson arrivals drawn here, not by SUMO) and driver types."""
    types = []
    lo, hi = (round(v / params.step_s) for v in params.action_step_range_s)

    def action_step() -> str:
        return f"{int(rng.integers(lo, hi + 1)) * params.step_s:.1f}"

    for k in range(params.driver_types):
        gap = float(params.gap_minor_median_s * math.exp(params.gap_minor_log_sd * rng.normal()))
        impatience = float(rng.uniform(0.0, params.impatience_max))
        accel = float(rng.uniform(2.0, 3.0))
        turner_step, opposing_step = action_step(), action_step()
        for size_index, (length, width) in enumerate(SIZES):
            types.append(
                f'  <vType id="turner{k}_{size_index}" length="{length}" width="{width}" '
                f'accel="{accel:.2f}" decel="4.5" sigma="{params.sigma}" '
                f'actionStepLength="{turner_step}" '
                f'speedFactor="normc(1,{params.speed_factor_sd},0.8,1.2)" '
                f'jmTimegapMinor="{gap:.3f}" impatience="{impatience:.3f}"/>'
            )
            types.append(
                f'  <vType id="opposing{k}_{size_index}" length="{length}" width="{width}" '
                f'accel="2.6" decel="4.5" sigma="{params.sigma}" '
                f'actionStepLength="{opposing_step}" '
                f'speedFactor="normc(1,{params.speed_factor_sd},0.8,1.2)"/>'
            )
    vehicles: list[tuple[float, str]] = []
    for kind, rate_veh_h in (("turner", params.turner_flow_veh_h), ("opposing", flow)):
        t = 0.0
        n = 0
        while True:
            t += float(rng.exponential(3600.0 / rate_veh_h))
            if t >= params.duration_s:
                break
            size_index = int(rng.integers(len(SIZES)))
            if kind == "turner":
                vtype = f"turner{int(rng.integers(params.driver_types))}_{size_index}"
                route, lane = "turn", "2"
            else:
                vtype = f"opposing{int(rng.integers(params.driver_types))}_{size_index}"
                route, lane = "through", "best"
            vehicles.append(
                (
                    t,
                    f'  <vehicle id="{kind}{n}" type="{vtype}" route="{route}" depart="{t:.1f}" '
                    f'departLane="{lane}" departSpeed="desired"/>',
                )
            )
            n += 1
    vehicles.sort()
    routes = workdir / "demand.rou.xml"
    routes.write_text(
        "<routes>\n"
        + "\n".join(types)
        + f'\n  <route id="turn" edges="{" ".join(TURNER_ROUTE)}"/>\n'
        + f'  <route id="through" edges="{" ".join(OPPOSING_ROUTE)}"/>\n'
        + "\n".join(v for _, v in vehicles)
        + "\n</routes>\n"
    )
    return routes


@contextmanager
def sumo_session(args: list[str]) -> Iterator[object]:
    import libsumo

    libsumo.start([_sumo_binary("sumo"), *args])
    try:
        yield libsumo
    finally:
        libsumo.close()


def simulate(net: Path, routes: Path, params: Parameters, sumo_seed: int) -> tuple[dict, int]:
    """Run one replication; traces of every vehicle near the junction and the collision count."""
    traces: dict[str, Trace] = {}
    collisions: set[str] = set()
    args = [
        "-n", str(net), "-r", str(routes),
        "--step-length", str(params.step_s),
        "--seed", str(sumo_seed),
        "--collision.check-junctions", "true",
        "--collision.action", "warn",
        "--no-step-log", "true", "--no-warnings", "true",
        "--time-to-teleport", "-1",
    ]  # fmt: skip
    with sumo_session(args) as traci:
        vehicle, simulation = traci.vehicle, traci.simulation  # type: ignore[attr-defined]
        while simulation.getMinExpectedNumber() > 0:
            traci.simulationStep()  # type: ignore[attr-defined]
            t = simulation.getTime()
            collisions.update(simulation.getCollidingVehiclesIDList())
            for vid in vehicle.getIDList():
                x, y = vehicle.getPosition(vid)
                if x * x + y * y > RECORD_RADIUS_M**2:
                    continue
                trace = traces.get(vid)
                if trace is None:
                    vtype = vehicle.getTypeID(vid)
                    size = int(vtype.rsplit("_", 1)[1])
                    if vid.startswith("turner"):
                        trace = Trace(route=TURNER_ROUTE, size=size)
                    else:
                        trace = Trace(route=OPPOSING_ROUTE, size=size)
                    traces[vid] = trace
                if trace.route == OPPOSING_ROUTE and vehicle.getRoadID(vid) == OPPOSING_ROUTE[0]:
                    # The lane it enters the junction from (it may still change lanes on approach).
                    trace.lane = vehicle.getLaneIndex(vid)
                trace.t.append(t)
                trace.x.append(x)
                trace.y.append(y)
                trace.angle.append(vehicle.getAngle(vid))
                trace.speed.append(vehicle.getSpeed(vid))
    return traces, len(collisions)


def arc_length(trace: Trace, path: ReferencePath) -> np.ndarray:
    """Arc length of the vehicle's centre on its movement's path (SUMO reports the front)."""
    length = SIZES[trace.size][0]
    heading = np.radians(np.array(trace.angle))  # SUMO: degrees clockwise from north
    x = np.array(trace.x) - 0.5 * length * np.sin(heading)
    y = np.array(trace.y) - 0.5 * length * np.cos(heading)
    s, _ = path.to_frenet(x, y)
    return np.asarray(s)


def interactions(
    traces: dict[str, Trace],
    paths: dict[tuple[str, int], ReferencePath],
    areas: dict[tuple[int, int, int], tuple[Occupancy, Occupancy]],
    window_s: float,
) -> list[dict[str, float]]:
    """One row per left turner that met an opposing vehicle within the window."""
    opposing = []
    for trace in traces.values():
        if trace.route == OPPOSING_ROUTE and trace.lane in (0, 1):
            s = arc_length(trace, paths[("opposing", trace.lane)])
            opposing.append((trace, np.array(trace.t), s))
    rows = []
    for trace in traces.values():
        if trace.route != TURNER_ROUTE:
            continue
        t = np.array(trace.t)
        s = arc_length(trace, paths[("turner", 2)])
        speed = np.array(trace.speed)
        best: tuple[float, dict[str, float]] | None = None
        for other, t_o, s_o in opposing:
            if abs(t_o[0] - t[0]) > 120.0:
                continue
            occ_turner, occ_other = areas[(trace.size, other.size, other.lane)]
            mine, theirs = passage(t, s, occ_turner), passage(t_o, s_o, occ_other)
            result = pet(mine, theirs)
            if result is None or abs(result.signed_pet_s) > window_s:
                continue
            if best is None or abs(result.signed_pet_s) < best[0]:
                assert mine.t_in_s is not None and theirs.t_in_s is not None
                before = s < occ_turner.s_in_m
                waited = bool(np.any(speed[before] < 0.1)) if before.any() else False
                best = (
                    abs(result.signed_pet_s),
                    {
                        "signed_pet_s": round(result.signed_pet_s, 3),
                        "t_s": round(mine.t_in_s, 2),
                        "turner_speed_mps": round(float(np.interp(mine.t_in_s, t, speed)), 2),
                        "opposing_speed_mps": round(
                            float(np.interp(theirs.t_in_s, t_o, np.array(other.speed))), 2
                        ),
                        "turner_waited": int(waited),
                        # Catalogue numbering: lane 1 is the inner through lane, 2 the outer.
                        "opposing_lane": 2 - other.lane,
                        "turner_length_m": SIZES[trace.size][0],
                    },
                )
        if best is not None:
            rows.append(best[1])
    return rows


def conflict_areas(
    paths: dict[tuple[str, int], ReferencePath],
) -> dict[tuple[int, int, int], tuple[Occupancy, Occupancy]]:
    areas = {}
    for a, (la, wa) in enumerate(SIZES):
        for b, (lb, wb) in enumerate(SIZES):
            for lane in (0, 1):
                area = conflict_area(
                    paths[("turner", 2)],
                    VehicleSize(la, wa),
                    paths[("opposing", lane)],
                    VehicleSize(lb, wb),
                )
                areas[(a, b, lane)] = (area.a, area.b)
    return areas


def main(argv: list[str] | None = None) -> int:
    defaults = Parameters()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("data/naturalistic/left_turn_pet.csv"))
    parser.add_argument("--seed", type=int, default=defaults.seed)
    parser.add_argument("--replications", type=int, default=defaults.replications)
    parser.add_argument("--duration", type=float, default=defaults.duration_s)
    parser.add_argument("--window", type=float, default=defaults.window_s)
    ns = parser.parse_args(argv)
    params = Parameters(
        seed=ns.seed, replications=ns.replications, duration_s=ns.duration, window_s=ns.window
    )
    version = subprocess.run(
        [_sumo_binary("sumo"), "--version"], capture_output=True, text=True, check=True
    ).stdout.splitlines()[0]
    rng = np.random.default_rng(params.seed)
    rows: list[dict[str, float]] = []
    collisions = 0
    started = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        net = build_network(workdir)
        paths = movement_paths(net)
        areas = conflict_areas(paths)
        for rep in range(params.replications):
            flow = params.opposing_flow_veh_h[rep % len(params.opposing_flow_veh_h)]
            routes = write_routes(workdir, params, rng, flow)
            traces, n_coll = simulate(net, routes, params, int(rng.integers(1, 2**31 - 1)))
            collisions += n_coll
            found = interactions(traces, paths, areas, params.window_s)
            for row in found:
                row["replication"] = rep
                row["opposing_flow_veh_h"] = flow
            rows.extend(found)
            turners = sum(1 for tr in traces.values() if tr.route == TURNER_ROUTE)
            print(
                f"replication {rep}: opposing {flow:.0f} veh/h, {turners} left turners, "
                f"{len(found)} interactions, {n_coll} colliding vehicles "
                f"({time.monotonic() - started:.0f} s)",
                file=sys.stderr,
            )
    columns = [
        "interaction_id",
        "signed_pet_s",
        "replication",
        "t_s",
        "opposing_flow_veh_h",
        "turner_speed_mps",
        "opposing_speed_mps",
        "turner_waited",
        "opposing_lane",
        "turner_length_m",
    ]
    ns.out.parent.mkdir(parents=True, exist_ok=True)
    with ns.out.open("w", newline="") as fh:
        fh.write("# provenance: simulated\n")
        fh.write(
            "# origin: Eclipse SUMO microsimulation of permissive unprotected left turns "
            "(scripts/naturalistic/make_left_turn_pet.py); not observed data\n"
        )
        fh.write(
            f"# generator: {version}; python {platform.python_version()}, numpy {np.__version__}\n"
        )
        fh.write(
            "# sign: signed_pet_s > 0 when the left turner (VUT role) passes the conflict area "
            "first, < 0 when it yields\n"
        )
        for key, value in params.description.items():
            fh.write(f"# param {key}: {value}\n")
        fh.write(f"# sumo colliding vehicles: {collisions}\n")
        fh.write(
            "# rows: one per left turner whose nearest opposing vehicle (smallest |PET|, either "
            f"through lane) passed within {params.window_s:g} s; see data/naturalistic/README.md\n"
        )
        fh.write(f"# command: make_left_turn_pet.py {' '.join(argv or sys.argv[1:])}\n")
        writer = csv.DictWriter(fh, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        for i, row in enumerate(rows):
            writer.writerow({"interaction_id": i, **row})
    print(f"wrote {len(rows)} interactions to {ns.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
