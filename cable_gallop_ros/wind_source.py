"""Synthetic anemometer signals from a documented recipe and a seed (no ROS).

Speed: a mean that ramps linearly from ``speed_start`` to ``speed_end`` [m/s]
over ``ramp_duration`` (then holds), plus turbulence u'(t) with standard
deviation ``turbulence_intensity`` * mean and an exponential autocorrelation of
integral time scale ``integral_time`` (a first-order, Ornstein-Uhlenbeck
process: its spectrum is S(f) = 4 sigma^2 T / (1 + (2 pi f T)^2)). Speeds are
clipped at 0.

Direction (meteorological, from, degrees): a mean that veers linearly from
``direction_start`` to ``direction_end`` over the ramp, plus an independent
first-order process of standard deviation ``direction_sigma_deg``; wrapped into
[0, 360).

The same recipe and seed give the same samples on every machine (numpy's
PCG64 generator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WindRecipe:
    """Parameters of a synthetic wind record (SI units, directions in degrees).

    Attributes:
        duration: record length [s].
        rate: sample rate of both sensors [Hz].
        speed_start, speed_end: mean speed at the start and end of the ramp [m/s].
        ramp_duration: ramp length [s]; None = the whole record.
        turbulence_intensity: sigma_u / mean speed [-].
        integral_time: integral time scale of the turbulence [s].
        direction_start, direction_end: mean direction at the start and end of the
            ramp [deg], meteorological (from).
        direction_sigma_deg: standard deviation of the direction fluctuation [deg].
        seed: random seed.
    """

    duration: float = 60.0
    rate: float = 20.0
    speed_start: float = 10.0
    speed_end: float = 10.0
    ramp_duration: float | None = None
    turbulence_intensity: float = 0.0
    integral_time: float = 10.0
    direction_start: float = 45.0
    direction_end: float = 45.0
    direction_sigma_deg: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        checks = [
            (self.duration > 0.0, "duration must be > 0 s"),
            (0.0 < self.rate <= 1000.0, "rate must lie in (0, 1000] Hz"),
            (self.speed_start >= 0.0 and self.speed_end >= 0.0, "mean speeds must be >= 0"),
            (self.ramp_duration is None
             or (math.isfinite(self.ramp_duration) and self.ramp_duration > 0.0),
             "ramp must be a finite number of seconds > 0"),
            (0.0 <= self.turbulence_intensity <= 1.0, "turbulence intensity must be in [0, 1]"),
            (self.integral_time > 0.0, "integral time must be > 0 s"),
            (0.0 <= self.direction_sigma_deg <= 90.0, "direction sigma must be in [0, 90] deg"),
        ]
        values = [self.duration, self.rate, self.speed_start, self.speed_end,
                  self.turbulence_intensity, self.integral_time, self.direction_start,
                  self.direction_end, self.direction_sigma_deg]
        if not all(math.isfinite(v) for v in values):
            raise ValueError("wind recipe values must be finite")
        for ok, text in checks:
            if not ok:
                raise ValueError(text)

    @property
    def count(self) -> int:
        """Number of samples."""
        return int(math.floor(self.duration * self.rate + 1e-9)) + 1


def _first_order_noise(rng: np.random.Generator, count: int, dt: float, time_scale: float
                       ) -> np.ndarray:
    """Unit-variance Ornstein-Uhlenbeck samples (exact discretisation)."""
    a = math.exp(-dt / time_scale)
    b = math.sqrt(1.0 - a * a)
    shocks = rng.standard_normal(count)
    out = np.empty(count)
    value = shocks[0]
    for k in range(count):
        if k:
            value = a * value + b * shocks[k]
        out[k] = value
    return out


def generate(recipe: WindRecipe) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample times [s], speeds [m/s] and directions [deg, from] of ``recipe``."""
    n = recipe.count
    dt = 1.0 / recipe.rate
    t = np.arange(n) * dt
    ramp = recipe.ramp_duration or recipe.duration
    frac = np.clip(t / ramp, 0.0, 1.0)
    mean = recipe.speed_start + (recipe.speed_end - recipe.speed_start) * frac
    rng = np.random.default_rng(recipe.seed)
    speed_noise = _first_order_noise(rng, n, dt, recipe.integral_time)
    direction_noise = _first_order_noise(rng, n, dt, recipe.integral_time)
    speed = np.maximum(mean * (1.0 + recipe.turbulence_intensity * speed_noise), 0.0)
    direction = recipe.direction_start + (recipe.direction_end - recipe.direction_start) * frac
    direction = np.mod(direction + recipe.direction_sigma_deg * direction_noise, 360.0)
    direction = np.where(direction >= 360.0, 0.0, direction)  # mod rounds -tiny up to 360
    return t, speed, direction
