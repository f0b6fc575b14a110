"""Hopf onset of the trivial equilibrium: eigenvalues against wind speed, V_cr, windows.

For one wind direction the reduced model is M q'' + C(V) q' + K q = 0 with
C(V) = C_s + k_v V C_a(A(V)), V the reference wind speed (U = k_v V at the cable) and
A the 2 x 2 linearised aerodynamic matrix of :mod:`aero`. The growth rate g(V) is
the largest real part of the eigenvalues of the first-order form; the cable is
unstable where g > 0. Instability may open and close again, so the result of a
search is the list of *unstable windows* [V_from, V_to] over the searched speeds
(V_to = inf when still unstable at the top); V_cr is the lower edge of the first.

Two ways to find every crossing g = 0, both refined by Brent's method to
``SPEED_TOLERANCE``:

- *Affine damping* (data without a Reynolds-number axis: A does not depend on V,
  C(V) = C_s + V C_1). The state matrix S(V) = S_0 + V S_1 has an eigenvalue pair
  lambda_i + lambda_j = 0 (a Hopf pair +-i omega, or a real pair +-mu) exactly where
  the bialternate sum of S(V) with itself (the map X -> S X + X S^T on antisymmetric
  matrices, eigenvalues lambda_i + lambda_j, i < j) is singular. That is a linear
  generalised eigenvalue problem in V, so *every* speed where g can change sign is a
  real eigenvalue of it: no unstable window is missed, however narrow (up to the
  rounding of the eigenvalues). g is then sampled once between neighbouring
  candidates to tell which intervals are unstable, and on a coarse ladder (ratio
  1.25) as a guard: should rounding ever lose a candidate so that a coarse sample
  disagrees, the search falls back to the fine ladder below.
- *Speed-dependent damping* (A depends on V through the Reynolds number). g is
  sampled on a geometric ladder V_{k+1} = ``SPEED_LADDER_RATIO`` V_k over the searched
  range (its ends included) and each sign change is refined. The sign at a ladder
  speed comes from the Routh-Hurwitz test on the characteristic polynomial (a
  quarter of the cost of the eigenvalues); where that test is too close to call, and
  on both sides of every sign change, the eigenvalues decide. A window [a, b] with
  b > ``SPEED_LADDER_RATIO`` a always contains a ladder speed, so **every unstable
  window wider than 1 % of its lower edge speed is found**; narrower ones may be
  missed.

The searched range is where the coefficient data are valid (their Reynolds-number
box mapped to speeds), capped at the search limit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .galerkin import GalerkinModel

SPEED_TOLERANCE = 1e-9  # m/s, absolute, on every window edge
SPEED_LADDER_RATIO = 1.01  # speed-dependent damping: successive sampled speeds
LADDER_START = 0.5  # m/s, lowest sampled speed when the range starts at 0
DEFAULT_MAX_SPEED = 150.0  # m/s, beyond any design wind; no onset below it means "none"
_CANDIDATE_IMAG = 1e-4  # |Im V| / |V| up to which a candidate crossing speed counts as real
_TIGHT_BRACKET = 1e-7  # relative half-width of the first bracket tried around a candidate
_BATCH_POINTS = 17  # speeds per batch when refining a speed-dependent modal source
_GUARD_LADDER_RATIO = 1.25  # coarse ladder that cross-checks the affine candidates
# Routh-Hurwitz entries that cancel below this share of their products are "too close to
# call" (on the shipped stay's ladders 0.06 % of 394 000 speeds over 721 directions, 7 of
# the 114 774 of its precompute; none of the rest disagreed with the eigenvalues, down to
# |g| of about 1e-9: doc/aerodynamics.md section 6).
ROUTH_CANCELLATION = 1e-6

DampingSource = np.ndarray | Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class CriticalPoint:
    """Hopf onset of one model at one wind direction.

    Attributes:
        speed: V_cr [m/s] (reference speed).
        eigenvalue: the crossing eigenvalue at V_cr (nondimensional, imaginary part > 0).
        modal_vector: its modal amplitudes q (complex, unit norm, largest entry real > 0).
        labels: mode labels of ``modal_vector``.
        branch: index of the critical eigenvalue among the eigenvalues with positive
            imaginary part sorted by frequency (the critical *eigen-branch*).
        branch_growth: real parts of those eigenvalues at V_cr, in the same order.
        at_range_start: True if the cable is already unstable at the lowest speed of the
            searched range (then ``speed`` is that speed, an upper bound of the onset).
        at_set_boundary: True if the onset is where a coefficient set that is unstable
            there takes over from one that is stable (see
            :func:`directions.join_onsets`): the onset the piecewise data give.
    """

    speed: float
    eigenvalue: complex
    modal_vector: np.ndarray
    labels: tuple[str, ...]
    branch: int = 0
    branch_growth: np.ndarray | None = None
    at_range_start: bool = False
    at_set_boundary: bool = False


@dataclass(frozen=True)
class OnsetSearch:
    """Every unstable window of one model at one direction up to the search limit.

    Attributes:
        windows: ((V_from, V_to), ...) [m/s], increasing; V_to = inf if still unstable
            at the top of the searched range.
        search_range: (lowest, highest) reference speed searched [m/s].
        critical: the onset at the first window's lower edge, or None if stable.
        window_sets: per window, the indices of the coefficient sets that decide within
            it (a direction's joined search, :func:`directions.join_onsets`); empty for
            one problem's own search.
    """

    windows: tuple[tuple[float, float], ...]
    search_range: tuple[float, float]
    critical: CriticalPoint | None
    window_sets: tuple[tuple[int, ...], ...] = ()

    @property
    def window_top(self) -> float:
        """Top [m/s] of the last window (inf: unstable at the search limit; nan: no
        window): with V_cr, the hull of the unstable speeds."""
        return self.windows[-1][1] if self.windows else math.nan

    @property
    def critical_speed(self) -> float:
        """V_cr [m/s]: lower edge of the first window, inf if none."""
        return self.windows[0][0] if self.windows else math.inf


class StabilityProblem:
    """Linear stability of one Galerkin model for one wind direction.

    Args:
        model: the reduced model.
        damping_matrix: A of the linearised force (2 x 2; the damping is then affine in
            V), or a callable mapping reference speeds V [m/s], shape (k,), to A at
            each, shape (k, 2, 2) (speed-dependent data, e.g. through Re).
        beta: yaw angle [rad].
        speed_factor: k_v, the ratio of the wind speed at the cable U to the reference V.
        speed_range: (lowest, highest) reference speed [m/s] where the damping data are
            valid; onsets are searched only there.
        modal: ``damping_matrix`` is already the modal aerodynamic damping per unit
            reference speed, C_a / V (n x n, or a callable of speeds giving (k, n, n)),
            e.g. integrated along the span (:mod:`.span_wind`); ``beta`` and
            ``speed_factor`` are then not used. A speed-dependent modal source is costly
            per call and cheap per extra speed, so its window edges are refined on
            batches of speeds (:meth:`_refine_in_batches`) instead of one at a time.
    """

    def __init__(
        self,
        model: GalerkinModel,
        damping_matrix: DampingSource,
        beta: float,
        speed_factor: float,
        speed_range: tuple[float, float] = (0.0, math.inf),
        *,
        modal: bool = False,
    ) -> None:
        self.model = model
        self.speed_range = (float(speed_range[0]), float(speed_range[1]))
        n = model.size
        mass_inv = np.linalg.inv(model.mass)
        self._stiffness = mass_inv @ model.stiffness
        self._damping0 = mass_inv @ model.structural_damping
        self._top = np.hstack([np.zeros((n, n)), np.eye(n)])
        if callable(damping_matrix):
            self._matrix_at = damping_matrix
            self._damping1 = None

            def aero_per_speed(matrices: np.ndarray) -> np.ndarray:
                if modal:
                    return mass_inv @ matrices
                return speed_factor * mass_inv @ model.aero_damping(matrices, beta)

            self._aero_per_speed = aero_per_speed
            self._refine_batched = modal
        elif modal:
            self._damping1 = mass_inv @ np.asarray(damping_matrix, dtype=float)
        else:
            self._damping1 = speed_factor * mass_inv @ model.aero_damping(damping_matrix, beta)
        self._crossing_pencil = None
        self._edge_matrices: dict[float, np.ndarray] = {}  # S at window edges, batched
        if not callable(damping_matrix):
            self._refine_batched = False

    @property
    def affine(self) -> bool:
        """True if the damping is affine in V (data without a Reynolds-number axis)."""
        return self._damping1 is not None

    def state_matrices(self, speeds: np.ndarray) -> np.ndarray:
        """First-order system matrices for reference speeds V [m/s], shape (k, 2n, 2n)."""
        speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
        if self.affine:
            damping = self._damping0 + speeds[:, None, None] * self._damping1
        else:
            per_speed = self._aero_per_speed(self._matrix_at(speeds))
            damping = self._damping0 + speeds[:, None, None] * per_speed
        bottom = np.concatenate(
            [np.broadcast_to(-self._stiffness, damping.shape), -damping], axis=-1
        )
        top = np.broadcast_to(self._top, bottom.shape)
        return np.concatenate([top, bottom], axis=-2)

    def eigenvalues(self, speeds: np.ndarray) -> np.ndarray:
        """Eigenvalues (nondimensional) for each speed V [m/s], shape (k, 2n)."""
        return np.linalg.eigvals(self.state_matrices(speeds))

    def growth_rate(self, speeds: np.ndarray) -> np.ndarray:
        """Largest real part of the eigenvalues at each speed V [m/s]."""
        return self.eigenvalues(speeds).real.max(axis=-1)

    def least_damping_ratio(self, speeds: np.ndarray) -> np.ndarray:
        """Least modal damping ratio -Re(lambda)/|lambda| at each speed V [m/s]."""
        lam = self.eigenvalues(speeds)
        return (-lam.real / np.abs(lam)).min(axis=-1)

    # -- onsets ---------------------------------------------------------------

    def find_onsets(self, max_speed: float = DEFAULT_MAX_SPEED) -> OnsetSearch:
        """All unstable windows over the valid speeds up to ``max_speed`` [m/s] (finite)."""
        low, high = self.speed_range[0], min(self.speed_range[1], float(max_speed))
        if not low < high:
            return OnsetSearch((), (low, high), None)
        sampled = self._affine_samples(low, high) if self.affine else None
        if sampled is None:
            sampled = self._ladder_samples(low, high, SPEED_LADDER_RATIO)
        samples, unstable, guesses = sampled
        changes = np.flatnonzero(unstable[:-1] != unstable[1:])
        if self._refine_batched:
            edges_found = self._refine_in_batches(
                [(float(samples[k]), float(samples[k + 1])) for k in changes])
        else:
            edges_found = [self._refine_crossing(samples[k], samples[k + 1], guesses[k])
                           for k in changes]
        starts_unstable = bool(unstable[0])
        bounds = ([low] if starts_unstable else []) + edges_found + (
            [math.inf] if unstable[-1] else [])
        windows = tuple((float(bounds[i]), float(bounds[i + 1]))
                        for i in range(0, len(bounds), 2))
        critical = None
        if windows:
            critical = self.describe(windows[0][0], at_range_start=starts_unstable)
        return OnsetSearch(windows, (low, high), critical)

    def unstable(self, speeds: np.ndarray) -> np.ndarray:
        """g(V) > 0 at each reference speed V [m/s] (bool, shape (k,)).

        Decided by the Routh-Hurwitz test (:func:`routh_hurwitz_unstable`, about a
        quarter of the cost of the eigenvalues); the few speeds where that test is too
        close to call are decided by the eigenvalues.
        """
        return self._unstable_at(self.state_matrices(speeds))

    @staticmethod
    def _unstable_at(matrices: np.ndarray) -> np.ndarray:
        """:meth:`unstable` of state matrices ``matrices`` (k, 2n, 2n)."""
        unstable, certain = routh_hurwitz_unstable(matrices)
        if not certain.all():
            unstable[~certain] = np.linalg.eigvals(matrices[~certain]).real.max(-1) > 0.0
        return unstable

    def _ladder_samples(self, low: float, high: float, ratio: float):
        """Growth-rate signs on a geometric ladder over [low, high] (ends included)."""
        start = low if low > 0.0 else min(LADDER_START, 0.5 * high)
        count = int(np.ceil(np.log(high / start) / np.log(ratio))) + 1
        samples = np.minimum(start * ratio ** np.arange(count), high)
        matrices = self.state_matrices(samples)
        unstable = self._unstable_at(matrices)
        # A guard: the samples on both sides of every sign change (the brackets that
        # Brent's method refines on the eigenvalues) are checked on the eigenvalues; on
        # any disagreement the whole ladder is.
        ends = np.flatnonzero(unstable[:-1] != unstable[1:])
        ends = np.union1d(ends, ends + 1)
        if len(ends) and np.any((_growth(matrices[ends]) > 0.0) != unstable[ends]):
            unstable = _growth(matrices) > 0.0
        return samples, unstable, [None] * len(samples)

    def _affine_samples(self, low: float, high: float):
        """Growth-rate signs between consecutive crossing candidates (affine damping).

        Each interval between candidates has one sign; it is sampled at its middle. As a
        guard against a candidate lost to rounding, the signs are also checked on a
        coarse ladder; on any disagreement None is returned (the caller then uses the
        fine ladder).
        """
        candidates = self._crossing_candidates(low, high)
        edges = np.concatenate([[low], candidates, [high]])
        samples = 0.5 * (edges[:-1] + edges[1:])
        coarse, _, _ = self._ladder_samples(low, high, _GUARD_LADDER_RATIO)
        # Away from the candidates the coarse samples must show the interval's sign.
        gap = np.min(np.abs(coarse[:, None] - candidates[None, :]), axis=1,
                     initial=math.inf) if len(candidates) else np.full(len(coarse), math.inf)
        coarse = coarse[gap > 1e-6 * coarse]
        unstable = self.growth_rate(np.concatenate([samples, coarse])) > 0.0
        unstable, coarse_unstable = unstable[:len(samples)], unstable[len(samples):]
        interval = np.clip(np.searchsorted(edges, coarse, side="right") - 1, 0,
                           len(samples) - 1)
        if np.any(coarse_unstable != unstable[interval]):
            return None
        return samples, unstable, list(candidates) + [None]

    def critical_point(self, max_speed: float = DEFAULT_MAX_SPEED) -> CriticalPoint | None:
        """Lowest Hopf onset below ``max_speed`` [m/s], or None if stable up to it.

        Raises:
            InputError: the model is unstable already at V -> 0 (damping data wrong).
        """
        return self.checked_onsets(max_speed).critical

    def checked_onsets(self, max_speed: float = DEFAULT_MAX_SPEED) -> OnsetSearch:
        """:meth:`find_onsets`, refusing a model unstable already at V -> 0.

        Raises:
            InputError: the model is unstable at the lowest speed (damping data wrong).
        """
        search = self.find_onsets(max_speed)
        point = search.critical
        if point is not None and point.at_range_start and search.search_range[0] == 0.0:
            raise InputError("model is unstable already at the lowest speed; check damping data")
        return search

    def _crossing_candidates(self, low: float, high: float) -> np.ndarray:
        """Speeds in (low, high) where some lambda_i + lambda_j = 0 (affine damping)."""
        if self._crossing_pencil is None:
            self._crossing_pencil = (_bialternate_sum(self.state_matrices(0.0)[0]),
                                     _bialternate_sum(self._state_slope()))
        import scipy.linalg  # on use: loading a model needs no scipy

        b0, b1 = self._crossing_pencil
        with np.errstate(divide="ignore", invalid="ignore"):
            speeds = scipy.linalg.eigvals(b0, -b1)
        speeds = speeds[np.isfinite(speeds)]
        real = speeds.real[np.abs(speeds.imag) <= _CANDIDATE_IMAG * np.abs(speeds.real)]
        return np.unique(real[(real > low) & (real < high)])

    def _state_slope(self) -> np.ndarray:
        """dS/dV: only the damping block, -M^-1 C_1."""
        n = self.model.size
        slope = np.zeros((2 * n, 2 * n))
        slope[n:, n:] = -self._damping1
        return slope

    def _largest_real(self, speed: float) -> float:
        return float(self.growth_rate(speed)[0])

    def _refine_crossing(self, low: float, high: float, guess: float | None) -> float:
        """Brent's method on g within [low, high] (which brackets a sign change); a
        tight bracket around a known candidate is tried first (fewer evaluations)."""
        from scipy.optimize import brentq  # on use: loading a model needs no scipy

        if guess is not None:
            width = _TIGHT_BRACKET * guess + SPEED_TOLERANCE
            a, b = max(low, guess - width), min(high, guess + width)
            if (self._largest_real(a) > 0.0) != (self._largest_real(b) > 0.0):
                low, high = a, b
        return brentq(self._largest_real, low, high, xtol=SPEED_TOLERANCE)

    def _refine_in_batches(self, brackets: list[tuple[float, float]]) -> list[float]:
        """Window edges in brackets [low, high] (each a sign change of g), all brackets
        of a search together in two batched calls: g on 17 Chebyshev points of every
        bracket, the root of each interpolant in its sub-bracket that changes sign, then
        g on both sides of every such root at SPEED_TOLERANCE / 2 (the state matrix at
        the root is kept for :meth:`describe`); where those do not straddle it (g not
        smooth enough there), Brent's method on the sub-bracket. Within SPEED_TOLERANCE
        of the edge either way."""
        from numpy.polynomial import chebyshev
        from scipy.optimize import brentq

        if not brackets:
            return []
        x = np.cos(np.pi * np.arange(_BATCH_POINTS)[::-1] / (_BATCH_POINTS - 1))
        low, high = (np.array(ends) for ends in zip(*brackets))
        speeds = low[:, None] + 0.5 * (high - low)[:, None] * (1.0 + x)
        speeds[:, 0], speeds[:, -1] = low, high
        g = self.growth_rate(speeds.ravel()).reshape(speeds.shape)
        found: list[float | None] = []
        narrowed = []
        for i in range(len(brackets)):
            k = int(np.flatnonzero((g[i, :-1] > 0.0) != (g[i, 1:] > 0.0))[0])
            narrowed.append((float(speeds[i, k]), float(speeds[i, k + 1])))
            roots = chebyshev.chebroots(chebyshev.chebfit(x, g[i], _BATCH_POINTS - 1))
            inside = [v for v in (low[i] + 0.5 * (high[i] - low[i]) * (1.0 + r.real)
                                  for r in roots if abs(r.imag) < 1e-9)
                      if narrowed[i][0] <= v <= narrowed[i][1]]
            found.append(float(inside[0]) if inside else None)
        guessed = [i for i, v in enumerate(found) if v is not None]
        if guessed:
            guess = np.array([found[i] for i in guessed])
            matrices = self.state_matrices(np.concatenate(
                [guess - 0.5 * SPEED_TOLERANCE, guess + 0.5 * SPEED_TOLERANCE, guess]))
            g_ends = np.linalg.eigvals(matrices[:2 * len(guess)]).real.max(axis=-1)
            straddles = (g_ends[:len(guess)] > 0.0) != (g_ends[len(guess):] > 0.0)
            for i, ok, matrix in zip(guessed, straddles, matrices[2 * len(guess):]):
                if ok:
                    self._edge_matrices[found[i]] = matrix
                else:
                    found[i] = None
        return [v if v is not None else
                brentq(self._largest_real, *narrowed[i], xtol=SPEED_TOLERANCE)
                for i, v in enumerate(found)]

    def describe(self, speed: float, at_range_start: bool = False,
                 at_set_boundary: bool = False) -> CriticalPoint:
        """The critical eigenvalue and mode at ``speed`` [m/s] (an onset)."""
        matrix = self._edge_matrices.get(speed)
        if matrix is None:
            matrix = self.state_matrices(speed)[0]
        values, vectors = np.linalg.eig(matrix)
        candidates = np.flatnonzero(values.imag >= 0.0)
        pick = candidates[np.argmax(values.real[candidates])]
        q = vectors[: self.model.size, pick]
        q = q / np.linalg.norm(q)
        big = np.argmax(np.abs(q))
        q = q * (np.abs(q[big]) / q[big])
        by_frequency = candidates[np.argsort(values.imag[candidates], kind="stable")]
        return CriticalPoint(
            speed=float(speed),
            eigenvalue=complex(values[pick]),
            modal_vector=q,
            labels=self.model.labels,
            branch=int(np.flatnonzero(by_frequency == pick)[0]),
            branch_growth=values.real[by_frequency],
            at_range_start=at_range_start,
            at_set_boundary=at_set_boundary,
        )


def _growth(matrices: np.ndarray) -> np.ndarray:
    """Largest real part of the eigenvalues of each state matrix (k, 2n, 2n)."""
    return np.linalg.eigvals(matrices).real.max(axis=-1)


def characteristic_polynomials(matrices: np.ndarray) -> np.ndarray:
    """Coefficients of det(s I - S) for a batch of square matrices S, shape (k, n + 1),
    highest power first (the first is 1), by the Faddeev-LeVerrier recursion.

    The recursion loses accuracy as n grows; for the state matrices here (n = 2 x the
    mode count, scaled to unit largest entry by the caller) it serves only the sign
    test of :func:`routh_hurwitz_unstable`, which checks its own cancellation.
    """
    count, n = matrices.shape[0], matrices.shape[-1]
    transposed = np.ascontiguousarray(matrices.transpose(0, 2, 1)).reshape(count, n * n)
    coefficients = np.empty((count, n + 1))
    coefficients[:, 0] = 1.0
    power = np.zeros_like(matrices)
    for k in range(1, n + 1):
        if k > 1:
            power = matrices @ power
        flat = power.reshape(count, n * n)
        flat[:, :: n + 1] += coefficients[:, k - 1, None]  # + c_(k-1) I
        coefficients[:, k] = -np.einsum("ki,ki->k", transposed, flat) / k  # -tr(S P) / k
    return coefficients


def routh_hurwitz_unstable(matrices: np.ndarray, cancellation: float = ROUTH_CANCELLATION
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Whether each real matrix of a batch has an eigenvalue with positive real part.

    The Routh array of the characteristic polynomial (leading coefficient 1): all
    roots lie in the open left half-plane exactly when its first column is positive.
    Each matrix is scaled to unit largest entry first (the signs are unchanged).

    Returns:
        (unstable, certain): bool arrays of shape (k,). ``certain`` is False where a
        first-column entry is the difference of two terms that cancel to less than
        ``cancellation`` of their size (a root close to the imaginary axis, or a
        chance near-zero entry), or where a division by zero occurred: there the
        answer is unreliable and the caller must decide otherwise.
    """
    scale = np.abs(matrices).max(axis=(-2, -1))
    scaled = matrices / np.where(scale > 0.0, scale, 1.0)[:, None, None]
    coefficients = characteristic_polynomials(scaled)
    degree = coefficients.shape[1] - 1
    upper = [coefficients[:, j] for j in range(0, degree + 1, 2)]
    lower = [coefficients[:, j] for j in range(1, degree + 1, 2)]
    positive = lower[0] > 0.0
    certain = np.isfinite(coefficients).all(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(degree - 1):
            ratio = upper[0] / lower[0]
            terms = [ratio * lower[j] if j < len(lower) else 0.0
                     for j in range(1, len(upper))]
            following = [upper[j] - terms[j - 1] for j in range(1, len(upper))]
            certain &= np.abs(following[0]) >= cancellation * (
                np.abs(upper[1]) + np.abs(terms[0]))
            upper, lower = lower, following
            positive &= lower[0] > 0.0
    return ~positive, certain


def _bialternate_sum(matrix: np.ndarray) -> np.ndarray:
    """Matrix of X -> S X + X S^T on antisymmetric X (basis e_p e_q^T - e_q e_p^T, p < q).

    Its eigenvalues are lambda_i + lambda_j (i < j) for the eigenvalues lambda of S.
    """
    size = matrix.shape[0]
    p, q = np.triu_indices(size, 1)
    basis = np.zeros((len(p), size, size))
    basis[np.arange(len(p)), p, q] = 1.0
    basis[np.arange(len(p)), q, p] = -1.0
    image = matrix @ basis + basis @ matrix.T
    return image[:, p, q].T
