"""A small dense convex QP solved by DAQP (an exact dual active-set method) through CasADi.

    min ½ xᵀHx + gᵀx   s.t.  lba <= A x <= uba,  lbx <= x <= ubx      (lba = uba: an equality)

The problem is called through CasADi's zero-copy buffer interface: a plain ``Function`` call costs
~50 µs of argument conversion on the target machine, the buffer ~1 µs, and these QPs are solved
many times per cycle.  Multipliers follow CasADi's convention: Hx + g + Aᵀλ_a + λ_x = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from solver.risk import FloatArray

INF = 1e20
"""What stands for an infinite bound."""


@dataclass(frozen=True)
class QpSolution:
    x: FloatArray
    lam_a: FloatArray
    lam_x: FloatArray
    success: bool


class DenseQP:
    """One QP shape (n variables, m general constraints), built once and solved many times.

    ``h`` and ``a`` may be fixed at construction (they are then never copied again).
    """

    def __init__(
        self,
        name: str,
        n: int,
        m: int,
        *,
        h: FloatArray | None = None,
        a: FloatArray | None = None,
        feas_tol: float = 1e-6,
    ) -> None:
        self.n, self.m = n, m
        self._feas_tol = feas_tol
        self._solver = ca.conic(
            name,
            "daqp",
            {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)},
            {"error_on_fail": False},
        )
        self._in: dict[str, FloatArray] = {
            "h": np.zeros(n * n),
            "g": np.zeros(n),
            "a": np.zeros(m * n),
            "lba": np.full(m, -INF),
            "uba": np.full(m, INF),
            "lbx": np.full(n, -INF),
            "ubx": np.full(n, INF),
            "x0": np.zeros(n),
            "lam_x0": np.zeros(n),
            "lam_a0": np.zeros(m),
        }
        self._out = {
            "x": np.zeros(n),
            "cost": np.zeros(1),
            "lam_a": np.zeros(m),
            "lam_x": np.zeros(n),
        }
        self._buffer: Any
        self._buffer, self._trigger = self._solver.buffer()
        for i, name_in in enumerate(self._solver.name_in()):
            if name_in in self._in:
                self._buffer.set_arg(i, memoryview(self._in[name_in].data))
        for i, name_out in enumerate(self._solver.name_out()):
            self._buffer.set_res(i, memoryview(self._out[name_out].data))
        self._h = np.zeros((n, n))
        self._a = np.zeros((m, n))
        if h is not None:
            self._set_matrix("h", h)
        if a is not None:
            self._set_matrix("a", a)

    @property
    def a_matrix(self) -> FloatArray:
        """The constraint matrix A currently set (read it, do not write it)."""
        return self._a

    def set_a(self, a: FloatArray) -> None:
        """Replace the constraint matrix A (kept for the following solves)."""
        self._set_matrix("a", a)

    def set_a_row(self, i: int, row: FloatArray) -> None:
        """Replace row i of the constraint matrix A (kept for the following solves)."""
        self._a[i] = row
        self._in["a"][i :: self.m] = row

    def _set_matrix(self, key: str, value: FloatArray) -> None:
        target = self._h if key == "h" else self._a
        target[...] = value
        # CasADi's dense storage is column-major.
        self._in[key][:] = np.asarray(value, dtype=float).ravel(order="F")

    def solve(
        self,
        *,
        g: FloatArray,
        lbx: FloatArray,
        ubx: FloatArray,
        lba: FloatArray | None = None,
        uba: FloatArray | None = None,
        h: FloatArray | None = None,
        a: FloatArray | None = None,
    ) -> QpSolution:
        """Solve; ``success`` is False unless DAQP succeeded and the point is feasible."""
        if h is not None:
            self._set_matrix("h", h)
        if a is not None:
            self._set_matrix("a", a)
        self._in["g"][:] = g
        self._in["lbx"][:] = np.maximum(lbx, -INF)
        self._in["ubx"][:] = np.minimum(ubx, INF)
        if self.m:
            self._in["lba"][:] = -INF if lba is None else np.maximum(lba, -INF)
            self._in["uba"][:] = INF if uba is None else np.minimum(uba, INF)
        self._trigger()
        x = self._out["x"].copy()
        tol = self._feas_tol
        ok = bool(np.all(np.isfinite(x)))
        ok = ok and bool(np.all(x >= self._in["lbx"] - tol) and np.all(x <= self._in["ubx"] + tol))
        if ok and self.m:
            ax = self._a @ x
            ok = bool(np.all(ax >= self._in["lba"] - tol) and np.all(ax <= self._in["uba"] + tol))
        return QpSolution(
            x=x, lam_a=self._out["lam_a"].copy(), lam_x=self._out["lam_x"].copy(), success=ok
        )
