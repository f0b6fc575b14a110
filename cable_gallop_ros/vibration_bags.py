"""Documented, seeded recipes of vibration bags; writing and reading them.

A recipe names the stay (a cable YAML, optionally with its mean static tension scaled
by ``tension_factor``: the unstretched length is changed until the catenary's mean
tension is that fraction of the design's), the wind (a
:class:`~cable_gallop_ros.wind_source.WindRecipe`: mean ramp, first-order turbulence,
direction ramp and fluctuation, anemometer rate, seed), the accelerometer
(:class:`~cable_gallop_ros.vibration.simulate.AccelerometerSpec`) and the simulation
settings. :func:`write_vibration_bag` simulates it and writes an MCAP bag (ROS 2 profile,
through :class:`bag.writing.BagWriter`) with

- ``/wind/speed``, ``/wind/direction``: std_msgs/msg/Float64, V [m/s] at mid-span and the
  meteorological direction [deg, from], as in the project's wind bags, quantised to the
  anemometer resolution (0.01 m/s, 0.1 deg);
- ``/<stay>/accel``: sensor_msgs/msg/Imu, linear_acceleration in the sensor frame, header
  stamp = sample time = log time;
- with a load cell (:class:`LoadCellSpec`), ``/<stay>/force``:
  geometry_msgs/msg/WrenchStamped, the static tension of the simulated stay at the load
  cell's anchorage (the catenary's: the simulator's true tension) times its calibration
  gain, with white noise, in wrench.force.x [N];
- a metadata record ``cable_gallop_ros.vibration_recipe`` with the recipe as JSON, the
  software version and the command that regenerates the file.

The same recipe gives the same file on the same machine (seeded PCG64 streams; the
float arithmetic is deterministic).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .bag import BagError
from .bag.encoding import (
    IMU_TYPE,
    WRENCH_TYPE,
    decode_imu,
    decode_scalar,
    decode_wrench_force,
    encode_float64,
    encode_imu,
    encode_wrench_stamped,
)
from .bag.imu_arrays import ImuArrays, read_imu_arrays
from .bag.reading import ReadReport, read_bag
from .bag.writing import BagWriter
from .config import CableConfig, load_cable
from .errors import InputError
from .files import load_json
from .mechanics.angles import wrap_degrees
from .mechanics.catenary import solve_static
from .package_data import resolve_path
from .vibration.simulate import AccelerometerSpec, SimulationResult, SimulationSettings, simulate
from .vibration.stay import StayModel
from .vibration.tension import length_for_tension, tensions, with_cable_length
from .wind_source import WindRecipe

METADATA_NAME = "cable_gallop_ros.vibration_recipe"
SPEED_TOPIC = "/wind/speed"
DIRECTION_TOPIC = "/wind/direction"
FLOAT64 = "std_msgs/msg/Float64"
SPEED_RESOLUTION = 0.01  # m/s
DIRECTION_RESOLUTION = 0.1  # deg


@dataclass(frozen=True)
class LoadCellSpec:
    """A load cell at an anchorage of the simulated stay.

    Attributes:
        anchorage: "lower" or "upper": whose static tension it reads.
        rate: sample rate [Hz].
        noise: white noise of one reading / the true force [-].
        gain: reading / true force [-] (1.1: a 10 % calibration error).
        frame_id: header.frame_id of the messages.
    """

    anchorage: str = "lower"
    rate: float = 1.0
    noise: float = 0.002
    gain: float = 1.0
    frame_id: str = "load_cell"

    def __post_init__(self) -> None:
        if self.anchorage not in ("lower", "upper"):
            raise InputError("load cell anchorage must be lower or upper")
        if not (math.isfinite(self.rate) and 0.0 < self.rate <= 1000.0):
            raise InputError("load cell rate must lie in (0, 1000] Hz")
        if not (math.isfinite(self.noise) and self.noise >= 0.0
                and math.isfinite(self.gain) and self.gain > 0.0):
            raise InputError("load cell noise must be >= 0 and its gain > 0")


@dataclass(frozen=True)
class VibrationRecipe:
    """One synthetic stay recording.

    Attributes:
        cable: cable YAML: a path, or ``package://cable_gallop_ros/...`` for a shipped one.
        tension_factor: mean static tension / design mean static tension [-].
        stay: stay name; the accelerometer topic is ``/<stay>/accel``.
        wind: the wind (its ``rate`` is the anemometer rate, its ``seed`` seeds all
            random streams, its ``duration`` is the record length [s]).
        sensor: the accelerometer.
        settings: wind field and numerics (spin-up, coherence length, force grid).
        modes: modes of the simulated Galerkin model (v1, v2, w1, w2: the resonant pair
            v1/w2 and the fundamental w1).
        load_cell: a load cell on ``/<stay>/force``, or None.
        start_time: time of the first sample [s since the epoch].
        note: what the recording is for.
    """

    cable: str = "package://cable_gallop_ros/config/cables/seed_2c.yaml"
    tension_factor: float = 1.0
    stay: str = "seed_2c"
    wind: WindRecipe = field(default_factory=WindRecipe)
    sensor: AccelerometerSpec = field(default_factory=AccelerometerSpec)
    settings: SimulationSettings = field(default_factory=SimulationSettings)
    modes: tuple[str, ...] = ("v1", "v2", "w1", "w2")
    start_time: float = 1_767_225_600.0  # 2026-01-01T00:00:00Z
    note: str = ""
    load_cell: LoadCellSpec | None = None

    @property
    def accel_topic(self) -> str:
        """Topic of the accelerometer."""
        return f"/{self.stay}/accel"

    @property
    def force_topic(self) -> str:
        """Topic of the load cell."""
        return f"/{self.stay}/force"

    def cable_path(self) -> Path:
        """The cable YAML (a package URL resolved to the installed copy)."""
        return resolve_path(self.cable)

    def to_dict(self) -> dict:
        """The recipe as plain JSON-able values."""
        return dataclasses.asdict(self)


def recipe_from_dict(data: dict) -> VibrationRecipe:
    """Inverse of :meth:`VibrationRecipe.to_dict`."""
    data = dict(data)
    settings = dict(data.pop("settings"))
    if settings.get("initial_state") is not None:
        settings["initial_state"] = tuple(tuple(x) for x in settings["initial_state"])
    sensor = dict(data.pop("sensor"))
    for key in ("bias", "drift_rate", "axis_map"):
        sensor[key] = tuple(sensor[key])
    load_cell = data.pop("load_cell", None)
    data["load_cell"] = None if load_cell is None else LoadCellSpec(**load_cell)
    return VibrationRecipe(wind=WindRecipe(**data.pop("wind")),
                           sensor=AccelerometerSpec(**sensor),
                           settings=SimulationSettings(**settings),
                           modes=tuple(data.pop("modes")), **data)


def stay_config(recipe: VibrationRecipe) -> CableConfig:
    """The cable configuration the recipe simulates (tension factor applied)."""
    config = load_cable(recipe.cable_path())
    if recipe.tension_factor != 1.0:
        design = tensions(solve_static(config.cable))["mean"]
        length = length_for_tension(config, recipe.tension_factor * design, "mean")
        config = with_cable_length(config, length)
    return config


_SPIN_UP = 6000.0
VIBRATION_PRESETS: dict[str, VibrationRecipe] = {
    # Light wind in the critical sector: ambient buffeting for identification. Below the
    # calibrated set's Reynolds range the smooth cylinder's subcritical drag (about 1.2,
    # four times the calibrated 0.3) decides: at 5 m/s its buffeting of w1 reached the
    # 0.5 b amplitude limit, and its aerodynamic damping (about 1 % in v1 and w2) merged
    # the peaks of the 1:1 pair v1-w2 (1.1 % apart); at 2 m/s the record is quiet and the
    # pair resolved (damping about 0.4-0.5 %).
    "calm": VibrationRecipe(
        wind=WindRecipe(duration=10800.0, rate=0.5, speed_start=2.0, speed_end=2.0,
                        turbulence_intensity=0.03, integral_time=10.0, direction_start=47.0,
                        direction_end=47.0, direction_sigma_deg=0.3, seed=21),
        settings=SimulationSettings(spin_up=_SPIN_UP),
        note="light wind (V = 2 m/s from 47 deg, theta = 47 deg): ambient response of "
             "the paper's stay for frequency, damping and tension identification"),
    # The same wind on the stay with 10 % less mean tension.
    "tension_loss": VibrationRecipe(
        tension_factor=0.9,
        wind=WindRecipe(duration=10800.0, rate=0.5, speed_start=4.0, speed_end=4.0,
                        turbulence_intensity=0.03, integral_time=10.0, direction_start=47.0,
                        direction_end=47.0, direction_sigma_deg=0.3, seed=22),
        settings=SimulationSettings(spin_up=_SPIN_UP),
        note="the paper's stay with its mean static tension reduced by 10 % (longer "
             "unstretched length) in a light wind from 47 deg (V = 4 m/s, 3 % turbulence: "
             "a little more excitation than calm)"),
    # A storm ramping through V_cr in the critical sector, then holding above it.
    "storm": VibrationRecipe(
        wind=WindRecipe(duration=12600.0, rate=0.5, speed_start=10.0, speed_end=20.0,
                        ramp_duration=7200.0, turbulence_intensity=0.05, integral_time=10.0,
                        direction_start=45.5, direction_end=45.5, direction_sigma_deg=0.3,
                        seed=23),
        settings=SimulationSettings(spin_up=_SPIN_UP),
        note="storm from 45.5 deg (theta = 45.5 deg, beta = 30.3 deg): mean speed ramps "
             "10 -> 20 m/s over 2 h through V_cr (15.75 m/s) and holds 1.5 h above it"),
    # A day in the critical sector below V_cr, for the damping trend's observed onset:
    # 12 h of strong wind just below V_cr, then (a front, 10 min) 12 h of light wind.
    # Two speeds far apart: the slope's uncertainty falls with their separation, and
    # the damping's absolute uncertainty with the damping itself, so the strong wind's
    # windows pin the zero crossing. Strong wind first: no window holds a response still
    # building up towards the stationary level of the lightly damped mode (at 14 m/s
    # its variance settles with 1/(2 zeta omega) ~ 1.4 h; at 2 m/s within 15 min). The
    # light wind is 2 m/s: at 4 m/s the smooth cylinder's subcritical buffeting of w1
    # passed the 0.5 b amplitude limit.
    # 1 Hz and a 4 s anemometer keep a day in a few MB (v2, 0.24 Hz, is below 0.5 Hz).
    "onset": VibrationRecipe(
        wind=WindRecipe(duration=86400.0, rate=0.25, speed_start=14.0, speed_end=14.0,
                        speed_knots=((0.0, 14.0), (43200.0, 14.0), (43800.0, 2.0)),
                        turbulence_intensity=0.05, integral_time=10.0,
                        direction_start=45.5, direction_end=45.5, direction_sigma_deg=0.3,
                        seed=24),
        sensor=AccelerometerSpec(rate=1.0),
        settings=SimulationSettings(spin_up=20000.0),
        note="a day from 45.5 deg (theta = 45.5 deg, V_cr 15.75 m/s) below the onset: "
             "12 h at 14 m/s (0.89 V_cr), then within 10 min down to 2 m/s (0.13 V_cr) "
             "for 12 h; 1 Hz accelerometer, 0.25 Hz anemometer: the damping trend of v1 "
             "extrapolated to zero against the model's V_cr"),
}


# The calm record with a load cell at the lower anchorage: its accelerometer and wind are
# the calm preset's, message for message (the load cell's noise has its own stream).
VIBRATION_PRESETS["load_cell"] = dataclasses.replace(
    VIBRATION_PRESETS["calm"], load_cell=LoadCellSpec(),
    note="the calm record with a load cell at the lower anchorage (1 Hz, 0.2 % noise): its "
         "force beside the vibration-method tension")

# The calm record at a real accelerometer's rate: the same stay, wind and sensor at 100 Hz
# (integrated at 0.1 s steps and sampled 10 times within each, see vibration.simulate); its
# extra noise is the 100 Hz sensor's own (noise density x sqrt(50 Hz)). Not bundled: 3 h
# are 1.08 M Imu messages, about 42 MB (20 minutes: 4.7 MB, written by a test).
VIBRATION_PRESETS["calm_100hz"] = dataclasses.replace(
    VIBRATION_PRESETS["calm"],
    sensor=dataclasses.replace(VIBRATION_PRESETS["calm"].sensor, rate=100.0),
    note="the calm record seen by a 100 Hz accelerometer (the node decimates it to its "
         "output rate, 2 Hz by default)")
#: Presets whose bags are too large to ship in bags/ (written on demand or in tests).
UNBUNDLED_PRESETS = frozenset({"calm_100hz"})


def load_cell_forces(recipe: VibrationRecipe, times: np.ndarray) -> np.ndarray:
    """The readings [N] of the recipe's load cell at ``times`` [s from the start]: the
    static tension at its anchorage of the simulated stay (tension factor applied) times
    its gain, with white noise of its own seeded stream."""
    spec = recipe.load_cell
    true = tensions(solve_static(stay_config(recipe).cable))[spec.anchorage]
    stream = np.random.SeedSequence(recipe.wind.seed).spawn(4)[3]  # the simulation's 3 first
    noise = np.random.Generator(np.random.PCG64(stream)).standard_normal(len(times))
    return spec.gain * true * (1.0 + spec.noise * noise)


def preset_recipe(name: str, seed: int | None = None, duration: float | None = None
                  ) -> VibrationRecipe:
    """The recipe of preset ``name`` with its seed or record length [s] replaced (a
    shorter record keeps the ramp of the full one, so it is the full one's start).

    Raises:
        InputError: an unknown preset, or a duration that is not positive and finite.
    """
    if name not in VIBRATION_PRESETS:
        raise InputError(f"unknown vibration preset {name!r}; use "
                         f"{', '.join(sorted(VIBRATION_PRESETS))}")
    recipe = VIBRATION_PRESETS[name]
    wind = recipe.wind
    if seed is not None:
        wind = dataclasses.replace(wind, seed=int(seed))
    if duration is not None:
        if not (math.isfinite(duration) and duration > 0.0):
            raise InputError(f"--duration must be a positive number of seconds, got {duration}")
        wind = dataclasses.replace(wind, duration=float(duration),
                                   ramp_duration=wind.ramp_duration or wind.duration)
    return dataclasses.replace(recipe, wind=wind)


def simulate_recipe(recipe: VibrationRecipe) -> tuple[StayModel, SimulationResult]:
    """Build the recipe's stay and simulate it."""
    stay = StayModel.build(stay_config(recipe), recipe.modes)
    return stay, simulate(stay, recipe.wind, recipe.sensor, recipe.settings)


def write_vibration_bag(path: str | Path, recipe: VibrationRecipe, command: str = "",
                        result: SimulationResult | None = None,
                        more: tuple[tuple[str, SimulationResult], ...] = ()
                        ) -> SimulationResult:
    """Simulate ``recipe`` (unless ``result`` is given) and write its MCAP bag.

    Args:
        more: further accelerometers on the same stay: (topic, the recipe simulated with
            that sensor: :func:`simulate_recipe` of ``dataclasses.replace(recipe,
            sensor=...)``, the same wind and seed, so the same cable motion seen at
            another s/l), written beside the first at the same sample times.

    Returns:
        The simulation result.
    """
    if result is None:
        _, result = simulate_recipe(recipe)
    start_ns = int(round(recipe.start_time * 1e9))
    sensor = recipe.sensor
    variance = sensor.noise_sigma ** 2
    with BagWriter(path, flush_interval=3600.0, create="replace") as bag:
        bag.metadata(METADATA_NAME, {
            "recipe": json.dumps(recipe.to_dict(), sort_keys=True),
            "software": f"cable_gallop_ros {__version__}",
            "command": command,
        })
        speed = bag.channel(SPEED_TOPIC, FLOAT64, "sensor")
        direction = bag.channel(DIRECTION_TOPIC, FLOAT64, "sensor")
        accel = bag.channel(recipe.accel_topic, IMU_TYPE, "sensor")
        others = [(bag.channel(topic, IMU_TYPE, "sensor"), other.readings.T)
                  for topic, other in more]
        forces: list[tuple[int, float]] = []
        if recipe.load_cell is not None:
            force = bag.channel(recipe.force_topic, WRENCH_TYPE, "sensor")
            times = np.arange(0.0, float(result.sample_times[-1]) + 1e-9,
                              1.0 / recipe.load_cell.rate)
            forces = list(zip((start_ns + np.round(times * 1e9).astype(np.int64)).tolist(),
                              load_cell_forces(recipe, times).tolist()))
        f = 0
        if any(len(readings) != len(result.readings.T) for _, readings in others):
            raise InputError("further accelerometers must have the first one's samples")
        wind_ns = start_ns + np.round(result.wind_times * 1e9).astype(np.int64)
        sample_ns = start_ns + np.round(result.sample_times * 1e9).astype(np.int64)
        j = 0
        readings = result.readings.T
        for k, t_ns in enumerate(sample_ns):
            while j < len(wind_ns) and wind_ns[j] <= t_ns:
                d = round(float(result.wind_direction[j]) / DIRECTION_RESOLUTION)
                bag.write(direction, int(wind_ns[j]),
                          encode_float64(wrap_degrees(d * DIRECTION_RESOLUTION)))
                v = round(float(result.wind_speed[j]) / SPEED_RESOLUTION) * SPEED_RESOLUTION
                bag.write(speed, int(wind_ns[j]), encode_float64(v))
                j += 1
            while f < len(forces) and forces[f][0] <= t_ns:
                bag.write(force, forces[f][0], encode_wrench_stamped(
                    forces[f][0], recipe.load_cell.frame_id, (forces[f][1], 0.0, 0.0)))
                f += 1
            bag.write(accel, int(t_ns), encode_imu(int(t_ns), sensor.frame_id, readings[k],
                                                   variance))
            for channel, values in others:
                bag.write(channel, int(t_ns), encode_imu(int(t_ns), sensor.frame_id,
                                                         values[k], variance))
    return result


@dataclass
class VibrationBag:
    """The accelerometer and scalar topics of a bag as arrays.

    Attributes:
        accel: Imu topic -> (stamps [ns], readings [m/s^2] of shape (3, k), frame_id).
        forces: WrenchStamped topic -> (stamps [ns], wrench.force [N] of shape (3, k)).
        scalars: Float64/Float32 topic -> (log times [ns], values) (the wind among them).
        recipe: the recipe of the metadata record, or None (a real recording).
        undecodable: messages that did not decode (counted, skipped).
        report: the reader's report (topics, losses, metadata).
    """

    accel: dict[str, tuple[np.ndarray, np.ndarray, str]]
    forces: dict[str, tuple[np.ndarray, np.ndarray]]
    scalars: dict[str, tuple[np.ndarray, np.ndarray]]
    recipe: VibrationRecipe | None
    undecodable: int
    report: ReadReport


SCALAR_TYPES = (FLOAT64, "std_msgs/msg/Float32")


READ_ENGINES = ("auto", "stream", "vector")


def read_engine(engine: str) -> str:
    """The reader ``engine`` stands for: "stream" or "vector" ("auto": the vector reader,
    which reads every bag the stream reader does).

    Raises:
        InputError: an unknown engine.
    """
    if engine not in READ_ENGINES:
        raise InputError(f"unknown engine {engine!r}; use {', '.join(READ_ENGINES)}")
    return "stream" if engine == "stream" else "vector"


def read_vibration_bag(path: str | Path, engine: str = "auto") -> VibrationBag:
    """Read every Imu topic, every WrenchStamped (load cell) topic and every scalar (wind)
    topic of a bag, damage tolerant: what does not decode is counted and skipped.

    Args:
        engine: "stream" (:func:`bag.reading.read_bag`, message by message), "vector"
            (the Imu messages as arrays from whole chunks,
            :func:`bag.imu_arrays.read_imu_arrays`) or "auto" (see :func:`read_engine`).
            Both give the same VibrationBag.

    Raises:
        BagError: as :func:`bag.reading.read_bag` (missing, empty, not MCAP),
            or a recipe record that cannot be read.
        InputError: an unknown engine.
    """
    engine = read_engine(engine)
    report = ReadReport()
    scalars: dict[str, tuple[list[int], list[float]]] = {}
    wrenches: dict[str, list[tuple[int, float, float, float]]] = {}
    bad = 0

    def other(msg) -> None:
        """A WrenchStamped or scalar message (others are not read)."""
        nonlocal bad
        try:
            if msg.type_name == WRENCH_TYPE:
                wrenches.setdefault(msg.topic, []).append(decode_wrench_force(msg.data))
            elif msg.type_name in SCALAR_TYPES:
                value = decode_scalar(msg.data, msg.type_name)
                times, numbers = scalars.setdefault(msg.topic, ([], []))
                times.append(msg.log_time)
                numbers.append(value)
        except BagError:
            bad += 1

    if engine == "stream":
        imu = _read_imu_stream(path, report, other)
    else:
        imu = read_imu_arrays(path, report, other, scalars=True)
    bad += imu.undecodable
    recipe = None
    meta = report.metadata.get(METADATA_NAME)
    if meta and "recipe" in meta:
        try:
            recipe = recipe_from_dict(load_json(meta["recipe"], path, "vibration recipe"))
        except (TypeError, KeyError, ValueError, AttributeError) as exc:
            raise BagError(f"{path}: the metadata record {METADATA_NAME} holds no usable "
                           f"recipe ({exc})") from None
    accel = {topic: (imu.stamps[topic], imu.acceleration[topic], frame)
             for topic, frame in imu.frames.items()}
    arrays = {topic: (np.array(t, dtype=np.int64), np.array(v, dtype=float))
              for topic, (t, v) in scalars.items()}
    arrays.update(imu.scalars)  # the vector reader's: none reach other()
    forces = {topic: (np.array([r[0] for r in rows], dtype=np.int64),
                      np.array([r[1:] for r in rows], dtype=float).T.reshape(3, -1))
              for topic, rows in wrenches.items()}
    return VibrationBag(accel, forces, arrays, recipe, bad, report)


def _read_imu_stream(path: str | Path, report: ReadReport, other) -> ImuArrays:
    """:func:`bag.imu_arrays.read_imu_arrays` message by message (:func:`read_bag` and
    :func:`decode_imu`): the reference the vector reader is held to."""
    stamps: dict[str, list[int]] = {}
    values: dict[str, list[tuple[float, float, float]]] = {}
    frames: dict[str, str] = {}
    bad = 0
    for msg in read_bag(path, report):
        if msg.type_name != IMU_TYPE:
            other(msg)
            continue
        try:
            imu = decode_imu(msg.data)
        except BagError:
            bad += 1
            continue
        stamps.setdefault(msg.topic, []).append(imu.stamp_ns)
        values.setdefault(msg.topic, []).append(imu.acceleration)
        frames.setdefault(msg.topic, imu.frame_id)
    return ImuArrays({t: np.array(v, dtype=np.int64) for t, v in stamps.items()},
                     {t: np.array(v, dtype=float).T.reshape(3, -1) for t, v in values.items()},
                     frames, bad)
