import numpy as np
import pytest

from viewers.scene_geometry import dashes, flat, polygon_mesh


def test_polygon_mesh_covers_a_non_convex_outline_exactly() -> None:
    outline = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]], dtype=float)  # an L
    vertices, faces = polygon_mesh(outline, z=0.5)
    assert vertices.shape[1] == 3 and np.all(vertices[:, 2] == 0.5)
    a, b, c = (vertices[faces[:, k], :2] for k in range(3))
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert np.abs(cross).sum() / 2 == pytest.approx(4 * 1 + 1 * 2)


def test_dashes_and_flat() -> None:
    pieces = dashes(np.array([[0.0, 0.0], [20.0, 0.0]]), dash_m=3.0, gap_m=6.0)
    assert [p[0, 0] for p in pieces] == [0.0, 9.0, 18.0]
    assert pieces[-1][1, 0] == 20.0  # the last dash stops at the end of the line
    assert dashes(np.array([[1.0, 1.0], [1.0, 1.0]])) == []
    assert flat(np.array([[1.0, 2.0]]), 0.3).tolist() == [[1.0, 2.0, 0.3]]
