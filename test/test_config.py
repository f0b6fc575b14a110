"""Cable and aerodynamic-data YAML files: bad input is rejected with a message naming
the field and the reason; the shipped seed file loads with its documented values."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from cable_gallop_ros import aero_file, config
from cable_gallop_ros.mechanics.aero import AeroCoefficients
from cable_gallop_ros.yaml_fields import ConfigError

REPO_ROOT = Path(__file__).resolve().parent.parent
SEED_CABLE = REPO_ROOT / "config" / "cables" / "seed_2c.yaml"
SEED_AERO = REPO_ROOT / "config" / "aero" / "seed_2c.yaml"
# The seed file's coefficient sets (the calibrated set first, the generic one behind it);
# variants replace the block with one absolute path.
_SEED_TEXT = SEED_CABLE.read_text(encoding="utf-8")
RELATIVE_AERO_LINE = _SEED_TEXT[_SEED_TEXT.index("aero:"):_SEED_TEXT.index("model:")]


def _cable_text(*replacements: tuple[str, str], aero: str | Path = SEED_AERO) -> str:
    """The seed cable file with ``aero`` pointing to an absolute path and each
    (old, new) text replacement applied; every ``old`` must occur exactly once, so a
    variant cannot silently equal the seed file."""
    text = SEED_CABLE.read_text(encoding="utf-8")
    assert text.count(RELATIVE_AERO_LINE) == 1
    text = text.replace(RELATIVE_AERO_LINE, f"aero: {aero}\n")
    for old, new in replacements:
        assert text.count(old) == 1, f"{old!r} must occur once in the seed file"
        text = text.replace(old, new)
    return text


def _write(tmp_path: Path, text: str | bytes, name: str = "cable.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _load_error(path: Path, loader=config.load_cable) -> str:
    with pytest.raises(ConfigError) as info:
        loader(path)
    return str(info.value)


def _model_section_with(report_cases_text: str) -> tuple[str, str]:
    """A replacement of the seed file's whole report_cases block."""
    text = SEED_CABLE.read_text(encoding="utf-8")
    start = text.index("  report_cases:")
    return text[start:], report_cases_text


# ---------------------------------------------------------------------------
# The seed file


def test_seed_cable_loads_with_documented_values():
    cfg = config.load_cable(SEED_CABLE)
    cable = cfg.cable
    assert cfg.name == "seed_2c"
    assert cable.chord_length == 700.0
    assert cable.chord_inclination == pytest.approx(math.radians(45.0), rel=1e-15)
    assert cable.cable_length == 703.5
    assert cable.mass_per_length == 60.8
    assert cable.diameter == 0.16
    assert cable.elastic_modulus == 2.1e11
    assert cfg.damping_ratio == 0.0008
    assert cfg.air_density == 1.25
    assert cfg.speed_factor == 1.6
    assert cfg.chord_bearing == pytest.approx(math.radians(90.0), rel=1e-15)
    assert cfg.aero is not None
    assert Path(cfg.aero_path) == SEED_AERO.resolve()
    assert cfg.settings.modes == ("v1", "v2", "w1", "w2")
    assert cfg.settings.direction_max_step_deg == 1.0
    assert cfg.settings.direction_tolerance == 0.01
    assert cfg.aero_sets[0] is cfg.aero and cfg.aero_paths[0] == cfg.aero_path
    assert [s.name for s in cfg.aero_sets] == ["seed_2c_calibrated", "smooth_cylinder"]
    assert cfg.kinematic_viscosity is None


def test_seed_scruton_number_is_m_xi_over_rho_b_squared():
    cfg = config.load_cable(SEED_CABLE)
    expected = 60.8 * 0.0008 / (1.25 * 0.16**2)
    assert cfg.scruton_number == pytest.approx(expected, rel=1e-12)
    assert cfg.scruton_number == pytest.approx(1.52, abs=0.01)


def test_exponent_without_sign_is_accepted_as_number(tmp_path):
    text = _cable_text(("elastic_modulus: 2.1e+11", "elastic_modulus: 2.1e11"))
    # Precondition: PyYAML (YAML 1.1) reads 2.1e11 as text, so this exercises the fallback.
    assert yaml.safe_load(text)["material"]["elastic_modulus"] == "2.1e11"
    cfg = config.load_cable(_write(tmp_path, text))
    assert cfg.cable.elastic_modulus == 2.1e11
    assert isinstance(cfg.cable.elastic_modulus, float)


def test_relative_aero_path_resolves_beside_the_cable_file(tmp_path):
    (tmp_path / "cables").mkdir()
    (tmp_path / "aero").mkdir()
    for name in ("seed_2c.yaml", "smooth_cylinder.yaml"):
        (tmp_path / "aero" / name).write_bytes((SEED_AERO.parent / name).read_bytes())
    path = tmp_path / "cables" / "c.yaml"
    path.write_bytes(SEED_CABLE.read_bytes())
    cfg = config.load_cable(path)
    assert cfg.aero_paths == tuple(str((tmp_path / "aero" / name).resolve())
                                   for name in ("seed_2c.yaml", "smooth_cylinder.yaml"))


# ---------------------------------------------------------------------------
# File-level errors


def test_missing_cable_file_is_reported_as_not_found(tmp_path):
    path = tmp_path / "absent.yaml"
    message = _load_error(path)
    assert "not found" in message
    assert str(path) in message


def test_invalid_yaml_is_reported_with_its_line(tmp_path):
    path = _write(tmp_path, "schema: cable_gallop_ros/cable/1\ngeometry: [unclosed\n")
    message = _load_error(path)
    assert str(path) in message
    assert "not valid YAML" in message
    assert "line" in message


def test_top_level_list_is_rejected_as_not_a_mapping(tmp_path):
    message = _load_error(_write(tmp_path, "- chord_length\n- 700\n"))
    assert "mapping" in message
    assert "top level" in message


def test_empty_file_is_rejected_as_not_a_mapping(tmp_path):
    message = _load_error(_write(tmp_path, ""))
    assert "mapping" in message


def test_non_utf8_file_is_rejected_with_config_error(tmp_path):
    path = _write(tmp_path, b"\xff\xfe\x00\x80binary garbage\x9c")
    message = _load_error(path)
    assert str(path) in message


def test_wrong_schema_string_names_the_schema_field(tmp_path):
    text = _cable_text(("schema: cable_gallop_ros/cable/1", "schema: cable_gallop_ros/cable/2"))
    message = _load_error(_write(tmp_path, text))
    assert "field 'schema'" in message
    assert "cable_gallop_ros/cable/1" in message
    assert "cable_gallop_ros/cable/2" in message


def test_missing_required_field_is_named_with_its_section(tmp_path):
    text = _cable_text(("  chord_length: 700.0          # m, anchorage to anchorage\n", ""))
    message = _load_error(_write(tmp_path, text))
    assert "field 'geometry.chord_length'" in message
    assert "is required" in message


def test_missing_section_is_named(tmp_path):
    text = _cable_text(("air:\n  density: 1.25                # kg/m^3\n", ""))
    message = _load_error(_write(tmp_path, text))
    assert "field 'air'" in message
    assert "missing" in message


def test_unknown_field_is_named(tmp_path):
    text = _cable_text(("  density: 1.25", "  densty: 1.25"))
    message = _load_error(_write(tmp_path, text))
    assert "field 'air.densty'" in message
    assert "not a known field" in message


# ---------------------------------------------------------------------------
# Bad values


BAD_VALUES = [
    # (id, old text, new text, dotted field, reason in the message)
    ("non-number", "chord_length: 700.0", "chord_length: abc",
     "geometry.chord_length", "must be a number"),
    ("bool", "chord_length: 700.0", "chord_length: true",
     "geometry.chord_length", "must be a number"),
    ("nan", "chord_length: 700.0", "chord_length: .nan",
     "geometry.chord_length", "must be finite"),
    ("inf", "mass_per_length: 60.8", "mass_per_length: .inf",
     "material.mass_per_length", "must be finite"),
    ("minus-inf", "density: 1.25", "density: -.inf", "air.density", "must be finite"),
    ("negative-mass", "mass_per_length: 60.8", "mass_per_length: -60.8",
     "material.mass_per_length", "out of range"),
    ("zero-diameter", "diameter: 0.16", "diameter: 0", "material.diameter", "out of range"),
    ("zero-modulus", "elastic_modulus: 2.1e+11", "elastic_modulus: 0",
     "material.elastic_modulus", "out of range"),
    ("inclination-90", "chord_inclination_deg: 45.0", "chord_inclination_deg: 90",
     "geometry.chord_inclination_deg", "out of range"),
    ("damping-too-high", "damping_ratio: 0.0008", "damping_ratio: 0.5",
     "material.damping_ratio", "out of range"),
    ("damping-negative", "damping_ratio: 0.0008", "damping_ratio: -0.001",
     "material.damping_ratio", "out of range"),
    ("speed-factor-zero", "speed_factor: 1.6", "speed_factor: 0",
     "wind.speed_factor", "out of range"),
    ("old-uniform-step", "direction_max_step_deg: 1.0", "direction_step_deg: 0.1",
     "model.direction_step_deg", "adaptive"),
    ("max-step-too-large", "direction_max_step_deg: 1.0", "direction_max_step_deg: 20",
     "model.direction_max_step_deg", "out of range"),
    ("tolerance-zero", "direction_tolerance: 0.01", "direction_tolerance: 0",
     "model.direction_tolerance", "out of range"),
    ("viscosity-out-of-range", "density: 1.25", "density: 1.25\n  kinematic_viscosity: 0.1",
     "air.kinematic_viscosity", "out of range"),
    ("collocation-not-whole", "collocation_order: 64", "collocation_order: 64.5",
     "model.collocation_order", "whole number"),
    ("bad-mode-label", "modes: [v1, v2, w1, w2]", "modes: [v1, x1]",
     "model.modes", "unknown mode label 'x1'"),
    ("duplicate-mode", "modes: [v1, v2, w1, w2]", "modes: v1,v1",
     "model.modes", "duplicate"),
    ("empty-name", "name: seed_2c", "name: ''", "name", "non-empty string"),
    # plausibility: ranges every real stay fits (a typo of orders of magnitude is caught)
    ("mass-1e300", "mass_per_length: 60.8", "mass_per_length: 1.0e+300",
     "material.mass_per_length", "out of range"),
    ("modulus-tiny", "elastic_modulus: 2.1e+11", "elastic_modulus: 1.0",
     "material.elastic_modulus", "out of range"),
    ("modulus-huge", "elastic_modulus: 2.1e+11", "elastic_modulus: 1.0e+300",
     "material.elastic_modulus", "out of range"),
    ("chord-too-long", "chord_length: 700.0", "chord_length: 7.0e+6",
     "geometry.chord_length", "out of range"),
    ("diameter-huge", "diameter: 0.16", "diameter: 16.0", "material.diameter", "out of range"),
]


@pytest.mark.parametrize(
    ("old", "new", "field", "reason"),
    [case[1:] for case in BAD_VALUES],
    ids=[case[0] for case in BAD_VALUES],
)
def test_bad_value_is_rejected_naming_field_and_reason(tmp_path, old, new, field, reason):
    path = _write(tmp_path, _cable_text((old, new)))
    message = _load_error(path)
    assert str(path) in message
    assert f"field '{field}'" in message
    assert reason in message


@pytest.mark.parametrize(("replacements", "field", "reason"), [
    ((("damping_speed_step: 0.5", "damping_speed_step: 0.01"),
      ("damping_max_speed: 60.0", "damping_max_speed: 1000.0")),
     "model.damping_speed_step", "100001 damping speeds"),
    ((("damping_speed_step: 0.5", "damping_speed_step: 0.01"),
      ("direction_max_step_deg: 1.0", "direction_max_step_deg: 0.01")),
     "model.direction_max_step_deg", "412 MiB of table (9001 nodes x 6001 speeds)"),
], ids=["damping-grid", "direction-and-damping"])
def test_table_settings_in_range_but_too_large_together_are_refused(tmp_path, replacements,
                                                                    field, reason):
    """Each setting in range, their product gigabytes (26.8 GiB for the worst in-range
    choice): refused before anything is allocated."""
    message = _load_error(_write(tmp_path, _cable_text(*replacements)))
    assert f"field '{field}'" in message and reason in message, message


def test_bad_report_case_is_named_with_its_index(tmp_path):
    replacement = _model_section_with("  report_cases:\n    - [v1]\n    - [v1, q7]\n")
    message = _load_error(_write(tmp_path, _cable_text(replacement)))
    assert "field 'model.report_cases[1]'" in message
    assert "unknown mode label 'q7'" in message


def test_report_cases_not_a_list_is_rejected_with_config_error(tmp_path):
    replacement = _model_section_with("  report_cases: 5\n")
    message = _load_error(_write(tmp_path, _cable_text(replacement)))
    assert "field 'model.report_cases'" in message


@pytest.mark.parametrize("length", ["700.0", "650.0"], ids=["equal", "shorter"])
def test_cable_not_longer_than_chord_names_both_lengths(tmp_path, length):
    text = _cable_text(("cable_length: 703.5", f"cable_length: {length}"))
    message = _load_error(_write(tmp_path, text))
    assert "field 'geometry.cable_length'" in message
    assert "chord_length" in message
    assert "longer" in message
    assert f"{float(length):g} m" in message
    assert "700 m" in message


# ---------------------------------------------------------------------------
# The aerodynamic data file


def test_missing_aero_file_is_reported_with_its_path(tmp_path):
    absent = tmp_path / "no_such_aero.yaml"
    message = _load_error(_write(tmp_path, _cable_text(aero=absent)))
    assert "aerodynamic data file not found" in message
    assert str(absent) in message


def test_missing_aero_file_message_names_the_cable_field(tmp_path):
    cable = _write(tmp_path, _cable_text(aero=tmp_path / "no_such_aero.yaml"))
    message = _load_error(cable)
    assert "field 'aero'" in message
    assert str(cable) in message


def _seed_aero_data() -> dict:
    return yaml.safe_load(SEED_AERO.read_text(encoding="utf-8"))


def _swap_first_two_beta(data):
    data["beta_deg"][0], data["beta_deg"][1] = data["beta_deg"][1], data["beta_deg"][0]


def _drop_last_cd(data):
    data["cd"] = data["cd"][:-1]


def _widen_validity(data):
    data["valid_beta_deg"] = [20.0, data["valid_beta_deg"][1]]


def _negative_cd_at_validity_edge(data):
    data["cd"][0] = -0.1


def _wrong_aero_schema(data):
    data["schema"] = "cable_gallop_ros/aero/9"


def _non_finite_cl(data):
    data["cl"][2] = float("nan")


def _validity_with_three_values(data):
    data["valid_beta_deg"] = [27.0, 30.0, 33.0]


def _negative_beta(data):
    data["beta_deg"] = [-3.0, *data["beta_deg"][1:]]


BAD_AERO = [
    ("wrong-schema", _wrong_aero_schema, ["field 'schema'", "cable_gallop_ros/aero/2",
                                          "cable_gallop_ros/aero/1"]),
    ("negative-beta", _negative_beta, ["field 'beta_deg'", "even in beta", "beta >= 0"]),
    ("beta-not-increasing", _swap_first_two_beta, ["beta", "strictly increasing"]),
    ("length-mismatch", _drop_last_cd, ["field 'cd'", "must hold 5 numbers"]),
    ("validity-outside-table", _widen_validity,
     ["validity range", "inside the tabulated beta range"]),
    ("cd-not-positive", _negative_cd_at_validity_edge, ["cd", "positive", "validity range"]),
    ("cl-nan", _non_finite_cl, ["field 'cl'", "finite"]),
    ("validity-three-values", _validity_with_three_values,
     ["field 'valid_beta_deg'", "[min, max]"]),
]


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [case[1:] for case in BAD_AERO],
    ids=[case[0] for case in BAD_AERO],
)
def test_bad_aero_file_is_rejected_with_reason(tmp_path, mutate, expected):
    data = _seed_aero_data()
    mutate(data)
    aero_path = _write(tmp_path, yaml.safe_dump(data, sort_keys=False), "aero.yaml")
    # Directly and through the cable file that refers to it.
    direct = _load_error(aero_path, aero_file.load_aero)
    via_cable = _load_error(_write(tmp_path, _cable_text(aero=aero_path)))
    for message in (direct, via_cable):
        assert str(aero_path) in message
        for text in expected:
            assert text in message


def test_unmodified_aero_data_round_trip_through_yaml_loads(tmp_path):
    """Guards the mutation tests above: the unmutated dump is valid."""
    data = _seed_aero_data()
    aero_path = _write(tmp_path, yaml.safe_dump(data, sort_keys=False), "aero.yaml")
    aero = aero_file.load_aero(aero_path)
    assert aero.drag.tolist() == data["cd"]
    assert aero.lift.tolist() == data["cl"]


def test_cable_without_aero_loads_only_when_aero_not_wanted(tmp_path):
    path = _write(tmp_path, _cable_text((f"aero: {SEED_AERO}", "")))
    message = _load_error(path)
    assert "field 'aero'" in message
    assert "is required" in message
    cfg = config.load_cable(path, with_aero=False)
    assert cfg.aero is None


def test_seed_coefficient_file_records_its_basis():
    data = _seed_aero_data()
    assert data["schema"] == "cable_gallop_ros/aero/2"
    assert data["basis"] == "total" and data["independence_principle"] is False
    aero = aero_file.load_aero(SEED_AERO)
    assert aero.basis == "total" and not aero.independence_principle
    assert not aero.has_reynolds and aero.has_reynolds_box
    assert aero.beta[0] == pytest.approx(math.radians(29.0))
    # Its Reynolds range is its targets' widened by the recorded spread.
    box = data["provenance"]["reynolds"]
    targets = [t["reynolds"] for t in box["targets"]]
    assert aero.valid_reynolds == pytest.approx(
        (min(targets) / box["spread"], max(targets) * box["spread"]), rel=1e-12)


def test_a_set_of_the_older_schema_still_loads_as_before(tmp_path):
    """aero/1 (signed beta, no Re axis, total basis implied) reads into the same set."""
    data = _seed_aero_data()
    data["schema"] = "cable_gallop_ros/aero/1"
    del data["basis"], data["independence_principle"], data["valid_reynolds"]
    older = aero_file.load_aero(_write(tmp_path, yaml.safe_dump(data, sort_keys=False),
                                    "aero.yaml"))
    current = aero_file.load_aero(SEED_AERO)
    assert older.basis == "total" and not older.independence_principle
    for name in ("beta", "drag", "lift", "valid_beta"):
        np.testing.assert_array_equal(getattr(older, name), getattr(current, name))


def test_a_cable_may_name_several_coefficient_sets_in_priority_order(tmp_path):
    smooth = SEED_AERO.parent / "smooth_cylinder.yaml"
    text = _cable_text(aero=SEED_AERO).replace(f"aero: {SEED_AERO}",
                                               f"aero: [{SEED_AERO}, {smooth}]")
    cfg = config.load_cable(_write(tmp_path, text))
    assert [s.name for s in cfg.aero_sets] == ["seed_2c_calibrated", "smooth_cylinder"]
    assert cfg.aero is cfg.aero_sets[0]
    assert cfg.aero_paths == (str(SEED_AERO.resolve()), str(smooth.resolve()))
    assert cfg.aero_sets[1].has_reynolds and cfg.aero_sets[1].independence_principle


@pytest.mark.parametrize(("value", "field", "reason"), [
    ("[]", "aero", "non-empty list"),
    ("[{seed}, {seed}]", "aero", "same name"),
    ("[{seed}, {tmp}/absent.yaml]", "aero[1]", "not found"),
])
def test_bad_coefficient_set_lists_name_the_entry(tmp_path, value, field, reason):
    text = _cable_text(aero=SEED_AERO).replace(
        f"aero: {SEED_AERO}", "aero: " + value.format(seed=SEED_AERO, tmp=tmp_path))
    path = _write(tmp_path, text)
    message = _load_error(path)
    assert str(path) in message and f"field '{field}'" in message and reason in message


def test_air_kinematic_viscosity_is_read(tmp_path):
    text = _cable_text(("density: 1.25", "density: 1.25\n  kinematic_viscosity: 1.6e-5"))
    assert config.load_cable(_write(tmp_path, text)).kinematic_viscosity == 1.6e-5


# ---------------------------------------------------------------------------
# Coefficient sets of the second schema


def _reynolds_table() -> dict:
    return {
        "schema": "cable_gallop_ros/aero/2",
        "name": "table_2d",
        "basis": "total",
        "beta_deg": [0.0, 20.0, 40.0],
        "reynolds": [1.0e5, 3.0e5, 1.0e6],
        "cd": [[1.2, 0.6, 0.3], [1.1, 0.55, 0.3], [0.9, 0.5, 0.28]],
        "cl": [[0.0, 0.0, 0.0], [0.05, 0.1, 0.02], [0.1, 0.15, 0.05]],
        "valid_beta_deg": [0.0, 40.0],
        "valid_reynolds": [1.0e5, 1.0e6],
        "kinematic_viscosity": 1.5e-5,
        "provenance": {"method": "test"},
    }


def _load_aero_dict(tmp_path, data) -> str | AeroCoefficients:
    return aero_file.load_aero(_write(tmp_path, yaml.safe_dump(data, sort_keys=False), "a.yaml"))


def test_shipped_smooth_cylinder_set_loads_with_its_sources():
    aero = aero_file.load_aero(SEED_AERO.parent / "smooth_cylinder.yaml")
    assert aero.basis == "normal" and aero.independence_principle
    assert aero.valid_reynolds == (1e4, 1e7)
    assert aero.valid_beta == pytest.approx((0.0, math.pi / 2))
    sources = " ".join(aero.provenance["sources"])
    for name in ("Roshko", "Achenbach", "Macdonald", "Larose"):
        assert name in sources


def test_two_dimensional_table_loads(tmp_path):
    aero = _load_aero_dict(tmp_path, _reynolds_table())
    assert aero.drag.shape == (3, 3) and aero.has_reynolds
    assert aero.kinematic_viscosity == 1.5e-5
    assert float(aero.values(math.radians(20.0), 3.0e5).drag) == pytest.approx(0.55)


@pytest.mark.parametrize("source", ["seed", "table", "smooth"])
def test_coefficient_sets_round_trip_through_yaml(tmp_path, source):
    original = {
        "seed": lambda: aero_file.load_aero(SEED_AERO),
        "table": lambda: _load_aero_dict(tmp_path, _reynolds_table()),
        "smooth": lambda: aero_file.load_aero(SEED_AERO.parent / "smooth_cylinder.yaml"),
    }[source]()
    document = aero_file.aero_to_yaml_dict(original)
    assert document["schema"] == "cable_gallop_ros/aero/2"
    again = _load_aero_dict(tmp_path, document)
    for name in ("drag", "lift", "reynolds", "valid_reynolds", "basis",
                 "independence_principle", "kinematic_viscosity", "provenance", "name"):
        a, b = getattr(original, name), getattr(again, name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b, name
    if original.beta is not None:
        np.testing.assert_allclose(again.beta, original.beta, rtol=1e-15)


def _mutation(**changes):
    def apply(data):
        for key, value in changes.items():
            if value is None:
                data.pop(key)
            else:
                data[key] = value
    return apply


BAD_AERO_2 = [
    ("basis", _mutation(basis="sideways"), "basis", "must be one of total, normal"),
    ("independence-total", _mutation(independence_principle=True), "independence_principle",
     "normal"),
    ("row-length", _mutation(cd=[[1.2, 0.6, 0.3], [1.1, 0.55], [0.9, 0.5, 0.28]]), "cd[1]",
     "3 numbers"),
    ("row-count", _mutation(cl=[[0.0, 0.0, 0.0]]), "cl", "3 rows"),
    ("no-reynolds-box", _mutation(valid_reynolds=None), "valid_reynolds", "required"),
    ("box-outside", _mutation(valid_reynolds=[5e4, 1e6]), None, "inside the tabulated range"),
    ("box-reversed", _mutation(valid_reynolds=[1e6, 1e5]), "valid_reynolds", "min < max"),
    ("hold-without-box", _mutation(reynolds=None, cd=[1.2, 1.1, 0.9], cl=[0.0, 0.1, 0.1],
                                   valid_reynolds=None, hold_below_reynolds=True),
     "hold_below_reynolds", "needs valid_reynolds"),
    ("box-not-finite", _mutation(reynolds=None, cd=[1.2, 1.1, 0.9], cl=[0.0, 0.1, 0.1],
                                 valid_reynolds=[1e5, float("inf")]), "valid_reynolds", "finite"),
    ("negative-valid-beta", _mutation(valid_beta_deg=[-5.0, 40.0]), "valid_beta_deg",
     "even in beta"),
    ("viscosity", _mutation(kinematic_viscosity=1.0), "kinematic_viscosity", "out of range"),
    ("not-a-flag", _mutation(independence_principle="yes"), "independence_principle",
     "true or false"),
    ("unknown-field", _mutation(cm=[0.0]), "cm", "not a known field"),
    ("no-basis", _mutation(basis=None), "basis", "non-empty string"),
]


@pytest.mark.parametrize(("mutate", "field", "reason"), [c[1:] for c in BAD_AERO_2],
                         ids=[c[0] for c in BAD_AERO_2])
def test_bad_second_schema_set_names_file_and_field(tmp_path, mutate, field, reason):
    data = _reynolds_table()
    mutate(data)
    path = _write(tmp_path, yaml.safe_dump(data, sort_keys=False), "aero.yaml")
    message = _load_error(path, aero_file.load_aero)
    assert str(path) in message and reason in message
    if field is not None:
        assert f"field '{field}'" in message


def test_independence_principle_set_gives_a_normal_curve_only(tmp_path):
    data = {"schema": "cable_gallop_ros/aero/2", "name": "ip", "basis": "normal",
            "independence_principle": True, "reynolds": [1e4, 1e5, 1e6],
            "cd": [1.2, 1.2, 0.4], "valid_beta_deg": [0.0, 60.0],
            "valid_reynolds": [1e4, 1e6]}
    aero = _load_aero_dict(tmp_path, data)
    assert aero.beta is None and np.all(aero.lift == 0.0)
    for extra, field in (({"cl": [0.0, 0.0, 0.0]}, "cl"), ({"beta_deg": [0.0, 10.0]},
                                                          "beta_deg")):
        path = _write(tmp_path, yaml.safe_dump(data | extra), "bad.yaml")
        assert f"field '{field}'" in _load_error(path, aero_file.load_aero)
