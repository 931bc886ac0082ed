"""The simulated vehicle under test: a driver model on a passenger-car plant, seen through a VBOX.

The VUT is deliberately *not* the planner's follower QP (METHOD.md: the follower model is the
planner's prediction of the VUT, not the VUT).  Its longitudinal behaviour comes from a
``DriverModel`` (``sim.generic_driver`` by default, or a user's own, docs/vut-models.md).
Lateral: a Stanley controller keeps it on its route through the same bicycle plant and steering
actuator as every vehicle, so its measured path has the small, realistic errors of a real one.

VUT plant parameters (``VUT_PLANT``): size and wheelbase from the scenario (Table I: 4.76 x
1.85 m; 2.85 m wheelbase, a mid-size electric car).  Limits are those of a production car's
drive-by-wire interface, not of the driver: 3 m/s^2 traction, 6 m/s^2 service braking, 9 m/s^2
emergency braking on dry asphalt (mu ~ 0.9), 10 / 30 m/s^3 jerk (normal / brake pressure
build-up), 0.3 s powertrain lag, road-wheel angle 0.6 rad at 0.6 rad/s (about 500 deg/s at the
steering wheel with a 15:1 ratio), 0.15 s steering lag.  Comfort limits are the driver model's.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import logging
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from mqtt_bridge.protocol import ControlMsg
from sim.participant import Participant
from sim.vehicle import Actuation, VehicleParams, VehicleState
from sim.world import World
from solver.geometry import IntersectionMap, ReferencePath
from solver.scenario import Pose

log = logging.getLogger(__name__)

VUT_STOP_DECEL_MPS2 = 3.0


def vut_plant(*, length_m: float, width_m: float, wheelbase_m: float) -> VehicleParams:
    return VehicleParams(
        length_m=length_m,
        width_m=width_m,
        wheelbase_m=wheelbase_m,
        accel_max_mps2=3.0,
        decel_max_mps2=6.0,
        decel_emergency_mps2=9.0,
        jerk_max_mps3=10.0,
        jerk_emergency_mps3=30.0,
        steer_max_rad=0.6,
        steer_rate_max_radps=0.6,
        tau_accel_s=0.3,
        tau_steer_s=0.15,
        speed_max_mps=25.0,
    )


class DriverModelError(ValueError):
    """A driver model that cannot be found, loaded or used."""


@dataclass(frozen=True)
class AgentView:
    """What the VUT knows about one vehicle (its own or another): true state, geometric centre."""

    id: str
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    accel_mps2: float
    length_m: float
    width_m: float


@dataclass(frozen=True)
class ConflictInterval:
    """Where the VUT and one target share a conflict area, as intervals of arc length on each
    route (m): a vehicle is in the area while its centre's arc length lies in its interval
    (its footprint then touches the other's corridor, solver.conflict)."""

    own_s_in_m: float
    own_s_out_m: float
    """On the VUT's route (compare with ``Observation.own_s_m``)."""
    target_s_in_m: float
    target_s_out_m: float
    """On the target's route (compare with ``TargetView.s_m``)."""
    own_s_point_m: float
    target_s_point_m: float
    """Arc lengths of the conflict point, where the two centre lines cross."""


@dataclass(frozen=True)
class TargetRoute:
    """What the field knows of a target before the run: its route and the shared conflict area."""

    route: ReferencePath
    conflict: ConflictInterval


@dataclass(frozen=True)
class TargetView:
    """One object target this step: its route, its conflict area with the VUT, and where on
    its route it is (true values, like ``others``)."""

    id: str
    route: ReferencePath
    conflict: ConflictInterval
    s_m: float
    """The target's arc length along its own route (m)."""
    l_m: float
    """Its lateral offset from that route (m, positive left)."""


@dataclass(frozen=True)
class Observation:
    """Everything a driver model is given each step (docs/vut-models.md)."""

    t_s: float
    """Time since the start command (s)."""
    dt_s: float
    """Length of this step (s)."""
    own: AgentView
    own_s_m: float
    """Own arc length along the route (m)."""
    own_l_m: float
    """Own lateral offset from the route (m, positive left)."""
    others: Mapping[str, AgentView]
    route: ReferencePath
    map: IntersectionMap
    cruise_speed_mps: float
    """Set speed given with the start command (or the model's default)."""
    targets: Mapping[str, TargetView] = field(default_factory=dict)
    """The object targets among ``others`` (the rest are other vehicles), by id."""


@dataclass(frozen=True)
class DriverCommand:
    """A driver model's output for one step."""

    accel_mps2: float
    """Desired longitudinal acceleration (m/s^2); the plant clips it to its limits."""
    emergency: bool = False
    """Allow the plant's emergency deceleration and brake build-up (AEB)."""
    decision: str | None = None
    """Short human-readable state for the monitor, e.g. "yielding to t1"; goes into the status
    detail, so keep it free of numbers that change every step."""


@runtime_checkable
class DriverModel(Protocol):
    """The interface a VUT driver model implements (docs/vut-models.md)."""

    default_cruise_speed_mps: float

    def reset(self, *, seed: int = 0, run: int = 0) -> None:
        """Forget everything about the previous run (called on every start).  ``seed`` is for
        the run's random draws (the same run, the same seed), ``run`` the run's index.  A model
        may also define ``reset(self)``; it is then called without them."""

    def step(self, obs: Observation) -> DriverCommand:
        """Decide this step's longitudinal command."""
        ...


def run_seed(field_seed: int, run: int) -> int:
    """The seed a driver model gets for one run: the field's seed and the run index mixed, so
    that neighbouring seeds or runs do not give correlated streams."""
    return int(
        np.random.SeedSequence([field_seed & 0xFFFFFFFF, run & 0xFFFFFFFF]).generate_state(1)[0]
    )


def resetter(driver: DriverModel) -> Callable[[int, int], None]:
    """``reset(seed, run)`` for ``driver``: with both when its ``reset`` takes them (or
    ``**kwargs``), without them for a model written as ``reset(self)``."""
    try:
        params = inspect.signature(driver.reset).parameters.values()
    except (TypeError, ValueError):  # a builtin or C-implemented reset: call it plainly
        return lambda seed, run: driver.reset()
    names = {p.name for p in params}
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params) or {"seed", "run"} <= names:
        return lambda seed, run: driver.reset(seed=seed, run=run)
    return lambda seed, run: driver.reset()  # type: ignore[call-arg]


def agent_view(pid: str, state: VehicleState, params: VehicleParams) -> AgentView:
    return AgentView(
        id=pid,
        x_m=state.x_m,
        y_m=state.y_m,
        yaw_rad=state.yaw_rad,
        speed_mps=state.speed_mps,
        accel_mps2=state.accel_mps2,
        length_m=params.length_m,
        width_m=params.width_m,
    )


class SimulatedVut(Participant):
    """The VUT: its driver model decides, its plant moves, a VBOX reports it."""

    role = "vehicle under test"

    def __init__(
        self,
        *,
        pid: str,
        params: VehicleParams,
        route: ReferencePath,
        start_pose: Pose,
        map: IntersectionMap,
        driver: DriverModel,
        targets: Mapping[str, TargetRoute] | None = None,
        seed: int = 0,
    ) -> None:
        """``targets``: the scenario's object targets, with their routes and conflict areas;
        ``seed``: the field's seed, mixed with the run index into the driver's ``reset``."""
        super().__init__(
            pid=pid,
            params=params,
            route=route,
            start_pose=start_pose,
            stop_decel_mps2=VUT_STOP_DECEL_MPS2,
        )
        self.map = map
        self.driver = driver
        self.targets = dict(targets or {})
        self.seed = seed
        self._reset_driver = resetter(driver)
        self._starts = 0
        self.cruise_speed_mps = driver.default_cruise_speed_mps
        self._t_start_s = 0.0
        self.decision: str | None = None

    def _on_start(self, msg: ControlMsg, now_s: float) -> None:
        self.cruise_speed_mps = (
            msg.cruise_speed_mps
            if msg.cruise_speed_mps is not None
            else self.driver.default_cruise_speed_mps
        )
        self._t_start_s = now_s
        self.decision = None
        self._starts += 1
        # The run's id when the cloud gives one (the real-time field), else the count of starts.
        run = msg.run_id if msg.run_id is not None else self._starts
        self._reset_driver(run_seed(self.seed, run), run)

    def observe(self, now_s: float, dt_s: float, world: World) -> Observation:
        st = self.state
        s, l = self.route_position()
        others = world.others(self.pid)
        targets = {}
        for tid, known in self.targets.items():
            p = others.get(tid)
            if p is not None:  # a mixed field simulates only some participants
                ts, tl = p.route_position()
                targets[tid] = TargetView(tid, known.route, known.conflict, ts, tl)
        return Observation(
            t_s=now_s - self._t_start_s,
            dt_s=dt_s,
            own=agent_view(self.pid, st, self.params),
            own_s_m=s,
            own_l_m=l,
            others={k: agent_view(k, p.state, p.params) for k, p in others.items()},
            route=self.route,
            map=self.map,
            cruise_speed_mps=self.cruise_speed_mps,
            targets=targets,
        )

    def _drive(self, now_s: float, dt_s: float, world: World) -> Actuation:
        try:
            cmd = self.driver.step(self.observe(now_s, dt_s, world))
            if not isinstance(cmd, DriverCommand) or not math.isfinite(cmd.accel_mps2):
                raise DriverModelError(f"step() must return a finite DriverCommand, got {cmd!r}")
        except Exception as exc:  # a user's model must not take the field down with it
            log.exception("VUT driver model failed")
            self.mode = "stopping"
            self.detail = f"{self.pid}: driver model failed ({exc!r}); controlled stop"
            return self._actuation(now_s, dt_s, world)
        self.decision = cmd.decision
        self.detail = cmd.decision
        return Actuation(cmd.accel_mps2, self._track(self.route), emergency=cmd.emergency)


PROFILES = ("cautious", "nominal", "assertive")


def load_driver(spec: str) -> DriverModel:
    """A driver model from ``cautious | nominal | assertive | ZOO-NAME | PATH.py:Class |
    module:Class`` (the zoo's names: ``sim.vuts.ZOO``).

    The class is instantiated without arguments.  A file's folder is put on ``sys.path`` (at
    its end, so it cannot shadow the project's modules), so that the file can import the
    modules next to it.  Raises DriverModelError saying what is wrong.
    """
    from sim.generic_driver import GenericDriver, profile
    from sim.vuts import ZOO

    if spec in PROFILES:
        return GenericDriver(profile(spec))
    if spec in ZOO:
        spec = ZOO[spec]
    if ":" not in spec:
        raise DriverModelError(
            f"VUT model {spec!r}: use one of {', '.join(PROFILES)}, a zoo model"
            f" ({', '.join(ZOO)}), PATH.py:Class or module:Class"
        )
    where, _, name = spec.rpartition(":")
    if where.endswith(".py"):
        path = Path(where)
        if not path.is_file():
            raise DriverModelError(f"VUT model file {path} does not exist")
        folder = str(path.resolve().parent)
        if folder not in sys.path:
            sys.path.append(folder)
        module_name = f"tm_user_vut_{abs(hash(path.resolve()))}"
        loader_spec = importlib.util.spec_from_file_location(module_name, path)
        if loader_spec is None or loader_spec.loader is None:
            raise DriverModelError(f"cannot load {path} as a Python module")
        module = importlib.util.module_from_spec(loader_spec)
        sys.modules[module_name] = module
        try:
            loader_spec.loader.exec_module(module)
        except Exception as exc:
            raise DriverModelError(f"{path} failed to import: {exc!r}") from exc
    else:
        try:
            module = importlib.import_module(where)
        except ImportError as exc:
            raise DriverModelError(f"cannot import module {where!r}: {exc}") from exc
    cls = getattr(module, name, None)
    if cls is None:
        raise DriverModelError(f"{where} has no {name!r}")
    try:
        model = cls()
    except Exception as exc:
        raise DriverModelError(f"{name}() failed: {exc!r}") from exc
    if not isinstance(model, DriverModel):
        raise DriverModelError(
            f"{name} is not a driver model: it needs default_cruise_speed_mps, reset() and"
            " step(obs) -> DriverCommand"
        )
    return model
