"""Static configuration of an inclined cable under self-weight (inextensible catenary).

The cable hangs between a lower support at the origin and an upper support at
``chord_length * (cos(phi), sin(phi))`` in its vertical plane; ``s`` is the arc
length from the lower support. With ``a = H / (m g)`` the shape is

    x(s) = a [asinh(s/a + c) - asinh(c)]
    y(s) = a [sqrt(1 + (s/a + c)^2) - sqrt(1 + c^2)]

(the paper prints ``arcsin``; the catenary needs ``asinh``). The two unknowns
``H`` and ``c`` follow from ``x(l) = x_l`` and ``y(l) = y_l``. Writing
``u = asinh(s/a + c)`` the conditions reduce to one equation for ``a``,

    sqrt(l^2 - y_l^2) = 2 a sinh(x_l / (2 a)),

solved with a bracketing root finder; ``c`` then follows in closed form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import UserError

STANDARD_GRAVITY = 9.80665  # m/s^2


class CableGeometryError(UserError, ValueError):
    """The cable description cannot hang as an inextensible catenary."""


@dataclass(frozen=True)
class CableProperties:
    """Geometry and material of one stay, SI units.

    Attributes:
        chord_length: distance between the anchorages [m].
        chord_inclination: angle of the chord above the horizontal [rad], in [0, pi/2).
        cable_length: unstretched length of the cable between anchorages [m].
        mass_per_length: m [kg/m].
        diameter: outer diameter b [m]; also sets the steel area A = pi b^2 / 4.
        elastic_modulus: E [Pa].
        gravity: g [m/s^2].
    """

    chord_length: float
    chord_inclination: float
    cable_length: float
    mass_per_length: float
    diameter: float
    elastic_modulus: float
    gravity: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        positive = {
            "chord_length": self.chord_length,
            "cable_length": self.cable_length,
            "mass_per_length": self.mass_per_length,
            "diameter": self.diameter,
            "elastic_modulus": self.elastic_modulus,
            "gravity": self.gravity,
        }
        for name, value in positive.items():
            if not np.isfinite(value) or value <= 0.0:
                raise CableGeometryError(f"{name} must be a finite positive number, got {value!r}")
        if not (0.0 <= self.chord_inclination < np.pi / 2):
            raise CableGeometryError(
                "chord_inclination must lie in [0, 90) degrees, got "
                f"{np.degrees(self.chord_inclination):.6g} deg"
            )
        if self.cable_length <= self.chord_length:
            raise CableGeometryError(
                f"cable_length ({self.cable_length} m) must be longer than chord_length "
                f"({self.chord_length} m): an inextensible cable no longer than its chord "
                "cannot hang under its own weight"
            )

    @property
    def area(self) -> float:
        """Axial area A = pi b^2 / 4 [m^2]."""
        return np.pi * self.diameter**2 / 4.0

    @property
    def axial_stiffness(self) -> float:
        """EA [N]."""
        return self.elastic_modulus * self.area

    @property
    def reference_frequency(self) -> float:
        """omega = sqrt(EA/m) / l [rad/s], the unit of the nondimensional time."""
        return float(np.sqrt(self.axial_stiffness / self.mass_per_length) / self.cable_length)


@dataclass(frozen=True)
class StaticConfiguration:
    """Solved catenary of one stay.

    Attributes:
        horizontal_tension: H [N].
        shape_constant: c [-], tan of the tangent angle at the lower support.
        sag: eta [m], distance from the chord, perpendicular to it, where the tangent
            is parallel to the chord.
        sag_arc_length: arc length [m] from the lower support of that point.
    """

    cable: CableProperties
    horizontal_tension: float
    shape_constant: float
    sag: float
    sag_arc_length: float

    @property
    def catenary_parameter(self) -> float:
        """a = H / (m g) [m]."""
        return self.horizontal_tension / (self.cable.mass_per_length * self.cable.gravity)

    @property
    def sag_ratio(self) -> float:
        """gamma = eta / l [-]."""
        return self.sag / self.cable.cable_length

    def tangent_slope(self, s: np.ndarray) -> np.ndarray:
        """tan(theta(s)) = s/a + c for arc length s [m]."""
        return np.asarray(s) / self.catenary_parameter + self.shape_constant

    def tangent_angle(self, s: np.ndarray) -> np.ndarray:
        """Angle of the tangent above the horizontal [rad] at arc length s [m]."""
        return np.arctan(self.tangent_slope(s))

    def position(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal and vertical coordinates (x, y) [m] at arc length s [m]."""
        a, c = self.catenary_parameter, self.shape_constant
        slope = self.tangent_slope(s)
        x = a * (np.arcsinh(slope) - np.arcsinh(c))
        y = a * (np.sqrt(1.0 + slope**2) - np.sqrt(1.0 + c**2))
        return x, y

    def tension(self, s: np.ndarray) -> np.ndarray:
        """Static tension T(s) = H / cos(theta) [N]."""
        return self.horizontal_tension * np.sqrt(1.0 + self.tangent_slope(s) ** 2)

    def curvature(self, s: np.ndarray) -> np.ndarray:
        """Curvature kappa(s) = (m g / H) cos^2(theta) [1/m]."""
        return 1.0 / (self.catenary_parameter * (1.0 + self.tangent_slope(s) ** 2))

    def nondimensional_tension(self, s_nd: np.ndarray) -> np.ndarray:
        """tau = T / EA at nondimensional abscissa s/l in [0, 1]."""
        s = np.asarray(s_nd) * self.cable.cable_length
        return self.tension(s) / self.cable.axial_stiffness

    def nondimensional_curvature(self, s_nd: np.ndarray) -> np.ndarray:
        """kappa = kappa_bar * l at nondimensional abscissa s/l in [0, 1]."""
        s = np.asarray(s_nd) * self.cable.cable_length
        return self.curvature(s) * self.cable.cable_length


def solve_static(cable: CableProperties) -> StaticConfiguration:
    """Solve the inextensible catenary of ``cable`` for H, c and the sag.

    Raises:
        CableGeometryError: if no catenary fits (should not happen once the
            properties validated) or the root finder does not converge.
    """
    length = cable.cable_length
    x_l = cable.chord_length * np.cos(cable.chord_inclination)
    y_l = cable.chord_length * np.sin(cable.chord_inclination)
    if x_l <= 0.0:
        raise CableGeometryError("a vertical chord has no catenary; chord_inclination < 90 deg")
    target = np.sqrt(length**2 - y_l**2)  # > x_l because length > chord

    # f(k) = sinh(k)/k - target/x_l with k = x_l / (2 a); f is increasing in k > 0.
    ratio = target / x_l

    def residual(k: float) -> float:
        return np.sinh(k) / k - ratio

    k_hi = 1.0
    while residual(k_hi) < 0.0:
        k_hi *= 2.0
        if k_hi > 700.0:
            raise CableGeometryError("catenary root not bracketed: cable far too slack")
    from scipy.optimize import brentq  # on use: loading a model needs no scipy

    k_lo = 1e-8
    k, info = brentq(residual, k_lo, k_hi, xtol=1e-300, rtol=1e-15, full_output=True)
    if not info.converged:
        raise CableGeometryError(f"catenary root finder did not converge: {info.flag}")
    a = x_l / (2.0 * k)
    # u2 - u1 = x_l / a and y_l / l = tanh((u1 + u2) / 2).
    mean_u = np.arctanh(y_l / length)
    u1 = mean_u - x_l / (2.0 * a)
    c = float(np.sinh(u1))
    horizontal_tension = a * cable.mass_per_length * cable.gravity

    # Sag point: tangent parallel to the chord, tan(theta) = tan(phi).
    s_sag = a * (np.tan(cable.chord_inclination) - c)
    partial = StaticConfiguration(cable, horizontal_tension, c, 0.0, s_sag)
    x_s, y_s = partial.position(s_sag)
    phi = cable.chord_inclination
    sag = float(x_s * np.sin(phi) - y_s * np.cos(phi))  # below the chord is positive
    return StaticConfiguration(cable, float(horizontal_tension), c, sag, float(s_sag))
