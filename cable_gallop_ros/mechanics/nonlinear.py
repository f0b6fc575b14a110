"""The nonlinear reduced model of paper eq. 10: stretching terms of eq. 3 and the force of eq. 7.

Units. Nondimensional time t~ = omega0 t (as :mod:`galerkin`), nondimensional abscissa
s = s_bar / l in [0, 1], modal amplitudes q in metres: v(s, t) = sum_v q_i psi_i(s)
along a2, w(s, t) = sum_w q_i psi_i(s) along a3 (psi normalised to integral psi^2 = 1).
The reduced model is

    M q'' + C_s q' + K q + n(q) = F(q')

with M, C_s, K those of the linear :class:`~.galerkin.GalerkinModel` (so the model is
the linear one at q = 0), n the quadratic and cubic elastic terms n2 + n3 and F the
generalised aerodynamic force (its constant part n0 removed, as the paper removes it:
the motion is about the mean-wind equilibrium).

Elastic terms. With the modal integrals a_i = integral kappa psi_i ds (v modes) and
B_ij = integral psi_i' psi_j' ds (same family), the dynamic strain of eq. 3 is

    eps(q) = e1 + e2,   e1 = -(a . q) / l,   e2 = q^T B q / (2 l^2).

The default form, ``"rederived"``, keeps the terms that the paper's stated approximations
(a1 ~ a1_bar + u', quasi-static axial motion, dynamic tension uniform along the span)
determine: the generalised force of the dynamic tension EA eps,

    n_k = eps (B q)_k - l a_k e2,

which is the gradient of the potential (l^2 / 2)(eps^2 - e1^2) (its quadratic part
is in K): the free undamped model conserves its energy exactly. The form ``"paper"``
adds the further terms as eq. 3 prints them (-2 kappa eps^2 / gamma, the nonlinear part
of -2 kappa eps tau / gamma, -kappa^2 eps v, gamma kappa (tau + eps)(v'^2 + w'^2)),
``"eq2"`` the same terms with the factors of the re-derivation from eq. 2 (1, 1, 0, 1/2).
Their size and the derivation are in ``doc/postcritical.md``. ``"none"`` drops every
elastic nonlinearity (a linear structure, only the force nonlinear): the model that
``synth-vibration`` integrates by default.

Aerodynamic force. The exact quasi-steady force of eq. 7 at every node of a force grid,
:func:`aero.nonlinear_force` (the project's one force law: relative wind, instantaneous
yaw and Reynolds number, the lift sign of the mean wind), minus its value at rest,
projected on the modes with Clenshaw-Curtis weights. The wind is uniform along the span
(U = k_v V) at the chord's inclination, as in the linear model. The coefficient set is
the one deciding at the mean wind; beyond its validity box the coefficients are held at
its limits (``hold_at_limits``), as in the vibration simulator. The option ``"cubic"``
replaces the local force law by its Taylor polynomial of degree 3 in the cable velocity
(paper eq. 8), whose coefficients are computed from eq. 7 (:func:`cubic_expansion`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .aero import AeroCoefficients, nonlinear_force
from .catenary import StaticConfiguration
from .galerkin import GalerkinModel
from .modes import ChebyshevGrid, LinearModes

ELASTIC_FORMS = ("rederived", "eq2", "paper", "none")
AERO_FORMS = ("exact", "cubic")
DEFAULT_FORCE_ORDER = 32
# Factors of the extra terms per form: (nonlinear kappa eps tau / gamma,
# kappa eps^2 / gamma, gamma kappa (tau + eps)(v'^2 + w'^2), kappa^2 eps v).
_EXTRA_FACTORS = {"rederived": (0.0, 0.0, 0.0, 0.0), "eq2": (1.0, 1.0, 0.5, 0.0),
                  "paper": (2.0, 2.0, 1.0, 1.0), "none": (0.0, 0.0, 0.0, 0.0)}
# Monomials v_dot^p w_dot^r of the cubic expansion (eq. 8), p + r = 1..3.
CUBIC_MONOMIALS = ((1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3))


@dataclass(frozen=True)
class ElasticTerms:
    """Quadratic and cubic elastic terms n2 + n3 of one Galerkin model (q in metres).

    Attributes:
        form: one of :data:`ELASTIC_FORMS`.
        length: cable length l [m].
        stretch: a_i = integral kappa psi_i ds [-] (zero for w modes).
        slope: B_ij = integral psi_i' psi_j' ds [-] (zero across families).
        prestress: c_i = integral kappa tau psi_i ds [-] (v modes).
        curvature2: G_ki = integral kappa^2 psi_k psi_i ds (v modes).
        local_tau, local: D_kij = integral kappa tau psi_k psi_i' psi_j' ds and
            E_kij = integral kappa psi_k psi_i' psi_j' ds (k a v mode, i, j one family).
    """

    form: str
    length: float
    stretch: np.ndarray
    slope: np.ndarray
    prestress: np.ndarray
    curvature2: np.ndarray
    local_tau: np.ndarray
    local: np.ndarray

    def strain(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(e1, e2): the linear and quadratic parts of the dynamic strain eps [-] at modal
        amplitudes q [m], shape (..., n)."""
        q = np.asarray(q, dtype=float)
        e1 = -(q @ self.stretch) / self.length
        e2 = ((q @ self.slope) * q).sum(-1) / (2.0 * self.length ** 2)
        return e1, e2

    def force(self, q: np.ndarray) -> np.ndarray:
        """n2(q, q) + n3(q, q, q) [m, per unit nondimensional time squared], shape (..., n)."""
        q = np.asarray(q, dtype=float)
        span = self.length
        e1, e2 = self.strain(q)
        eps = (e1 + e2)[..., None]
        bq = q @ self.slope.T
        out = eps * bq - span * self.stretch * e2[..., None]
        c_tau, c_sq, c_loc, c_g = _EXTRA_FACTORS[self.form]
        if self.form != "rederived":
            quad_tau = np.einsum("kij,...i,...j->...k", self.local_tau, q, q)
            quad = np.einsum("kij,...i,...j->...k", self.local, q, q)
            out = (out - c_tau * span * self.prestress * e2[..., None]
                   - c_sq * span * self.stretch * (e1 * e1 + 2.0 * e1 * e2)[..., None]
                   + c_loc / span * (quad_tau + e1[..., None] * quad)
                   - c_g * eps * (q @ self.curvature2.T))
        return out

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """d n / d q at q [m], shape (..., n, n) (row: equation, column: amplitude)."""
        q = np.asarray(q, dtype=float)
        span = self.length
        e1, e2 = self.strain(q)
        eps = (e1 + e2)[..., None, None]
        bq = q @ self.slope.T
        de1 = -self.stretch / span
        de2 = bq / span ** 2
        deps = de1 + de2
        out = (bq[..., :, None] * deps[..., None, :] + eps * self.slope
               - span * self.stretch[:, None] * de2[..., None, :])
        if self.form != "rederived":
            c_tau, c_sq, c_loc, c_g = _EXTRA_FACTORS[self.form]
            e1b, e2b = e1[..., None, None], e2[..., None, None]
            quad = np.einsum("kij,...i,...j->...k", self.local, q, q)
            gq = q @ self.curvature2.T
            d_sq = (2.0 * (e1b + e2b) * de1[None, :]  # d(e1^2 + 2 e1 e2)/dq
                    + 2.0 * e1b * de2[..., None, :])
            out = (out - c_tau * span * self.prestress[:, None] * de2[..., None, :]
                   - c_sq * span * self.stretch[:, None] * d_sq
                   + c_loc / span * (2.0 * np.einsum("kij,...j->...ki", self.local_tau, q)
                                  + quad[..., :, None] * de1[None, :]
                                  + 2.0 * e1b * np.einsum("kij,...j->...ki", self.local, q))
                   - c_g * (gq[..., :, None] * deps[..., None, :] + eps * self.curvature2))
        return out

    def energy(self, q: np.ndarray) -> np.ndarray:
        """The potential of the ``"rederived"`` terms, (l^2 / 2)(eps^2 - e1^2) [m^2], whose
        gradient is :meth:`force` for that form."""
        e1, e2 = self.strain(q)
        return 0.5 * self.length ** 2 * ((e1 + e2) ** 2 - e1 ** 2)


def elastic_terms(static: StaticConfiguration, in_plane: LinearModes,
                  out_of_plane: LinearModes, labels: tuple[str, ...] | list[str],
                  form: str = "rederived") -> ElasticTerms:
    """The elastic terms of eq. 3 projected on the modes ``labels`` (the Galerkin model's
    order), by Clenshaw-Curtis quadrature on the modes' collocation grid.

    Raises:
        InputError: an unknown form or a mode that was not computed.
    """
    if form not in ELASTIC_FORMS:
        raise InputError(f"unknown elastic form {form!r}: use one of {', '.join(ELASTIC_FORMS)}")
    grid = in_plane.grid
    shapes, families = _shapes(in_plane, out_of_plane, labels)
    slopes = shapes @ grid.differentiation.T
    s = grid.nodes
    kappa = static.nondimensional_curvature(s)
    tau = static.nondimensional_tension(s)
    in_v = families == 0
    same = families[:, None] == families[None, :]
    w = grid.weights
    stretch = np.where(in_v, shapes @ (kappa * w), 0.0)
    slope = np.where(same, (slopes * w) @ slopes.T, 0.0)
    prestress = np.where(in_v, shapes @ (kappa * tau * w), 0.0)
    curvature2 = np.where(in_v[:, None] & in_v[None, :], (shapes * kappa ** 2 * w) @ shapes.T,
                          0.0)
    triple = np.einsum("kx,ix,jx,x->kij", shapes, slopes, slopes, w * kappa)
    triple_tau = np.einsum("kx,ix,jx,x->kij", shapes, slopes, slopes, w * kappa * tau)
    mask = in_v[:, None, None] & same[None, :, :]
    if form == "none":  # a linear structure (synth-vibration's default): every term zero
        stretch, slope, mask = 0.0 * stretch, 0.0 * slope, np.zeros_like(mask)
    return ElasticTerms(form, float(static.cable.cable_length), stretch, slope, prestress,
                        curvature2, np.where(mask, triple_tau, 0.0), np.where(mask, triple, 0.0))


def _shapes(in_plane: LinearModes, out_of_plane: LinearModes, labels) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    shapes, families = [], []
    for label in labels:
        modes = in_plane if label[0] == "v" else out_of_plane
        k = int(label[1:]) - 1
        if k >= len(modes.frequencies):
            raise InputError(f"mode {label} was not computed")
        shapes.append(modes.shapes[k])
        families.append(0 if label[0] == "v" else 1)
    return np.array(shapes), np.array(families)


# ---------------------------------------------------------------------------
# The aerodynamic force


@dataclass(frozen=True)
class WindState:
    """The mean wind on the cable and the air it moves in.

    Attributes:
        n_local: unit wind vector (n.a1, n.a2, n.a3) of the mean wind.
        speed: wind speed at the cable U [m/s] (k_v V).
        coefficients: the coefficient set deciding at this mean wind.
        air_density: rho [kg/m^3]; diameter: b [m].
        kinematic_viscosity: nu [m^2/s] or None (the set's own).
    """

    n_local: np.ndarray
    speed: float
    coefficients: AeroCoefficients
    air_density: float
    diameter: float
    kinematic_viscosity: float | None = None

    def force(self, velocity: np.ndarray) -> np.ndarray:
        """Eq. 7 per unit length (f_v, f_w) [N/m] minus its value at rest, at cable
        velocities (v_dot, w_dot) [m/s], shape (..., 2)."""
        return self.exact_force(velocity) - self.rest_force

    def exact_force(self, velocity: np.ndarray) -> np.ndarray:
        """Eq. 7 per unit length (f_v, f_w) [N/m] at cable velocities [m/s], (..., 2)."""
        return nonlinear_force(self.n_local, velocity, self.speed, self.coefficients,
                               self.air_density, self.diameter, self.kinematic_viscosity,
                               hold_at_limits=True)

    @property
    def rest_force(self) -> np.ndarray:
        """Eq. 7 on the cable at rest [N/m] (the constant force n0 the model removes)."""
        cached = self.__dict__.get("_rest")
        if cached is None:
            cached = self.exact_force(np.zeros(2))
            object.__setattr__(self, "_rest", cached)
        return cached


def cubic_expansion(wind: WindState, radius: float | None = None) -> np.ndarray:
    """Taylor coefficients of eq. 7 in the cable velocity to third order (paper eq. 8).

    The local force is fitted, by least squares on a polar grid of velocities of radius
    ``radius`` [m/s] (default 2e-3 U), with a polynomial of degree 6; its terms of degree
    1-3 are the Taylor coefficients (the fit's higher terms absorb the truncation).

    Returns:
        c, shape (2, 9): c[j, m] multiplies v_dot^p w_dot^r of :data:`CUBIC_MONOMIALS`[m]
        in component j (0: a2, 1: a3) [N/m per (m/s)^(p + r)].
    """
    r = radius if radius is not None else 2e-3 * max(wind.speed, 1e-3)
    rings = r * np.array([0.25, 0.5, 0.75, 1.0])
    angles = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)
    points = np.concatenate([[[0.0, 0.0]]] + [
        np.stack([ring * np.cos(angles), ring * np.sin(angles)], -1) for ring in rings])
    degree = 6
    powers = [(p, d - p) for d in range(1, degree + 1) for p in range(d, -1, -1)]
    scaled = points / r
    design = np.stack([scaled[:, 0] ** p * scaled[:, 1] ** q for p, q in powers], -1)
    values = wind.force(points)
    fit, *_ = np.linalg.lstsq(design, values, rcond=None)
    out = np.zeros((2, len(CUBIC_MONOMIALS)))
    for m, (p, q) in enumerate(CUBIC_MONOMIALS):
        out[:, m] = fit[powers.index((p, q))] / r ** (p + q)
    return out


def cubic_force(coefficients: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """The cubic force law of eq. 8 (:func:`cubic_expansion`) at velocities [m/s],
    shape (..., 2) -> (..., 2) [N/m]."""
    velocity = np.asarray(velocity, dtype=float)
    v, w = velocity[..., 0], velocity[..., 1]
    monomials = np.stack([v ** p * w ** r for p, r in CUBIC_MONOMIALS], -1)
    return monomials @ coefficients.T


# ---------------------------------------------------------------------------
# The reduced model


@dataclass(frozen=True)
class NonlinearModel:
    """The reduced model of eq. 10 on the modes of a Galerkin model, without the wind.

    Attributes:
        galerkin: the linear model (M, K, C_s; its labels give the order of q).
        elastic: n2 + n3.
        reference_frequency: omega0 [rad/s]; mass_per_length: m [kg/m].
        force_nodes: s of the interior nodes of the force grid [-].
        force_weights: their Clenshaw-Curtis weights [-].
        force_shapes: psi_i at those nodes per family, shape (n, nodes, 2) (component
            f_i only): velocity at the nodes = omega0 q' @ force_shapes.
        span_nodes, span_shapes: a uniform grid over the span and psi_i there, shape
            (n, points) (for amplitudes along the span).
        static: the static state (for the tangent angle at a sensor).
    """

    galerkin: GalerkinModel
    elastic: ElasticTerms
    reference_frequency: float
    mass_per_length: float
    force_nodes: np.ndarray
    force_weights: np.ndarray
    force_shapes: np.ndarray
    span_nodes: np.ndarray
    span_shapes: np.ndarray
    mode_grid: ChebyshevGrid
    mode_shapes: np.ndarray

    @property
    def size(self) -> int:
        """Number of modes n."""
        return self.galerkin.size

    def shapes_at(self, s: np.ndarray) -> np.ndarray:
        """psi_i at abscissae s/l [-], shape (n, len(s))."""
        return self.mode_shapes @ self.mode_grid.interpolation(np.atleast_1d(s)).T

    def generalised_force(self, wind: WindState, q_dot: np.ndarray,
                          cubic: np.ndarray | None = None) -> np.ndarray:
        """F(q') [m per nondimensional time squared] at modal velocities q' [m per
        nondimensional time], shape (..., n); ``cubic``: coefficients of
        :func:`cubic_expansion` to use the cubic law instead of eq. 7."""
        velocity = self.reference_frequency * np.einsum("...i,ijc->...jc", q_dot,
                                                        self.force_shapes)
        local = wind.force(velocity) if cubic is None else cubic_force(cubic, velocity)
        scale = 1.0 / (self.mass_per_length * self.reference_frequency ** 2)
        return scale * np.einsum("...jc,ijc,j->...i", local, self.force_shapes,
                                 self.force_weights)

    def force_jacobian(self, wind: WindState, q_dot: np.ndarray,
                       cubic: np.ndarray | None = None, step: float | None = None
                       ) -> np.ndarray:
        """dF/dq' at modal velocities q', shape (..., n, n), by central differences of the
        local force law in the two velocity components at each node (step [m/s],
        default 2e-6 U)."""
        q_dot = np.asarray(q_dot, dtype=float)
        velocity = self.reference_frequency * np.einsum("...i,ijc->...jc", q_dot,
                                                        self.force_shapes)
        h = step if step is not None else 2e-6 * max(wind.speed, 1.0)
        law = wind.force if cubic is None else (lambda u: cubic_force(cubic, u))
        columns = []
        for c in range(2):
            delta = np.zeros(2)
            delta[c] = h
            columns.append((law(velocity + delta) - law(velocity - delta)) / (2.0 * h))
        local = np.stack(columns, -1)  # (..., nodes, 2 out, 2 in)
        scale = 1.0 / (self.mass_per_length * self.reference_frequency)
        return scale * np.einsum("...jcd,kjc,ijd,j->...ki", local, self.force_shapes,
                                 self.force_shapes, self.force_weights)

    def span_displacement(self, q: np.ndarray) -> np.ndarray:
        """(v, w) [m] on the span grid at modal amplitudes q [m], shape (..., points, 2)."""
        fam = self.galerkin.families
        v = np.asarray(q)[..., fam == 0] @ self.span_shapes[fam == 0]
        w = np.asarray(q)[..., fam == 1] @ self.span_shapes[fam == 1]
        return np.stack([v, w], -1)


def build_nonlinear_model(static: StaticConfiguration, in_plane: LinearModes,
                          out_of_plane: LinearModes, galerkin: GalerkinModel, *,
                          form: str = "rederived", force_order: int = DEFAULT_FORCE_ORDER,
                          span_points: int = 201) -> NonlinearModel:
    """The nonlinear reduced model on the modes of ``galerkin`` (built from the same
    modes).

    Args:
        static: the catenary; in_plane, out_of_plane: its modes (one grid).
        galerkin: the linear model on the chosen modes.
        form: elastic terms, one of :data:`ELASTIC_FORMS`.
        force_order: Chebyshev order of the aerodynamic force grid (even, >= 8).
        span_points: points of the uniform span grid for amplitudes.
    """
    if force_order < 8 or force_order % 2:
        raise InputError("force_order must be an even number >= 8")
    labels = galerkin.labels
    elastic = elastic_terms(static, in_plane, out_of_plane, labels, form)
    shapes, families = _shapes(in_plane, out_of_plane, labels)
    grid = ChebyshevGrid.of_order(force_order)
    inner = slice(1, force_order)
    nodes = grid.nodes[inner]
    on_nodes = shapes @ in_plane.grid.interpolation(nodes).T
    force_shapes = np.zeros((len(labels), len(nodes), 2))
    force_shapes[np.arange(len(labels)), :, families] = on_nodes
    span = np.linspace(0.0, 1.0, span_points)
    span_shapes = shapes @ in_plane.grid.interpolation(span).T
    return NonlinearModel(galerkin, elastic, float(static.cable.reference_frequency),
                          float(static.cable.mass_per_length), nodes, grid.weights[inner],
                          force_shapes, span, span_shapes, in_plane.grid, shapes)


@dataclass(frozen=True)
class ReducedSystem:
    """The reduced model of eq. 10 in a steady wind, as a first-order system in
    nondimensional time: y = (q, q') [m, m per nondimensional time].

    Attributes:
        model: the nonlinear model; wind: the mean wind (None: no wind).
        cubic: coefficients of the cubic force law (eq. 8) instead of eq. 7, or None.
        damped: include the structural damping C_s.
    """

    model: NonlinearModel
    wind: WindState | None
    cubic: np.ndarray | None = None
    damped: bool = True

    def __post_init__(self) -> None:
        g = self.model.galerkin
        object.__setattr__(self, "_mass_inv", np.linalg.inv(g.mass))

    def acceleration(self, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        """q'' at (q, q'), shape (..., n)."""
        g = self.model.galerkin
        rhs = -q @ g.stiffness.T - self.model.elastic.force(q)
        if self.damped:
            rhs = rhs - q_dot @ g.structural_damping.T
        if self.wind is not None:
            rhs = rhs + self.model.generalised_force(self.wind, q_dot, self.cubic)
        return rhs @ self._mass_inv.T

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt~ for scipy's solve_ivp (y of shape (2n,) or (2n, k))."""
        n = self.model.size
        y = np.asarray(y)
        q, p = y[:n].T, y[n:].T
        return np.concatenate([p.T, self.acceleration(q, p).T])

    def jacobian(self, y: np.ndarray) -> np.ndarray:
        """d(dy/dt~)/dy at states y, shape (..., 2n, 2n)."""
        n = self.model.size
        y = np.asarray(y, dtype=float)
        q, p = y[..., :n], y[..., n:]
        g = self.model.galerkin
        stiff = g.stiffness + self.model.elastic.jacobian(q)
        damp = np.broadcast_to(g.structural_damping if self.damped else 0.0 * g.mass,
                               stiff.shape)
        if self.wind is not None:
            damp = damp - self.model.force_jacobian(self.wind, p, self.cubic)
        lower = np.concatenate([-self._mass_inv @ stiff, -self._mass_inv @ damp], -1)
        upper = np.broadcast_to(np.concatenate([np.zeros((n, n)), np.eye(n)], -1),
                                lower.shape)
        return np.concatenate([upper, lower], -2)

    def energy(self, y: np.ndarray) -> np.ndarray:
        """Kinetic + linear + stretching energy per unit mass of the ``"rederived"`` form
        [m^2 per nondimensional time squared]: conserved without wind and damping."""
        n = self.model.size
        y = np.asarray(y, dtype=float)
        q, p = y[..., :n], y[..., n:]
        g = self.model.galerkin
        return (0.5 * np.einsum("...i,ij,...j->...", p, g.mass, p)
                + 0.5 * np.einsum("...i,ij,...j->...", q, g.stiffness, q)
                + self.model.elastic.energy(q))


def wind_state(n_local: np.ndarray, speed_at_cable: float, coefficients: AeroCoefficients,
               air_density: float, diameter: float,
               kinematic_viscosity: float | None = None) -> WindState:
    """A :class:`WindState`, validated (speed >= 0, finite)."""
    if not (math.isfinite(speed_at_cable) and speed_at_cable >= 0.0):
        raise InputError(f"wind speed at the cable must be a finite number >= 0, got "
                         f"{speed_at_cable!r}")
    return WindState(np.asarray(n_local, dtype=float), float(speed_at_cable), coefficients,
                     float(air_density), float(diameter), kinematic_viscosity)
