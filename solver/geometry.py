"""Road geometry: the intersection map, reference paths and the Frenet frame.

Frame: x east, y north, metres, origin at the centre of the intersection; yaw counter-clockwise
from +x, radians.  A reference path is a densely sampled, G2-continuous centre line; its Frenet
coordinates are ``s`` (arc length along the path, m) and ``l`` (signed lateral offset, m, positive
to the left of the direction of travel), as in the paper (Sec. III-B).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

ArmName = Literal["north", "east", "south", "west"]
FloatArray = NDArray[np.float64]

# Direction of travel of an arm's *inbound* traffic (towards the centre).
_INBOUND_HEADING: dict[str, tuple[float, float]] = {
    "south": (0.0, 1.0),
    "north": (0.0, -1.0),
    "west": (1.0, 0.0),
    "east": (-1.0, 0.0),
}
_SAMPLE_STEP_M = 0.25


class GeometryError(ValueError):
    """A map or route that cannot be built as described."""


@dataclass(frozen=True)
class Arm:
    name: ArmName
    inbound: tuple[str, ...]
    """Inbound lane kinds, innermost (next to the centre line) first, e.g. ("left", "through")."""
    outbound: int

    @property
    def heading(self) -> FloatArray:
        return np.array(_INBOUND_HEADING[self.name])

    @property
    def right(self) -> FloatArray:
        d = self.heading
        return np.array([d[1], -d[0]])


@dataclass(frozen=True)
class IntersectionMap:
    """A four-arm intersection of straight roads with right-hand traffic."""

    lane_width_m: float
    arm_length_m: float
    arms: dict[str, Arm]

    def __post_init__(self) -> None:
        if not 2.0 <= self.lane_width_m <= 6.0:
            raise GeometryError(f"lane width {self.lane_width_m} m is outside 2-6 m")
        if set(self.arms) != set(_INBOUND_HEADING):
            raise GeometryError("the map needs exactly the arms north, east, south and west")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> IntersectionMap:
        arms = {
            name: Arm(name=name, inbound=tuple(spec["inbound"]), outbound=int(spec["outbound"]))
            for name, spec in data["arms"].items()
        }
        return cls(
            lane_width_m=float(data["lane_width_m"]),
            arm_length_m=float(data["arm_length_m"]),
            arms=arms,
        )

    def half_extent(self, axis_arms: tuple[str, str]) -> float:
        """Half-width of the road formed by two opposite arms, from the centre line outwards."""
        w = self.lane_width_m
        return max(max(len(self.arms[a].inbound), self.arms[a].outbound) for a in axis_arms) * w

    @property
    def box_half_x(self) -> float:
        """Half-size of the intersection box in x (set by the north-south road)."""
        return self.half_extent(("north", "south"))

    @property
    def box_half_y(self) -> float:
        return self.half_extent(("east", "west"))

    def _box_edge(self, arm: Arm) -> float:
        return self.box_half_y if arm.name in ("south", "north") else self.box_half_x

    def lane_centre(self, arm_name: str, lane: int, direction: Literal["in", "out"]) -> FloatArray:
        """Centre line of one lane of an arm, from the far end to the box edge (2x2, m).

        Inbound lanes are listed innermost first; outbound lanes likewise.  Outbound lanes are
        returned in their direction of travel (from the box edge outwards).
        """
        arm = self.arms[arm_name]
        count = len(arm.inbound) if direction == "in" else arm.outbound
        if not 0 <= lane < count:
            raise GeometryError(f"arm {arm_name} has no {direction}bound lane {lane}")
        offset = (lane + 0.5) * self.lane_width_m * (1.0 if direction == "in" else -1.0)
        d, r = arm.heading, arm.right
        edge = self._box_edge(arm)
        near = -d * edge + r * offset
        far = -d * (edge + self.arm_length_m) + r * offset
        return np.array([far, near]) if direction == "in" else np.array([near, far])

    def route(self, *, from_arm: str, from_lane: int, to_arm: str, to_lane: int) -> ReferencePath:
        """The centre line from an inbound lane through the box into an outbound lane."""
        entry = self.lane_centre(from_arm, from_lane, "in")
        exit_ = self.lane_centre(to_arm, to_lane, "out")
        d0 = self.arms[from_arm].heading
        d1 = -self.arms[to_arm].heading
        p0, p1 = entry[1], exit_[0]
        if abs(float(np.dot(d0, d1))) > 0.999 and float(np.dot(d0, d1)) > 0:
            gap = p1 - p0
            lateral = float(d0[0] * gap[1] - d0[1] * gap[0])
            if abs(lateral) > 1e-6:
                raise GeometryError(
                    f"straight route {from_arm}/{from_lane} -> {to_arm}/{to_lane} would need a "
                    f"lane change of {lateral:.2f} m inside the box"
                )
            turn = np.array([p0, p1])
        else:
            turn = _quintic_connector(p0, d0, p1, d1)
        points = np.vstack([entry[:1], turn, exit_[1:]])
        return ReferencePath.from_points(points)

    def road_polygons(self) -> list[FloatArray]:
        """Drivable surface: one rectangle per arm and the box, each (4x2, m)."""
        polys = []
        for arm in self.arms.values():
            d, r = arm.heading, arm.right
            edge = self._box_edge(arm)
            right = len(arm.inbound) * self.lane_width_m
            left = arm.outbound * self.lane_width_m
            near, far = -d * edge, -d * (edge + self.arm_length_m)
            polys.append(
                np.array([near + r * right, far + r * right, far - r * left, near - r * left])
            )
        bx, by = self.box_half_x, self.box_half_y
        polys.append(np.array([[-bx, -by], [bx, -by], [bx, by], [-bx, by]]))
        return polys

    def lane_markings(self) -> list[tuple[FloatArray, Literal["solid", "dashed"]]]:
        """Lane lines of every arm and the stop lines: (points n x 2, style)."""
        marks: list[tuple[FloatArray, Literal["solid", "dashed"]]] = []
        w = self.lane_width_m
        for arm in self.arms.values():
            d, r = arm.heading, arm.right
            edge = self._box_edge(arm)
            near, far = -d * edge, -d * (edge + self.arm_length_m)
            marks.append((np.array([far, near]), "solid"))  # between the directions
            for k in range(1, len(arm.inbound)):
                marks.append((np.array([far + r * k * w, near + r * k * w]), "dashed"))
            for k in range(1, arm.outbound):
                marks.append((np.array([far - r * k * w, near - r * k * w]), "dashed"))
            marks.append((np.array([near, near + r * len(arm.inbound) * w]), "solid"))  # stop line
        return marks


def _quintic_connector(
    p0: FloatArray, d0: FloatArray, p1: FloatArray, d1: FloatArray
) -> FloatArray:
    """A quintic Bezier from p0 (heading d0) to p1 (heading d1) with zero end curvature.

    Doubled control points along each end tangent make the second derivative tangent at both
    ends, so the straight approach, the turn and the straight exit join with continuous curvature
    (G2): a Stanley controller sees no curvature step.
    """
    a = 0.22 * float(np.linalg.norm(p1 - p0))
    ctrl = np.array([p0, p0 + a * d0, p0 + 2 * a * d0, p1 - 2 * a * d1, p1 - a * d1, p1])
    u = np.linspace(0.0, 1.0, 200)[:, None]
    coeff = [1, 5, 10, 10, 5, 1]
    curve = sum(coeff[i] * (1 - u) ** (5 - i) * u**i * ctrl[i] for i in range(6))
    return np.asarray(curve)


@dataclass(frozen=True)
class ReferencePath:
    """A centre line sampled every ~0.25 m with arc length, heading and curvature."""

    xy: FloatArray
    """Sample points (n x 2, m)."""
    s: FloatArray = field(repr=False)
    """Arc length at each sample (n, m), starting at 0."""
    yaw: FloatArray = field(repr=False)
    """Heading at each sample (n, rad)."""
    curvature: FloatArray = field(repr=False)
    """Signed curvature at each sample (n, 1/m), positive turning left."""

    @classmethod
    def from_points(cls, points: FloatArray) -> ReferencePath:
        pts = np.asarray(points, dtype=float)
        keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]
        pts = pts[keep]
        if len(pts) < 2:
            raise GeometryError("a path needs at least two distinct points")
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        s_raw = np.r_[0.0, np.cumsum(seg)]
        n = max(2, int(np.ceil(s_raw[-1] / _SAMPLE_STEP_M)) + 1)
        s = np.linspace(0.0, s_raw[-1], n)
        xy = np.column_stack([np.interp(s, s_raw, pts[:, 0]), np.interp(s, s_raw, pts[:, 1])])
        dx, dy = np.gradient(xy[:, 0], s), np.gradient(xy[:, 1], s)
        yaw = np.unwrap(np.arctan2(dy, dx))
        curvature = np.gradient(yaw, s)
        return cls(xy=xy, s=s, yaw=yaw, curvature=curvature)

    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    def point_at(self, s: float | FloatArray) -> FloatArray:
        s_arr = np.clip(np.asarray(s, dtype=float), 0.0, self.length_m)
        return np.stack(
            [np.interp(s_arr, self.s, self.xy[:, 0]), np.interp(s_arr, self.s, self.xy[:, 1])],
            axis=-1,
        )

    def yaw_at(self, s: float | FloatArray) -> FloatArray:
        return np.asarray(np.interp(np.clip(s, 0.0, self.length_m), self.s, self.yaw))

    def curvature_at(self, s: float | FloatArray) -> FloatArray:
        return np.asarray(np.interp(np.clip(s, 0.0, self.length_m), self.s, self.curvature))

    def to_cartesian(self, s: float | FloatArray, l: float | FloatArray) -> FloatArray:
        """Frenet (s, l) to (x, y); beyond the ends the path is extended along its end tangents."""
        s_arr = np.asarray(s, dtype=float)
        base = self.point_at(s_arr)
        yaw = self.yaw_at(s_arr)
        over = np.maximum(s_arr - self.length_m, 0.0) + np.minimum(s_arr, 0.0)
        tangent = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)
        normal = np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1)
        lateral = normal * np.asarray(l, dtype=float)[..., None]
        return np.asarray(base + tangent * over[..., None] + lateral)

    def to_frenet(
        self, x: float | FloatArray, y: float | FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Project points onto the path: (s, l) of the nearest point on the polyline.

        Points before the start or beyond the end project onto the extended end tangents, so s
        may be negative or exceed ``length_m``.
        """
        p = np.stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)], axis=-1)
        flat = p.reshape(-1, 2)
        a, b = self.xy[:-1], self.xy[1:]
        ab = b - a
        ab2 = np.einsum("ij,ij->i", ab, ab)
        ap = flat[:, None, :] - a[None, :, :]
        u = np.einsum("kij,ij->ki", ap, ab) / ab2
        last = len(ab) - 1
        u_clipped = np.clip(u, 0.0, 1.0)
        u_clipped[:, 0] = np.minimum(u[:, 0], 1.0)  # extend before the start
        u_clipped[:, last] = np.maximum(u[:, last], 0.0)  # and beyond the end
        proj = a[None] + u_clipped[..., None] * ab[None]
        d2 = np.sum((flat[:, None, :] - proj) ** 2, axis=-1)
        i = np.argmin(d2, axis=1)
        k = np.arange(len(flat))
        seg_len = np.sqrt(ab2[i])
        s = self.s[i] + u_clipped[k, i] * seg_len
        cross = ab[i, 0] * ap[k, i, 1] - ab[i, 1] * ap[k, i, 0]
        l = np.sign(cross) * np.sqrt(d2[k, i])
        return s.reshape(p.shape[:-1]), l.reshape(p.shape[:-1])


def wrap_angle(angle: float | FloatArray) -> FloatArray:
    """Angle(s) wrapped into [-pi, pi)."""
    return np.asarray((np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi)
