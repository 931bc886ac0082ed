"""The field's site (``TM_SITE``, docs/site.md): read once per file version, and as the API
shows it.  A site file that cannot be used stops the process that needs it with the reason
(``SiteError``), rather than running a field in the wrong place."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
from shapely.geometry import Polygon

from backend.scenarios.schemas import SiteOut
from config.settings import Settings
from solver.site import Site, SiteError, read_site


def field_site(settings: Settings) -> Site | None:
    if settings.site is None:
        return None
    path = settings.site.resolve()
    try:
        version = path.stat().st_mtime_ns
    except OSError as exc:
        raise SiteError(f"{path}: {exc.strerror}") from None
    return _read(path, version)


@lru_cache(maxsize=4)
def _read(path: Path, version: int) -> Site:
    try:
        return read_site(path.read_text())
    except SiteError as exc:
        raise SiteError(f"{path}: {exc}") from None


def site_out(site: Site) -> SiteOut:
    def ring(area: Polygon) -> list[tuple[float, float]]:
        xy = np.asarray(area.exterior.coords)[:-1]
        return [(round(float(x), 3), round(float(y), 3)) for x, y in xy]

    return SiteOut(
        name=site.name,
        lat_deg=site.origin.lat_deg,
        lon_deg=site.origin.lon_deg,
        alt_m=site.origin.alt_m,
        x_axis_bearing_deg=site.x_axis_bearing_deg,
        utm_epsg=int(site.utm_crs().to_epsg() or 0),
        north_yaw_rad=site.north_yaw_rad(),
        drivable_area=None if site.drivable_area is None else ring(site.drivable_area),
        participant_areas={pid: ring(a) for pid, a in site.participant_areas.items()},
    )
