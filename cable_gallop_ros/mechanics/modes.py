"""Linear modes of the sagged inclined cable by Chebyshev collocation.

Nondimensional problem on s in [0, 1] with fixed ends (v = w = 0 at s = 0, 1):

    out of plane:  -(tau w')'                                  = omega^2 w
    in plane:      -(tau v')' - kappa^2 tau v
                   + kappa (1 + 2 tau) * integral_0^1 kappa v ds = omega^2 v

omega is in units of the reference frequency sqrt(EA/m)/l. The integral is
taken with Clenshaw-Curtis weights on the collocation nodes, so the whole
operator is one dense matrix on the interior nodes.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .catenary import StaticConfiguration

DEFAULT_COLLOCATION_ORDER = 64


@dataclass(frozen=True)
class ChebyshevGrid:
    """Chebyshev-Gauss-Lobatto nodes on [0, 1] with differentiation and quadrature.

    Attributes:
        nodes: s_j, j = 0..N, increasing from 0 to 1.
        differentiation: D with (D f)_j = f'(s_j) for the interpolating polynomial.
        weights: Clenshaw-Curtis weights, sum_j w_j f(s_j) = integral_0^1 f ds.
    """

    nodes: np.ndarray
    differentiation: np.ndarray
    weights: np.ndarray

    @classmethod
    def of_order(cls, order: int) -> ChebyshevGrid:
        """Grid with ``order + 1`` nodes (polynomial degree ``order``)."""
        if order < 4:
            raise InputError(f"collocation order must be at least 4, got {order}")
        n = order
        j = np.arange(n + 1)
        x = np.cos(np.pi * j / n)  # 1 .. -1
        # Differentiation matrix on [-1, 1] (negative-sum trick for the diagonal).
        c = np.where((j == 0) | (j == n), 2.0, 1.0) * (-1.0) ** j
        dx = x[:, None] - x[None, :]
        d = np.outer(c, 1.0 / c) / (dx + np.eye(n + 1))
        d -= np.diag(d.sum(axis=1))
        # Clenshaw-Curtis weights on [-1, 1].
        theta = np.pi * j / n
        w = np.zeros(n + 1)
        interior = slice(1, n)
        v = np.ones(n - 1)
        if n % 2 == 0:
            w[0] = w[n] = 1.0 / (n**2 - 1)
            for k in range(1, n // 2):
                v -= 2.0 * np.cos(2 * k * theta[interior]) / (4 * k**2 - 1)
            v -= np.cos(n * theta[interior]) / (n**2 - 1)
        else:
            w[0] = w[n] = 1.0 / n**2
            for k in range(1, (n - 1) // 2 + 1):
                v -= 2.0 * np.cos(2 * k * theta[interior]) / (4 * k**2 - 1)
        w[interior] = 2.0 * v / n
        # Map s = (1 - x) / 2, so s increases with j; ds/dx = -1/2.
        s = (1.0 - x) / 2.0
        return cls(nodes=s, differentiation=-2.0 * d, weights=w / 2.0)

    def integrate(self, values: np.ndarray) -> np.ndarray:
        """Integral over [0, 1] along the last axis of nodal values."""
        return np.asarray(values) @ self.weights

    def interpolation(self, targets: np.ndarray) -> np.ndarray:
        """Rows evaluating the interpolating polynomial of nodal values at ``targets`` in
        [0, 1], shape (len(targets), nodes): ``interpolation(s) @ f`` is f(s). Barycentric
        formula with the Chebyshev-Lobatto weights (stable at any order); a target on a
        node gives that node's value exactly."""
        targets = np.asarray(targets, dtype=float)
        rows = targets[:, None] - self.nodes[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):  # in place: no temporaries
            np.divide(self._barycentric_weights, rows, out=rows)
            rows /= rows.sum(axis=1, keepdims=True)
        # targets on a node (the nodes increase: found by bisection, not by a full pass)
        at = np.minimum(np.searchsorted(self.nodes, targets), len(self.nodes) - 1)
        hit = np.flatnonzero(self.nodes[at] == targets)
        if len(hit):
            rows[hit] = 0.0
            rows[hit, at[hit]] = 1.0
        return rows

    @functools.cached_property
    def _barycentric_weights(self) -> np.ndarray:
        """(-1)^j, halved at both ends: the barycentric weights of the Lobatto nodes."""
        weights = (-1.0) ** np.arange(len(self.nodes))
        weights[[0, -1]] *= 0.5
        return weights


@dataclass(frozen=True)
class LinearModes:
    """Modes of one family (in plane "v" or out of plane "w").

    Attributes:
        family: "v" (in plane, along a2) or "w" (out of plane, along a3).
        frequencies: nondimensional circular frequencies omega_k, increasing.
        shapes: nodal values psi_k(s_j), shape (n_modes, N + 1), zero at both ends,
            normalised to integral psi^2 ds = 1, sign chosen so psi'(0) > 0.
        grid: the collocation grid the shapes live on.
    """

    family: str
    frequencies: np.ndarray
    shapes: np.ndarray
    grid: ChebyshevGrid

    def labels(self) -> list[str]:
        """Paper-style labels: v1, v2, ... or w1, w2, ..."""
        return [f"{self.family}{k + 1}" for k in range(len(self.frequencies))]


def operator_matrices(
    static: StaticConfiguration, grid: ChebyshevGrid
) -> tuple[np.ndarray, np.ndarray]:
    """Full nodal matrices (L_v, L_w) of the in-plane and out-of-plane operators."""
    s = grid.nodes
    tau = static.nondimensional_tension(s)
    kappa = static.nondimensional_curvature(s)
    d = grid.differentiation
    stretch = -d @ (tau[:, None] * d)  # -(tau f')'
    out_of_plane = stretch
    in_plane = (
        stretch
        - np.diag(kappa**2 * tau)
        + np.outer(kappa * (1.0 + 2.0 * tau), kappa * grid.weights)
    )
    return in_plane, out_of_plane


def _solve_family(
    operator: np.ndarray, grid: ChebyshevGrid, family: str, count: int
) -> LinearModes:
    import scipy.linalg  # on use: loading a model needs no scipy

    inner = slice(1, len(grid.nodes) - 1)
    eigenvalues, vectors = scipy.linalg.eig(operator[inner, inner])
    # Keep physical (real, positive) eigenvalues; spurious ones lie at the top end.
    real = np.abs(eigenvalues.imag) <= 1e-9 * np.maximum(1.0, np.abs(eigenvalues.real))
    keep = np.flatnonzero(real & (eigenvalues.real > 0.0))
    order = keep[np.argsort(eigenvalues.real[keep])]
    if len(order) < count:
        raise InputError(f"only {len(order)} {family} modes resolved; raise the collocation order")
    order = order[:count]
    shapes = np.zeros((count, len(grid.nodes)))
    shapes[:, inner] = vectors[:, order].real.T
    norms = np.sqrt(grid.integrate(shapes**2))
    shapes /= norms[:, None]
    slope_at_start = shapes @ grid.differentiation[0]
    shapes *= np.where(slope_at_start < 0.0, -1.0, 1.0)[:, None]
    frequencies = np.sqrt(eigenvalues.real[order])
    return LinearModes(family, frequencies, shapes, grid)


def solve_modes(
    static: StaticConfiguration,
    in_plane_count: int,
    out_of_plane_count: int,
    order: int = DEFAULT_COLLOCATION_ORDER,
) -> tuple[LinearModes, LinearModes]:
    """First ``in_plane_count`` v-modes and ``out_of_plane_count`` w-modes of the cable.

    Args:
        static: the solved catenary.
        in_plane_count, out_of_plane_count: how many modes of each family (>= 1).
        order: Chebyshev polynomial degree; the interior has ``order - 1`` nodes.
    """
    if in_plane_count < 1 or out_of_plane_count < 1:
        raise InputError("at least one mode of each family is needed")
    if max(in_plane_count, out_of_plane_count) > order // 3:
        raise InputError(
            f"{max(in_plane_count, out_of_plane_count)} modes need a collocation order of at "
            f"least {3 * max(in_plane_count, out_of_plane_count)}, got {order}"
        )
    grid = ChebyshevGrid.of_order(order)
    in_plane, out_of_plane = operator_matrices(static, grid)
    return (
        _solve_family(in_plane, grid, "v", in_plane_count),
        _solve_family(out_of_plane, grid, "w", out_of_plane_count),
    )
