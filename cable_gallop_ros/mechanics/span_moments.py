"""Running integrals along the span and the damping of its pieces (:mod:`.span_wind`).

The along-span damping of one direction is a sum over pieces of the span, each the change
of a running integral over the piece times a cubic in a shift (:class:`.span_wind.
SpanDamping`). This module holds the arithmetic that does not know about wind: the
Chebyshev grid of the running integrals (:class:`MomentGrid`), the folding of each
Reynolds-number interval's cubics into them (:func:`folded`), and the pieces' damping from
interpolation-row differences, many speeds at once (:func:`by_interval`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .modes import ChebyshevGrid

_BINOMIAL = np.array([[math.comb(i, j) for j in range(4)] for i in range(4)], dtype=float)
# (l, i, m): 1 where i = l + m (the power m of delta that c_i r^l carries)
_SHIFTED = (np.arange(4)[None, :, None]
            == np.arange(4)[:, None, None] + np.arange(4)[None, None, :]).astype(float)


@dataclass(frozen=True)
class MomentGrid:
    """A Chebyshev-Lobatto grid on [0, 1] for running integrals of smooth functions:
    ``cumulative @ f(nodes)`` is the integral from 0 to each node of the interpolating
    polynomial of f (exact to rounding for degree <= order)."""

    grid: ChebyshevGrid
    cumulative: np.ndarray

    @property
    def nodes(self) -> np.ndarray:
        return self.grid.nodes

    @classmethod
    def of_order(cls, order: int) -> MomentGrid:
        from numpy.polynomial import chebyshev

        grid = ChebyshevGrid.of_order(order)
        x = 2.0 * grid.nodes - 1.0
        vandermonde = chebyshev.chebvander(x, order)
        integrals = chebyshev.chebval(x, chebyshev.chebint(np.eye(order + 1), lbnd=-1.0))
        cumulative = 0.5 * np.linalg.solve(vandermonde.T, integrals).T  # ds = dx / 2
        return cls(grid, cumulative)

    def interpolation(self, s: np.ndarray) -> np.ndarray:
        """Rows evaluating a nodal function at points s, (p, nodes)."""
        return self.grid.interpolation(s)


def folded(coefficients: np.ndarray, running: np.ndarray) -> np.ndarray:
    """The running integrals H (g, q, l, x) of the powers (rho - rho(1/2))^l folded with
    each Reynolds interval's cubics (coefficients (q, k, 4), ascending in y - break_k):
    S_k[g, m, x] = sum_(q, l) c_q,k,(l+m) C(l+m, l) H[g, q, l, x], shape (k, g, 4 x).

    Why: on interval k a piece's cubic in y = log10 V + rho is sum_i c_i (delta + r)^i,
    r = rho - rho(1/2) and delta = log10 V + rho(1/2) - break_k; its weight of r^l is
    sum_m c_(l+m) C(l+m, l) delta^m. So the piece's damping is sum_m delta^m times the
    change of S_k over it: one product with 4 columns per matrix entry instead of one per
    (q, l), and no weights per piece."""
    terms = (_SHIFTED[None, None] * _BINOMIAL.T[None, None, :, :, None]
             * coefficients[:, :, None, :, None])  # (q, k, l, i, m): i = l + m only
    weights = terms.sum(axis=3).transpose(1, 3, 0, 2)  # (k, m, q, l)
    k, g = weights.shape[0], running.shape[0]
    out = weights.reshape(4 * k, -1) @ running.transpose(1, 2, 0, 3).reshape(
        weights.shape[2] * 4, -1)  # (k m, g x)
    return out.reshape(k, 4, g, -1).transpose(0, 2, 1, 3).reshape(k, g, -1)


def constant_table(running: np.ndarray) -> np.ndarray:
    """The running integrals (g, x) of a set without a Reynolds axis as a folded table
    (g, 4 x) whose cubic in delta is the integral alone (the powers 1 to 3 are zero)."""
    return np.concatenate([running, np.zeros((running.shape[0], 3 * running.shape[1]))],
                          axis=1)


def by_interval(rows: np.ndarray, interval: np.ndarray, delta: np.ndarray,
                tables: np.ndarray | Sequence[np.ndarray], entries: int) -> np.ndarray:
    """The damping of each piece (p, entries) from its interpolation-row difference
    ``rows`` (p, g), its table index ``interval`` and its shift delta: the pieces of one
    table take one product with it (``tables[k]``, (g, 4 entries): :func:`folded`,
    :func:`constant_table`), then the cubic in delta.

    The pieces are put in table order once, so each table's product reads and writes
    contiguous columns (many speeds: a ladder has thousands of pieces in a dozen tables),
    and the products are kept transposed, (4 entries, p), so that the cubic runs over
    contiguous rows."""
    count = len(rows)
    if not count:
        return np.zeros((0, entries))
    order = np.argsort(interval, kind="stable")
    ordered = interval[order]
    starts = np.flatnonzero(np.concatenate(([True], ordered[1:] != ordered[:-1])))
    taken = rows[order].T  # (g, p)
    block = np.empty((4 * entries, count))
    for a, b in zip(starts, np.append(starts[1:], count)):
        np.matmul(tables[ordered[a]].T, taken[:, a:b], out=block[:, a:b])
    d, x = delta[order], entries
    value = ((block[3 * x:] * d + block[2 * x:3 * x]) * d + block[x:2 * x]) * d + block[:x]
    out = np.empty((count, entries))
    out[order] = value.T
    return out
