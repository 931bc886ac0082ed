"""r(ψ), the paper's h(ψ) and Table I's weights (paper Eq. 9-12, Table I; METHOD.md "Risk")."""

import numpy as np
import pytest

from solver.risk import (
    SEVERE_RISK,
    TABLE_I,
    RiskError,
    UtilityWeights,
    compliance_cost,
    hazard_cost,
    paper_h,
    risk_value,
    smoothness_cost,
)


def test_risk_is_one_at_the_vertex_and_zero_at_the_style_bounds() -> None:
    assert float(risk_value(0.0)) == pytest.approx(1.0)
    assert float(risk_value(-6.0)) == pytest.approx(0.0)
    assert float(risk_value(6.0)) == pytest.approx(0.0)
    assert float(risk_value(-10.0)) == 0.0 and float(risk_value(10.0)) == 0.0


def test_severe_conflict_threshold_matches_the_paper() -> None:
    # Paper Sec. V: risk > 0.85 is a severe conflict, i.e. PET < 2.3 s (m = n = 6 s).
    assert float(risk_value(2.32)) == pytest.approx(SEVERE_RISK, abs=2e-3)
    assert float(risk_value(-2.32)) == pytest.approx(SEVERE_RISK, abs=2e-3)


def test_asymmetric_style_moves_the_vertex_and_the_zeros() -> None:
    m, n = 4.0, 8.0
    assert float(risk_value(-m, m, n)) == pytest.approx(0.0)
    assert float(risk_value(n, m, n)) == pytest.approx(0.0)
    # The unclipped vertex value 1 + (n - m)²/(4mn) exceeds 1; r is clipped to [0, 1].
    assert float(risk_value((n - m) / 2, m, n)) == 1.0
    assert float(risk_value(-2.0, m, n)) == pytest.approx(1.0 - (4.0 + (m - n) * -2.0) / (m * n))


def test_paper_h_is_two_minus_r_inside_the_bounds() -> None:
    psi = np.linspace(-6.0, 6.0, 41)
    np.testing.assert_allclose(paper_h(psi), 2.0 - risk_value(psi), atol=1e-12)
    assert float(paper_h(0.0)) == pytest.approx(1.0)


def test_table_one_weights_and_q() -> None:
    assert (TABLE_I.w_hazard, TABLE_I.w_smooth, TABLE_I.w_compliance) == (0.7, 0.2, 0.1)
    assert TABLE_I.q_diag == (1.0, 20.0, 1.0, 5.0)
    assert TABLE_I.m_s == 6.0 and TABLE_I.n_s == 6.0


def test_weights_are_validated() -> None:
    with pytest.raises(RiskError):
        UtilityWeights(w_hazard=0.5, w_smooth=0.2, w_compliance=0.1)
    with pytest.raises(RiskError):
        UtilityWeights(m_s=0.0)
    with pytest.raises(RiskError):
        risk_value(1.0, m_s=-1.0)


def test_cost_terms() -> None:
    assert hazard_cost(-1.3, -1.5, 0.1) == pytest.approx(4.0)
    u = np.array([[1.0, 0.0], [0.0, 2.0]])
    assert smoothness_cost(u) == pytest.approx(2.5)
    x = np.array([[1.0, 3.0, 0.1, 0.0]])
    ref = np.array([[0.0, 2.0, 0.0, 0.0]])
    assert compliance_cost(x, ref, np.array(TABLE_I.q_diag)) == pytest.approx(1 + 20 + 0.01)
