import numpy as np
import pytest

from solver.conflict import VehicleSize, conflict_area
from solver.geometry import GeometryError, ReferencePath


def _line(a, b) -> ReferencePath:  # type: ignore[no-untyped-def]
    return ReferencePath.from_points(np.array([a, b], dtype=float))


def test_perpendicular_crossing_occupancy_is_width_plus_length() -> None:
    # A goes east along y=0, B goes north along x=0; both 4 x 2 m.
    a, b = _line([-50, 0], [50, 0]), _line([0, -50], [0, 50])
    size = VehicleSize(4.0, 2.0)
    area = conflict_area(a, size, b, size)
    np.testing.assert_allclose(area.point, [0.0, 0.0], atol=1e-9)
    # A's footprint touches B's 2 m corridor from s = 50 - 1 - 2 to s = 50 + 1 + 2.
    assert area.a.s_in_m == pytest.approx(47.0, abs=0.03)
    assert area.a.s_out_m == pytest.approx(53.0, abs=0.03)
    assert area.a.s_point_m == pytest.approx(50.0)
    assert area.b.s_out_m - area.b.s_in_m == pytest.approx(6.0, abs=0.05)


def test_left_turn_conflict_area_is_plausible() -> None:
    from solver import catalog

    scenario = catalog.get("left-turn")
    area = scenario.conflict("t1")
    assert area.point[0] == pytest.approx(-5.25)
    for occ in (area.a, area.b):
        assert occ.s_in_m < occ.s_point_m < occ.s_out_m
        assert 5.0 < occ.s_out_m - occ.s_in_m < 10.0


def test_parallel_paths_have_no_conflict() -> None:
    size = VehicleSize(4.0, 2.0)
    with pytest.raises(GeometryError, match="do not cross"):
        conflict_area(_line([0, 0], [50, 0]), size, _line([0, 5], [50, 5]), size)
