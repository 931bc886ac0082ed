"""The follower's QP (the VUT model, paper Eq. 14 as built): exact solutions, KKT conditions, the
gate's meaning, and the shortcuts (closed form, hard constraints) equal the full QP."""

from collections.abc import Callable

import numpy as np
import pytest

from solver.game import ConflictGeometry, FollowerQP, GameConfig, Strategy
from solver.game.reference import FollowerReference

GeometryFactory = Callable[[float, float], ConflictGeometry]
GEO_ARGS = (20.0, 40.0)  # target 20 m, VUT 40 m from the area


@pytest.fixture(scope="module")
def qp(config: GameConfig) -> FollowerQP:
    return FollowerQP(config)


def ref(qp: FollowerQP, s0: float, v0: float) -> FollowerReference:
    """Cruise at 8 m/s, re-anchored at the current state."""
    return FollowerReference.build(s0_m=s0, v0_mps=v0, cruise_mps=8.0, config=qp.config)


def _soft(qp: FollowerQP, strategy: Strategy, s: float, v: float, gate: float, geo):
    """The slack form of the QP solved directly (no shortcut), for comparison."""
    n, cfg = qp.n, qp.config
    sign = 1.0 if strategy == "rush" else -1.0
    c = qp.terminal_time(strategy, gate, v, ref(qp, s, v))
    b = qp.bound(strategy, gate, geo, c)
    rows = sign * qp._rows(c)
    qp._soft[strategy].set_a_row(n, np.append(rows[n], -qp._slack_map[n]))
    drift = s + v * np.append(qp._c.t, qp._c.t[-1] + c)
    g = np.concatenate([qp._gradient(s, v, ref(qp, s, v)), np.full(n, cfg.slack_linear)])
    return qp._soft[strategy].solve(g=g, lbx=qp._lbx, ubx=qp._ubx, uba=sign * (b - drift))


@pytest.mark.parametrize(
    ("strategy", "s0", "v0", "gate"),
    [
        ("rush", 0.0, 8.0, 9.0),  # must wait for a late gate
        ("rush", 0.0, 8.0, 5.5),  # slows a little
        ("rush", 0.0, 8.0, 2.0),  # unaffected
        ("rush", 34.0, 8.0, 4.0),  # too close to stop: slack
        ("yield", 0.0, 8.0, 5.0),  # pushed to clear early
        ("yield", 0.0, 8.0, 9.0),  # unaffected
        ("yield", 0.0, 3.0, 2.0),  # cannot clear in time: slack
    ],
)
def test_response_is_the_qp_solution_and_meets_its_kkt_conditions(
    qp: FollowerQP,
    geometry: GeometryFactory,
    strategy: Strategy,
    s0: float,
    v0: float,
    gate: float,
) -> None:
    geo = geometry(*GEO_ARGS)
    r = qp.respond(strategy, s_m=s0, v_mps=v0, gate_s=gate, geometry=geo, reference=ref(qp, s0, v0))
    assert r.success
    kkt = qp.kkt(r, reference=ref(qp, s0, v0))
    assert kkt.stationarity < 1e-6, kkt
    assert kkt.complementarity < 1e-6, kkt
    direct = _soft(qp, strategy, s0, v0, gate, geo)
    assert direct.success
    np.testing.assert_allclose(r.controls, direct.x[: qp.n], atol=1e-6)
    np.testing.assert_allclose(r.slack, direct.x[qp.n :], atol=1e-6)


def test_rush_gate_keeps_the_vut_out_of_the_area_until_the_gate_time(
    qp: FollowerQP, config: GameConfig, geometry: GeometryFactory
) -> None:
    geo = geometry(*GEO_ARGS)
    for gate in (3.0, 4.0, 5.5, 7.0):
        r = qp.respond(
            "rush", s_m=0.0, v_mps=8.0, gate_s=gate, geometry=geo, reference=ref(qp, 0.0, 8.0)
        )
        t_in = qp.crossing_time(r, geo.follower_in_m, reference=ref(qp, 0.0, 8.0), release_s=gate)
        assert t_in >= gate - 1e-6
        assert np.all(r.controls >= config.follower.a_min_mps2 - 1e-9)
        assert np.all(r.controls <= config.follower.a_max_mps2 + 1e-9)
        assert np.max(r.slack) < 1e-9
    # A gate long after the horizon: the VUT model ends the horizon able to stop s_safe before
    # the area at its braking limit (not racing there to brake beyond the horizon).
    r = qp.respond(
        "rush", s_m=0.0, v_mps=8.0, gate_s=20.0, geometry=geo, reference=ref(qp, 0.0, 8.0)
    )
    assert r.gated
    s_n, v_n = r.states[-1]
    stop = s_n + v_n**2 / (2.0 * abs(config.follower.a_min_mps2))
    assert stop <= geo.follower_in_m - config.s_safe_m + 1e-6
    # Stopped at the stop point, it waits there.
    r = qp.respond(
        "rush", s_m=38.0, v_mps=0.0, gate_s=20.0, geometry=geo, reference=ref(qp, 38.0, 0.0)
    )
    assert r.states[-1, 0] == pytest.approx(geo.follower_in_m - config.s_safe_m, abs=1e-6)


def test_yield_gate_makes_the_vut_leave_the_area_by_the_gate_time(
    qp: FollowerQP, geometry: GeometryFactory
) -> None:
    geo = geometry(*GEO_ARGS)  # free exit at 48 m / 8 m/s = 6 s
    r = qp.respond(
        "yield", s_m=0.0, v_mps=8.0, gate_s=5.5, geometry=geo, reference=ref(qp, 0.0, 8.0)
    )
    assert r.gated
    t_out = qp.crossing_time(r, geo.follower_out_m, reference=ref(qp, 0.0, 8.0))
    assert t_out <= 5.5 + 1e-6


def test_free_response_tracks_the_cruise_speed_within_the_acceleration_bounds(
    qp: FollowerQP, config: GameConfig
) -> None:
    r = qp.free(s_m=0.0, v_mps=2.0, reference=ref(qp, 0.0, 2.0))
    assert r.success and not r.gated
    assert np.max(r.controls) == pytest.approx(config.follower.a_max_mps2)
    assert r.states[-1, 1] == pytest.approx(8.0, abs=0.3)
    kkt = qp.kkt(r, reference=ref(qp, 0.0, 2.0))
    assert kkt.stationarity < 1e-6 and kkt.complementarity < 1e-6
