"""Galerkin reduced model of the linearised cable on a chosen set of modes.

With q the modal amplitudes (nondimensional time t~ = omega0 t, omega0 the
reference frequency sqrt(EA/m)/l) the linear reduced model reads

    M q'' + (C_s + C_a(U)) q' + K q = 0

M_ij = integral psi_i psi_j ds (same family), K_ij = omega_j^2 M_ij (the modes are
eigenfunctions of the collocated operator), C_s = diag(2 xi_i omega_i), and the
aerodynamic part

    C_a,ij = rho b U / (2 m omega0 cos beta) * A[f_i, f_j] * P_ij,

with f_i the family (0 = v along a2, 1 = w along a3) of mode i, A the 2 x 2
matrix of :func:`aero.linear_damping_matrix` and P_ij = integral psi_i psi_j ds
over all pairs (across families too).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .modes import LinearModes

_LABEL = re.compile(r"^([vw])([1-9][0-9]*)$")
FAMILY_INDEX = {"v": 0, "w": 1}


def parse_mode_labels(text: str | list[str]) -> list[str]:
    """Validate paper-style mode labels ("v1,v2,w1" or a list) and return them in order.

    Raises:
        ValueError: on an unknown label, a duplicate or an empty selection.
    """
    items = text.split(",") if isinstance(text, str) else list(text)
    labels = [item.strip() for item in items if item.strip()]
    if not labels:
        raise InputError("empty mode selection; give labels such as v1,v2,w1,w2")
    for label in labels:
        if not _LABEL.match(label):
            shown = repr(label) if len(label) <= 40 else (
                f"{label[:30]!r}... ({len(label)} characters)")  # one short line, always
            raise InputError(
                f"unknown mode label {shown}: use v1, v2, ... (in plane) or w1, w2, ... "
                "(out of plane)"
            )
    seen: set[str] = set()
    for label in labels:
        if label in seen:
            raise InputError(f"duplicate mode label {label} in the selection of "
                             f"{len(labels)} modes")
        seen.add(label)
    return labels


def mode_counts(labels: list[str]) -> tuple[int, int]:
    """Highest in-plane and out-of-plane mode number needed by ``labels``."""
    highest = {"v": 0, "w": 0}
    for label in labels:
        family, number = _LABEL.match(label).groups()
        highest[family] = max(highest[family], int(number))
    return highest["v"], highest["w"]


@dataclass(frozen=True)
class GalerkinModel:
    """Linear reduced model on a selection of modes (nondimensional time).

    Attributes:
        labels: mode labels in model order, e.g. ("v1", "w2").
        families: 0 (v, in plane) or 1 (w, out of plane) per mode.
        frequencies: nondimensional natural frequencies per mode.
        mass, stiffness, structural_damping: M, K, C_s (n x n).
        projection: P_ij = integral psi_i psi_j ds over all pairs (n x n).
        aero_scale: rho b / (2 m omega0) [s/m]; multiplies U / cos(beta) A[f_i, f_j] P_ij.
    """

    labels: tuple[str, ...]
    families: np.ndarray
    frequencies: np.ndarray
    mass: np.ndarray
    stiffness: np.ndarray
    structural_damping: np.ndarray
    projection: np.ndarray
    aero_scale: float

    @property
    def size(self) -> int:
        """Number of degrees of freedom."""
        return len(self.labels)

    def aero_damping(self, damping_matrix: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """C_a per unit wind speed at the cable [s/m], shape (..., n, n).

        Args:
            damping_matrix: A of the linearised force, shape (..., 2, 2).
            beta: yaw angle [rad], shape (...).
        """
        f = self.families
        a = np.asarray(damping_matrix)[..., f[:, None], f[None, :]]
        scale = self.aero_scale / np.cos(np.asarray(beta))[..., None, None]
        return scale * a * self.projection

    def subset(self, labels: list[str]) -> GalerkinModel:
        """The reduced model on a subset of this model's modes."""
        missing = [label for label in labels if label not in self.labels]
        if missing:
            raise InputError(f"modes {','.join(missing)} are not in this model")
        idx = np.array([self.labels.index(label) for label in labels])
        sub = np.ix_(idx, idx)
        return GalerkinModel(
            labels=tuple(labels),
            families=self.families[idx],
            frequencies=self.frequencies[idx],
            mass=self.mass[sub],
            stiffness=self.stiffness[sub],
            structural_damping=self.structural_damping[sub],
            projection=self.projection[sub],
            aero_scale=self.aero_scale,
        )


def build_galerkin(
    in_plane: LinearModes,
    out_of_plane: LinearModes,
    labels: list[str],
    damping_ratios: dict[str, float] | float,
    air_density: float,
    diameter: float,
    mass_per_length: float,
    reference_frequency: float,
) -> GalerkinModel:
    """Project the linear cable on the modes named by ``labels``.

    Args:
        in_plane, out_of_plane: modes from :func:`modes.solve_modes` on one grid.
        labels: selection such as ["v1", "w2"].
        damping_ratios: structural damping ratio xi [-], one for all modes or per label.
        air_density: rho [kg/m^3]; diameter: b [m]; mass_per_length: m [kg/m].
        reference_frequency: omega0 = sqrt(EA/m)/l [rad/s].
    """
    labels = parse_mode_labels(labels)
    grid = in_plane.grid
    families, frequencies, shapes = [], [], []
    for label in labels:
        family, number = _LABEL.match(label).groups()
        modes = in_plane if family == "v" else out_of_plane
        k = int(number) - 1
        if k >= len(modes.frequencies):
            raise InputError(f"mode {label} was not computed (only {len(modes.frequencies)})")
        families.append(FAMILY_INDEX[family])
        frequencies.append(modes.frequencies[k])
        shapes.append(modes.shapes[k])
    families = np.array(families)
    frequencies = np.array(frequencies)
    shapes = np.array(shapes)
    projection = grid.integrate(shapes[:, None, :] * shapes[None, :, :])
    same_family = families[:, None] == families[None, :]
    mass = np.where(same_family, projection, 0.0)
    stiffness = mass * frequencies[None, :] ** 2
    if isinstance(damping_ratios, dict):
        xi = np.array([damping_ratios[label] for label in labels])
    else:
        xi = np.full(len(labels), float(damping_ratios))
    return GalerkinModel(
        labels=tuple(labels),
        families=families,
        frequencies=frequencies,
        mass=mass,
        stiffness=stiffness,
        structural_damping=np.diag(2.0 * xi * frequencies),
        projection=projection,
        aero_scale=air_density * diameter / (2.0 * mass_per_length * reference_frequency),
    )
