"""The model file of one stay: its format only (save, load, validate).

The model is built by :mod:`precompute`; this module writes and reads it.

The model file is JSON (never a pickle): an envelope

    {"format": "cable_gallop_ros.model", "schema_version": 1,
     "sha256": <hex digest of the canonical payload>, "payload": {...}}

whose payload holds everything the monitor needs: static shape, modes, Galerkin
matrices, the direction table, the cable's orientation, the coefficient set and
provenance. The canonical payload text is ``json.dumps(payload, sort_keys=True,
separators=(",", ":"))``; floats round-trip exactly. Non-finite numbers are
stored as null (not assessed) or the string "inf" (no onset below the limit).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .aero_file import aero_from_dict, aero_to_yaml_dict
from .errors import UserError
from .files import MAX_MODEL_BYTES, FileInputError, OutputFile, load_json, read_text, shown
from .mechanics.aero import AeroCoefficients
from .mechanics.direction_table import ASSESSED, OUTSIDE_AERO_DATA, STABLE_TO_LIMIT, DirectionTable
from .mechanics.galerkin import FAMILY_INDEX, GalerkinModel, parse_mode_labels
from .mechanics.hopf import HOPF_TYPES
from .mechanics.postcritical import AmplitudeTable
from .mechanics.span_wind import WindModel
from .mechanics.wind_profile import TerrainSector, WindProfile
from .yaml_fields import ConfigError

MODEL_FORMAT = "cable_gallop_ros.model"
# 2: several coefficient sets, adaptive direction table; 3: coefficient sets valid over a
# Reynolds-number range decide by speed (speed segments per node), held calm coefficients;
# 4: the wind model (uniform, or a height profile and the local inclination along the span)
# and the optional amplitude table (``precompute --postcritical``)
MODEL_SCHEMA_VERSION = 4
# Read too: version 3 is version 4 without the wind model (the uniform wind) and without an
# amplitude table
LEGACY_SCHEMA_VERSION = 3


class ModelFileError(UserError, ValueError):
    """A model file is missing, corrupt, of another version or malformed."""


@dataclass(frozen=True)
class PrecomputedModel:
    """Everything the monitor needs for one stay, as loaded from a model file.

    Attributes:
        model_id: short identifier (cable name and a digest of the inputs).
        cable_name: the stay's name.
        chord_bearing: plan bearing of the chord, lower to upper anchorage [rad].
        inclination: chord inclination phi [rad].
        speed_factor: k_v = U / V.
        galerkin: the reduced model.
        aero_sets: the coefficient sets in priority order (the first valid at a
            direction's yaw angle decides there; the table records which).
        diameter: cable diameter b [m] (for the Reynolds number).
        kinematic_viscosity: nu of the air [m^2/s], or None (each set's own, else the
            default of :mod:`mechanics.coefficients`).
        table: V_cr and damping over the reduced wind angle.
        static: summary numbers of the catenary (SI, see :func:`static_summary`).
        modes: nodes and nodal shapes: {"nodes": [...], "v1": {...}, ...}.
        static_profile: sampled shape, tension and curvature (see :func:`static_profile`).
        design_point: V_cr of the configured report cases at the design theta
            ({"theta_deg", "alpha_deg", "beta_deg", "assessed", "cases": [...]}).
        provenance: inputs and software that produced the file.
        amplitude_table: predicted limit-cycle amplitude over direction and speed
            (``precompute --postcritical``), or None.
        wind_model: how the wind varies along the span (the table was built with it;
            ``speed_factor`` is its k_v at mid-span).
    """

    model_id: str
    cable_name: str
    chord_bearing: float
    inclination: float
    speed_factor: float
    galerkin: GalerkinModel
    aero_sets: tuple[AeroCoefficients, ...]
    diameter: float
    kinematic_viscosity: float | None
    table: DirectionTable
    static: dict
    modes: dict
    static_profile: dict
    design_point: dict
    provenance: dict
    amplitude_table: AmplitudeTable | None = None
    wind_model: WindModel | None = None

    def __post_init__(self) -> None:
        if self.wind_model is None:
            object.__setattr__(self, "wind_model", WindModel(speed_factor=self.speed_factor))

    @property
    def set_names(self) -> tuple[str, ...]:
        """Names of the coefficient sets, in priority order."""
        return tuple(s.name for s in self.aero_sets)


# ---------------------------------------------------------------------------
# Save


def canonical_json(payload: dict) -> str:
    """The canonical text of ``payload`` (sorted keys, no spaces, no nan/inf)."""
    return json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _finite_or_marker(values: np.ndarray) -> list:
    out = []
    for v in np.asarray(values, dtype=float).ravel():
        if math.isnan(v):
            out.append(None)
        elif math.isinf(v):
            out.append("inf" if v > 0 else "-inf")
        else:
            out.append(float(v))
    return out


def model_to_payload(model: PrecomputedModel) -> dict:
    """The JSON payload of ``model`` (see module docstring)."""
    g, t = model.galerkin, model.table
    assessed = np.flatnonzero(t.assessed)
    return {
        "model_id": model.model_id,
        "cable_name": model.cable_name,
        "orientation": {
            "chord_bearing_deg": math.degrees(model.chord_bearing),
            "chord_inclination_deg": math.degrees(model.inclination),
        },
        "speed_factor": model.speed_factor,
        "wind_model": model.wind_model.to_json(),
        "static": model.static,
        "modes": model.modes,
        "galerkin": {
            "labels": list(g.labels),
            "families": g.families.tolist(),
            "frequencies": g.frequencies.tolist(),
            "mass": g.mass.tolist(),
            "stiffness": g.stiffness.tolist(),
            "structural_damping": g.structural_damping.tolist(),
            "projection": g.projection.tolist(),
            "aero_scale": g.aero_scale,
        },
        "aero_sets": [aero_to_yaml_dict(x) for x in model.aero_sets],
        "air": {"diameter": model.diameter,
                "kinematic_viscosity": model.kinematic_viscosity},
        "direction_table": {
            "theta_reduced": t.theta_reduced.tolist(),
            "status": t.status.tolist(),
            "alpha": t.alpha.tolist(),
            "beta": t.beta.tolist(),
            "critical_speed": _finite_or_marker(t.critical_speed),
            "deciding_set": t.deciding_set.tolist(),
            "speed_range": [_finite_or_marker(row) for row in t.speed_range],
            "critical_branch": t.critical_branch.tolist(),
            "windows": [[_finite_or_marker(w) for w in node] for node in t.windows],
            "segments": [[[*_finite_or_marker([low, high]), index] for low, high, index in node]
                         for node in t.segments],
            "held_below": _finite_or_marker(t.held_below),
            "max_speed": t.max_speed,
            "damping_speeds": t.damping_speeds.tolist(),
            "damping_rows": assessed.tolist(),
            "damping_ratio": [_finite_or_marker(t.damping_ratio[k]) for k in assessed],
            "set_names": list(t.set_names),
            "tolerance": t.tolerance,
            "relative_tolerance": t.relative_tolerance,
        },
        "static_profile": model.static_profile,
        "design_point": model.design_point,
        "provenance": model.provenance,
    } | ({} if model.amplitude_table is None else
         {"amplitude_table": _amplitude_table_json(model.amplitude_table)})


def _amplitude_table_json(table: AmplitudeTable) -> dict:
    return {
        "theta_reduced": table.theta_reduced.tolist(),
        "speeds": table.speeds.tolist(),
        "amplitude_ratio": [_finite_or_marker(row) for row in table.amplitude_ratio],
        "lowest_cycle_speed": _finite_or_marker(table.lowest_cycle_speed),
        "hopf_speed": _finite_or_marker(table.hopf_speed),
        "hopf_type": list(table.hopf_type),
        "lyapunov_coefficient": _finite_or_marker(table.lyapunov_coefficient),
        "elastic_form": table.elastic_form,
        "aero": table.aero,
        "elapsed_s": table.elapsed_s,
    }


def save_model(model: PrecomputedModel, path: str | Path) -> None:
    """Write ``model`` to ``path`` atomically (temporary file, then rename)."""
    payload = model_to_payload(model)
    text = canonical_json(payload)
    envelope = {
        "format": MODEL_FORMAT,
        "schema_version": MODEL_SCHEMA_VERSION,
        "sha256": hashlib.sha256(text.encode()).hexdigest(),
        "payload": payload,
    }
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ModelFileError(f"cannot write model file {path}: {exc.strerror or exc}") from None
    try:  # beside the target and renamed onto it; a device is written in place
        with OutputFile(path, "model file") as handle:
            json.dump(envelope, handle, sort_keys=True, separators=(",", ":"), allow_nan=False)
            handle.write("\n")
    except FileInputError as exc:
        raise ModelFileError(str(exc)) from None


# ---------------------------------------------------------------------------
# Load and validate


class _Reader:
    """Checked access into the payload; errors name the dotted field."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, field: str, message: str) -> ModelFileError:
        return ModelFileError(f"model file {self.path}: field '{field}' {message}")

    def get(self, data: dict, field: str, kind: type | tuple):
        node = data
        for part in field.split("."):
            if isinstance(node, list) and part.isdigit() and int(part) < len(node):
                node = node[int(part)]  # an entry of a list, by its position
                continue
            if not isinstance(node, dict) or part not in node:
                raise self.fail(field, "is missing")
            node = node[part]
        if kind is float:
            if isinstance(node, bool) or not isinstance(node, (int, float)):
                raise self.fail(field, f"must be a number, got {type(node).__name__}")
            try:
                value = float(node)
            except OverflowError:
                raise self.fail(field, "is too large for a float") from None
            if not math.isfinite(value):
                raise self.fail(field, "must be finite")
            return value
        if not isinstance(node, kind):
            raise self.fail(field, f"has the wrong type {type(node).__name__}")
        return node

    def optional(self, data: dict, field: str, kind: type | tuple):
        """Like :meth:`get`, but None when the field holds null."""
        parent, _, last = field.rpartition(".")
        node = self.get(data, parent, dict) if parent else data
        if last not in node:
            raise self.fail(field, "is missing")
        return None if node[last] is None else self.get(data, field, kind)

    def array(self, data: dict, field: str, shape: tuple, allow_markers: bool = False,
              integer: bool = False) -> np.ndarray:
        """A nested list of JSON numbers as an array of ``shape`` (-1: any length).

        With ``allow_markers``, null (nan) and "inf" are allowed; with ``integer``,
        only whole numbers of at most 2**53 (exact in a float; larger ones would be cast
        to garbage integers).
        """
        raw = self.get(data, field, list)
        numbers = self._numbers(raw, field, allow_markers, integer, depth=len(shape))
        try:
            values = np.array(numbers, dtype=float)
        except ValueError:
            raise self.fail(field, "has rows of unequal length") from None
        if values.shape != shape and not (
            len(shape) == len(values.shape)
            and all(s in (-1, v) for s, v in zip(shape, values.shape))
        ):
            raise self.fail(field, f"has shape {values.shape}, expected {shape}")
        return values

    def _numbers(self, raw, field: str, allow_markers: bool, integer: bool, depth: int):
        if depth > 1:
            if not all(isinstance(row, list) for row in raw):
                raise self.fail(field, "must be a nested list (a matrix)")
            return [self._numbers(row, field, allow_markers, integer, depth - 1) for row in raw]
        out = []
        for value in raw:
            if allow_markers and value is None:
                out.append(math.nan)
            elif allow_markers and value == "inf":
                out.append(math.inf)
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                expected = 'a number, null or "inf"' if allow_markers else "a number"
                raise self.fail(field, f"holds {shown(value)}, expected {expected}")
            else:
                try:
                    number = float(value)
                except OverflowError:
                    raise self.fail(field, "holds a number too large for a float") from None
                if not math.isfinite(number):
                    raise self.fail(field, "must hold finite numbers only")
                if integer and (number != round(number) or abs(number) > 2**53):
                    raise self.fail(field, f"holds {shown(value)}, expected a whole number")
                out.append(number)
        return out


def load_model(path: str | Path) -> PrecomputedModel:
    """Read and validate a model file.

    Raises:
        ModelFileError: missing or unreadable file, not a model file, another schema
            version, checksum mismatch, or a missing or malformed field.
    """
    path = Path(path)
    try:
        envelope = load_json(read_text(path, "cable_gallop_ros model", MAX_MODEL_BYTES), path,
                             "cable_gallop_ros model file")
    except FileInputError as exc:
        raise ModelFileError(f"{exc}; create one with `cable-gallop precompute`") from None
    if not isinstance(envelope, dict) or envelope.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{path} is not a cable_gallop_ros model file (format field)")
    version = envelope.get("schema_version")
    if version not in (MODEL_SCHEMA_VERSION, LEGACY_SCHEMA_VERSION) or isinstance(version,
                                                                                 bool):
        raise ModelFileError(
            f"model file {path} has schema version {shown(version)}; this software reads "
            f"version {MODEL_SCHEMA_VERSION} (and {LEGACY_SCHEMA_VERSION}, the uniform wind "
            "without an amplitude table): run `cable-gallop precompute` again"
        )
    payload = envelope.get("payload")
    if not isinstance(payload, dict):
        raise ModelFileError(f"model file {path}: the payload is missing")
    try:
        digest = hashlib.sha256(canonical_json(payload).encode()).hexdigest()
    except ValueError:
        raise ModelFileError(f"model file {path}: payload holds non-finite numbers") from None
    if envelope.get("sha256") != digest:
        raise ModelFileError(
            f"model file {path}: checksum mismatch (file changed or damaged after precompute)"
        )
    if version == LEGACY_SCHEMA_VERSION:
        newer = [key for key in ("wind_model", "amplitude_table") if key in payload]
        if newer:
            raise ModelFileError(f"model file {path}: schema version {version} must not hold "
                                 f"the field {newer[0]!r} (version {MODEL_SCHEMA_VERSION}'s)")
    return _model_from_payload(payload, _Reader(path), legacy=version == LEGACY_SCHEMA_VERSION)


def _model_from_payload(p: dict, r: _Reader, legacy: bool = False) -> PrecomputedModel:
    """The model of a checked payload (``legacy``: version 3's, the uniform wind)."""
    labels = r.get(p, "galerkin.labels", list)
    n = len(labels)
    try:
        if n == 0 or not all(isinstance(x, str) for x in labels):
            raise ValueError("empty")
        # A selection skips blank items and trims labels; a file's labels must be exact.
        if parse_mode_labels(labels) != labels:
            raise ValueError("not canonical")
    except ValueError:
        raise r.fail("galerkin.labels", "must be a non-empty list of mode labels") from None
    families = r.array(p, "galerkin.families", (n,), integer=True).astype(int)
    if not np.array_equal(families, [FAMILY_INDEX[label[0]] for label in labels]):
        raise r.fail("galerkin.families", "must be 0 for v modes and 1 for w modes")
    galerkin = GalerkinModel(
        labels=tuple(labels),
        families=families,
        frequencies=r.array(p, "galerkin.frequencies", (n,)),
        mass=r.array(p, "galerkin.mass", (n, n)),
        stiffness=r.array(p, "galerkin.stiffness", (n, n)),
        structural_damping=r.array(p, "galerkin.structural_damping", (n, n)),
        projection=r.array(p, "galerkin.projection", (n, n)),
        aero_scale=r.get(p, "galerkin.aero_scale", float),
    )
    raw_sets = r.get(p, "aero_sets", list)
    if not raw_sets or not all(isinstance(x, dict) for x in raw_sets):
        raise r.fail("aero_sets", "must be a non-empty list of coefficient sets")
    try:
        aero_sets = tuple(aero_from_dict(x, f"model file {r.path} (aero_sets[{k}])")
                          for k, x in enumerate(raw_sets))
    except ConfigError as exc:
        raise ModelFileError(str(exc)) from None
    diameter = r.get(p, "air.diameter", float)
    if not 0.0 < diameter <= 5.0:
        raise r.fail("air.diameter", "must lie in (0, 5] m")
    viscosity = r.optional(p, "air.kinematic_viscosity", float)
    if viscosity is not None and not 0.0 < viscosity < 1.0:
        raise r.fail("air.kinematic_viscosity", "must lie in (0, 1) m^2/s")
    table = _direction_table(p, r, len(aero_sets))
    bearing = r.get(p, "orientation.chord_bearing_deg", float)
    inclination = r.get(p, "orientation.chord_inclination_deg", float)
    if not 0.0 <= bearing <= 360.0:
        raise r.fail("orientation.chord_bearing_deg", "must lie in [0, 360] deg")
    if not 0.0 <= inclination < 90.0:
        raise r.fail("orientation.chord_inclination_deg", "must lie in [0, 90) deg")
    speed_factor = r.get(p, "speed_factor", float)
    if not 0.0 < speed_factor <= 5.0:
        raise r.fail("speed_factor", "must lie in (0, 5] (the cable file's range)")
    static = r.get(p, "static", dict)
    for key in ("H", "c", "sag", "gamma"):
        r.get(p, f"static.{key}", float)
    wind_model = (WindModel(speed_factor=speed_factor) if legacy
                  else _wind_model(p, r, speed_factor))
    return PrecomputedModel(
        model_id=r.get(p, "model_id", str),
        cable_name=r.get(p, "cable_name", str),
        chord_bearing=math.radians(bearing),
        inclination=math.radians(inclination),
        speed_factor=speed_factor,
        galerkin=galerkin,
        aero_sets=aero_sets,
        diameter=diameter,
        kinematic_viscosity=viscosity,
        table=table,
        static=static,
        modes=r.get(p, "modes", dict),
        static_profile=_profile(p, r),
        design_point=r.get(p, "design_point", dict),
        provenance=r.get(p, "provenance", dict),
        amplitude_table=_amplitude_table(p, r) if "amplitude_table" in p else None,
        wind_model=wind_model,
    )


def _amplitude_table(p: dict, r: _Reader) -> AmplitudeTable:
    """The amplitude table, every array checked against the others."""
    key = "amplitude_table."
    theta = r.array(p, key + "theta_reduced", (-1,))
    count = len(theta)
    if (count < 1 or np.any(theta < 0.0) or np.any(theta > 0.5 * math.pi + 1e-12)
            or np.any(np.diff(theta) <= 0.0)):
        raise r.fail(key + "theta_reduced", "must increase within [0, pi/2]")
    speeds = r.array(p, key + "speeds", (-1,))
    if len(speeds) < 2 or speeds[0] < 0.0 or np.any(np.diff(speeds) <= 0.0):
        raise r.fail(key + "speeds", "must be at least two increasing speeds >= 0")
    amplitude = r.array(p, key + "amplitude_ratio", (count, len(speeds)), allow_markers=True)
    if np.any(np.isinf(amplitude)) or np.any(amplitude < 0.0):
        raise r.fail(key + "amplitude_ratio", "must hold amplitudes >= 0 or null")
    arrays = {}
    for name in ("lowest_cycle_speed", "hopf_speed"):
        arrays[name] = r.array(p, key + name, (count,), allow_markers=True)
        if np.any(np.isinf(arrays[name])) or np.any(arrays[name] < 0.0):
            raise r.fail(key + name, "must hold speeds >= 0 or null")
    l1 = r.array(p, key + "lyapunov_coefficient", (count,), allow_markers=True)
    if np.any(np.isinf(l1)):
        raise r.fail(key + "lyapunov_coefficient", "must hold numbers or null")
    types = r.get(p, key + "hopf_type", list)
    if len(types) != count or not all(t in HOPF_TYPES for t in types):
        raise r.fail(key + "hopf_type", f"must hold {count} of "
                     + ", ".join(repr(t) for t in HOPF_TYPES))
    if any((t == "") != math.isnan(v) for t, v in zip(types, arrays["hopf_speed"])):
        raise r.fail(key + "hopf_type", "must be '' exactly where hopf_speed is null")
    form = r.get(p, key + "elastic_form", str)
    aero = r.get(p, key + "aero", str)
    elapsed = r.get(p, key + "elapsed_s", float)
    return AmplitudeTable(theta, speeds, amplitude, arrays["lowest_cycle_speed"],
                          arrays["hopf_speed"], tuple(types), l1, form, aero, elapsed)


def _wind_model(p: dict, r: _Reader, speed_factor: float) -> WindModel:
    """The wind model section, checked against the model's speed factor."""
    kind = r.get(p, "wind_model.kind", str)
    local = r.get(p, "wind_model.local_inclination", bool)
    if kind == "uniform":
        factor = r.get(p, "wind_model.speed_factor", float)
        if factor != speed_factor:
            raise r.fail("wind_model.speed_factor", "differs from the model's speed_factor")
        return WindModel(speed_factor=factor, local_inclination=local)
    if kind != "profile":
        raise r.fail("wind_model.kind", "must be 'uniform' or 'profile'")
    raw = r.get(p, "wind_model.profile", dict)
    known = {"code", "terrain_category", "exponent", "lower_anchorage_height",
             "reference_height", "sectors"}  # sectors: optional, newer files only
    if set(raw) - known:
        raise r.fail("wind_model.profile", f"has unknown fields {sorted(set(raw) - known)}")

    def optional(key: str, kind: type):
        return r.optional(p, f"wind_model.profile.{key}", kind) if key in raw else None

    sectors = []
    for k, entry in enumerate(r.get(p, "wind_model.profile.sectors", list)
                              if "sectors" in raw else []):
        where = f"wind_model.profile.sectors.{k}"
        if not isinstance(entry, dict) or set(entry) - {"from_deg", "to_deg",
                                                        "terrain_category", "exponent"}:
            raise r.fail(where, "must be a mapping of from_deg, to_deg and "
                         "terrain_category or exponent")
        sectors.append(TerrainSector(
            r.get(p, f"{where}.from_deg", float), r.get(p, f"{where}.to_deg", float),
            *(r.optional(p, f"{where}.{key}", kind) if key in entry else None
              for key, kind in (("terrain_category", str), ("exponent", float)))))
    try:
        profile = WindProfile(
            code=r.get(p, "wind_model.profile.code", str),
            lower_anchorage_height=r.get(p, "wind_model.profile.lower_anchorage_height",
                                         float),
            terrain_category=optional("terrain_category", str),
            exponent=optional("exponent", float),
            reference_height=optional("reference_height", float),
            sectors=tuple(sectors))
    except UserError as exc:
        raise r.fail("wind_model.profile", str(exc)) from None
    return WindModel(profile=profile, local_inclination=local)


def _direction_table(p: dict, r: _Reader, set_count: int) -> DirectionTable:
    """The adaptive direction table, every array checked against the others."""
    key = "direction_table."
    theta = r.array(p, key + "theta_reduced", (-1,))
    count = len(theta)
    if (count < 2 or theta[0] != 0.0 or abs(theta[-1] - 0.5 * math.pi) > 1e-12
            or np.any(np.diff(theta) < 0.0)):
        raise r.fail(key + "theta_reduced", "must rise from 0 to pi/2")
    same = np.flatnonzero(np.diff(theta) == 0.0)
    if np.any(np.diff(same) == 1):
        raise r.fail(key + "theta_reduced", "holds an angle more than twice")
    status = r.array(p, key + "status", (count,), integer=True).astype(int)
    if not np.all(np.isin(status, (ASSESSED, OUTSIDE_AERO_DATA, STABLE_TO_LIMIT))):
        raise r.fail(key + "status", "holds an unknown status code")
    critical = r.array(p, key + "critical_speed", (count,), allow_markers=True)
    if np.any(np.isnan(critical) != (status == OUTSIDE_AERO_DATA)) or np.any(
        np.isinf(critical) != (status == STABLE_TO_LIMIT)
    ):
        raise r.fail(key + "critical_speed", "disagrees with the status codes")
    if np.any(critical[status == ASSESSED] <= 0.0):
        raise r.fail(key + "critical_speed", "must be positive where assessed")
    deciding = r.array(p, key + "deciding_set", (count,), integer=True).astype(int)
    if np.any((deciding < -1) | (deciding >= set_count)) or np.any(
            (deciding == -1) != (status == OUTSIDE_AERO_DATA)):
        raise r.fail(key + "deciding_set", "must name a coefficient set where assessed")
    speed_range = r.array(p, key + "speed_range", (count, 2), allow_markers=True)
    assessed = status != OUTSIDE_AERO_DATA
    bounds = speed_range[assessed]
    if np.any(np.isnan(bounds)) or np.any(bounds[:, 0] < 0.0) or np.any(
            bounds[:, 1] <= bounds[:, 0]):
        raise r.fail(key + "speed_range", "must be [V_lo, V_hi] with 0 <= V_lo < V_hi")
    windows_raw = r.get(p, key + "windows", list)
    if len(windows_raw) != count:
        raise r.fail(key + "windows", f"must have {count} entries")
    windows = []
    for k, node in enumerate(windows_raw):
        pairs = r.array({"w": node}, "w", (-1, 2), allow_markers=True) if node else []
        for low, high in pairs:
            if not (0.0 <= low < high):
                raise r.fail(key + f"windows[{k}]", "must hold [V_from, V_to] pairs")
        windows.append(tuple((float(a), float(b)) for a, b in pairs))
    segments_raw = r.get(p, key + "segments", list)
    if len(segments_raw) != count:
        raise r.fail(key + "segments", f"must have {count} entries")
    segments = []
    for k, node in enumerate(segments_raw):
        rows = r.array({"s": node}, "s", (-1, 3), allow_markers=True) if node else []
        field = key + f"segments[{k}]"
        if bool(len(rows)) != bool(assessed[k]):
            raise r.fail(field, "must list the speed segments exactly where assessed")
        previous = -math.inf
        for low, high, index in rows:
            if not (previous <= low < high) or index != int(index) or not (
                    0 <= index < set_count):
                raise r.fail(field, "must hold increasing [V_lo, V_hi, set index] rows")
            previous = high
        segments.append(tuple((float(a), float(b), int(c)) for a, b, c in rows))
    held_below = r.array(p, key + "held_below", (count,))
    if np.any(held_below < 0.0):
        raise r.fail(key + "held_below", "must be speeds >= 0")
    speeds = r.array(p, key + "damping_speeds", (-1,))
    if (len(speeds) < 2 or speeds[0] != 0.0 or np.any(np.diff(speeds) <= 0.0)
            or not np.allclose(np.diff(speeds), speeds[1], rtol=1e-9, atol=0.0)):
        raise r.fail(key + "damping_speeds", "must increase uniformly from 0")
    rows = r.array(p, key + "damping_rows", (-1,), integer=True).astype(int)
    if not np.array_equal(rows, np.flatnonzero(assessed)):
        raise r.fail(key + "damping_rows", "must list the assessed directions")
    damping = np.full((count, len(speeds)), np.nan)
    if len(rows):
        damping[rows] = r.array(p, key + "damping_ratio", (len(rows), len(speeds)),
                                allow_markers=True)
    max_speed = r.get(p, key + "max_speed", float)
    if max_speed <= 0.0:
        raise r.fail(key + "max_speed", "must be positive")
    names = r.get(p, key + "set_names", list)
    if len(names) != set_count or not all(isinstance(n, str) for n in names):
        raise r.fail(key + "set_names", "must name every coefficient set")
    return DirectionTable(
        theta_reduced=theta,
        alpha=r.array(p, key + "alpha", (count,)),
        beta=r.array(p, key + "beta", (count,)),
        status=status,
        critical_speed=critical,
        deciding_set=deciding,
        speed_range=speed_range,
        critical_branch=r.array(p, key + "critical_branch", (count,), integer=True).astype(int),
        windows=tuple(windows),
        max_speed=max_speed,
        damping_speeds=speeds,
        damping_ratio=damping,
        set_names=tuple(names),
        tolerance=r.get(p, key + "tolerance", float),
        relative_tolerance=r.get(p, key + "relative_tolerance", float),
        segments=tuple(segments),
        held_below=held_below,
    )


def _profile(p: dict, r: _Reader) -> dict:
    """The static profile, every array checked to the same length."""
    count = len(r.get(p, "static_profile.s", list))
    return {key: r.array(p, f"static_profile.{key}", (count,)).tolist()
            for key in ("s", "x", "y", "tau", "kappa")}
