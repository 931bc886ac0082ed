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
import logging
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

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

    def reset(self) -> None:
        """Forget everything about the previous run (called on every start)."""

    def step(self, obs: Observation) -> DriverCommand:
        """Decide this step's longitudinal command."""
        ...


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
    ) -> None:
        super().__init__(
            pid=pid,
            params=params,
            route=route,
            start_pose=start_pose,
            stop_decel_mps2=VUT_STOP_DECEL_MPS2,
        )
        self.map = map
        self.driver = driver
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
        self.driver.reset()

    def observe(self, now_s: float, dt_s: float, world: World) -> Observation:
        st = self.state
        s, l = self.route_position()
        return Observation(
            t_s=now_s - self._t_start_s,
            dt_s=dt_s,
            own=agent_view(self.pid, st, self.params),
            own_s_m=s,
            own_l_m=l,
            others={k: agent_view(k, p.state, p.params) for k, p in world.others(self.pid).items()},
            route=self.route,
            map=self.map,
            cruise_speed_mps=self.cruise_speed_mps,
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
    """A driver model from ``cautious | nominal | assertive | PATH.py:Class | module:Class``.

    The class is instantiated without arguments.  Raises DriverModelError saying what is wrong.
    """
    from sim.generic_driver import GenericDriver, profile

    if spec in PROFILES:
        return GenericDriver(profile(spec))
    if ":" not in spec:
        raise DriverModelError(
            f"VUT model {spec!r}: use one of {', '.join(PROFILES)}, PATH.py:Class or module:Class"
        )
    where, _, name = spec.rpartition(":")
    if where.endswith(".py"):
        path = Path(where)
        if not path.is_file():
            raise DriverModelError(f"VUT model file {path} does not exist")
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
