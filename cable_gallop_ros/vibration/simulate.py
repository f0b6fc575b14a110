"""Time response of a stay to turbulent wind, and the accelerometer that measures it.

Model (all dimensional: metres, seconds). The displacement of the cable axis from its
mean-wind equilibrium is v(s, t) = sum_v q_i(t) psi_i(s) along a2 (in plane) and
w(s, t) = sum_w q_i(t) psi_i(s) along a3 (out of plane), on the modes of
:class:`~cable_gallop_ros.vibration.stay.StayModel` (default v1, v2, w1, w2: the two
first modes of each family, which hold the resonant pair psi_v1, psi_w2 and the
fundamental psi_w1). The Galerkin equations are

    M q'' + omega0 C_s q' + omega0^2 K q = (1/m) * integral_0^1 psi_i(s) f_i(s, t) ds - g0(t)

with M, K, C_s of the project's Galerkin model (nondimensional time omega0 t, hence the
factors omega0), f_i the aerodynamic force per unit length [N/m] along the family
direction of mode i, and the integral taken with Clenshaw-Curtis weights on the
Chebyshev nodes of a force grid (order ``force_order``; mode shapes interpolated there).

The force is the full quasi-steady law of paper eq. 7 at every node, the project's one
implementation :func:`mechanics.aero.nonlinear_force`: relative wind U n - u_dot (so the
cable velocity enters nonlinearly, which is what bounds a galloping amplitude),
instantaneous yaw beta* and Reynolds number Re* from it, the lift sign of the wind
direction.

Which coefficient set. The set that decides at the *mean* wind (the recipe's direction
ramp and mean speed, without their fluctuations), by the cable's priority order and the
sets' yaw and Reynolds-number ranges, exactly as
:func:`mechanics.directions.stability_problem_at` decides for the linear model; so in
the critical sector of the shipped stay it is the calibrated set between 12.56 and 21 m/s
and the smooth cylinder below and above. The set is never
switched because the instantaneous beta* of a moving cable leaves its yaw range (the
calibrated set has lift, the generic smooth cylinder none: a switch inside a vibration
cycle would be a jump of the force that no flow has). Beyond the deciding set's validity
box the coefficients are *held at their values at the nearest limit* (no extrapolation of
the steep fitted slopes, which would give negative drag): a modelling choice of the
simulator, not data. A mean wind that no set holds is refused.

Wind: U(s, t) = k_v V(t) (1 + I u'(s, t)) along the horizontal direction theta(t), where
V(t) is the mean speed of a :class:`~cable_gallop_ros.wind_source.WindRecipe` (its ramp,
or its piecewise-linear knots), I its turbulence
intensity, u' a unit-variance first-order (Ornstein-Uhlenbeck) process of the recipe's
integral time at each node, correlated along the span as exp(-|ds| l / L) with L the
``coherence_length`` (a uniform gust would not excite the antisymmetric modes), and
theta(t) the recipe's direction ramp plus its fluctuation (uniform along the span).
Only the longitudinal turbulence is modelled; the vertical and lateral components and
the aerodynamic admittance are left out.

The mean static force g0(t) (the force of the mean wind V(t), theta_mean(t) on the
cable at rest, projected) is removed: the motion is about the mean-wind equilibrium, as
the paper neglects n0 in the linear problem. By default the structure is linear: the
quadratic and cubic elastic terms of eq. 3 are not integrated (at the amplitudes of
buffeting, centimetres on a 700 m stay, they are negligible; the bundled bags are made so).
At galloping amplitudes they are not: the dynamic tension detunes the resonant pair v1-w2
and bounds its cycle (at 45.5 deg, 20 m/s, the coupled cycle's w2 amplitude is 2.6 b with
them and 6.2 b without, doc/postcritical.md). ``SimulationSettings.elastic_form`` adds
them (a form of :mod:`mechanics.nonlinear`; "rederived", the one ``postcritical``
continues by default): the simulator then integrates the same nonlinear reduced model in a
turbulent wind.

Integration: classical Runge-Kutta 4 with a fixed step h (at most ``max_step``, and an
integer fraction of the sensor period); its numerical damping, about
(omega h)^5 / 144, is below 2e-6 for the default h = 0.125 s and the v2 mode.

Determinism: one numpy PCG64 stream per random input (turbulence, direction, sensor),
all spawned from the recipe's seed and drawn in time order, so the first T seconds of a
longer record equal a record of duration T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..mechanics.aero import horizontal_wind_local, nonlinear_force, wind_angles
from ..mechanics.angles import theta_from_direction, wrap_degrees
from ..mechanics.catenary import STANDARD_GRAVITY
from ..mechanics.directions import NO_SET, deciding_sets
from ..mechanics.modes import ChebyshevGrid
from ..mechanics.nonlinear import ELASTIC_FORMS, elastic_terms
from ..wind_source import WindRecipe
from .accumulator import parse_axis_map
from .stay import StayModel

DEFAULT_FORCE_ORDER = 32
DEFAULT_MAX_STEP = 0.125  # s
_CHUNK_STEPS = 4096  # integration steps per block of generated wind


# ---------------------------------------------------------------------------
# Accelerometer


@dataclass(frozen=True)
class AccelerometerSpec:
    """A triaxial accelerometer fixed on the cable.

    Attributes:
        position: abscissa s/l [-] of the sensor (0 = lower anchorage).
        rate: output sample rate [Hz].
        noise_density: white noise [m/s^2/sqrt(Hz)]; the per-sample standard deviation is
            noise_density * sqrt(rate / 2). 2.2e-4 is about 22 ug/sqrt(Hz), a low-noise
            MEMS sensor.
        bias: constant offset per sensor axis [m/s^2].
        drift_rate: linear drift per sensor axis [m/s^2 per s] (e.g. warming).
        bias_walk: random walk of the bias [m/s^2/sqrt(s)].
        resolution: output quantisation step [m/s^2] (0 = none).
        axis_map: sensor x, y, z along which local directions (see :func:`parse_axis_map`).
        gravity: include the static specific force of gravity (a DC sensor: g sin(theta)
            along a1 and g cos(theta) along a2, theta the static tangent angle at the
            sensor). The tilt of the sensor by the vibration itself is not modelled.
        frame_id: header.frame_id of the messages.
    """

    position: float = 0.2
    rate: float = 2.0
    noise_density: float = 2.2e-4
    bias: tuple[float, float, float] = (0.02, -0.015, 0.01)
    drift_rate: tuple[float, float, float] = (2e-7, -1e-7, 1e-7)
    bias_walk: float = 2e-6
    resolution: float = 2.0 ** -15
    axis_map: tuple[str, str, str] = ("+a1", "+a2", "+a3")
    gravity: bool = True
    frame_id: str = "accelerometer"

    def __post_init__(self) -> None:
        values = [self.position, self.rate, self.noise_density, self.bias_walk,
                  self.resolution, *self.bias, *self.drift_rate]
        if not all(math.isfinite(v) for v in values):
            raise InputError("accelerometer values must be finite")
        if not 0.0 < self.position < 1.0:
            raise InputError("accelerometer position s/l must lie in (0, 1)")
        if not 0.0 < self.rate <= 1000.0:
            raise InputError("accelerometer rate must lie in (0, 1000] Hz")
        if min(self.noise_density, self.bias_walk, self.resolution) < 0.0:
            raise InputError("noise, bias walk and resolution must be >= 0")
        parse_axis_map(self.axis_map)

    @property
    def noise_sigma(self) -> float:
        """Standard deviation of the white noise per sample [m/s^2]."""
        return self.noise_density * math.sqrt(self.rate / 2.0)

    def measure(self, times: np.ndarray, local: np.ndarray, tangent_angle: float,
                rng: np.random.Generator) -> np.ndarray:
        """Sensor readings [m/s^2], shape (3, k), from kinematic accelerations.

        Args:
            times: sample times [s] from the record start, shape (k,).
            local: accelerations along (a1, a2, a3) [m/s^2], shape (3, k).
            tangent_angle: static tangent angle at the sensor [rad] (for gravity).
            rng: the sensor's random stream.
        """
        specific = np.array(local, dtype=float, copy=True)
        if self.gravity:
            specific[0] += STANDARD_GRAVITY * math.sin(tangent_angle)
            specific[1] += STANDARD_GRAVITY * math.cos(tangent_angle)
        readings = parse_axis_map(self.axis_map) @ specific
        k = readings.shape[1]
        draws = rng.standard_normal((k, 6)).T  # per sample, so a record's start never changes
        noise = draws[:3] * self.noise_sigma
        steps = draws[3:] * (self.bias_walk * math.sqrt(1.0 / self.rate))
        walk = np.cumsum(steps, axis=1)
        drift = np.asarray(self.drift_rate)[:, None] * times[None, :]
        readings = readings + np.asarray(self.bias)[:, None] + drift + walk + noise
        if self.resolution > 0.0:
            readings = np.round(readings / self.resolution) * self.resolution
        return readings


# ---------------------------------------------------------------------------
# Simulation


@dataclass(frozen=True)
class SimulationSettings:
    """Numerical and wind-field settings of :func:`simulate`.

    Attributes:
        coherence_length: L [m] of the spanwise correlation exp(-|ds| l / L) of u'.
        force_order: Chebyshev order of the force grid (its interior nodes carry the
            force; Clenshaw-Curtis weights integrate it).
        max_step: largest integration step [s].
        initial_state: (q, q_dot) at the start of the integration [m, m/s] per mode; None
            = at rest.
        spin_up: seconds integrated before the record starts, in the wind of the record's
            start (mean speed and direction held), so that a lightly damped stay has
            reached its stationary buffeting level at t = 0; they are not recorded.
        keep_states: keep q, q_dot at the sensor samples (for tests and analysis).
        elastic_form: the quadratic and cubic elastic terms of the nonlinear reduced
            model integrated, one of :data:`mechanics.nonlinear.ELASTIC_FORMS`; "none":
            a linear structure (the bundled bags).
    """

    coherence_length: float = 120.0
    force_order: int = DEFAULT_FORCE_ORDER
    max_step: float = DEFAULT_MAX_STEP
    initial_state: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    spin_up: float = 0.0
    keep_states: bool = True
    elastic_form: str = "none"

    def __post_init__(self) -> None:
        if not self.coherence_length > 0.0:
            raise InputError("coherence_length must be > 0 m")
        if self.force_order < 8 or self.force_order % 2:
            raise InputError("force_order must be an even number >= 8")
        if not self.max_step > 0.0:
            raise InputError("max_step must be > 0 s")
        if not (math.isfinite(self.spin_up) and self.spin_up >= 0.0):
            raise InputError("spin_up must be >= 0 s")
        if self.elastic_form not in ELASTIC_FORMS:
            raise InputError(f"elastic_form must be one of {', '.join(ELASTIC_FORMS)}")


@dataclass
class SimulationResult:
    """What :func:`simulate` produced.

    Attributes:
        labels: mode labels of q.
        sample_times: sensor sample times [s from the start], shape (k,).
        acceleration_local: kinematic acceleration at the sensor along (a1, a2, a3)
            [m/s^2], shape (3, k) (a1 is zero: axial motion is condensed out).
        readings: sensor readings [m/s^2] in sensor axes, shape (3, k).
        q, q_dot: modal amplitudes [m] and velocities [m/s] at the samples, (n, k) or None.
        wind_times: anemometer sample times [s], wind_speed: V at mid-span [m/s],
            wind_direction: meteorological direction [deg, from].
        mean_speed: the recipe's mean V at the samples [m/s].
        step: integration step used [s].
    """

    labels: tuple[str, ...]
    sample_times: np.ndarray
    acceleration_local: np.ndarray
    readings: np.ndarray
    q: np.ndarray | None
    q_dot: np.ndarray | None
    wind_times: np.ndarray
    wind_speed: np.ndarray
    wind_direction: np.ndarray
    mean_speed: np.ndarray
    step: float
    info: dict = field(default_factory=dict)


class _WindField:
    """Streaming generator of the spanwise wind on a half-step time grid."""

    def __init__(self, recipe: WindRecipe, nodes_m: np.ndarray, coherence_length: float,
                 half_step: float, turbulence_rng: np.random.Generator,
                 direction_rng: np.random.Generator, first_index: int = 0) -> None:
        self.recipe = recipe
        distance = np.abs(nodes_m[:, None] - nodes_m[None, :])
        self.cholesky = np.linalg.cholesky(np.exp(-distance / coherence_length))
        self.a = math.exp(-half_step / recipe.integral_time)
        self.b = math.sqrt(1.0 - self.a * self.a)
        self.half_step = half_step
        self.rng_u = turbulence_rng
        self.rng_d = direction_rng
        self.state_u: np.ndarray | None = None
        self.state_d: np.ndarray | None = None
        self.next_index = first_index

    def _ou(self, rng: np.random.Generator, count: int, width: int,
            state: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        from scipy.signal import lfilter  # imported here: see identify's imports

        shocks = rng.standard_normal((count, width))
        if state is None:  # stationary start: the first value is a plain draw
            first = shocks[:1]
            rest, _ = lfilter([self.b], [1.0, -self.a], shocks[1:], axis=0,
                              zi=self.a * first)
            values = np.concatenate([first, rest])
        else:
            values, _ = lfilter([self.b], [1.0, -self.a], shocks, axis=0,
                                zi=self.a * state[None, :])
        return values, values[-1]

    def block(self, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The next ``count`` half-step points: t [s], V_mean [m/s], u' (count, nodes),
        direction [deg, from]."""
        r = self.recipe
        t = (self.next_index + np.arange(count)) * self.half_step
        self.next_index += count
        xi, self.state_u = self._ou(self.rng_u, count, self.cholesky.shape[0], self.state_u)
        d, self.state_d = self._ou(self.rng_d, count, 1, self.state_d)
        ramp = r.ramp_duration or r.duration
        frac = np.clip(t / ramp, 0.0, 1.0)
        mean = r.mean_speed(t)
        direction = r.direction_start + (r.direction_end - r.direction_start) * frac
        direction = direction + r.direction_sigma_deg * d[:, 0]
        return t, mean, xi @ self.cholesky.T, direction


def _deciding_sets(cfg, beta: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Index of the set deciding at each mean wind (yaw [rad], reference speed [m/s]):
    :func:`mechanics.directions.deciding_sets`, the one priority rule; refuses a mean
    wind no set holds."""
    index = deciding_sets(cfg.aero_sets, beta, speed, cfg.speed_factor, cfg.cable.diameter,
                          cfg.kinematic_viscosity)
    if np.any(index == NO_SET):
        k = int(np.flatnonzero(index == NO_SET)[0])
        raise InputError(f"the mean wind of the recipe (|beta| = "
                         f"{float(np.degrees(np.abs(beta[k]))):.2f} deg, V = "
                         f"{float(speed[k]):.2f} m/s) lies outside every coefficient set of "
                         "the stay: it cannot be simulated")
    return index


def simulate(stay: StayModel, wind: WindRecipe, sensor: AccelerometerSpec,
             settings: SimulationSettings = SimulationSettings()) -> SimulationResult:
    """Integrate the stay's response to ``wind`` and sample ``sensor``.

    Args:
        stay: the stay (its config supplies m, b, rho, k_v, bearing and aero data).
        wind: mean ramp, turbulence and direction of the wind, its duration [s], the
            anemometer rate [Hz] (``wind.rate``) and the seed.
        sensor: the accelerometer (position, rate, noise, axes).
        settings: wind-field and numerical settings.

    Raises:
        InputError: if the stay has no aerodynamic data or the rates do not fit the step.
    """
    cfg = stay.config
    if not cfg.aero_sets:
        raise InputError(f"cable {cfg.name} names no aerodynamic data")
    # A sensor slower than the largest step is sampled every `sub` steps; a faster one
    # (real accelerometers: 50-200 Hz) `per_step` times within each step, from the step's
    # cubic Hermite interpolation (see _dense_samples): its rate does not shrink the step.
    per_step = _samples_per_step(sensor.rate, wind.rate, settings.max_step)
    sub = max(1, math.ceil((1.0 / sensor.rate) / settings.max_step - 1e-9))
    h = per_step / sensor.rate if per_step > 1 else 1.0 / (sensor.rate * sub)
    half = 0.5 * h
    wind_every = (1.0 / wind.rate) / half
    if abs(wind_every - round(wind_every)) > 1e-6:
        raise InputError(f"the anemometer period 1/{wind.rate:g} s must be a multiple of the "
                         f"half integration step {half:g} s")
    wind_every = round(wind_every)
    n_spin = int(math.ceil(settings.spin_up / (sub * h) - 1e-9)) * sub
    n_steps = int(math.floor(wind.duration / h + 1e-9)) + n_spin
    labels = stay.labels
    n = len(labels)
    g = stay.galerkin
    omega0 = stay.reference_frequency
    m = cfg.cable.mass_per_length

    # Force grid: interior Chebyshev nodes, CC weights, shapes interpolated there.
    grid = ChebyshevGrid.of_order(settings.force_order)
    inner = slice(1, settings.force_order)
    s_nodes = grid.nodes[inner]
    weights = grid.weights[inner]
    shapes = np.array([stay.shape_at(label, s_nodes) for label in labels])  # (n, k)
    families = np.array([stay.family(label) for label in labels])
    b_v = (shapes * (families == 0)[:, None]).T  # (k, n): v_dot at nodes = b_v @ q_dot
    b_w = (shapes * (families == 1)[:, None]).T
    p_v = (b_v * weights[:, None]).T / m  # (n, k): generalised force from f_v
    p_w = (b_w * weights[:, None]).T / m
    load_uniform_v = p_v.sum(axis=1)
    load_uniform_w = p_w.sum(axis=1)
    mass_inv = np.linalg.inv(g.mass)
    damping = mass_inv @ (omega0 * g.structural_damping)
    stiffness = mass_inv @ (omega0**2 * g.stiffness)
    p_v = mass_inv @ p_v
    p_w = mass_inv @ p_w
    load_uniform_v = mass_inv @ load_uniform_v
    load_uniform_w = mass_inv @ load_uniform_w
    sensor_row = np.array([float(stay.shape_at(label, sensor.position)) for label in labels])
    sensor_v = sensor_row * (families == 0)
    sensor_w = sensor_row * (families == 1)

    rho, diameter, k_v = cfg.air_density, cfg.cable.diameter, cfg.speed_factor
    inclination = cfg.cable.chord_inclination
    intensity = wind.turbulence_intensity

    seeds = np.random.SeedSequence(wind.seed).spawn(3)
    rngs = [np.random.Generator(np.random.PCG64(s)) for s in seeds]
    field_ = _WindField(wind, s_nodes * cfg.cable.cable_length, settings.coherence_length,
                        half, rngs[0], rngs[1], first_index=-2 * n_spin)
    middle = len(s_nodes) // 2  # s = 1/2 (even order): the anemometer's point

    nu = cfg.kinematic_viscosity
    stretching = settings.elastic_form != "none"
    if stretching:
        elastic = elastic_terms(stay.static, stay.in_plane, stay.out_of_plane, labels,
                                settings.elastic_form)
        elastic_gain = mass_inv * omega0**2  # n(q) is per nondimensional time squared

    def acceleration(q, q_dot, speed_nodes, n_local, mean_load, aero):
        velocity = np.stack([b_v @ q_dot, b_w @ q_dot], axis=-1)
        f = nonlinear_force(n_local, velocity, speed_nodes, aero, rho, diameter, nu,
                            hold_at_limits=True)
        out = p_v @ f[:, 0] + p_w @ f[:, 1] - mean_load - damping @ q_dot - stiffness @ q
        if stretching:
            out = out - elastic_gain @ elastic.force(q)
        return out

    def mean_loads(n_mean, mean_speed, deciding):
        """Generalised force of the mean wind on the cable at rest, per half-step point."""
        force = np.empty((len(mean_speed), 2))
        for index in np.unique(deciding):
            at = deciding == index
            force[at] = nonlinear_force(n_mean[at], np.zeros((int(at.sum()), 2)),
                                        mean_speed[at], cfg.aero_sets[index], rho, diameter,
                                        nu, hold_at_limits=True)
        return np.outer(force[:, 0], load_uniform_v) + np.outer(force[:, 1], load_uniform_w)

    if settings.initial_state is None:
        q = np.zeros(n)
        q_dot = np.zeros(n)
    else:
        q = np.array(settings.initial_state[0], dtype=float)
        q_dot = np.array(settings.initial_state[1], dtype=float)

    n_samples = ((n_steps - n_spin) * per_step if per_step > 1
                 else (n_steps - n_spin) // sub + 1)
    if per_step > 1:
        n_samples += 1  # the record's last point
        dense = _dense_weights(per_step)
        pending = None  # (q, q_dot, acceleration, mean speed) at the last step's start
    sample_times = np.arange(n_samples) / sensor.rate
    acc_v = np.empty(n_samples)
    acc_w = np.empty(n_samples)
    keep = settings.keep_states
    q_out = np.empty((n, n_samples)) if keep else None
    qd_out = np.empty((n, n_samples)) if keep else None
    mean_out = np.empty(n_samples)
    wind_t, wind_v, wind_d = [], [], []
    bearing = cfg.chord_bearing
    last_wind = -1
    carry = None
    n_steps_total = n_steps
    step = 0
    while step <= n_steps:
        count = min(_CHUNK_STEPS, n_steps - step + 1)
        # Steps [step, step + count) need the half-step points 2 step .. 2 (step + count).
        t_half, mean, u, direction = field_.block(2 * count + 1 if carry is None else 2 * count)
        if carry is not None:  # the previous block's last point starts this one
            t_half = np.concatenate([[carry[0]], t_half])
            mean = np.concatenate([[carry[1]], mean])
            u = np.concatenate([carry[2][None, :], u])
            direction = np.concatenate([[carry[3]], direction])
        theta = theta_from_direction(np.radians(direction), bearing)
        n_loc = horizontal_wind_local(theta, inclination)
        theta_mean = theta_from_direction(
            np.radians(wind.direction_start + (wind.direction_end - wind.direction_start)
                       * np.clip(t_half / (wind.ramp_duration or wind.duration), 0.0, 1.0)),
            bearing)
        n_mean = horizontal_wind_local(theta_mean, inclination)
        deciding = _deciding_sets(cfg, wind_angles(n_mean)[1], mean)
        speed = np.maximum(k_v * mean[:, None] * (1.0 + intensity * u), 0.0)
        mean_load = mean_loads(n_mean, k_v * mean, deciding)
        first = 2 * (step - n_spin)
        for j in range((-first) % wind_every, len(t_half), wind_every):
            index = first + j
            if index > last_wind and 0.0 <= t_half[j] <= wind.duration + 1e-9:
                last_wind = index
                wind_t.append(t_half[j])
                wind_v.append(max(mean[j] * (1.0 + intensity * u[j, middle]), 0.0))
                wind_d.append(wrap_degrees(direction[j]))
        for k in range(count):
            i0, i1, i2 = 2 * k, 2 * k + 1, 2 * k + 2
            aero = cfg.aero_sets[deciding[i1]]  # the mean wind's set over the whole step
            a1 = acceleration(q, q_dot, speed[i0], n_loc[i0], mean_load[i0], aero)
            if per_step > 1 and step + k >= n_spin:
                now = (q, q_dot, a1, mean[i0])
                if pending is not None:  # the step just integrated, sampled within
                    at = slice((step + k - 1 - n_spin) * per_step,
                               (step + k - n_spin) * per_step)
                    _dense_samples(dense, h, pending, now, at, sensor_v, sensor_w,
                                   acc_v, acc_w, mean_out, q_out, qd_out)
                pending = now
                if step + k == n_steps:  # the record's last point
                    _dense_samples(dense[:1], h, now, now, slice(n_samples - 1, n_samples),
                                   sensor_v, sensor_w, acc_v, acc_w, mean_out, q_out,
                                   qd_out)
            elif per_step == 1 and step + k >= n_spin and (step + k - n_spin) % sub == 0:
                idx = (step + k - n_spin) // sub
                acc_v[idx] = sensor_v @ a1
                acc_w[idx] = sensor_w @ a1
                mean_out[idx] = mean[i0]
                if keep:
                    q_out[:, idx] = q
                    qd_out[:, idx] = q_dot
            if step + k == n_steps:
                break
            k1q, k1v = q_dot, a1
            k2q = q_dot + half * k1v
            k2v = acceleration(q + half * k1q, k2q, speed[i1], n_loc[i1], mean_load[i1], aero)
            k3q = q_dot + half * k2v
            k3v = acceleration(q + half * k2q, k3q, speed[i1], n_loc[i1], mean_load[i1], aero)
            k4q = q_dot + h * k3v
            k4v = acceleration(q + h * k3q, k4q, speed[i2], n_loc[i2], mean_load[i2], aero)
            q = q + (h / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
            q_dot = q_dot + (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        carry = (t_half[-1], mean[-1], u[-1], direction[-1])
        step += count
    local = np.vstack([np.zeros(n_samples), acc_v, acc_w])
    readings = sensor.measure(sample_times, local, stay.tangent_angle(sensor.position),
                              rngs[2])
    return SimulationResult(
        labels=labels, sample_times=sample_times, acceleration_local=local,
        readings=readings, q=q_out, q_dot=qd_out, wind_times=np.array(wind_t),
        wind_speed=np.array(wind_v), wind_direction=np.array(wind_d), mean_speed=mean_out,
        step=h, info={"force_nodes": len(s_nodes), "substeps": sub,
                      "spin_up_steps": n_spin, "steps": n_steps_total,
                      "samples_per_step": per_step},
    )


def _samples_per_step(rate: float, wind_rate: float, max_step: float) -> int:
    """Sensor samples per integration step: 1 for a sensor period of at least the largest
    step ``max_step`` [s], else the largest k with k / rate <= max_step for which the
    anemometer period 1/``wind_rate`` [s] is a whole number of half steps (so the wind is
    sampled where the integration evaluates it)."""
    if 1.0 / rate >= max_step - 1e-12:
        return 1
    for k in range(max(1, math.floor(max_step * rate + 1e-9)), 0, -1):
        halves = 2.0 * rate / (wind_rate * k)
        if abs(halves - round(halves)) <= 1e-9:
            return k
    return 1  # no k fits: the step is the sensor period (the half-step check decides)


def _dense_weights(per_step: int) -> np.ndarray:
    """Cubic Hermite weights at theta = j / per_step (j = 0 .. per_step - 1) of a step:
    rows (h00, h10, h01, h11) for a value and (h00', h10', h01', h11') for its derivative
    (per unit theta), shape (per_step, 2, 4)."""
    t = np.arange(per_step) / per_step
    value = np.stack([2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2,
                      t**3 - t**2], axis=-1)
    slope = np.stack([6 * t**2 - 6 * t, 3 * t**2 - 4 * t + 1, -6 * t**2 + 6 * t,
                      3 * t**2 - 2 * t], axis=-1)
    return np.stack([value, slope], axis=1)


def _dense_samples(weights, h, start, end, at, sensor_v, sensor_w, acc_v, acc_w, mean_out,
                   q_out, qd_out) -> None:
    """The samples within one step of length ``h`` [s] from its ends ``start``, ``end``
    = (q, q_dot, acceleration, mean speed): q from the Hermite cubic on (q, q_dot), q_dot
    from the one on (q_dot, acceleration) and the acceleration as that cubic's derivative
    (exact at the ends, third order in h between them); the mean speed linear."""
    (q0, v0, a0, m0), (q1, v1, a1, m1) = start, end
    value, slope = weights[:, 0], weights[:, 1]
    velocity_ends = np.stack([v0, h * a0, v1, h * a1])  # (4, n)
    acc = slope @ velocity_ends / h  # (k, n)
    acc_v[at] = acc @ sensor_v
    acc_w[at] = acc @ sensor_w
    theta = np.arange(len(weights)) / max(len(weights), 1)
    mean_out[at] = m0 + (m1 - m0) * theta
    if q_out is not None:
        q_out[:, at] = (value @ np.stack([q0, h * v0, q1, h * v1])).T
        qd_out[:, at] = (value @ velocity_ends).T
