"""The linear model of one stay as the vibration code uses it.

Everything comes from the project's mechanics (catenary, collocation modes, Galerkin
model, linearised quasi-steady damping, stability); this module only adds what the
measurement side needs: frequencies in Hz, mode shapes at an arbitrary abscissa, and
the modal frequencies and damping ratios of the linear model at a given wind, each
assigned to a mode label.

Units: the Galerkin model works in the nondimensional time omega0 t (omega0 =
sqrt(EA/m)/l [rad/s]); everything returned here is dimensional unless named
otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# scipy.interpolate and scipy.optimize are imported where used (about 0.5 s at start-up of
# every process otherwise; see identify's imports)
from ..config import CableConfig
from ..errors import InputError
from ..mechanics.catenary import StaticConfiguration
from ..mechanics.directions import DirectionProblem, stability_problem_at
from ..mechanics.galerkin import FAMILY_INDEX, GalerkinModel, parse_mode_labels
from ..mechanics.modes import LinearModes
from ..precompute import galerkin_for, solve_cable


@dataclass(frozen=True)
class ModalState:
    """Modal frequencies and damping of the linear model at one wind.

    Attributes:
        speed: reference wind speed V [m/s]; theta: paper's angle [rad]; beta: yaw [rad].
        assessed: False if no coefficient set holds the wind (its yaw angle, or its
            speed's Reynolds number): then the numbers below are nan.
        coefficient_set: the set that decides at this wind ("" if none).
        frequency_hz: {label: damped frequency [Hz]} of the eigenvalue assigned to each mode.
        damping_ratio: {label: -Re(lambda)/|lambda| [-]}.
        least_damping_ratio: the least over all modes [-].
    """

    speed: float
    theta: float
    beta: float
    assessed: bool
    coefficient_set: str
    frequency_hz: dict[str, float]
    damping_ratio: dict[str, float]
    least_damping_ratio: float


@dataclass(frozen=True)
class StayModel:
    """Static state, modes and Galerkin model of one stay.

    Attributes:
        config: the cable description it was built from.
        static: the catenary.
        in_plane, out_of_plane: the linear modes (collocation grid of the config).
        galerkin: the reduced model on ``labels``.
    """

    config: CableConfig
    static: StaticConfiguration
    in_plane: LinearModes
    out_of_plane: LinearModes
    galerkin: GalerkinModel

    @classmethod
    def build(cls, config: CableConfig, labels: list[str] | tuple[str, ...] | None = None
              ) -> StayModel:
        """Solve the catenary and modes of ``config`` and project on ``labels`` (default:
        the config's model modes)."""
        labels = parse_mode_labels(list(labels or config.settings.modes))
        static, in_plane, out_of_plane = solve_cable(config, labels)
        return cls(config, static, in_plane, out_of_plane,
                   galerkin_for(config, in_plane, out_of_plane, labels))

    @property
    def labels(self) -> tuple[str, ...]:
        """Mode labels of the reduced model, e.g. ("v1", "v2", "w1", "w2")."""
        return self.galerkin.labels

    @property
    def reference_frequency(self) -> float:
        """omega0 = sqrt(EA/m)/l [rad/s]."""
        return self.config.cable.reference_frequency

    def angular_frequency(self, label: str) -> float:
        """Natural circular frequency of mode ``label`` [rad/s] (no wind)."""
        return float(self.galerkin.frequencies[self.labels.index(label)]
                     * self.reference_frequency)

    def frequencies_hz(self) -> dict[str, float]:
        """{label: natural frequency [Hz]} of the reduced model's modes (no wind)."""
        return {label: self.angular_frequency(label) / (2.0 * math.pi)
                for label in self.labels}

    def family(self, label: str) -> int:
        """0 for an in-plane (v, along a2) mode, 1 for an out-of-plane (w, a3) mode."""
        return FAMILY_INDEX[label[0]]

    def shape(self, label: str) -> np.ndarray:
        """Nodal values of psi(s) on the collocation grid (integral psi^2 ds = 1)."""
        family = self.in_plane if label[0] == "v" else self.out_of_plane
        return family.shapes[int(label[1:]) - 1]

    @property
    def nodes(self) -> np.ndarray:
        """Collocation nodes s/l in [0, 1]."""
        return self.in_plane.grid.nodes

    def shape_at(self, label: str, s: np.ndarray) -> np.ndarray:
        """psi(s) of mode ``label`` at abscissae s/l [-] (polynomial interpolation).

        The weights are computed with a fixed node permutation (``rng=0``): scipy permutes
        the nodes at random otherwise, and the last bits of psi, and of every amplitude
        computed from it, would change from call to call (a node and its replay must
        agree bit for bit)."""
        from scipy.interpolate import BarycentricInterpolator

        return BarycentricInterpolator(self.nodes, self.shape(label), rng=0)(
            np.asarray(s, float))

    def shape_maximum(self, label: str) -> float:
        """max |psi(s)| over the span (the antinode value)."""
        return float(np.max(np.abs(self.shape_at(label, np.linspace(0.0, 1.0, 2001)))))

    def tangent_angle(self, s: float) -> float:
        """Angle of the static tangent above the horizontal at s/l [rad]."""
        return float(self.static.tangent_angle(s * self.config.cable.cable_length))

    def stability(self, theta: float) -> DirectionProblem:
        """The linear stability problem at the paper's angle theta [rad], set up as
        everywhere else (:func:`mechanics.directions.stability_problem_at`: the deciding
        coefficient set of the cable's priority list, its valid speed range)."""
        cfg = self.config
        if not cfg.aero_sets:
            raise InputError(f"cable {cfg.name} names no aerodynamic data")
        return stability_problem_at(self.galerkin, cfg.aero_sets, cfg.cable.chord_inclination,
                                    cfg.speed_factor, theta, diameter=cfg.cable.diameter,
                                    kinematic_viscosity=cfg.kinematic_viscosity)

    def not_assessed(self, speed: float, theta: float, beta: float = math.nan) -> ModalState:
        """A modal state with every number nan (no wind, or no coefficient set holds it)."""
        nan = dict.fromkeys(self.labels, math.nan)
        return ModalState(speed, theta, beta, False, "", nan, dict(nan), math.nan)

    def modal_state(self, speed: float, theta: float) -> ModalState:
        """Frequencies and damping ratios of the linear model at reference speed V [m/s].

        Each eigenvalue (upper half plane) is assigned to the mode label that dominates its
        eigenvector (largest share of q^H M q, one eigenvalue per label). Not assessed
        (nan) where no coefficient set holds the wind, or V lies outside the deciding
        set's valid speeds.
        """
        here = self.stability(theta)
        segment = here.segment_at(speed)
        if segment is None:
            return self.not_assessed(speed, theta, here.beta)
        values, vectors = np.linalg.eig(segment.problem.state_matrices(speed)[0])
        upper = np.flatnonzero(values.imag > 0.0)
        n = self.galerkin.size
        q = vectors[:n, upper]
        share = np.abs(q) ** 2 * np.diag(self.galerkin.mass)[:, None]
        from scipy.optimize import linear_sum_assignment

        rows, cols = linear_sum_assignment(-share / share.sum(axis=0, keepdims=True))
        omega0 = self.reference_frequency
        freq, zeta = {}, {}
        for i, k in zip(rows, cols):
            lam = values[upper[k]]
            freq[self.labels[i]] = float(lam.imag * omega0 / (2.0 * math.pi))
            zeta[self.labels[i]] = float(-lam.real / abs(lam))
        least = float(np.min(-values.real / np.abs(values)))
        return ModalState(speed, theta, here.beta, True, segment.coefficients.name, freq,
                          zeta, least)
