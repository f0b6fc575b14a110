"""How much structural damping the stay needs: the damping demand for a design wind speed.

For a design speed V_design (reference speed, as V_cr) and a wind direction, the demand
is the structural damping ratio zeta_n of each mode with which the linear model has no
onset below V_design (V_cr >= V_design): the stability problem of that direction as the
direction table sets it up (:func:`mechanics.directions.stability_problem_at`: the
coefficient set deciding at each speed, the Reynolds term), with C_s = diag(2 zeta_n
omega_n) in place of the model's own structural damping.

A demand per mode needs a rule that shares it between coupled modes. Here:

    zeta_n = own_n + delta,

own_n the damping that cancels mode n's own aerodynamic damping at its worst speed up to
V_design (max over V of -C_a,nn(V) / (2 omega_n), at least 0), delta >= 0 one increment
common to all modes, the least with which the coupled model is stable up to V_design
(zero when the modes do not couple: then each mode needs exactly its own). delta is
root-found (Brent) on the largest growth rate over the speeds up to V_design (a ladder of
ratio 1.01 over each speed segment, with the segment ends and V_design), and the result is
checked by the exact onset search of the stability module (a window the ladder missed is
sampled densely and the root found again).

The guide's cross-checks are reported beside it: the Scruton number of the demand
Sc = m zeta / (rho D^2) against FHWA-HRT-05-083's minimum Scruton numbers, and the
guide's empirical dry-galloping criterion U_crit = c f D sqrt(Sc) with its constant c as
an explicit parameter (the constant could not be read here; see :data:`GUIDE_SOURCE`).

:func:`demand_for_model` works from a model file (the measured damping against the demand,
in the monitor, is not implemented yet).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from .errors import InputError
from .mechanics.aero import AeroCoefficients
from .mechanics.angles import direction_from_theta
from .mechanics.damper import modal_damping_ratios, with_modal_damping
from .mechanics.direction_table import fold_theta
from .mechanics.directions import DirectionProblem, stability_problem_at
from .mechanics.galerkin import GalerkinModel
from .mechanics.stability import LADDER_START, SPEED_LADDER_RATIO
from .model_file import PrecomputedModel
from .model_summary import symmetric_thetas
from .precompute import require_uniform_wind

#: Minimum Scruton numbers m zeta / (rho D^2) of FHWA-HRT-05-083, chapter 4.
MINIMUM_SCRUTON = {"regular": 10.0, "effective_surface_treatment": 5.0}
GUIDE_SOURCE = (
    "FHWA-HRT-05-083 (Kumarasena, Jones, Irwin and Taylor, Wind-Induced Vibration of Stay "
    "Cables, FHWA 2007), chapter 4 'Design Guidelines', section 'Minimum Scruton Number': "
    "m zeta/(rho D^2) > 10 for regular cable arrangements, > 5 for cable pipes with an "
    "effective surface treatment against rain/wind vibration; verified in a stored copy of "
    "the FHWA web edition (chap4.cfm, which has no page numbers). The guide's dry-galloping "
    "criterion U_crit = c f D sqrt(m zeta/(rho D^2)) is implemented with c as a parameter "
    "(--guide-constant): its value and page could NOT be read here (the stored copies of "
    "chapters 3 and 4 end before it), so no value is assumed; U is the wind speed at the "
    "cable (k_v V_design), f each mode's natural frequency [Hz], D the diameter")
MAX_DAMPING_RATIO = 0.5  # a demand above this is reported as not reachable by damping
DEMAND_TOLERANCE = 1e-7  # absolute, on zeta
DENSE_LADDER_RATIO = 1.0005  # around an onset the ladder missed
DEFAULT_STEP_DEG = 1.0  # reduced-angle grid of the demand rose


@dataclass(frozen=True)
class DirectionDemand:
    """The damping demand at one wind direction.

    Attributes:
        theta: paper's wind angle [rad] as given.
        alpha, beta: attack and yaw angle [rad].
        assessed: False where no coefficient set decides below V_design (no demand).
        required: {label: zeta_n [-]}, the structural damping ratio each mode needs
            (empty where not assessed; inf where damping alone cannot reach V_design).
        own: {label: zeta [-]} the part of each that cancels the mode's own
            aerodynamic damping at its worst speed below V_design.
        coupling: the increment delta [-] the coupled modes need on top.
        governing_speed: reference speed [m/s] at which the model with the demand is
            marginal (nan where not assessed or where no damping is needed).
        coefficient_set: the set deciding at the governing speed ("" if none).
    """

    theta: float
    alpha: float
    beta: float
    assessed: bool
    required: dict[str, float]
    own: dict[str, float]
    coupling: float
    governing_speed: float
    coefficient_set: str

    @property
    def largest(self) -> float:
        """The largest required ratio over the modes (nan where not assessed)."""
        return max(self.required.values()) if self.required else math.nan


class SpeedSamples:
    """State matrices with zero structural damping at sampled speeds up to V_design."""

    def __init__(self, galerkin: GalerkinModel, problem: DirectionProblem,
                 design_speed: float, extra: Sequence[float] = ()) -> None:
        speeds, matrices, owners = [], [], []
        for segment in problem.segments:
            low, high = segment.low, min(segment.high, design_speed)
            if low > design_speed or high < low:
                continue
            start = low if low > 0.0 else min(LADDER_START, high)
            count = max(2, int(np.ceil(np.log(high / start) / np.log(SPEED_LADDER_RATIO))) + 1)
            ladder = np.minimum(start * SPEED_LADDER_RATIO ** np.arange(count), high)
            inside = [v for v in extra if low <= v <= high]
            v = np.unique(np.concatenate([[low] if low > 0.0 else [], ladder, [high],
                                          inside]))
            speeds.append(v)
            matrices.append(segment.problem.state_matrices(v))
            owners += [segment.coefficients.name] * len(v)
        self.n = galerkin.size
        self.speeds = np.concatenate(speeds) if speeds else np.zeros(0)
        self.matrices = np.concatenate(matrices) if matrices else np.zeros((0, 2 * self.n,
                                                                             2 * self.n))
        self.owners = owners
        self.mass = galerkin.mass
        self.mass_inverse = np.linalg.inv(galerkin.mass)
        self.frequencies = galerkin.frequencies

    def aero_damping(self) -> np.ndarray:
        """C_a(V) (times k_v V) at every sample, shape (k, n, n)."""
        n = self.n
        return -self.mass @ self.matrices[:, n:, n:]

    def growth(self, zeta: np.ndarray) -> np.ndarray:
        """Largest real part of the eigenvalues at each sample with C_s = diag(2 zeta w)."""
        n = self.n
        states = self.matrices.copy()
        states[:, n:, n:] -= self.mass_inverse @ np.diag(2.0 * zeta * self.frequencies)
        return np.linalg.eigvals(states).real.max(axis=-1)


def _zero_damping(galerkin: GalerkinModel) -> GalerkinModel:
    return replace(galerkin, structural_damping=np.zeros_like(galerkin.structural_damping))


def demand_at(galerkin: GalerkinModel, coefficient_sets: Sequence[AeroCoefficients],
              inclination: float, speed_factor: float, theta: float, design_speed: float,
              *, diameter: float | None = None, kinematic_viscosity: float | None = None,
              yaw_sets: Sequence[int] | None = None) -> DirectionDemand:
    """The damping demand of ``galerkin`` at wind angle ``theta`` [rad] for V_design
    ``design_speed`` [m/s] (see the module docstring).

    Args:
        galerkin: the reduced model (its own structural damping is not used).
        coefficient_sets, inclination, speed_factor, diameter, kinematic_viscosity,
            yaw_sets: as for :func:`mechanics.directions.stability_problem_at`.

    Raises:
        InputError: a design speed that is not a positive finite number.
    """
    from scipy.optimize import brentq  # on use: loading a model needs no scipy

    if not (math.isfinite(design_speed) and design_speed > 0.0):
        raise InputError(f"the design speed must be a positive number, got {design_speed!r}")
    bare = _zero_damping(galerkin)

    def setup(model: GalerkinModel) -> DirectionProblem:
        return stability_problem_at(model, coefficient_sets, inclination, speed_factor,
                                    theta, diameter=diameter,
                                    kinematic_viscosity=kinematic_viscosity,
                                    yaw_sets=yaw_sets)

    problem = setup(bare)
    labels = list(galerkin.labels)
    extra: list[float] = []
    for _ in range(4):
        samples = SpeedSamples(bare, problem, design_speed, extra)
        if not len(samples.speeds):
            return DirectionDemand(theta, problem.alpha, problem.beta, False, {}, {}, math.nan,
                                   math.nan, "")
        aero = samples.aero_damping()
        diagonal = np.diagonal(aero, axis1=1, axis2=2)
        own = np.maximum(0.0, (-diagonal / (2.0 * galerkin.frequencies)).max(axis=0))

        def worst(delta: float, own=own, samples=samples) -> float:
            return float(samples.growth(own + delta).max())

        if worst(0.0) <= 0.0:
            delta = 0.0
        else:
            high = max(1e-4, float(own.max()))
            while worst(high) > 0.0:
                high *= 2.0
                if high > MAX_DAMPING_RATIO:
                    required = dict.fromkeys(labels, math.inf)
                    return DirectionDemand(theta, problem.alpha, problem.beta, True,
                                           required, _as_dict(labels, own), math.inf,
                                           math.nan, "")
            # the root plus its tolerance: strictly stable at every sample, not marginal
            delta = brentq(worst, 0.0, high, xtol=DEMAND_TOLERANCE) + DEMAND_TOLERANCE
        zeta = own + delta
        growth = samples.growth(zeta)
        governing = int(np.argmax(growth))
        check = setup(with_modal_damping(galerkin, _as_dict(labels, zeta)))
        search = check.find_onsets(design_speed)
        missed = [w for w in (search.windows if search else ())
                  if w[0] < design_speed * (1.0 - 1e-9)]
        if not missed:
            needed = bool(np.any(zeta > 0.0))  # no demand: no speed governs it
            return DirectionDemand(
                theta, problem.alpha, problem.beta, True, _as_dict(labels, zeta),
                _as_dict(labels, own), float(delta),
                float(samples.speeds[governing]) if needed else math.nan,
                samples.owners[governing] if needed else "")
        for low, high in missed:  # sample the window the ladder stepped over densely
            top = min(high, design_speed)
            count = int(np.ceil(np.log(top * 1.01 / (low / 1.01)) / np.log(DENSE_LADDER_RATIO)))
            extra += list(low / 1.01 * DENSE_LADDER_RATIO ** np.arange(count + 1))
    raise InputError(f"the damping demand at theta = {math.degrees(theta):.3f} deg did not "
                     "converge (an onset the sampled speeds keep missing)")


def _as_dict(labels: list[str], values: np.ndarray) -> dict[str, float]:
    return {label: float(x) for label, x in zip(labels, values)}


def demand_for_model(model: PrecomputedModel, theta: float, design_speed: float,
                     yaw_sets: Sequence[int] | None = None) -> DirectionDemand:
    """The demand at wind angle ``theta`` [rad] for ``design_speed`` [m/s] of a model
    file's stay (its modes, coefficient sets and air).

    Raises:
        InputError: the model's wind changes along the span (:func:`require_uniform_wind`).
    """
    require_uniform_wind(model.wind_model, "the damping demand")
    return demand_at(model.galerkin, model.aero_sets, model.inclination, model.speed_factor,
                     theta, design_speed, diameter=model.diameter,
                     kinematic_viscosity=model.kinematic_viscosity, yaw_sets=yaw_sets)


def _on_both_sides(model: PrecomputedModel, theta: float, design_speed: float
                   ) -> DirectionDemand:
    """At an angle where the table jumps (a yaw edge of a set): the larger demand of the
    two sides (each side's sets, as :func:`precompute.stability_at` reads an edge)."""
    sides = [demand_for_model(model, theta + side, design_speed) for side in (-1e-7, 1e-7)]
    sides = [replace(d, theta=theta) for d in sides]
    assessed = [d for d in sides if d.assessed]
    if not assessed:
        return sides[0]
    return max(assessed, key=lambda d: d.largest)


@dataclass(frozen=True)
class DemandRose:
    """The damping demand over the reduced wind angle theta_r in [0, 90] deg.

    Attributes:
        design_speed: V_design [m/s].
        directions: demand per reduced angle (``theta`` is theta_r), increasing.
        worst: the direction with the largest demand (refined between grid angles).
    """

    design_speed: float
    directions: tuple[DirectionDemand, ...]
    worst: DirectionDemand | None

    def envelope(self) -> dict[str, float]:
        """{label: the largest demand of the mode over every assessed direction}."""
        out: dict[str, float] = {}
        for d in self.directions:
            for label, value in d.required.items():
                out[label] = max(out.get(label, 0.0), value)
        return out


def demand_rose(model: PrecomputedModel, design_speed: float,
                step_deg: float = DEFAULT_STEP_DEG, progress=None) -> DemandRose:
    """The demand at reduced angles every ``step_deg`` [deg], at each jump of the model's
    direction table (both sides) and where its V_cr is least; the worst direction refined
    between its neighbours (bounded Brent in theta_r to 0.01 deg).

    Args:
        model: the stay's model file.
        design_speed: V_design [m/s].
        step_deg: grid spacing [deg] (0.01 to 10).
        progress: optional callable(done, total).
    """
    from scipy.optimize import minimize_scalar  # on use

    require_uniform_wind(model.wind_model, "the damping demand")
    if not 0.01 <= step_deg <= 10.0:
        raise InputError(f"the demand grid step must lie in [0.01, 10] deg, got {step_deg!r}")
    table = model.table
    count = max(1, math.ceil(90.0 / step_deg - 1e-9))
    grid = set(np.radians(np.linspace(0.0, 90.0, count + 1)).tolist())
    jumps = set(table.theta_reduced[table.double_node].tolist())
    finite = np.flatnonzero(table.assessed & np.isfinite(table.critical_speed))
    if len(finite):
        grid.add(float(table.theta_reduced[finite[np.argmin(table.critical_speed[finite])]]))
    angles = sorted(grid | jumps)
    found = []
    for k, theta in enumerate(angles):
        if theta in jumps:
            found.append(_on_both_sides(model, theta, design_speed))
        else:
            found.append(demand_for_model(model, theta, design_speed))
        if progress is not None:
            progress(k + 1, len(angles))
    assessed = [k for k, d in enumerate(found) if d.assessed]
    if not assessed:
        return DemandRose(design_speed, tuple(found), None)
    best = max(assessed, key=lambda k: found[k].largest)
    worst = found[best]
    if math.isfinite(worst.largest) and angles[best] not in jumps:
        low = angles[best - 1] if best > 0 else angles[best]
        high = angles[best + 1] if best + 1 < len(angles) else angles[best]
        if high > low:
            result = minimize_scalar(
                lambda t: -_finite(demand_for_model(model, t, design_speed).largest),
                bounds=(low, high), method="bounded",
                options={"xatol": math.radians(0.01)})
            refined = demand_for_model(model, float(result.x), design_speed)
            if refined.assessed and refined.largest > worst.largest:
                worst = refined
    return DemandRose(design_speed, tuple(found), worst)


def _finite(value: float) -> float:
    return value if math.isfinite(value) else -1.0


# ---------------------------------------------------------------------------
# Design-guide cross-checks


def scruton_number(mass_per_length: float, damping_ratio: float, air_density: float,
                   diameter: float) -> float:
    """Sc = m zeta / (rho D^2) [-] (m [kg/m], rho [kg/m^3], D [m])."""
    return mass_per_length * damping_ratio / (air_density * diameter**2)


def guide_criterion(frequencies_hz: dict[str, float], wind_speed_at_cable: float,
                    diameter: float, constant: float | None) -> dict:
    """The guide's dry-galloping criterion U_crit = c f D sqrt(Sc): the Scruton number
    each mode needs for U_crit >= U (``wind_speed_at_cable`` [m/s]), Sc = (U / (c f D))^2,
    and the largest of them; null without ``constant`` (the guide's c, not assumed)."""
    if constant is not None and not (math.isfinite(constant) and constant > 0.0):
        raise InputError(f"the guide's constant must be a positive number, got {constant!r}")
    by_mode = None if constant is None else {
        label: (wind_speed_at_cable / (constant * f * diameter)) ** 2
        for label, f in frequencies_hz.items()}
    return {
        "constant": constant,
        "scruton_number_required": None if by_mode is None else max(by_mode.values()),
        "scruton_number_required_by_mode": by_mode,
        "wind_speed_at_cable": wind_speed_at_cable,
        "minimum_scruton_numbers": dict(MINIMUM_SCRUTON),
        "source": GUIDE_SOURCE,
    }


# ---------------------------------------------------------------------------
# Summary (the JSON of `cable-gallop damping-demand`, its fields in doc/json.md)


def _compass(model: PrecomputedModel, theta_reduced: float) -> list[float]:
    return sorted(math.degrees(direction_from_theta(t, model.chord_bearing))
                  for t in symmetric_thetas(theta_reduced))


def demand_summary(model: PrecomputedModel, rose: DemandRose, mass_per_length: float,
                   air_density: float, frequencies_hz: dict[str, float],
                   guide_constant: float | None = None) -> dict:
    """The damping-demand report as a JSON-ready dict.

    Args:
        model: the model file's stay.
        rose: its demand (:func:`demand_rose`).
        mass_per_length, air_density: m [kg/m] and rho [kg/m^3] for the Scruton number.
        frequencies_hz: natural frequency [Hz] of each mode (the guide's criterion).
        guide_constant: the guide's c, or None.
    """
    worst = rose.worst
    installed = modal_damping_ratios(model.galerkin)
    required = {} if worst is None else worst.required
    largest = None if worst is None else worst.largest
    envelope = rose.envelope()
    return {
        "model_id": model.model_id,
        "design_speed": rose.design_speed,
        "design_speed_at_cable": model.speed_factor * rose.design_speed,
        "required_damping_ratio": required,
        "own_damping_ratio": {} if worst is None else worst.own,
        "coupling_increment": None if worst is None else worst.coupling,
        "worst_direction_deg": None if worst is None else math.degrees(
            fold_theta(worst.theta)),
        "worst_directions_compass_deg": [] if worst is None else _compass(
            model, float(fold_theta(worst.theta))),
        "governing_speed": None if worst is None else worst.governing_speed,
        "governing_coefficient_set": "" if worst is None else worst.coefficient_set,
        "scruton_number": None if largest is None else scruton_number(
            mass_per_length, largest, air_density, model.diameter),
        "envelope_damping_ratio": envelope,
        "installed_damping_ratio": installed,
        "installed_scruton_number": scruton_number(
            mass_per_length, min(installed.values()), air_density, model.diameter),
        "installed_sufficient": None if worst is None else all(
            installed[label] >= envelope[label] for label in envelope),
        "guide_criterion": guide_criterion(frequencies_hz, model.speed_factor
                                           * rose.design_speed, model.diameter,
                                           guide_constant),
        "by_direction": [
            {"theta_deg": math.degrees(d.theta),
             "assessed": d.assessed,
             "required_damping_ratio": d.required,
             "coupling_increment": d.coupling if d.assessed else None,
             "governing_speed": d.governing_speed if d.assessed else None}
            for d in rose.directions],
    }


# ---------------------------------------------------------------------------
# Measured damping against the demand (identify)

#: The reserve's upper bound is reserve + RESERVE_Z sigma (a two-sided 95 % normal interval
#: of the damping combined over the windows).
RESERVE_Z = 1.96
RESERVE_WARNING = "the measured damping is not enough for V_design from here"


def damping_reserve(measured: dict[str, float], sigma: dict[str, float],
                    model_total: dict[str, float], installed: dict[str, float],
                    demand: dict[str, float]) -> dict:
    """The stay's measured structural damping against the demand, per mode.

    The measured total damping ratio minus the model's aerodynamic part at the same winds
    (the model's total ``model_total`` minus its structural ``installed``) is the
    measured structural damping; the reserve is that minus ``demand``, its upper bound
    reserve + :data:`RESERVE_Z` sigma. A mode without a measurement (nan) has no reserve.

    Args:
        measured, sigma: identified total damping ratio and its sigma [-] per mode.
        model_total: the model's total damping ratio at the measured winds [-].
        installed: the model's structural damping ratio [-].
        demand: the demand at the wind direction for V_design [-].

    Returns:
        {"by_mode": {label: {structural, sigma, reserve, upper}}, "level": "OK" | "WARN"
        | None (no mode measured), "message": "" or :data:`RESERVE_WARNING`}; WARN when
        some mode's upper bound is below zero.
    """
    by_mode = {}
    for label, need in demand.items():
        total, s = measured.get(label, math.nan), sigma.get(label, math.nan)
        structural = total - (model_total.get(label, math.nan) - installed[label])
        reserve = structural - need  # -inf where no damping suffices (an infinite demand)
        if not (math.isfinite(structural) and math.isfinite(s)):
            by_mode[label] = {"structural": None, "sigma": None, "reserve": None,
                              "upper": None}
            continue
        by_mode[label] = {"structural": structural, "sigma": s, "reserve": reserve,
                          "upper": reserve + RESERVE_Z * s}
    uppers = [m["upper"] for m in by_mode.values() if m["upper"] is not None]
    short = any(u < 0.0 for u in uppers)
    return {"by_mode": by_mode,
            "level": None if not uppers else ("WARN" if short else "OK"),
            "message": RESERVE_WARNING if short else ""}
