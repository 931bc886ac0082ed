"""The follower's QP (the VUT model, paper Eq. 14 as built): exact solutions, KKT conditions, the
gate's meaning, and the shortcuts (closed form, hard constraints) equal the full QP."""

from collections.abc import Callable

import numpy as np
import pytest

from solver import catalog
from solver.game import ConflictGeometry, FollowerQP, GameConfig, Strategy
from solver.game.follower import FollowerSituation
from solver.game.reference import FollowerReference, RouteSpeed

GeometryFactory = Callable[[float, float], ConflictGeometry]
GEO_ARGS = (20.0, 40.0)  # target 20 m, VUT 40 m from the area


@pytest.fixture(scope="module")
def qp(config: GameConfig) -> FollowerQP:
    return FollowerQP(config)


def sit(qp: FollowerQP, s0: float, v0: float, a0: float = 0.0) -> FollowerSituation:
    """Cruise at 8 m/s, re-anchored at the current state."""
    ref = FollowerReference.build(s0_m=s0, v0_mps=v0, cruise_mps=8.0, config=qp.config)
    return qp.situation(s_m=s0, v_mps=v0, accel_mps2=a0, reference=ref)


def _soft(qp: FollowerQP, strategy: Strategy, st: FollowerSituation, gate: float, geo):
    """The slack form of the QP solved directly (no shortcut), for comparison."""
    n, cfg = qp.n, qp.config
    sign = 1.0 if strategy == "rush" else -1.0
    c = qp.terminal_time(strategy, gate, st)
    b = qp.bound(strategy, gate, geo, c)
    rows = sign * qp._rows(c)
    qp._soft[strategy].set_a_row(n, np.append(rows[n], -qp._slack_map[n]))
    drift = np.append(st.s_drift, st.s_drift[-1] + c * st.v_drift[-1])
    g = np.concatenate([st.grad, np.full(n, cfg.slack_linear)])
    return qp._soft[strategy].solve(g=g, lbx=qp._lbx, ubx=qp._ubx, uba=sign * (b - drift))


@pytest.mark.parametrize(
    ("strategy", "s0", "v0", "a0", "gate"),
    [
        ("rush", 0.0, 8.0, 0.0, 9.0),  # must wait for a late gate
        ("rush", 0.0, 8.0, 0.0, 5.5),  # slows a little
        ("rush", 0.0, 8.0, 1.0, 2.0),  # unaffected
        ("rush", 34.0, 8.0, 0.0, 4.0),  # too close to stop: slack
        ("yield", 0.0, 8.0, -1.0, 5.0),  # pushed to clear early
        ("yield", 0.0, 8.0, 0.0, 9.0),  # unaffected
        ("yield", 0.0, 3.0, 0.0, 2.0),  # cannot clear in time: slack
    ],
)
def test_response_is_the_qp_solution_and_meets_its_kkt_conditions(
    qp: FollowerQP,
    geometry: GeometryFactory,
    strategy: Strategy,
    s0: float,
    v0: float,
    a0: float,
    gate: float,
) -> None:
    geo = geometry(*GEO_ARGS)
    st = sit(qp, s0, v0, a0)
    r = qp.respond(strategy, st, gate_s=gate, geometry=geo)
    assert r.success
    kkt = qp.kkt(r, st)
    assert kkt.stationarity < 1e-6, kkt
    assert kkt.complementarity < 1e-6, kkt
    direct = _soft(qp, strategy, st, gate, geo)
    assert direct.success
    k = qp.reaction_steps
    np.testing.assert_allclose(r.controls[k:], direct.x[: qp.n - k], atol=1e-6)
    np.testing.assert_allclose(r.slack, direct.x[qp.n - k :], atol=1e-6)


def test_the_vut_model_continues_its_acceleration_for_its_reaction_time(
    qp: FollowerQP, config: GameConfig
) -> None:
    k = qp.reaction_steps
    assert k == round(config.follower_reaction_s / config.dt_s) > 0
    r = qp.free(sit(qp, 0.0, 6.0, -1.5))
    np.testing.assert_allclose(r.controls[:k], -1.5)
    # ... then changes it smoothly (the jerk term), back towards its cruise speed.
    assert np.max(np.abs(np.diff(r.controls[k - 1 :]))) < 1.5
    assert r.states[-1, 1] > 6.0


def test_rush_gate_keeps_the_vut_out_of_the_area_until_the_gate_time(
    qp: FollowerQP, config: GameConfig, geometry: GeometryFactory
) -> None:
    geo = geometry(*GEO_ARGS)
    st = sit(qp, 0.0, 8.0)
    for gate in (3.0, 4.0, 5.5, 7.0):
        r = qp.respond("rush", st, gate_s=gate, geometry=geo)
        t_in = qp.crossing_time(r, geo.follower_in_m, reference=st.reference, release_s=gate)
        assert t_in >= gate - 1e-6
        assert np.all(r.controls >= config.follower.a_min_mps2 - 1e-9)
        assert np.all(r.controls <= config.follower.a_max_mps2 + 1e-9)
        assert np.max(r.slack) < 1e-9
    # A gate long after the horizon: the VUT model ends the horizon able to stop s_safe before
    # the area at its braking limit (not racing there to brake beyond the horizon).
    r = qp.respond("rush", st, gate_s=20.0, geometry=geo)
    assert r.gated
    s_n, v_n = r.states[-1]
    stop = s_n + v_n**2 / (2.0 * abs(config.follower.a_min_mps2))
    assert stop <= geo.follower_in_m - config.s_safe_m + 1e-6
    # Stopped at the stop point, it waits there.
    r = qp.respond("rush", sit(qp, 38.0, 0.0), gate_s=20.0, geometry=geo)
    assert r.states[-1, 0] == pytest.approx(geo.follower_in_m - config.s_safe_m, abs=1e-6)


def test_yield_gate_makes_the_vut_leave_the_area_by_the_gate_time(
    qp: FollowerQP, geometry: GeometryFactory
) -> None:
    geo = geometry(*GEO_ARGS)  # free exit at 48 m / 8 m/s = 6 s
    st = sit(qp, 0.0, 8.0)
    r = qp.respond("yield", st, gate_s=5.5, geometry=geo)
    assert r.gated
    assert qp.crossing_time(r, geo.follower_out_m, reference=st.reference) <= 5.5 + 1e-6


def test_free_response_tracks_the_cruise_speed_within_the_acceleration_bounds(
    qp: FollowerQP, config: GameConfig
) -> None:
    st = sit(qp, 0.0, 2.0)
    r = qp.free(st)
    assert r.success and not r.gated
    assert np.max(r.controls) <= config.follower.a_max_mps2 + 1e-9
    assert r.states[-1, 1] == pytest.approx(8.0, abs=0.7)  # it catches up on its reference
    kkt = qp.kkt(r, st)
    assert kkt.stationarity < 1e-6 and kkt.complementarity < 1e-6


def test_route_reference_slows_the_vut_model_for_the_left_turn(config: GameConfig) -> None:
    scenario = catalog.get("left-turn")
    path = scenario.path("vut")
    route = RouteSpeed.build(path.s, path.curvature, cruise_mps=8.0, config=config)
    in_turn = route.v_max_mps[(path.s > 95.0) & (path.s < 105.0)]
    assert np.all(in_turn <= np.sqrt(config.follower_lat_accel_mps2 / 0.09) + 1e-9)
    assert route.v_max_mps[path.s < 60.0].min() == pytest.approx(8.0)
    ref = FollowerReference.build(s0_m=80.0, v0_mps=8.0, cruise_mps=8.0, config=config, route=route)
    assert ref.v_mps.min() < 5.0  # it brakes for the turn inside the horizon
    # Beyond the horizon it follows the profile: slower than at cruise.
    assert ref.time_after(90.0, 5.0, 105.0) > 15.0 / 5.0
