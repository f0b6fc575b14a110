"""One limit cycle of the reduced model: harmonic balance, Floquet multipliers, measures.

At one wind direction (:class:`WindSetup`: the mean wind at a reference speed V) a
periodic solution of the nonlinear reduced model (:mod:`nonlinear`) is found by

- *harmonic balance*: q(t~) = X_0 + sum_{h=1..H} X_ch cos(h w t~) + X_sh sin(h w t~), the
  residual of eq. 10 sampled at ``samples`` times per period and projected back on the
  harmonics (the exact force of eq. 7 evaluated in the time domain); unknowns X, the
  frequency w and V; phase condition X_s1 = 0 for the mode of largest share in the
  critical eigenvector;
- its *stability* by the Floquet multipliers: the monodromy matrix of the linearised
  first-order system over one period (classical Runge-Kutta, ``floquet_steps`` steps);
  the trivial multiplier (the phase shift, eigenvector along the orbit's velocity) is set
  aside, the cycle is stable when all others lie inside the unit circle.

Amplitudes (:func:`cycle_measures`): the largest zero-to-peak displacement over the span
of the cable axis about its mean (the norm of (v, w), the semi-major axis of the local
orbit), in metres and in diameters; at each sensor the zero-to-peak displacement and
acceleration along a2 and a3 (acceleration in m/s^2, comparable with identify's measured
amplitude); the frequency; the share of each mode in the oscillating part of q (sum of
squared harmonic amplitudes; the modes are normalised to integral psi^2 ds = 1, so it is
the share of the span-integrated mean-square displacement).

The branches of these cycles against V are :mod:`postcritical`'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .aero import horizontal_wind_local
from .directions import DirectionProblem, SpeedSegment
from .nonlinear import NonlinearModel, ReducedSystem, WindState, cubic_expansion


@dataclass(frozen=True)
class BranchSettings:
    """Numerical settings of the branches: the harmonic balance, the Floquet multipliers and
    the continuation (:mod:`postcritical`).

    Attributes:
        harmonics: H, harmonics of the balance (0..H).
        samples: time samples per period of the residual (>= 3 H + 1: no aliasing of the
            cubic terms).
        floquet_steps: Runge-Kutta steps per period of the monodromy matrix.
        start_amplitude: amplitude of the first two solutions next to the Hopf point, in
            diameters b (of the reference mode's first harmonic; the second at twice it).
        initial_step, min_step, max_step: arclength steps (b and m/s).
        max_speed_step: largest change of V between two points [m/s].
        max_points: points of one branch at most.
        max_amplitude_ratio: a branch stops above this amplitude / b.
        newton_tolerance: on the scaled residual; newton_iterations: at most per point.
        aero: "exact" (eq. 7) or "cubic" (eq. 8).
    """

    harmonics: int = 3
    samples: int = 24
    floquet_steps: int = 128
    start_amplitude: float = 0.02
    initial_step: float = 0.1
    min_step: float = 1e-4
    max_step: float = 1.0
    max_speed_step: float = 0.5
    max_points: int = 400
    max_amplitude_ratio: float = 100.0
    newton_tolerance: float = 1e-11
    newton_iterations: int = 12
    aero: str = "exact"

    def __post_init__(self) -> None:
        if self.harmonics < 1 or self.samples < 3 * self.harmonics + 1:
            raise InputError("harmonic balance needs harmonics >= 1 and samples >= "
                             "3 harmonics + 1")
        if self.aero not in ("exact", "cubic"):
            raise InputError(f"aero must be 'exact' or 'cubic', got {self.aero!r}")
        if not (0.0 < self.min_step <= self.initial_step <= self.max_step):
            raise InputError("steps must satisfy 0 < min_step <= initial_step <= max_step")
        if not self.max_speed_step > 0.0:
            raise InputError("max_speed_step must be > 0 m/s")


@dataclass(frozen=True)
class WindSetup:
    """What turns a reference speed into the mean wind on the cable at one direction.

    Attributes:
        problem: the direction's linear stability problem (angles, sets by speed).
        n_local: unit wind vector in the cable basis.
        speed_factor: k_v = U / V.
        air_density: rho [kg/m^3]; diameter: b [m]; kinematic_viscosity: nu or None.
    """

    problem: DirectionProblem
    n_local: np.ndarray
    speed_factor: float
    air_density: float
    diameter: float
    kinematic_viscosity: float | None

    def wind(self, speed: float, segment: SpeedSegment) -> WindState:
        """The mean wind at reference speed V [m/s] with ``segment``'s coefficient set."""
        return WindState(self.n_local, float(speed) * self.speed_factor, segment.coefficients,
                         self.air_density, self.diameter, self.kinematic_viscosity)


def wind_setup(problem: DirectionProblem, inclination: float, speed_factor: float,
               air_density: float, diameter: float,
               kinematic_viscosity: float | None = None) -> WindSetup:
    """A :class:`WindSetup` for ``problem`` (from :func:`directions.stability_problem_at`).

    Args:
        inclination: chord inclination phi [rad] (the wind's local components).
    """
    return WindSetup(problem, horizontal_wind_local(problem.theta, inclination),
                     float(speed_factor), float(air_density), float(diameter),
                     kinematic_viscosity)


# ---------------------------------------------------------------------------
# Harmonic balance


class HarmonicBalance:
    """Residual and Jacobian of the harmonic balance of eq. 10 with one coefficient set.

    Unknowns z = (X, w, V): X of shape (2H + 1, n) in diameters b (rows c0, c1, s1, c2,
    s2, ...), w the nondimensional frequency, V the reference speed [m/s].
    """

    def __init__(self, model: NonlinearModel, setup: WindSetup, segment: SpeedSegment,
                 settings: BranchSettings) -> None:
        self.model = model
        self.setup = setup
        self.segment = segment
        self.settings = settings
        self.b = setup.diameter
        h = settings.harmonics
        n_t = settings.samples
        self.n = model.size
        self.width = 2 * h + 1
        theta = 2.0 * np.pi * np.arange(n_t) / n_t
        self.synthesis, self.first, self.second = _synthesis(theta, h)
        analysis = 2.0 / n_t * self.synthesis.T
        analysis[0] /= 2.0
        self.analysis = analysis
        self.reference = 0
        self._cubic_cache: dict[float, np.ndarray] = {}

    # -- the system at one speed ------------------------------------------------

    def system(self, speed: float) -> ReducedSystem:
        """The first-order system at reference speed V [m/s] (this branch's set)."""
        wind = self.setup.wind(speed, self.segment)
        cubic = None
        if self.settings.aero == "cubic":
            cubic = cubic_expansion(wind)
        return ReducedSystem(self.model, wind, cubic)

    def split(self, z: np.ndarray) -> tuple[np.ndarray, float, float]:
        """(X, w, V) of the unknown vector z."""
        return z[:-2].reshape(self.width, self.n), float(z[-2]), float(z[-1])

    def _time_residual(self, system: ReducedSystem, x: np.ndarray, omega: float):
        g = self.model.galerkin
        q = self.b * (self.synthesis @ x)
        p = self.b * omega * (self.first @ x)
        a = self.b * omega ** 2 * (self.second @ x)
        r = (a @ g.mass.T + p @ g.structural_damping.T + q @ g.stiffness.T
             + self.model.elastic.force(q))
        if system.wind is not None:
            r = r - self.model.generalised_force(system.wind, p, system.cubic)
        return r / self.b, q, p

    def residual(self, z: np.ndarray) -> np.ndarray:
        """Harmonic residuals (flattened) and the phase condition."""
        x, omega, speed = self.split(z)
        r, _, _ = self._time_residual(self.system(speed), x, omega)
        return np.concatenate([(self.analysis @ r).ravel(), [x[2, self.reference]]])

    def residual_and_jacobian(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual (n (2H+1) + 1) and its Jacobian with respect to z."""
        x, omega, speed = self.split(z)
        system = self.system(speed)
        g = self.model.galerkin
        r, q, p = self._time_residual(system, x, omega)
        stiff = g.stiffness + self.model.elastic.jacobian(q)
        damp = g.structural_damping - self.model.force_jacobian(system.wind, p, system.cubic)
        jx = (np.einsum("ct,tki,td->ckdi", self.analysis, stiff, self.synthesis)
              + omega * np.einsum("ct,tki,td->ckdi", self.analysis, damp, self.first)
              + omega ** 2 * np.einsum("ct,td,ki->ckdi", self.analysis, self.second, g.mass))
        size = self.width * self.n
        jx = jx.reshape(size, size)
        d_omega = (2.0 * omega * (self.second @ x) @ g.mass.T
                   + np.einsum("tki,ti->tk", damp, self.first @ x))
        j_omega = (self.analysis @ d_omega).ravel()
        dv = 1e-6 * max(speed, 1.0)
        r_up, _, _ = self._time_residual(self.system(speed + dv), x, omega)
        r_dn, _, _ = self._time_residual(self.system(speed - dv), x, omega)
        j_speed = (self.analysis @ ((r_up - r_dn) / (2.0 * dv))).ravel()
        jac = np.zeros((size + 1, size + 2))
        jac[:size, :size] = jx
        jac[:size, size] = j_omega
        jac[:size, size + 1] = j_speed
        jac[size, 2 * self.n + self.reference] = 1.0
        res = np.concatenate([(self.analysis @ r).ravel(), [x[2, self.reference]]])
        return res, jac

    def solve(self, z: np.ndarray, constraint) -> tuple[np.ndarray | None, int]:
        """Newton's method on the residual plus one scalar ``constraint(z) -> (value,
        gradient)``; (solution or None, iterations)."""
        z = np.array(z, dtype=float)
        for k in range(1, self.settings.newton_iterations + 1):
            res, jac = self.residual_and_jacobian(z)
            value, grad = constraint(z)
            full_res = np.concatenate([res, [value]])
            full_jac = np.vstack([jac, grad])
            try:
                step = np.linalg.solve(full_jac, -full_res)
            except np.linalg.LinAlgError:
                return None, k
            z = z + step
            if not np.all(np.isfinite(z)):
                return None, k
            if np.max(np.abs(step[:-2])) < 1e-9 and np.max(np.abs(full_res)) < 1e-6 or \
                    np.max(np.abs(full_res)) < self.settings.newton_tolerance:
                res = self.residual(z)
                if np.max(np.abs(res)) < 1e-8:
                    return z, k
        return None, self.settings.newton_iterations

    # -- one cycle -----------------------------------------------------------

    def state_at(self, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """States y = (q, q') [m, m per nondimensional time] at phases theta, (k, 2n)."""
        x, omega, _ = self.split(z)
        e, e1, _ = _synthesis(np.atleast_1d(theta), self.settings.harmonics)
        return self.b * np.concatenate([e @ x, omega * (e1 @ x)], axis=-1)

    def monodromy(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(monodromy matrix of the linearised first-order system over one period of the
        cycle z, the orbit's unit velocity at phase 0)."""
        x, omega, speed = self.split(z)
        system = self.system(speed)
        steps = self.settings.floquet_steps
        theta = np.pi * np.arange(2 * steps + 1) / steps
        states = self.state_at(z, theta)
        jac = system.jacobian(states)
        h = 2.0 * np.pi / omega / steps
        phi = np.eye(2 * self.n)
        for k in range(steps):
            a0, am, a1 = jac[2 * k], jac[2 * k + 1], jac[2 * k + 2]
            k1 = a0 @ phi
            k2 = am @ (phi + 0.5 * h * k1)
            k3 = am @ (phi + 0.5 * h * k2)
            k4 = a1 @ (phi + h * k3)
            phi = phi + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        velocity = system.rhs(0.0, states[0])
        return phi, velocity / np.linalg.norm(velocity)

    def floquet(self, z: np.ndarray) -> np.ndarray:
        """Floquet multipliers of the cycle z, the trivial one (phase shift) removed."""
        phi, velocity = self.monodromy(z)
        values, vectors = np.linalg.eig(phi)
        return np.delete(values, trivial_multiplier(values, vectors, velocity))


def trivial_multiplier(values: np.ndarray, vectors: np.ndarray, velocity: np.ndarray) -> int:
    """Index of the multiplier of the phase shift: near 1, its eigenvector along the
    orbit's unit velocity."""
    unit = vectors / np.linalg.norm(vectors, axis=0)
    return int(np.argmax(np.abs(velocity.conj() @ unit) - np.abs(values - 1.0)))


def _synthesis(theta: np.ndarray, harmonics: int):
    """Rows [1, cos t, sin t, cos 2t, sin 2t, ...] at phases theta, with their first and
    second derivatives in the phase."""
    cols, d1, d2 = [np.ones_like(theta)], [np.zeros_like(theta)], [np.zeros_like(theta)]
    for h in range(1, harmonics + 1):
        c, s = np.cos(h * theta), np.sin(h * theta)
        cols += [c, s]
        d1 += [-h * s, h * c]
        d2 += [-h * h * c, -h * h * s]
    return np.stack(cols, -1), np.stack(d1, -1), np.stack(d2, -1)


# ---------------------------------------------------------------------------
# Measures of one cycle


@dataclass(frozen=True)
class CyclePoint:
    """One periodic solution of a branch.

    Attributes:
        speed: reference speed V [m/s].
        amplitude_m: largest zero-to-peak displacement about the mean over the span [m].
        amplitude_ratio: the same over the diameter b [-].
        amplitude_v_m, amplitude_w_m: the largest in plane and out of plane [m].
        frequency_hz: the cycle's frequency [Hz].
        stable: all nontrivial Floquet multipliers inside the unit circle.
        floquet_max: their largest modulus [-].
        mode_participation: {label: share} [-] (sum 1).
        modal_amplitude_ratio: {label: amplitude of the mode's first harmonic at the
            mode shape's largest |psi|, / b} [-]: what ``identify`` reads per mode (the
            band-passed acceleration of the mode's direction / omega^2, carried from the
            sensor to the antinode by the mode shape).
        sensors: per sensor position s/l, zero-to-peak displacement [m] and acceleration
            [m/s^2] along a2 and a3.
        state: the unknowns (X in b, w, V) of the harmonic balance.
    """

    speed: float
    amplitude_m: float
    amplitude_ratio: float
    amplitude_v_m: float
    amplitude_w_m: float
    frequency_hz: float
    stable: bool
    floquet_max: float
    mode_participation: dict[str, float]
    modal_amplitude_ratio: dict[str, float]
    sensors: list[dict]
    state: np.ndarray = field(repr=False)

    def as_json(self) -> dict:
        """The point as the JSON of ``postcritical --json``."""
        return {"speed": self.speed, "amplitude_m": self.amplitude_m,
                "amplitude_ratio": self.amplitude_ratio, "amplitude_v_m": self.amplitude_v_m,
                "amplitude_w_m": self.amplitude_w_m, "frequency_hz": self.frequency_hz,
                "stable": self.stable, "floquet_max": self.floquet_max,
                "mode_participation": self.mode_participation,
                "modal_amplitude_ratio": self.modal_amplitude_ratio, "sensors": self.sensors}


def span_amplitudes(model: NonlinearModel, q: np.ndarray) -> tuple[float, float, float]:
    """(largest |(v, w) - mean|, largest |v - mean|, largest |w - mean|) over the span and
    the samples of modal amplitudes q [m], shape (k, n) over whole periods [m]."""
    u = model.span_displacement(q)
    u = u - u.mean(axis=0)
    return (float(np.sqrt((u ** 2).sum(-1)).max()), float(np.abs(u[..., 0]).max()),
            float(np.abs(u[..., 1]).max()))


def cycle_measures(hb: HarmonicBalance, z: np.ndarray, sensors: Sequence[float] = (),
                   samples: int = 64) -> dict:
    """Amplitudes, frequency, mode shares and sensor values of the cycle z (see the
    module doc); ``sensors``: positions s/l [-]."""
    x, omega, speed = hb.split(z)
    theta = 2.0 * np.pi * np.arange(samples) / samples
    e, _, e2 = _synthesis(theta, hb.settings.harmonics)
    q = hb.b * (e @ x)
    total, in_plane, out_of_plane = span_amplitudes(hb.model, q)
    w0 = hb.model.reference_frequency
    energy = (x[1:] ** 2).sum(axis=0)
    shares = energy / energy.sum() if energy.sum() > 0 else energy
    first = np.hypot(x[1], x[2]) * np.abs(hb.model.span_shapes).max(axis=1)  # b
    labels = hb.model.galerkin.labels
    fam = hb.model.galerkin.families
    out_sensors = []
    if len(sensors):
        psi = hb.model.shapes_at(np.asarray(sensors, dtype=float))
        acc = hb.b * w0 ** 2 * omega ** 2 * (e2 @ x)
        for k, s in enumerate(sensors):
            disp = q - q.mean(axis=0)
            entry = {"position": float(s)}
            for name, f in (("a2", 0), ("a3", 1)):
                mask = fam == f
                shape = psi[mask, k]
                entry[f"displacement_{name}_m"] = float(np.abs(disp[:, mask] @ shape).max())
                entry[f"acceleration_{name}_m_s2"] = float(np.abs(acc[:, mask] @ shape).max())
            out_sensors.append(entry)
    return {"speed": speed, "amplitude_m": total, "amplitude_ratio": total / hb.b,
            "amplitude_v_m": in_plane, "amplitude_w_m": out_of_plane,
            "frequency_hz": omega * w0 / (2.0 * np.pi),
            "mode_participation": {label: float(v) for label, v in zip(labels, shares)},
            "modal_amplitude_ratio": {label: float(v) for label, v in zip(labels, first)},
            "sensors": out_sensors}

