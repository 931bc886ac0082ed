"""Tracking controllers: PID on speed (longitudinal), Stanley (lateral); paper Sec. III-B.3.

Pure: no I/O, no clock; the caller passes ``dt_s``.  The same objects run in the simulated field
(``sim/``) and can run on a real chassis computer.

Frame and sign conventions follow ``solver.geometry``: x east, y north, yaw counter-clockwise
from +x (rad); steering angle positive to the left (rad); a path's lateral offset ``l`` is positive
to the left of its direction of travel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from solver.geometry import FloatArray, ReferencePath, wrap_angle


class TrackingError(ValueError):
    """Controller gains or a reference that cannot be used."""


def clip(value: float, lo: float, hi: float) -> float:
    """Scalar clip (``np.clip`` costs ~20 us per scalar call; these loops run at 100 Hz)."""
    return lo if value < lo else hi if value > hi else value


class PathProjector:
    """Fast repeated projection of a moving point onto one path.

    ``ReferencePath.to_frenet`` searches the whole path (O(n)); a vehicle moves a few
    centimetres per step, so after the first call only a window of ``window_m`` around the
    previous projection is searched.  When the result lands on the window's edge (the point
    jumped, or the path is ambiguous there) it falls back to the global search.
    """

    def __init__(self, path: ReferencePath, *, window_m: float = 8.0) -> None:
        self.path = path
        step = float(path.s[1] - path.s[0]) if len(path.s) > 1 else 1.0
        self._half = max(2, math.ceil(window_m / step))
        self._last: int | None = None

    def project(self, x_m: float, y_m: float) -> tuple[float, float]:
        """(s, l) of the nearest point on the path, as ``ReferencePath.to_frenet``."""
        path = self.path
        n_seg = len(path.xy) - 1
        if self._last is None:
            return self._global(x_m, y_m)
        lo = max(0, self._last - self._half)
        hi = min(n_seg, self._last + self._half)
        a = path.xy[lo:hi]
        ab = path.xy[lo + 1 : hi + 1] - a
        ab2 = np.einsum("ij,ij->i", ab, ab)
        ap = np.array([x_m, y_m]) - a
        u = np.einsum("ij,ij->i", ap, ab) / ab2
        u_c = np.clip(u, 0.0, 1.0)
        if lo == 0:
            u_c[0] = min(u[0], 1.0)
        if hi == n_seg:
            u_c[-1] = max(u[-1], 0.0)
        d = ap - u_c[:, None] * ab
        d2 = np.einsum("ij,ij->i", d, d)
        k = int(np.argmin(d2))
        if (k == 0 and lo > 0) or (k == len(d2) - 1 and hi < n_seg):
            return self._global(x_m, y_m)
        i = lo + k
        self._last = i
        s = float(path.s[i] + u_c[k] * math.sqrt(ab2[k]))
        cross = ab[k, 0] * ap[k, 1] - ab[k, 1] * ap[k, 0]
        return s, math.copysign(math.sqrt(float(d2[k])), cross) if cross != 0.0 else 0.0

    def _global(self, x_m: float, y_m: float) -> tuple[float, float]:
        s, l = self.path.to_frenet(x_m, y_m)
        s_f = float(s)
        self._last = int(np.clip(np.searchsorted(self.path.s, s_f) - 1, 0, len(self.path.xy) - 2))
        return s_f, float(l)


@dataclass(frozen=True)
class PidGains:
    """Gains and limits of a PID loop on speed; output is an acceleration command (m/s^2)."""

    kp: float = 1.2
    """Proportional gain (1/s: m/s^2 per m/s of speed error)."""
    ki: float = 0.3
    """Integral gain (1/s^2)."""
    kd: float = 0.0
    """Derivative gain (dimensionless: m/s^2 per m/s^2 of error rate)."""
    derivative_tau_s: float = 0.1
    """Time constant of the first-order filter on the derivative term (s)."""
    integral_limit_mps2: float = 1.0
    """Largest contribution of the integral term (m/s^2)."""
    output_min_mps2: float = -6.0
    output_max_mps2: float = 2.5

    def __post_init__(self) -> None:
        if min(self.kp, self.ki, self.kd, self.integral_limit_mps2) < 0.0:
            raise TrackingError("PID gains and the integral limit must not be negative")
        if self.derivative_tau_s <= 0.0:
            raise TrackingError("the derivative filter time constant must be positive")
        if self.output_min_mps2 >= self.output_max_mps2:
            raise TrackingError("PID output range is empty")


class PidController:
    """Speed PID with acceleration feed-forward and clamping anti-windup.

    ``u = a_ff + kp e + I + kd de/dt`` clipped to the output range.  The integral only grows
    while the output is not saturated in the direction the error pushes it (conditional
    integration), and is also bounded by ``integral_limit_mps2``: a chassis held at its
    acceleration limit for seconds must not overshoot when the limit lets go.
    """

    def __init__(self, gains: PidGains | None = None) -> None:
        self.gains = gains or PidGains()
        self._integral = 0.0
        self._prev_error: float | None = None
        self._derivative = 0.0

    def reset(self) -> None:
        self._integral = 0.0
        self._prev_error = None
        self._derivative = 0.0

    @property
    def integral_mps2(self) -> float:
        return self._integral

    def update(self, *, error: float, dt_s: float, feedforward: float = 0.0) -> float:
        """One control step: ``error`` = reference speed - measured speed (m/s); returns m/s^2."""
        if dt_s <= 0.0:
            raise TrackingError(f"PID step needs dt_s > 0, got {dt_s}")
        g = self.gains
        if self._prev_error is not None and g.kd > 0.0:
            raw = (error - self._prev_error) / dt_s
            alpha = dt_s / (g.derivative_tau_s + dt_s)
            self._derivative += alpha * (raw - self._derivative)
        self._prev_error = error
        unsaturated = feedforward + g.kp * error + self._integral + g.kd * self._derivative
        pushing_up = error > 0.0 and unsaturated >= g.output_max_mps2
        pushing_down = error < 0.0 and unsaturated <= g.output_min_mps2
        if not (pushing_up or pushing_down):
            self._integral = clip(
                self._integral + g.ki * error * dt_s, -g.integral_limit_mps2, g.integral_limit_mps2
            )
        u = feedforward + g.kp * error + self._integral + g.kd * self._derivative
        return clip(u, g.output_min_mps2, g.output_max_mps2)


@dataclass(frozen=True)
class StanleyGains:
    """Stanley steering law (Hoffmann et al., 2007), kinematic form.

    No curvature feed-forward: with the law acting at the front axle, the heading error on a
    circle already equals the steady-state steering angle (the front wheels' velocity is
    tangent to the path), so adding atan(L kappa) would double it and leave a standing offset.
    """

    wheelbase_m: float
    front_offset_m: float
    """Distance from the vehicle's reference point (the point whose pose is passed in) forward
    to the front axle (m); the law acts on the front axle.  Geometric centre with the axles
    symmetric about it: wheelbase / 2."""
    k: float = 1.5
    """Cross-track gain (1/s): steer atan(k e / (v + softening)) towards the path."""
    softening_mps: float = 1.0
    """Keeps the cross-track term finite at low speed (m/s)."""
    steer_max_rad: float = 0.6

    def __post_init__(self) -> None:
        if self.wheelbase_m <= 0.0 or self.k <= 0.0 or self.softening_mps <= 0.0:
            raise TrackingError("Stanley needs positive wheelbase, gain and softening")
        if not 0.0 < self.steer_max_rad < math.pi / 2:
            raise TrackingError("Stanley steering limit must be in (0, pi/2) rad")


@dataclass(frozen=True)
class StanleyOutput:
    steer_rad: float
    """Steering command, clipped to the limit (rad, positive left)."""
    cross_track_m: float
    """Signed lateral offset of the controlled axle from the path (m, positive left)."""
    heading_error_rad: float
    """Path yaw minus vehicle yaw at the front axle's projection (rad)."""
    s_m: float
    """Arc length of the front axle's projection on the path (m)."""


class StanleyController:
    """Lateral control on a ``ReferencePath`` (or a polyline, turned into one).

    ``delta = psi_e + atan(-k l / (softening + v))``, both at the front axle.
    Reversing (``reverse=True``) applies the same law to a virtual vehicle that drives forward
    along the reversed path with the real rear axle as its "front" axle, the steering sign
    flipped and a curvature feed-forward (the rear axle is not steered, so the heading error
    does not supply the curve's steering angle).  On a straight line the linearised error
    dynamics are then e'' + (v/L) e' + (k v / L) e = 0, stable for any v > 0: enough for the
    slow drive back to a start pose.
    """

    def __init__(self, gains: StanleyGains) -> None:
        self.gains = gains
        self._projector: PathProjector | None = None

    def _project(self, path: ReferencePath, x_m: float, y_m: float) -> tuple[float, float]:
        if self._projector is None or self._projector.path is not path:
            self._projector = PathProjector(path)
        return self._projector.project(x_m, y_m)

    def steer(
        self,
        path: ReferencePath,
        *,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        speed_mps: float,
        reverse: bool = False,
    ) -> StanleyOutput:
        """Steering command for a vehicle whose reference point is at (x_m, y_m).

        For ``reverse=True`` pass the path in the direction of travel (as driven backwards), and
        ``speed_mps`` as a magnitude.
        """
        g = self.gains
        heading = yaw_rad + (math.pi if reverse else 0.0)
        offset = (g.wheelbase_m - g.front_offset_m) if reverse else g.front_offset_m
        fx = x_m + offset * math.cos(heading)
        fy = y_m + offset * math.sin(heading)
        s_f, l_f = self._project(path, fx, fy)
        psi_e = float(wrap_angle(float(np.interp(s_f, path.s, path.yaw)) - heading))
        kappa = float(np.interp(s_f, path.s, path.curvature))
        # The path is that of the reference point; on a curve the controlled axle runs on a
        # parallel curve (steady-state kinematics, centre of rotation on the rear axle line):
        # the front axle outside by (2 L f - f^2) kappa / 2, the rear axle inside by
        # (L - f)^2 kappa / 2.  Without this the reference point would cut every curve
        # (13 cm on a 15 m radius with a 2.3 m wheelbase).
        f, wb = g.front_offset_m, g.wheelbase_m
        l_target = (wb - f) ** 2 * kappa / 2 if reverse else -(2 * wb * f - f * f) * kappa / 2
        delta = psi_e + math.atan2(-g.k * (l_f - l_target), g.softening_mps + abs(speed_mps))
        if reverse:
            # The controlled (rear) axle is not steered: its velocity is along the body, so on
            # a curve psi_e tends to 0 and the steering must come from the curvature.
            delta += math.atan(wb * kappa)
        delta = -delta if reverse else delta
        delta = clip(delta, -g.steer_max_rad, g.steer_max_rad)
        return StanleyOutput(steer_rad=delta, cross_track_m=l_f, heading_error_rad=psi_e, s_m=s_f)

    def steer_on_polyline(
        self,
        points_xy: FloatArray,
        *,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        speed_mps: float,
    ) -> StanleyOutput:
        """Convenience: track a polyline (n x 2, m); raises TrackingError if it has no length."""
        try:
            path = ReferencePath.from_points(np.asarray(points_xy, dtype=float))
        except ValueError as exc:
            raise TrackingError(f"cannot track this polyline: {exc}") from None
        return self.steer(path, x_m=x_m, y_m=y_m, yaw_rad=yaw_rad, speed_mps=speed_mps)
