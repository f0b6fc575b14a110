"""The wind along the span: height profile, local Reynolds number, local inclination.

The paper applies one wind speed U = k_v(1/2) V and the chord's inclination to the whole
stay. Here (derivation in ``doc/wind_along_span.md``) each point s of the static shape
sees its own wind:

- U(s) = k_v(s) V, k_v(s) the profile factor (:class:`.wind_profile.WindProfile`) at the
  height of the static shape at s (lower anchorage height plus the catenary's rise);
- the cable axis at s is the catenary's tangent, inclined phi(s) (``local_inclination``)
  instead of the chord's phi, so alpha(s) and beta(s) follow from phi(s) as the chord's
  angles follow from phi;
- Re(s) = U(s) b / nu.

The aerodynamic damping of the Galerkin model is the integral over s of the local 2 x 2
matrix A(s) of :func:`aero.damping_matrix_from_values` (Reynolds term included):

    C_a,ij(V) = V rho b / (2 m omega0) integral_0^1 k_v(s) / cos beta(s)
                A(s)[f_i, f_j] psi_i(s) psi_j(s) ds.

Coefficient sets along the span. Each point takes the set the package's priority rule
gives it (:class:`.directions.DirectionProblem`): the first whose box holds the point's own
|beta(s)| and Re(s). The span is cut where the deciding set changes (a yaw edge: fixed for a
direction; a Reynolds-number edge: it moves with V), and each piece is integrated exactly
through running integrals (:class:`SpanDamping`), so the damping and V_cr move
continuously with the direction and the speed as the pieces do. A speed is assessed only where every
point has a set (checked at the collocation nodes, the midpoints of the yaw pieces and
mid-span); no set is ever read outside its box. Why this is the conservative reading is in
the derivation page.

With a flat profile and the chord's inclination the integral is k_v / cos beta A P_ij, the
uniform model's matrix (:meth:`.galerkin.GalerkinModel.aero_damping`), to quadrature
rounding; the uniform model itself never comes here (it keeps its own arithmetic, bit for
bit).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .aero import AeroCoefficients, damping_matrix_from_values, wind_angles
from .catenary import StaticConfiguration
from .galerkin import GalerkinModel
from .modes import ChebyshevGrid
from .span_moments import MomentGrid, by_interval, constant_table, folded
from .wind_profile import WindProfile

NO_SET = -1  # owner index where no set holds a point
REFERENCE_POINT = 0.5  # nondimensional abscissa of the paper's k_v(1/2)
_YAW_SAMPLES = 1025  # points along the span where a yaw edge is looked for
_ROOT_STEPS = 60  # at most, locating an edge along the span (8 to 12 suffice)
_ROOT_TOLERANCE = 4e-16  # relative step on the abscissa of an edge: converged
_FINE_POINTS = 1025  # samples of log10 Re along the span, where its crossings are found
_LEAST_SPEED = 1e-30  # m/s: V = 0 read as this in log10 V (the held calm coefficients)
_SINGLE_KEPT = 16  # single-speed results kept per direction
_KEPT_GRIDS = 64  # arrays of k_v(s), phi(s) kept per stay (the check points vary a little)


@dataclass(frozen=True)
class WindModel:
    """How the wind varies along the span of a stay.

    Attributes:
        speed_factor: k_v of the uniform model (the paper's); None with a profile.
        profile: the height profile, or None (uniform).
        local_inclination: True takes alpha(s), beta(s) from the local tangent of the
            static shape instead of the chord.
    """

    speed_factor: float | None = None
    profile: WindProfile | None = None
    local_inclination: bool = False

    def __post_init__(self) -> None:
        if (self.speed_factor is None) == (self.profile is None):
            raise InputError("a wind model has either a uniform speed_factor or a profile")

    @property
    def kind(self) -> str:
        """"uniform" or "profile"."""
        return "uniform" if self.profile is None else "profile"

    @property
    def along_span(self) -> bool:
        """True when the wind changes along the span (profile or local inclination)."""
        return self.profile is not None or self.local_inclination

    @property
    def label(self) -> str:
        """"uniform", "profile", "uniform+inclination" or "profile+inclination" (the names
        of ``aero-compare --wind-model``)."""
        return self.kind + ("+inclination" if self.local_inclination else "")

    def to_json(self) -> dict:
        """The wind model as the model file records it."""
        return {"kind": self.kind, "speed_factor": self.speed_factor,
                "profile": None if self.profile is None else self.profile.to_json(),
                "local_inclination": self.local_inclination}


class SpanWind:
    """The wind seen along one stay: heights, speed factors and tangent angles over s.

    Args:
        static: the stay's catenary.
        wind: the wind model (must vary along the span).
        grid: the collocation grid of the mode shapes.
        shapes: mode label -> nodal values psi(s_j) on ``grid``.

    Raises:
        InputError: the stay dips to or below the ground (no profile there).
    """

    def __init__(self, static: StaticConfiguration, wind: WindModel, grid: ChebyshevGrid,
                 shapes: Mapping[str, np.ndarray]) -> None:
        self.static = static
        self.wind = wind
        self.grid = grid
        self._shapes = {k: np.asarray(v, dtype=float) for k, v in shapes.items()}
        self._moment_grids: dict[int, MomentGrid] = {}
        self._moment_psi: dict[tuple, np.ndarray] = {}
        # k_v(s) and phi(s) do not depend on the wind direction: kept per grid of s (the
        # fine, yaw and moment grids recur at every direction of a table)
        self._along: dict[tuple, object] = {}
        self.speed_factors(np.linspace(0.0, 1.0, 257))  # refuses a stay below the ground

    # -- the wind along the span ---------------------------------------------------

    def heights(self, s: np.ndarray) -> np.ndarray:
        """Height [m] above ground of the static shape at nondimensional arc length s."""
        if self.wind.profile is None:
            raise InputError("a uniform wind has no heights")
        _, rise = self.static.position(np.asarray(s, dtype=float) * self.static.cable.cable_length)
        return self.wind.profile.lower_anchorage_height + rise

    def speed_factors(self, s: np.ndarray) -> np.ndarray:
        """k_v(s) = U(s) / V [-] at nondimensional arc lengths s (do not modify the
        result: grids that recur are computed once)."""
        s = np.asarray(s, dtype=float)
        if self.wind.profile is None:
            return np.full(s.shape, float(self.wind.speed_factor))
        return self._kept("k_v", s, lambda x: self.wind.profile.factor(self.heights(x)))

    def inclinations(self, s: np.ndarray) -> np.ndarray:
        """Inclination [rad] of the cable axis at s: the tangent's with
        ``local_inclination``, else the chord's (do not modify the result)."""
        s = np.asarray(s, dtype=float)
        if not self.wind.local_inclination:
            return np.full(s.shape, self.static.cable.chord_inclination)
        return self._kept("phi", s, lambda x: self.static.tangent_angle(
            x * self.static.cable.cable_length))

    def _kept(self, name: str, s: np.ndarray, compute) -> np.ndarray:
        """``compute(s)``, kept for arrays of s of 16 points or more (the grids; the
        root finders' few points vary from call to call), at most _KEPT_GRIDS of them."""
        key = (name, s.tobytes())
        if s.size < 16 or (key not in self._along and len(self._along) >= _KEPT_GRIDS):
            return compute(s)
        if key not in self._along:
            kept = np.asarray(compute(s))
            kept.setflags(write=False)
            self._along[key] = kept
        return self._along[key]

    @property
    def reference_speed_factor(self) -> float:
        """k_v at mid-span, the paper's k_v(1/2)."""
        return float(self.speed_factors(np.array([REFERENCE_POINT]))[0])

    def wind_angles_at(self, theta: float, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(alpha(s), beta(s)) [rad] of the horizontal wind at paper angle ``theta`` [rad]."""
        phi = self.inclinations(s)
        local = np.stack([-math.sin(theta) * np.cos(phi), math.sin(theta) * np.sin(phi),
                          np.full(phi.shape, math.cos(theta))], axis=-1)
        return wind_angles(local)

    def shape_values(self, labels: Sequence[str], s: np.ndarray) -> np.ndarray:
        """Mode shapes psi(s) of ``labels`` at arc lengths s, shape (len(labels), len(s))
        (barycentric interpolation of the collocation polynomial)."""
        ratio = self.grid.interpolation(s)
        try:
            table = np.stack([self._shapes[label] for label in labels])
        except KeyError as exc:
            raise InputError(f"mode {exc.args[0]} has no shape in this stay's wind") from None
        return table @ ratio.T

    def moment_grid(self, labels: Sequence[str]) -> MomentGrid:
        """The Chebyshev grid of the running integrals for modes ``labels``: order 24 plus
        12 per half-wave of the highest mode (a product of two shapes has twice its
        half-waves), within [48, twice the collocation order]. On the shipped stay order 48
        and 64 give V_cr and window tops within 1e-13 m/s (32: 1e-11, 24: 3e-8)."""
        order = self._moment_order(labels)
        if order not in self._moment_grids:
            self._moment_grids[order] = MomentGrid.of_order(order)
        return self._moment_grids[order]

    def _moment_order(self, labels: Sequence[str]) -> int:
        highest = max(int(label[1:]) for label in labels)
        return int(min(max(48, 24 + 12 * highest), 2 * (len(self.grid.nodes) - 1)))

    def moment_shapes(self, labels: Sequence[str]) -> np.ndarray:
        """Mode shapes of ``labels`` on the moment grid, (nodes, len(labels))."""
        key = (self._moment_order(labels), tuple(labels))
        if key not in self._moment_psi:
            self._moment_psi[key] = self.shape_values(
                labels, self.moment_grid(labels).nodes).T
        return self._moment_psi[key]

    def damping(self, galerkin: GalerkinModel, coefficient_sets: Sequence[AeroCoefficients],
                theta: float, *, diameter: float, kinematic_viscosity: float | None = None,
                reynolds_term: bool = True) -> SpanDamping:
        """The along-span aerodynamic damping of ``galerkin`` at wind angle ``theta``."""
        return SpanDamping(self, galerkin, coefficient_sets, theta, diameter=diameter,
                           kinematic_viscosity=kinematic_viscosity,
                           reynolds_term=reynolds_term)


class SpanDamping:
    """C_a / V of one Galerkin model at one wind direction, integrated along the span.

    Call it with reference speeds V [m/s], shape (k,), for the modal aerodynamic damping
    per unit reference speed, shape (k, n, n) (nondimensional time, as
    :meth:`.galerkin.GalerkinModel.aero_damping` times k_v): the damping source of
    :class:`.stability.StabilityProblem` with ``modal=True``.

    How. On a piece of the span where one set decides and its Reynolds number stays
    within one interval of its table, each coefficient value is sum_q a_q(beta(s))
    P_q(log10 V + rho(s)) with P_q a cubic (:meth:`.coefficients.AeroCoefficients.
    reynolds_decomposition`) and rho(s) = log10(Re(s) / V). Expanding the cubic in powers
    of rho(s) - rho(1/2) leaves integrals of smooth functions of s alone, whose running
    integrals are built once per direction (spectral integration on a Chebyshev grid).
    Each table interval's cubics are folded into the running integrals once per direction
    (:func:`.span_moments.folded`). A speed then costs the cuts (where log10 V + rho(s)
    crosses a table break or a validity edge, and the yaw edges), and per piece one
    product of an interpolation-row difference with its interval's folded integrals and a
    cubic in the shift (:func:`.span_moments.by_interval`, all pieces of all speeds of a
    call at once): exact to rounding, continuous in V, and cheap enough for a precompute.

    Attributes:
        yaw_cuts: abscissas in (0, 1) where |beta(s)| reaches a yaw edge of some set.
        constant: the damping per unit speed (n, n) when no set depends on the Reynolds
            number or has a Reynolds box (the damping is then affine in V), else None.
    """

    def __init__(self, span: SpanWind, galerkin: GalerkinModel,
                 coefficient_sets: Sequence[AeroCoefficients], theta: float, *,
                 diameter: float, kinematic_viscosity: float | None = None,
                 reynolds_term: bool = True) -> None:
        self.span = span
        self.galerkin = galerkin
        self.sets = tuple(coefficient_sets)
        self.theta = float(theta)
        self._values = 6 if reynolds_term else 4
        # Re in the total basis per unit speed at the cable, b / nu, per set
        self._reynolds_per_speed = [diameter / c.viscosity(kinematic_viscosity)
                                    for c in self.sets]
        self._shared: dict = {}
        self._single: dict[float, np.ndarray] = {}  # results at one speed, by V
        self._grid = span.moment_grid(galerkin.labels)
        self._start_row, self._end_row = self._grid.interpolation(np.array([0.0, 1.0]))
        self.yaw_cuts = self._yaw_cuts()
        # which sets are valid by yaw on each piece between yaw cuts (constant there)
        edges = np.concatenate([[0.0], self.yaw_cuts, [1.0]])
        _, beta = span.wind_angles_at(self.theta, 0.5 * (edges[:-1] + edges[1:]))
        self._yaw_valid = [np.asarray(c.is_valid(beta), dtype=bool) for c in self.sets]
        # a set that no yaw piece admits decides nowhere on the span at any speed: it
        # needs no running integrals, and its Reynolds edges cut nothing
        self._moments = [self._running_integrals(k) if self._yaw_valid[k].any() else None
                         for k in range(len(self.sets))]
        # every set's tables in one list (a piece names its table by one index)
        self._tables: list[np.ndarray] = []
        self._table_offsets = []
        for moments in self._moments:
            self._table_offsets.append(len(self._tables))
            if moments is not None:
                self._tables += (list(moments["folded"]) if moments["pieces"] is not None
                                 else [constant_table(moments["running"].reshape(
                                     len(self._grid.nodes), -1))])
        self.constant = None
        if not any(c.has_reynolds or c.has_reynolds_box for c in self.sets):
            self.constant = self(np.array([1.0]))[0]

    # -- which set holds where --------------------------------------------------------

    def _angles(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(alpha(s), beta(s)) at this direction, kept for the grids of 16 points or more
        (the yaw samples and the fine table are one grid; the moment grid recurs)."""
        if s.size < 16:
            return self.span.wind_angles_at(self.theta, s)
        key = ("angles", s.tobytes())
        if key not in self._shared:
            angles = self.span.wind_angles_at(self.theta, s)
            for values in angles:
                values.setflags(write=False)  # shared: read only
            self._shared[key] = angles
        return self._shared[key]

    def _yaw_cuts(self) -> np.ndarray:
        s = np.linspace(0.0, 1.0, _YAW_SAMPLES)
        _, beta = self._angles(s)
        cuts = []
        for coefficients in self.sets:
            for edge in coefficients.valid_beta:
                gap = np.abs(beta) - edge
                k = np.flatnonzero((gap[:-1] < 0.0) != (gap[1:] < 0.0))
                if len(k):  # the edge is crossed somewhere on the span
                    cuts.append(_root(lambda x, e=edge: np.abs(
                        self.span.wind_angles_at(self.theta, x)[1]) - e, s[k], s[k + 1]))
        return np.unique(np.concatenate([np.zeros(0), *cuts]))

    def _reynolds_per_unit(self, index: int, s: np.ndarray, beta: np.ndarray,
                           speed_factor: np.ndarray | None = None) -> np.ndarray:
        """Re in set ``index``'s basis per unit reference speed [s/m] at points s (with
        yaw ``beta`` and, if known, k_v there)."""
        if speed_factor is None:
            speed_factor = self.span.speed_factors(s)
        per = speed_factor * self._reynolds_per_speed[index]
        if self.sets[index].basis == "normal":
            per = per * np.cos(beta)
        return per

    def _log_reynolds_per_unit(self, index: int, s: np.ndarray) -> np.ndarray:
        """rho(s) = log10 of set ``index``'s Re per unit reference speed at points s."""
        beta = self._angles(s)[1]
        with np.errstate(divide="ignore"):
            return np.log10(self._reynolds_per_unit(index, s, beta))

    def _speed_box(self, index: int, per: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reference speeds [m/s] (low, high) at which set ``index`` holds points whose
        Reynolds number per unit speed is ``per`` (yaw not checked)."""
        c = self.sets[index]
        if not c.has_reynolds_box:
            return np.zeros(per.shape), np.full(per.shape, math.inf)
        lo, hi = c.valid_reynolds
        positive = per > 0.0
        safe = np.where(positive, per, 1.0)
        high = np.where(positive, hi / safe, math.inf)
        low = np.zeros(per.shape) if c.hold_below_reynolds else np.where(
            positive, lo / safe, math.inf)
        return low, high

    def _owners(self, speeds: np.ndarray, beta: np.ndarray, per: Sequence[np.ndarray]
                ) -> np.ndarray:
        """Deciding set per point: the priority rule on reference speeds ``speeds``
        [m/s], the points' yaw ``beta`` and their Reynolds numbers per unit speed ``per``
        (one array per set), all broadcast together."""
        speeds = np.asarray(speeds, dtype=float)
        out = np.full(np.broadcast_shapes(speeds.shape, beta.shape), NO_SET, dtype=np.int64)
        for index, c in enumerate(self.sets):
            low, high = self._speed_box(index, per[index])
            holds = c.is_valid(beta) & (speeds >= low) & (speeds <= high)
            out = np.where((out == NO_SET) & holds, index, out)
        return out

    def owners(self, speed: float, s: np.ndarray) -> np.ndarray:
        """Index of the set deciding at each point s at reference speed V [m/s]
        (:data:`NO_SET` where none holds)."""
        s = np.asarray(s, dtype=float)
        _, beta = self.span.wind_angles_at(self.theta, s)
        per = [self._reynolds_per_unit(k, s, beta) for k in range(len(self.sets))]
        return self._owners(np.array(speed), beta, per)

    def check_points(self) -> np.ndarray:
        """Where the assessment of a speed is checked: the collocation nodes, the middle
        of every yaw piece and mid-span."""
        edges = np.concatenate([[0.0], self.yaw_cuts, [1.0]])
        return np.unique(np.concatenate([self.span.grid.nodes, 0.5 * (edges[:-1] + edges[1:]),
                                         [REFERENCE_POINT]]))

    def assessed_ranges(self) -> list[tuple[float, float]]:
        """Reference speed intervals [m/s] (closed, increasing) at which every checked
        point has a deciding set."""
        points = self.check_points()
        _, beta = self.span.wind_angles_at(self.theta, points)
        lows, highs = [], []
        for k, c in enumerate(self.sets):
            low, high = self._speed_box(k, self._reynolds_per_unit(k, points, beta))
            holds = c.is_valid(beta) & (low <= high)
            lows.append(np.where(holds, low, math.inf))
            highs.append(np.where(holds, high, -math.inf))
        return _covered(np.array(lows), np.array(highs))

    def reference_boxes(self) -> tuple[tuple[int, ...], list[tuple[float, float]], list[float]]:
        """At mid-span: the sets valid by yaw (priority order), their speed boxes [m/s]
        and the speed below which each holds its coefficients (0 if it does not)."""
        point = np.array([REFERENCE_POINT])
        _, beta = self.span.wind_angles_at(self.theta, point)
        valid, boxes, held = [], [], []
        for index, c in enumerate(self.sets):
            if bool(c.is_valid(beta[0])):
                per = self._reynolds_per_unit(index, point, beta)
                low, high = self._speed_box(index, per)
                valid.append(index)
                boxes.append((float(low[0]), float(high[0])))
                held.append(float(c.valid_reynolds[0] / per[0])
                            if c.hold_below_reynolds and per[0] > 0.0 else 0.0)
        return tuple(valid), boxes, held

    # -- the running integrals ------------------------------------------------------

    def _density(self) -> tuple[np.ndarray, np.ndarray]:
        """(beta, T) on the moment grid, shared by the sets: T_m(s) = k_v / cos beta
        basis_m[f_i, f_j] psi_i psi_j, shape (g, m, n, n)."""
        if "density" not in self._shared:
            s = self.span.moment_grid(self.galerkin.labels).nodes
            alpha, beta = self._angles(s)
            basis = damping_matrix_from_values(alpha[:, None], beta[:, None], *np.eye(6))
            f = self.galerkin.families
            modal = basis[:, :self._values][:, :, f[:, None], f[None, :]]  # (g, m, n, n)
            psi = self.span.moment_shapes(self.galerkin.labels)  # (g, n)
            scale = self.span.speed_factors(s) / np.cos(beta)
            self._shared["density"] = beta, modal * (
                scale[:, None, None] * psi[:, :, None] * psi[:, None, :])[:, None]
        return self._shared["density"]

    def _log_shape(self, basis: str) -> dict:
        """log10 of k_v(s) (times cos beta(s) in the normal basis) on the fine table, its
        monotony (+1, -1, 0) and a cubic spline of it (None if not finite): rho(s) of a
        set in that basis less its constant log10(b / nu)."""
        key = ("shape", basis)
        # in the total basis rho(s) is log10 k_v(s), the same at every direction
        store = self.span._along if basis != "normal" else self._shared
        if key not in store:
            from scipy.interpolate import CubicSpline  # on use: loading a model needs none

            fine = np.linspace(0.0, 1.0, _FINE_POINTS)
            value = self.span.speed_factors(fine)
            if basis == "normal":
                value = value * np.cos(self._angles(fine)[1])
            with np.errstate(divide="ignore"):
                table = np.log10(value)
            steps = np.diff(table)
            finite = bool(np.all(np.isfinite(table)))
            # rho(s) is smooth (k_v, cos beta of a catenary): a cubic spline on the fine
            # table is exact to ~1e-15 and far cheaper than the wind angles
            store[key] = {
                "fine": table,
                "monotone": 1 if np.all(steps > 0.0) else -1 if np.all(steps < 0.0) else 0,
                "spline": CubicSpline(fine, table) if finite else None}
        return store[key]

    def _running_integrals(self, index: int) -> dict:
        """Set ``index``'s running integrals H[q, l](s) = int_0^s sum_m T_m a_mq
        (rho - rho(1/2))^l ds on the moment grid, with T_m(s) = k_v / cos beta
        basis_m[f_i, f_j] psi_i psi_j (basis_m: A of the m-th unit coefficient value,
        :func:`aero.damping_matrix_basis`), its cut targets (table breaks and validity
        edges in log10 Re) and its pieces."""
        grid = self.span.moment_grid(self.galerkin.labels)
        s = grid.nodes
        beta, density = self._density()
        c = self.sets[index]
        a, pieces = c.reynolds_decomposition(beta)
        a = a[:, :self._values]
        targets: list[float] = []
        if c.has_reynolds_box:
            lo, hi = c.valid_reynolds
            targets += [math.log10(hi)] + ([] if c.hold_below_reynolds else [math.log10(lo)])
        out = {"pieces": pieces}
        if c.has_reynolds_box or pieces is not None:
            out["rho0"] = float(self._log_reynolds_per_unit(index, np.array([REFERENCE_POINT]))[0])
            out["rho"] = self._log_reynolds_per_unit(index, s)
            shape = self._log_shape(c.basis)  # rho differs between sets by a constant
            offset = math.log10(self._reynolds_per_speed[index])
            out["fine_rho"] = shape["fine"] + offset
            out["fine_low"], out["fine_high"] = out["fine_rho"].min(), out["fine_rho"].max()
            out["monotone"] = shape["monotone"]
            out["offset"] = offset
            out["rho_spline"] = (None if shape["spline"] is None else
                                 lambda x, spline=shape["spline"]: spline(x) + offset)
        mixed = np.einsum("gmq,gmij->gqij", a, density)
        if pieces is None:
            integrand = mixed[:, :, None]
        else:
            targets += list(pieces.breaks[1:-1])
            powers = (out["rho"] - out["rho0"])[:, None] ** np.arange(4)  # (g, l)
            integrand = mixed[:, :, None] * powers[:, None, :, None, None]
        n = self.galerkin.size
        running = grid.cumulative @ integrand.reshape(len(s), -1)
        out["running"] = running.reshape((len(s),) + integrand.shape[1:3] + (n, n))
        if pieces is not None:
            out["folded"] = folded(pieces.coefficients,
                                    out["running"].reshape(len(s), -1, 4, n * n))
        out["targets"] = np.array(sorted(set(targets)))
        return out

    # -- one speed after another ------------------------------------------------------

    def piece_edges(self, speeds: np.ndarray) -> np.ndarray:
        """The span's pieces at each speed, as edges (k, c + 2) from 0 to 1: the yaw cuts
        and every point where log10 V + rho(s) of some set crosses one of its table breaks
        or validity edges, sorted; rows with fewer cuts are padded with 1 (pieces of no
        width). A break crossed twice between two nodes of the moment grid is not seen."""
        speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
        log_speed = np.log10(np.maximum(speeds, _LEAST_SPEED))
        rows, cuts = [], []
        for index, moments in enumerate(self._moments):
            if moments is None or not len(moments["targets"]):
                continue
            row, target = np.nonzero(
                (log_speed[:, None] + moments["fine_low"] <= moments["targets"][None, :])
                & (moments["targets"][None, :] <= log_speed[:, None] + moments["fine_high"]))
            if len(row):
                wanted = moments["targets"][target] - log_speed[row]  # rho at the cut
                found, cut = self._crossings(index, moments, wanted)
                rows.append(row[found])
                cuts.append(cut)
        row = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
        cut = np.concatenate(cuts) if cuts else np.zeros(0)
        per_row = np.bincount(row, minlength=len(speeds))
        width = len(self.yaw_cuts) + int(per_row.max(initial=0))
        edges = np.ones((len(speeds), width + 2))
        edges[:, 0] = 0.0
        edges[:, 1:1 + len(self.yaw_cuts)] = self.yaw_cuts
        if len(row):
            if len(rows) > 1:  # one set's cuts come row by row already; the row is sorted
                order = np.argsort(row, kind="stable")  # below, so only rows need order
                row, cut = row[order], cut[order]
            rank = np.arange(len(row)) - np.searchsorted(row, row)
            edges[row, 1 + len(self.yaw_cuts) + rank] = cut
        return np.sort(edges, axis=1)

    def _crossings(self, index: int, moments: dict, wanted: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Abscissas where rho(s) of set ``index`` equals each value of ``wanted``:
        (which of ``wanted``, repeated per crossing; the abscissas). A monotone rho (the
        usual case: k_v and cos beta grow up the span) is inverted on its fine table and
        polished by one Newton step on the exact function; otherwise every sign change
        on the fine table is refined by regula falsi."""
        fine = moments["fine_rho"]
        h = 1.0 / (len(fine) - 1)
        if moments["monotone"]:
            ascending = fine if moments["monotone"] > 0 else fine[::-1]
            cell = _clip(np.searchsorted(ascending, wanted) - 1, 0, len(fine) - 2)
            if moments["monotone"] < 0:
                cell = len(fine) - 2 - cell
            slope = (fine[cell + 1] - fine[cell]) / h
            s = _clip(cell * h + (wanted - fine[cell]) / slope, cell * h, (cell + 1) * h)
            s = s - (self._rho(index, moments, s) - wanted) / slope
            return np.arange(len(wanted)), _clip(s, 0.0, 1.0)
        gap = fine[None, :] - wanted[:, None]
        which, cell = np.nonzero((gap[:, :-1] < 0.0) != (gap[:, 1:] < 0.0))
        if not len(which):
            return which, np.zeros(0)
        target = wanted[which]
        return which, _root(lambda x: self._rho(index, moments, x) - target,
                            cell * h, (cell + 1) * h)

    def _rho(self, index: int, moments: dict, s: np.ndarray) -> np.ndarray:
        """rho(s) of set ``index`` from its spline (exact where the spline is absent)."""
        spline = moments.get("rho_spline")
        return spline(s) if spline is not None else self._log_reynolds_per_unit(index, s)

    def _piece_owners(self, log_speed: np.ndarray, middle: np.ndarray
                      ) -> tuple[np.ndarray, list[np.ndarray | None]]:
        """Deciding set of pieces with middles ``middle`` at log10 V ``log_speed`` (one
        per piece): the priority rule of :meth:`owners`, with yaw validity from the yaw
        piece and log10 Re from the spline (a piece lies inside its cuts, so its middle
        decides it). Also log10 Re per unit speed at the middles, per set (None where the
        set does not depend on Re)."""
        yaw_piece = np.searchsorted(self.yaw_cuts, middle)
        owner = np.full(middle.shape, NO_SET, dtype=np.int64)
        rho = []
        shapes: dict[str, np.ndarray] = {}  # sets of one basis share the spline
        for index, c in enumerate(self.sets):
            moments = self._moments[index]
            if moments is None:  # valid on no yaw piece
                rho.append(None)
                continue
            if "rho0" not in moments:
                rho.append(None)
            elif moments["rho_spline"] is None:
                rho.append(self._rho(index, moments, middle))
            else:
                if c.basis not in shapes:
                    shapes[c.basis] = self._log_shape(c.basis)["spline"](middle)
                rho.append(shapes[c.basis] + moments["offset"])
            holds = self._yaw_valid[index][yaw_piece]
            if c.has_reynolds_box:
                y = log_speed + rho[index]
                low, high = (math.log10(r) for r in c.valid_reynolds)
                holds = holds & (y <= high) & ((y >= low) | c.hold_below_reynolds)
            owner = np.where((owner == NO_SET) & holds, index, owner)
        return owner, rho

    def pieces(self, speed: float) -> list[tuple[float, float, int]]:
        """The span cut where the deciding set changes at reference speed V [m/s]:
        [(s_from, s_to, set index), ...] covering [0, 1], neighbours of one set joined."""
        edges = np.unique(self.piece_edges(np.array([speed]))[0])
        middle = 0.5 * (edges[:-1] + edges[1:])
        owners, _ = self._piece_owners(np.full(middle.shape, math.log10(max(speed, _LEAST_SPEED))),
                                       middle)
        pieces: list[list] = []
        for low, high, owner in zip(edges[:-1], edges[1:], owners):
            if pieces and pieces[-1][2] == owner:
                pieces[-1][1] = float(high)
            else:
                pieces.append([float(low), float(high), int(owner)])
        return [(a, b, k) for a, b, k in pieces]

    def __call__(self, speeds: np.ndarray) -> np.ndarray:
        speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
        if len(speeds) == 1:  # an onset is described at the same speed several times
            key = float(speeds[0])
            if key not in self._single:
                if len(self._single) >= _SINGLE_KEPT:
                    self._single.pop(next(iter(self._single)))
                self._single[key] = self._damping(speeds)
            return self._single[key].copy()
        return self._damping(speeds)

    def _damping(self, speeds: np.ndarray) -> np.ndarray:
        n = self.galerkin.size
        if not len(speeds):
            return np.zeros((0, n, n))
        edges = self.piece_edges(speeds)
        wide = edges[:, 1:] > edges[:, :-1]  # the pieces (padding has no width)
        low, high = edges[:, :-1][wide], edges[:, 1:][wide]
        row = np.nonzero(wide)[0]
        middle = 0.5 * (low + high)
        log_speeds = np.log10(np.maximum(speeds, _LEAST_SPEED))
        owner, rho = self._piece_owners(log_speeds[row], middle)
        if np.any(owner == NO_SET):
            bad = speeds[row[np.flatnonzero(owner == NO_SET)[0]]]
            raise InputError(f"no coefficient set holds part of the span at V = {bad:g} m/s "
                             "(outside the assessed speeds)")
        # H(high) - H(low) as one product: the difference of the interpolation rows
        # (49 columns) is far cheaper than that of the integrals (hundreds). A speed's
        # pieces are consecutive, each starting where the one before ends (the first at
        # s = 0, the last ending at s = 1), so only the cuts are interpolated.
        starts = np.concatenate([[0], np.cumsum(wide.sum(axis=1))[:-1]])  # first pieces
        ends = np.append(starts[1:], len(high)) - 1  # last pieces
        at_high = np.empty((len(high), len(self._end_row)))
        at_high[ends] = self._end_row
        if len(high) > len(ends):
            cut = np.ones(len(high), dtype=bool)
            cut[ends] = False
            cut = np.flatnonzero(cut)
            at_high[cut] = self._grid.interpolation(high[cut])
        differences = np.empty_like(at_high)
        np.subtract(at_high[1:], at_high[:-1], out=differences[1:])
        differences[starts] = at_high[starts] - self._start_row
        # each piece's table (its set's, and its Reynolds interval's) and shift delta
        table = np.empty(len(owner), dtype=np.int64)
        delta = np.zeros(len(owner))
        for index, moments in enumerate(self._moments):
            mine = owner == index if moments is not None else None
            if mine is None or not mine.any():
                continue
            first = self._table_offsets[index]
            pieces = moments["pieces"]
            if pieces is None:
                table[mine] = first
                continue
            log_speed = log_speeds[row[mine]]
            y = log_speed + rho[index][mine]
            k = _clip(np.searchsorted(pieces.breaks, y, side="right") - 1, 0,
                      len(pieces.breaks) - 2)
            table[mine] = first + k
            delta[mine] = log_speed + moments["rho0"] - pieces.breaks[k]
        contribution = by_interval(differences, table, delta, self._tables, n * n)
        out = np.add.reduceat(contribution, starts, axis=0)
        return self.galerkin.aero_scale * out.reshape(len(speeds), n, n)


def _clip(values: np.ndarray, low, high) -> np.ndarray:
    """np.clip of values without NaN (the same result, without its per-call cost)."""
    return np.minimum(np.maximum(values, low), high)


def _root(function, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Roots of a continuous ``function`` (array in, array out, elementwise) in each
    bracket [low, high] whose ends differ in sign, all brackets at once: the Illinois
    variant of regula falsi (superlinear, never leaves its bracket), to rounding of s."""
    a, b = np.array(low, dtype=float), np.array(high, dtype=float)
    fa, fb = function(a), function(b)
    for _ in range(_ROOT_STEPS):
        with np.errstate(divide="ignore", invalid="ignore"):
            c = b - fb * (b - a) / (fb - fa)
        c = np.where(np.isfinite(c) & (c > np.minimum(a, b)) & (c < np.maximum(a, b)), c,
                     0.5 * (a + b))
        fc = function(c)
        crossed = (fc < 0.0) != (fb < 0.0)
        # the end kept twice in a row has its value halved (Illinois), so both ends move
        fa = np.where(crossed, fb, 0.5 * fa)
        a = np.where(crossed, b, a)
        step = np.abs(c - b)
        b, fb = c, fc
        a = np.where(fc == 0.0, c, a)  # on the root: the bracket closes
        if np.all((step <= _ROOT_TOLERANCE * (1.0 + np.abs(b))) | (fc == 0.0)):
            break
    return b


def _covered(low: np.ndarray, high: np.ndarray) -> list[tuple[float, float]]:
    """The closed intervals (increasing, apart) of the values V at which every column of
    ``low`` and ``high`` (sets, points) has a row with low <= V <= high (an empty box has
    low > high). Their ends are box ends, and between two consecutive box ends whether a
    value is covered does not change, so the ends and one value between each two decide."""
    boxes = low <= high
    ends = np.unique(np.concatenate([low[boxes], high[boxes]]))
    if not len(ends):
        return []
    between = np.where(np.isinf(ends[1:]), ends[:-1] + 1.0, 0.5 * (ends[:-1] + ends[1:]))
    values = np.empty(2 * len(ends) - 1)
    values[0::2], values[1::2] = ends, between
    covered = ((low[None] <= values[:, None, None]) & (values[:, None, None] <= high[None])
               ).any(axis=1).all(axis=1)
    # a run of covered values starts and ends at box ends (the boxes are closed)
    change = np.diff(np.concatenate([[False], covered, [False]]).astype(np.int8))
    return [(float(values[a]), float(values[b - 1]))
            for a, b in zip(np.flatnonzero(change == 1), np.flatnonzero(change == -1))]
