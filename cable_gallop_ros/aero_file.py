"""Aerodynamic coefficient-set YAML files (schema ``cable_gallop_ros/aero/2``; the older
``cable_gallop_ros/aero/1`` is still read): validation, loading, writing back.

Every number is SI unless its key ends in ``_deg`` (degrees). Errors raise
:class:`~.yaml_fields.ConfigError` with the file, the dotted field name and what was
expected. The schema is documented in ``config/README.md``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .files import shown
from .mechanics.aero import AeroCoefficients, AeroDataError
from .mechanics.coefficients import BASES
from .yaml_fields import ConfigError, Fields, read_yaml_mapping

AERO_SCHEMA = "cable_gallop_ros/aero/2"
AERO_SCHEMA_V1 = "cable_gallop_ros/aero/1"  # signed beta, no Re axis: still read
KINEMATIC_VISCOSITY_RANGE = (1e-6, 1e-4)  # m^2/s: air between about -50 and +300 deg C
# |cd|, |cl| of a cylinder are of order 1; far above this the interpolants' slopes overflow.
COEFFICIENT_LIMIT = 100.0


def load_aero(path: str | Path, *, check_drag: bool = True) -> AeroCoefficients:
    """Load an aerodynamic coefficient set (schema ``cable_gallop_ros/aero/2``, or the
    older ``cable_gallop_ros/aero/1`` when its yaw angles are >= 0).

    Args:
        path: the YAML file.
        check_drag: check cd > 0 over the validity box now, which builds the
            interpolants (scipy); False leaves it to the first evaluation (a file a cached
            model was built from passed it then).
    """
    path = Path(path)
    coefficients = aero_from_dict(read_yaml_mapping(path, "aerodynamic data"), str(path))
    if check_drag:
        try:
            coefficients.check()
        except AeroDataError as exc:
            raise ConfigError(f"{path}: {exc}") from None
    return coefficients


def aero_from_dict(data: dict, source: str) -> AeroCoefficients:
    """Validate an aerodynamic-data mapping; ``source`` names it in error messages."""
    fields = Fields(data, source)
    schema = fields.data.get("schema")
    if schema == AERO_SCHEMA_V1:
        return _aero_v1(fields)
    if schema != AERO_SCHEMA:
        raise fields.fail("schema", f"must be {AERO_SCHEMA!r} (or the older "
                          f"{AERO_SCHEMA_V1!r}), got {shown(schema)}")
    fields.allow_only(
        "schema", "name", "basis", "independence_principle", "beta_deg", "reynolds", "cd",
        "cl", "valid_beta_deg", "valid_reynolds", "hold_below_reynolds", "kinematic_viscosity",
        "provenance",
    )
    name = fields.text("name")
    basis = fields.text("basis")
    if basis not in BASES:
        raise fields.fail("basis", f"must be one of {', '.join(BASES)}, got {shown(basis)}")
    independence = fields.flag("independence_principle", default=False)
    if independence and basis != "normal":
        raise fields.fail("independence_principle",
                          "needs basis: normal (the curve is cd_N over Re_N)")
    reynolds = fields.number_list("reynolds", min_length=2) if fields.has("reynolds") else None
    if independence:
        if fields.has("beta_deg"):
            raise fields.fail("beta_deg", "must be absent with the independence principle "
                              "(the set is one curve cd_N over Re_N)")
        if reynolds is None:
            raise fields.fail("reynolds", "is required with the independence principle")
        beta = None
        drag = fields.number_table("cd", len(reynolds), None)
        lift = np.zeros_like(drag)
        if fields.has("cl"):
            raise fields.fail("cl", "must be absent with the independence principle (cl = 0)")
    else:
        beta_deg = _yaw_angles(fields, "beta_deg", fields.number_list("beta_deg", min_length=2))
        beta = np.radians(beta_deg)
        columns = None if reynolds is None else len(reynolds)
        drag = fields.number_table("cd", len(beta), columns)
        lift = fields.number_table("cl", len(beta), columns)
    _check_coefficients(fields, drag=drag, lift=lift)
    valid_beta = _yaw_angles(fields, "valid_beta_deg",
                             np.array(fields.pair("valid_beta_deg", "deg")))
    if np.any(valid_beta > 90.0):
        raise fields.fail("valid_beta_deg", "must lie within [0, 90] deg")
    valid_reynolds = None
    if fields.has("valid_reynolds"):
        # Also without a reynolds axis: Re-independent data valid only near the Reynolds
        # numbers they were obtained at (a calibrated set).
        valid_reynolds = fields.pair("valid_reynolds", "Reynolds number")
        if not 0.0 < valid_reynolds[0] < valid_reynolds[1] < math.inf:
            raise fields.fail("valid_reynolds", "must be [Re_min, Re_max] with "
                              "0 < Re_min < Re_max, finite")
    elif reynolds is not None:
        raise fields.fail("valid_reynolds", "is required with a reynolds axis: "
                          "[Re_min, Re_max] where the data may be used")
    hold = fields.flag("hold_below_reynolds", default=False)
    if hold and valid_reynolds is None:
        raise fields.fail("hold_below_reynolds", "needs valid_reynolds (the Reynolds number "
                          "below which the coefficients are held)")
    viscosity = None
    if fields.has("kinematic_viscosity"):
        low, high = KINEMATIC_VISCOSITY_RANGE
        viscosity = fields.number("kinematic_viscosity", low=low, high=high, unit="m^2/s")
    return _make_aero(
        fields, name=name, beta=beta, drag=drag, lift=lift,
        valid_beta=tuple(np.radians(valid_beta)), provenance=_provenance(fields),
        reynolds=reynolds, valid_reynolds=valid_reynolds, basis=basis,
        independence_principle=independence, kinematic_viscosity=viscosity,
        hold_below_reynolds=hold,
    )


def _aero_v1(fields: Fields) -> AeroCoefficients:
    """The older schema: beta over signed yaw, no Reynolds number, total basis."""
    fields.allow_only("schema", "name", "beta_deg", "cd", "cl", "valid_beta_deg", "provenance")
    name = fields.text("name")
    beta_deg = _yaw_angles(fields, "beta_deg", fields.number_list("beta_deg", min_length=2))
    drag = fields.number_list("cd", min_length=2)
    lift = fields.number_list("cl", min_length=2)
    _check_coefficients(fields, drag=drag, lift=lift)
    valid = fields.number_list("valid_beta_deg", min_length=2)
    if len(valid) != 2:
        raise fields.fail("valid_beta_deg", "must be [beta_min, beta_max] in degrees")
    valid = _yaw_angles(fields, "valid_beta_deg", valid)
    return _make_aero(
        fields, name=name, beta=np.radians(beta_deg), drag=drag, lift=lift,
        valid_beta=(math.radians(valid[0]), math.radians(valid[1])),
        provenance=_provenance(fields),
    )


def _check_coefficients(fields: Fields, **tables: np.ndarray) -> None:
    """Refuse aerodynamic coefficients beyond +/- COEFFICIENT_LIMIT (a typo, not data)."""
    for label, key in (("drag", "cd"), ("lift", "cl")):
        values = tables[label]
        if np.any(np.abs(values) > COEFFICIENT_LIMIT):
            worst = float(values.flat[np.argmax(np.abs(values))])
            raise fields.fail(key, f"holds {worst:g}; coefficients lie within "
                              f"+/- {COEFFICIENT_LIMIT:g}")


def _yaw_angles(fields: Fields, key: str, values: np.ndarray) -> np.ndarray:
    """Yaw angles [deg] of a coefficient table: 0 <= beta < 90 (validity up to 90)."""
    if np.any(values < 0.0):
        raise fields.fail(
            key, "holds negative yaw angles: cd and cl are even in beta (the section's "
            "reflection through its normal plane leaves them unchanged), so a set gives "
            "beta >= 0 only and the other sign follows; drop the negative half (it must "
            "mirror the positive one)")
    if key == "beta_deg" and np.any(values >= 90.0):
        raise fields.fail(key, "values must lie in [0, 90) deg")
    return values


def _provenance(fields: Fields) -> dict:
    provenance = fields.data.get("provenance", {})
    if not isinstance(provenance, dict):
        raise fields.fail("provenance", "must be a mapping")
    return provenance


def _make_aero(fields: Fields, **values) -> AeroCoefficients:
    try:
        return AeroCoefficients(**values)
    except AeroDataError as exc:
        raise ConfigError(f"{fields.path}: {exc}") from None


def aero_to_yaml_dict(coefficients: AeroCoefficients) -> dict:
    """The YAML mapping (schema ``cable_gallop_ros/aero/2``) that :func:`load_aero`
    reads back into ``coefficients``."""

    def numbers(values: np.ndarray) -> list:
        return np.asarray(values, dtype=float).tolist()

    document = {"schema": AERO_SCHEMA, "name": coefficients.name, "basis": coefficients.basis,
                "independence_principle": bool(coefficients.independence_principle)}
    if coefficients.beta is not None:
        document["beta_deg"] = numbers(np.degrees(coefficients.beta))
    if coefficients.has_reynolds:
        document["reynolds"] = numbers(coefficients.reynolds)
    document["cd"] = numbers(coefficients.drag)
    if not coefficients.independence_principle:
        document["cl"] = numbers(coefficients.lift)
    document["valid_beta_deg"] = [float(math.degrees(x)) for x in coefficients.valid_beta]
    if coefficients.has_reynolds_box:
        document["valid_reynolds"] = [float(x) for x in coefficients.valid_reynolds]
    if coefficients.hold_below_reynolds:
        document["hold_below_reynolds"] = True
    if coefficients.kinematic_viscosity is not None:
        document["kinematic_viscosity"] = float(coefficients.kinematic_viscosity)
    document["provenance"] = coefficients.provenance
    return document
