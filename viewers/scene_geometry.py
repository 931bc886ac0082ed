"""Map geometry in the shapes the 3D views draw (map frame, m): flat polylines, dashes, and
triangulated polygons.  Shared by the Rerun recordings and the viser scene."""

from __future__ import annotations

import numpy as np
import shapely


def flat(points: np.ndarray, z: float = 0.0) -> np.ndarray:
    """Points (n x 2) lifted to height ``z`` (n x 3)."""
    points = np.asarray(points, dtype=float)
    return np.column_stack([points, np.full(len(points), z)])


def dashes(line: np.ndarray, dash_m: float = 3.0, gap_m: float = 6.0) -> list[np.ndarray]:
    """A dashed lane line: the straight line from ``line[0]`` to ``line[-1]`` cut into dashes
    (each 2 x 2), ``dash_m`` long with ``gap_m`` between them."""
    start, end = np.asarray(line[0], dtype=float), np.asarray(line[-1], dtype=float)
    length = float(np.linalg.norm(end - start))
    if length == 0.0:
        return []
    direction = (end - start) / length
    return [
        np.array([start + direction * a, start + direction * min(a + dash_m, length)])
        for a in np.arange(0.0, length, dash_m + gap_m)
    ]


def polygon_mesh(polygon: np.ndarray, z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A simple polygon (n x 2) as a flat triangle mesh at height ``z``: vertices (m x 3,
    float32) and faces (k x 3, uint32).  Works for non-convex outlines (conflict areas)."""
    triangles = shapely.constrained_delaunay_triangles(shapely.Polygon(polygon))
    vertices: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []
    for triangle in shapely.get_parts(triangles):
        corners = np.asarray(triangle.exterior.coords)[:3]
        base = len(vertices)
        vertices.extend((float(x), float(y), z) for x, y in corners)
        faces.append((base, base + 1, base + 2))
    return np.asarray(vertices, dtype=np.float32), np.asarray(faces, dtype=np.uint32)
