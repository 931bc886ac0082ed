"""Rerun recordings of runs: one ``.rrd`` file per run from its stored telemetry, and a live
stream of the running run.

Entity tree (map frame: x east, y north, z up, m; time line ``run_time`` = seconds since the
run's start, and ``unix_time``):

- ``world/map/road/<k>`` (surface meshes), ``world/map/lanes/{solid,dashed}``: the static map,
  logged once;
- ``world/paths/<id>``, ``world/conflict/<target>``: reference paths and conflict areas (static);
- ``world/vut``, ``world/targets/<id>``: a box of the vehicle's size (static) moved by a
  ``Transform3D`` per state;
- ``world/plans/<target>``: the planner's path for the target, per planner cycle;
- ``planner/predicted_pet_s/<target>``, ``planner/cycle_ms/<target>``, ``planner/strategy``;
- ``plots/speed_mps/<id>``, ``plots/accel_mps2/<id>``, ``links/latency_ms/<id>``.

The viewer layout is ``blueprint()``, saved into every file.

Privacy: the Rerun CLI and viewer send usage analytics unless their configuration says no.
``rerun_env()`` gives the environment for any Rerun *process* (the CLI, a viewer): its config and
data folders inside the project, with analytics disabled in a config written before first use.
The SDK used in-process here writes files and streams without touching that configuration.

Network: ``RecordingStream.serve_grpc`` (rerun-sdk 0.41) listens on 0.0.0.0 whatever URL it
returns, so nothing here calls it.  The live stream *connects out* (``LiveRecording``) to a
``RerunServer``: the CLI's gRPC server and web viewer, started with ``--bind 127.0.0.1``.
The web viewer itself (the page and its wasm, as the CLI serves them) calls out to Rerun's
analytics, GitHub and Google Fonts from the browser that opens it, whatever the server's
configuration says; ``backend/dashboards`` serves it to browsers under a Content-Security-Policy
that allows no other host than the command centre and this server.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import shutil
import socket
import subprocess
import time
import uuid
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol
from urllib.parse import quote

import numpy as np

from mqtt_bridge.protocol import PlannerMsg
from viewers.scene_geometry import dashes, flat, polygon_mesh

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

    from solver.scenario import Scenario

log = logging.getLogger(__name__)

APPLICATION_ID = "troublemaker"
VEHICLE_HEIGHT_M = 1.5
ROLE_COLOURS = {"vut": (230, 80, 60), "target": (60, 130, 230)}
ROAD_COLOUR = (90, 90, 95)
LANE_COLOUR = (235, 235, 235)
CONFLICT_COLOUR = (250, 190, 40)


class SeriesLike(Protocol):
    """One participant's samples (as in ``backend.runs.telemetry.Series``), equal lengths.
    Read-only members, so that a model's lists and dicts match them."""

    @property
    def t(self) -> Sequence[float]: ...
    @property
    def x(self) -> Sequence[float]: ...
    @property
    def y(self) -> Sequence[float]: ...
    @property
    def yaw_rad(self) -> Sequence[float]: ...
    @property
    def speed_mps(self) -> Sequence[float]: ...
    @property
    def accel_mps2(self) -> Sequence[float]: ...
    @property
    def t_recv(self) -> Sequence[float]: ...


class RunTelemetryLike(Protocol):
    """A run's telemetry (as ``backend.runs.telemetry.RunTelemetry``)."""

    @property
    def run_id(self) -> int: ...
    @property
    def t_start(self) -> float | None: ...
    @property
    def participants(self) -> Mapping[str, SeriesLike]: ...


# -- no phoning home ---------------------------------------------------------------------------
def rerun_env(home: Path, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for a Rerun process: XDG config/data/cache under ``home``, analytics off.

    Writes ``home/config/rerun/analytics.json`` (``analytics_enabled: false``) if it is not
    there, so the first run of the CLI or viewer already finds analytics disabled."""
    home = home.resolve()
    config, data, cache = home / "config", home / "data", home / "cache"
    settings = config / "rerun" / "analytics.json"
    if not settings.exists():
        settings.parent.mkdir(parents=True, exist_ok=True)
        settings.write_text(
            json.dumps(
                {
                    "analytics_enabled": False,
                    "analytics_id": uuid.uuid4().hex,
                    "metadata": {},
                    "config_file_path": str(settings),
                    "data_dir_path": str(data / "rerun" / "analytics"),
                }
            )
        )
    env = dict(os.environ if base is None else base)
    env.update(
        {
            "XDG_CONFIG_HOME": str(config),
            "XDG_DATA_HOME": str(data),
            "XDG_CACHE_HOME": str(cache),
        }
    )
    env.pop("FORCE_RERUN_ANALYTICS", None)
    return env


def rerun_cli() -> Path | None:
    """The ``rerun`` executable shipped in the rerun-sdk wheel (the binary itself, not the
    Python launcher in the venv's bin/, so that stopping it stops the server), if installed."""
    try:
        import rerun_cli as package
    except ImportError:
        found = shutil.which("rerun")
        return Path(found) if found else None
    binary = Path(package.__file__).with_name("rerun")
    return binary if binary.exists() else None


def verify_rrd(path: Path, home: Path) -> None:
    """``rerun rrd verify``: raises ``RuntimeError`` with the CLI's message if the file is bad."""
    cli = rerun_cli()
    if cli is None:
        raise RuntimeError("the rerun CLI is not installed (it ships with rerun-sdk)")
    done = subprocess.run(
        [str(cli), "rrd", "verify", str(path)],
        env=rerun_env(home),
        capture_output=True,
        text=True,
        timeout=120,
    )
    if done.returncode != 0:
        raise RuntimeError(f"rerun rrd verify {path}: {done.stderr.strip() or done.stdout}")


# -- layout and static scene -------------------------------------------------------------------
def blueprint() -> rrb.Blueprint:
    """The viewer layout: the field in 3D beside speed, planner and link plots."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="Field"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="plots/speed_mps", name="Speed (m/s)"),
                rrb.TimeSeriesView(origin="planner/predicted_pet_s", name="Predicted PET (s)"),
                rrb.TimeSeriesView(origin="links/latency_ms", name="Link latency (ms)"),
                rrb.TextLogView(origin="planner/strategy", name="Planner"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="run_time"),
        collapse_panels=True,
    )


def log_static_scene(rec: rr.RecordingStream, scenario: Scenario) -> None:
    """Map, reference paths, conflict areas and vehicle boxes, logged once as static data."""
    import rerun as rr

    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for k, polygon in enumerate(scenario.map.road_polygons()):
        vertices, faces = polygon_mesh(polygon, -0.02)
        rec.log(
            f"world/map/road/{k}",
            rr.Mesh3D(vertex_positions=vertices, triangle_indices=faces, albedo_factor=ROAD_COLOUR),
            static=True,
        )
    solid = [flat(pts, 0.01) for pts, style in scenario.map.lane_markings() if style == "solid"]
    dashed = [
        flat(d, 0.01)
        for pts, style in scenario.map.lane_markings()
        if style == "dashed"
        for d in dashes(pts)
    ]
    rec.log(
        "world/map/lanes/solid", rr.LineStrips3D(solid, colors=LANE_COLOUR, radii=0.08), static=True
    )
    if dashed:
        rec.log(
            "world/map/lanes/dashed",
            rr.LineStrips3D(dashed, colors=LANE_COLOUR, radii=0.06),
            static=True,
        )
    for spec in scenario.participants:
        colour = ROLE_COLOURS[spec.role]
        rec.log(
            f"world/paths/{spec.id}",
            rr.LineStrips3D([flat(scenario.path(spec.id).xy, 0.02)], colors=colour, radii=0.05),
            static=True,
        )
        rec.log(
            entity_of(spec.id, spec.role),
            rr.Boxes3D(
                half_sizes=[[spec.size.length_m / 2, spec.size.width_m / 2, VEHICLE_HEIGHT_M / 2]],
                centers=[[0.0, 0.0, VEHICLE_HEIGHT_M / 2]],
                colors=colour,
                labels=spec.id,
                fill_mode="solid",
            ),
            static=True,
        )
    for target in scenario.targets:
        polygon = np.asarray(scenario.conflict(target.id).polygon, dtype=float)
        rec.log(
            f"world/conflict/{target.id}",
            rr.LineStrips3D(
                [flat(np.vstack([polygon, polygon[:1]]), 0.03)], colors=CONFLICT_COLOUR, radii=0.1
            ),
            static=True,
        )


def entity_of(participant: str, role: str | None) -> str:
    return "world/vut" if role == "vut" else f"world/targets/{participant}"


def _roles(scenario: Scenario | None) -> dict[str, str]:
    return {} if scenario is None else {p.id: p.role for p in scenario.participants}


# -- the file of a run -------------------------------------------------------------------------
def write_run_recording(
    telemetry: RunTelemetryLike,
    scenario: Scenario,
    path: Path,
    *,
    planner: Iterable[Mapping[str, Any]] = (),
) -> Path:
    """Write the run's ``.rrd`` (static scene, every state, the planner's output) to ``path``.

    ``planner``: planner messages as stored in ``commands.payload`` (kind ``planner``), i.e.
    dicts with ``participant``, ``t``, ``plan_xy`` and optionally ``predicted_pet_s``,
    ``cycle_ms``, ``strategy``.  Returns ``path``, which appears complete or not at all.
    Samples of participants the scenario does not name are drawn as targets without a box."""
    import rerun as rr

    path.parent.mkdir(parents=True, exist_ok=True)
    # Written beside and renamed at the end, so a download never sees half a file.
    partial = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.partial")
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"run-{telemetry.run_id}")
    rec.save(partial, default_blueprint=blueprint())
    rec.send_recording_name(f"run {telemetry.run_id}: {scenario.name}")
    log_static_scene(rec, scenario)
    roles = _roles(scenario)
    t0 = telemetry.t_start
    if t0 is None:
        starts = [s.t[0] for s in telemetry.participants.values() if len(s.t)]
        t0 = min(starts) if starts else 0.0
    for pid, series in telemetry.participants.items():
        t = np.asarray(series.t, dtype=float)
        if t.size == 0:
            continue
        times = [
            rr.TimeColumn("run_time", duration=t - t0),
            rr.TimeColumn("unix_time", timestamp=t),
        ]
        yaw = np.asarray(series.yaw_rad, dtype=float)
        rec.send_columns(
            entity_of(pid, roles.get(pid)),
            indexes=times,
            columns=rr.Transform3D.columns(
                translation=np.column_stack([series.x, series.y, np.zeros(t.size)]),
                rotation_axis_angle=[rr.RotationAxisAngle(axis=(0, 0, 1), radians=a) for a in yaw],
            ),
        )
        for name, values in (("speed_mps", series.speed_mps), ("accel_mps2", series.accel_mps2)):
            rec.send_columns(
                f"plots/{name}/{pid}",
                indexes=times,
                columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
            )
        latency_ms = (np.asarray(series.t_recv, dtype=float) - t) * 1e3
        rec.send_columns(
            f"links/latency_ms/{pid}",
            indexes=times,
            columns=rr.Scalars.columns(scalars=latency_ms),
        )
    for message in planner:
        _log_planner(rec, message, t0)
    rec.flush()
    rec.disconnect()
    partial.replace(path)
    return path


def _log_planner(rec: rr.RecordingStream, message: Mapping[str, Any], t0: float) -> None:
    import rerun as rr

    target, t = message["participant"], float(message["t"])
    rec.set_time("run_time", duration=t - t0)
    rec.set_time("unix_time", timestamp=t)
    plan = np.asarray(message.get("plan_xy") or [], dtype=float).reshape(-1, 2)
    rec.log(
        f"world/plans/{target}",
        rr.LineStrips3D([flat(plan, 0.05)], colors=ROLE_COLOURS["target"], radii=0.15),
    )
    for name in ("predicted_pet_s", "cycle_ms"):
        value = message.get(name)
        if value is not None and math.isfinite(value):
            rec.log(f"planner/{name}/{target}", rr.Scalars(float(value)))
    if message.get("strategy"):
        rec.log("planner/strategy", rr.TextLog(f"{target}: {message['strategy']}", level="INFO"))


# -- the live stream ---------------------------------------------------------------------------
class RerunServer:
    """The Rerun gRPC server (and, with ``web_viewer_port``, the web viewer) as a child process
    bound to ``bind`` (loopback by default), analytics off (``rerun_env(home)``).

    A live recording streams to ``url``; a browser on this machine opens ``web_url``.  From
    anywhere else, put it behind the backend rather than binding it wider."""

    def __init__(
        self,
        home: Path,
        *,
        grpc_port: int,
        web_viewer_port: int | None = None,
        bind: str = "127.0.0.1",
        memory_limit: str = "1GiB",
    ) -> None:
        self.home, self.bind = home, bind
        self.grpc_port, self.web_viewer_port = grpc_port, web_viewer_port
        self.memory_limit = memory_limit
        self._proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"rerun+http://{self.bind}:{self.grpc_port}/proxy"

    @property
    def web_url(self) -> str | None:
        if self.web_viewer_port is None:
            return None
        return f"http://{self.bind}:{self.web_viewer_port}/?url={quote(self.url, safe='')}"

    def spawn(self) -> None:
        """Start the server process without waiting for it to listen (``listening`` says when).

        Call it from a thread that lives as long as the server should (the main thread, or the
        event loop's): the server is stopped when the thread that started it ends."""
        cli = rerun_cli()
        if cli is None:
            raise RuntimeError("the rerun CLI is not installed (it ships with rerun-sdk)")
        mode = ["--serve-grpc"] if self.web_viewer_port is None else ["--serve-web"]
        cmd = [str(cli), *mode, "--bind", self.bind, "--port", str(self.grpc_port)]
        if self.web_viewer_port is not None:
            cmd += ["--web-viewer-port", str(self.web_viewer_port)]
        cmd += ["--server-memory-limit", self.memory_limit]
        self._proc = subprocess.Popen(
            cmd,
            env=rerun_env(self.home),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            preexec_fn=_die_with_parent,
        )

    @property
    def ports(self) -> list[int]:
        return [self.grpc_port] + ([self.web_viewer_port] if self.web_viewer_port else [])

    def listening(self) -> bool:
        """Whether the process runs and listens on every port; ``RuntimeError`` if it died."""
        if self._proc is None or self._proc.poll() is not None:
            raise RuntimeError(f"the Rerun server on {self.bind}:{self.ports} is not running")
        return all(_listening(self.bind, p) for p in self.ports)

    def start(self, timeout_s: float = 20.0) -> RerunServer:
        """Start the server; raises ``RuntimeError`` if it does not listen within the time.
        The same thread rule as ``spawn``."""
        self.spawn()
        deadline = time.monotonic() + timeout_s
        while not self._listening_or_stop(deadline):
            time.sleep(0.1)
        return self

    async def restart(self, timeout_s: float = 20.0) -> None:
        """Stop the server and start it afresh on the same ports, emptying its buffer: a viewer
        that connects later is sent only what is streamed from now on.  Awaited on the event
        loop's thread (``spawn``'s rule); the loop is not blocked while the old process stops
        and the new one comes up."""
        import asyncio

        await asyncio.to_thread(self.stop)
        self.spawn()
        deadline = time.monotonic() + timeout_s
        while not self._listening_or_stop(deadline):
            await asyncio.sleep(0.1)

    def _listening_or_stop(self, deadline: float) -> bool:
        try:
            if self.listening():
                return True
        except RuntimeError:
            pass
        else:
            if time.monotonic() <= deadline:
                return False
        self.stop()
        raise RuntimeError(f"the Rerun server did not listen on {self.bind}:{self.ports}")

    def stop(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        self._proc = None


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the parent thread ends (Linux), so a crashed API
    leaves no server holding the ports."""
    import ctypes
    import signal

    PR_SET_PDEATHSIG = 1
    with contextlib.suppress(OSError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _listening(host: str, port: int) -> bool:
    with socket.socket() as sock:
        sock.settimeout(0.2)
        return sock.connect_ex((host, port)) == 0


class StateLike(Protocol):
    """A participant's state (``StateMsg``, or the fast path's ``StateWire``)."""

    participant: str
    t: float
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float


class LiveRecording:
    """A live Rerun stream of one run to ``connect_url`` (a ``RerunServer.url`` or a viewer the
    operator runs): ``log_state`` and ``log_planner`` as the cloud receives them.

    ``t0`` (unix s) is the zero of ``run_time``: the run's start, or the first sample's time.
    No socket listens here: ``RecordingStream.serve_grpc`` (rerun-sdk 0.41) would listen on
    0.0.0.0 whatever URL it returns, so serving is left to ``RerunServer``."""

    def __init__(
        self,
        scenario: Scenario | None,
        *,
        connect_url: str,
        run_id: int,
        t0: float | None = None,
    ) -> None:
        import rerun as rr

        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"run-{run_id}-live")
        self.rec.connect_grpc(connect_url, default_blueprint=blueprint())
        self.rec.send_recording_name(f"run {run_id} (live)")
        self.url, self.run_id, self.t0 = connect_url, run_id, t0
        self.roles = _roles(scenario)
        if scenario is not None:
            log_static_scene(self.rec, scenario)

    def _zero(self, t: float) -> float:
        if self.t0 is None:
            self.t0 = t
        return self.t0

    def log_state(self, state: StateLike, received: float) -> None:
        """One state; ``received`` (unix s) is when the cloud had it, for the latency plot."""
        import rerun as rr

        rec, pid, t = self.rec, state.participant, state.t
        rec.set_time("run_time", duration=t - self._zero(t))
        rec.set_time("unix_time", timestamp=t)
        rec.log(
            entity_of(pid, self.roles.get(pid)),
            rr.Transform3D(
                translation=(state.x_m, state.y_m, 0.0),
                rotation_axis_angle=rr.RotationAxisAngle(axis=(0, 0, 1), radians=state.yaw_rad),
            ),
        )
        rec.log(f"plots/speed_mps/{pid}", rr.Scalars(state.speed_mps))
        rec.log(f"links/latency_ms/{pid}", rr.Scalars((received - t) * 1e3))

    def log_planner(self, message: PlannerMsg) -> None:
        """One planner cycle; those of other runs are ignored."""
        if message.run_id == self.run_id:
            _log_planner(self.rec, message.model_dump(), self._zero(message.t))

    def close(self, timeout_s: float = 2.0) -> None:
        """Name the recording as a past run (``run <id>``, no longer "live"), send what is
        buffered (waiting at most ``timeout_s``) and disconnect."""
        try:
            self.rec.send_recording_name(f"run {self.run_id}")
            self.rec.flush(timeout_sec=timeout_s)
        except RuntimeError as exc:  # the server went away: the live view is best effort
            log.warning("live Rerun stream to %s: %s", self.url, exc)
        self.rec.disconnect()
