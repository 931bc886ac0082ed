import numpy as np
import pytest

from solver import catalog
from solver.geometry import GeometryError, IntersectionMap, ReferencePath

MAP = {
    "lane_width_m": 3.5,
    "arm_length_m": 90.0,
    "arms": {
        a: {"inbound": ["left", "through", "through"], "outbound": 2}
        for a in ("north", "east", "south", "west")
    },
}


def test_frenet_round_trip_on_the_left_turn() -> None:
    path = catalog.get("left-turn").path("vut")
    rng = np.random.default_rng(0)
    s = rng.uniform(1.0, path.length_m - 1.0, 200)
    l = rng.uniform(-1.5, 1.5, 200)
    xy = path.to_cartesian(s, l)
    s2, l2 = path.to_frenet(xy[:, 0], xy[:, 1])
    np.testing.assert_allclose(s2, s, atol=0.05)
    np.testing.assert_allclose(l2, l, atol=0.02)


def test_lateral_offset_is_positive_to_the_left() -> None:
    straight = ReferencePath.from_points(np.array([[0.0, 0.0], [10.0, 0.0]]))
    s, l = straight.to_frenet(5.0, 1.0)
    assert s == pytest.approx(5.0) and l == pytest.approx(1.0)


def test_beyond_the_end_extends_the_tangent() -> None:
    straight = ReferencePath.from_points(np.array([[0.0, 0.0], [10.0, 0.0]]))
    s, l = straight.to_frenet(12.0, 0.0)
    assert s == pytest.approx(12.0) and l == pytest.approx(0.0)
    np.testing.assert_allclose(straight.to_cartesian(12.0, 0.0), [12.0, 0.0])


def test_turn_is_curvature_continuous_and_ends_in_the_right_lanes() -> None:
    m = IntersectionMap.from_dict(MAP)
    path = m.route(from_arm="south", from_lane=0, to_arm="west", to_lane=0)
    assert path.xy[0][0] == pytest.approx(1.75) and path.xy[-1][1] == pytest.approx(1.75)
    assert path.yaw[0] == pytest.approx(np.pi / 2) and path.yaw[-1] == pytest.approx(np.pi)
    # G2 joins: curvature starts and ends near zero and has no jump between samples.
    assert abs(path.curvature[0]) < 1e-3 and abs(path.curvature[-1]) < 1e-3
    assert np.max(np.abs(np.diff(path.curvature))) < 0.01
    assert 8.0 < 1.0 / np.max(np.abs(path.curvature)) < 20.0


def test_lane_width_is_configurable() -> None:
    wide = IntersectionMap.from_dict({**MAP, "lane_width_m": 4.0})
    path = wide.route(from_arm="north", from_lane=1, to_arm="south", to_lane=1)
    assert np.allclose(path.xy[:, 0], -6.0)


def test_impossible_map_and_route_are_refused() -> None:
    with pytest.raises(GeometryError, match="lane width"):
        IntersectionMap.from_dict({**MAP, "lane_width_m": 12.0})
    m = IntersectionMap.from_dict(MAP)
    with pytest.raises(GeometryError, match="no inbound lane 5"):
        m.route(from_arm="south", from_lane=5, to_arm="west", to_lane=0)
    with pytest.raises(GeometryError, match="lane change"):
        m.route(from_arm="north", from_lane=0, to_arm="south", to_lane=1)
