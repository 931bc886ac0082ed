"""The frame the exported files are written in.

Without a site it is the map frame itself (x east, y north by convention, origin at the centre
of the intersection).  With a site (solver/site.py) it is the site's local east-north frame at
the map's origin: the map frame turned by φ = 90° − ``x_axis_bearing_deg`` about the origin, so
that +x points east and +y north.  That frame is, to well below a millimetre over a test site's
few kilometres, a transverse Mercator projection centred on the origin and scaled to the
origin's height, which is what the OpenDRIVE header's ``geoReference`` (a PROJ string) says.
A heading offset in the header's ``<offset>`` would say the same, but tools disagree on its
sign, so the rotation is applied to the coordinates instead.  For a site whose +x already
points east (bearing 90°) both frames are the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from solver.site import Site

FloatArray = NDArray[np.float64]
_WGS84_A_M = 6_378_137.0
_WGS84_E2 = 6.694379990141317e-3


def _height_scale(lat_deg: float, alt_m: float) -> float:
    """The projection's scale at the origin: the map frame is a plane at the origin's height,
    a projection maps the ellipsoid, and at 190 m up the two part by 3 mm per 100 m without it.
    1 + h/R, R the Gaussian mean radius of curvature at the origin's latitude."""
    w = 1.0 - _WGS84_E2 * math.sin(math.radians(lat_deg)) ** 2
    meridian = _WGS84_A_M * (1.0 - _WGS84_E2) / w**1.5
    prime_vertical = _WGS84_A_M / math.sqrt(w)
    return 1.0 + alt_m / math.sqrt(meridian * prime_vertical)


@dataclass(frozen=True)
class ExportFrame:
    """Map frame → export frame: a rotation by ``rotation_rad`` about the map's origin."""

    rotation_rad: float = 0.0
    geo_reference: str | None = None
    """The PROJ string of the export frame; None when the map is on no site."""

    @classmethod
    def of(cls, site: Site | None) -> ExportFrame:
        if site is None:
            return cls()
        o = site.origin
        proj = (
            f"+proj=tmerc +lat_0={o.lat_deg!r} +lon_0={o.lon_deg!r} "
            f"+k={_height_scale(o.lat_deg, o.alt_m)!r} +x_0=0 +y_0=0 "
            "+datum=WGS84 +units=m +no_defs"
        )
        return cls(math.radians(90.0 - site.x_axis_bearing_deg), proj)

    def xy(self, x_m: FloatArray | float, y_m: FloatArray | float) -> tuple[FloatArray, FloatArray]:
        """Map-frame positions (m) in the export frame (m)."""
        c, s = math.cos(self.rotation_rad), math.sin(self.rotation_rad)
        x, y = np.asarray(x_m, dtype=np.float64), np.asarray(y_m, dtype=np.float64)
        return c * x - s * y, s * x + c * y

    def yaw(self, yaw_rad: FloatArray | float) -> FloatArray:
        """Map-frame headings (rad) in the export frame (rad), not wrapped."""
        return np.asarray(yaw_rad, dtype=np.float64) + self.rotation_rad

    def to_map(
        self, x_m: FloatArray | float, y_m: FloatArray | float
    ) -> tuple[FloatArray, FloatArray]:
        """Export-frame positions (m) back in the map frame (m): for readers of the files."""
        return ExportFrame(-self.rotation_rad).xy(x_m, y_m)
