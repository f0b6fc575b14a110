"""Cable and aerodynamic-data YAML files: bad input is rejected with a message naming
the field and the reason; the shipped seed file loads with its documented values."""

import math
from pathlib import Path

import pytest
import yaml

from cable_gallop_ros import config
from cable_gallop_ros.config import ConfigError

REPO_ROOT = Path(__file__).resolve().parent.parent
SEED_CABLE = REPO_ROOT / "config" / "cables" / "seed_2c.yaml"
SEED_AERO = REPO_ROOT / "config" / "aero" / "seed_2c.yaml"
RELATIVE_AERO_LINE = "aero: ../aero/seed_2c.yaml"


def _cable_text(*replacements: tuple[str, str], aero: str | Path = SEED_AERO) -> str:
    """The seed cable file with ``aero`` pointing to an absolute path and each
    (old, new) text replacement applied; every ``old`` must occur exactly once, so a
    variant cannot silently equal the seed file."""
    text = SEED_CABLE.read_text(encoding="utf-8")
    assert text.count(RELATIVE_AERO_LINE) == 1
    text = text.replace(RELATIVE_AERO_LINE, f"aero: {aero}")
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
    assert cfg.settings.direction_step_deg == 0.1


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
    (tmp_path / "aero" / "seed_2c.yaml").write_bytes(SEED_AERO.read_bytes())
    path = tmp_path / "cables" / "c.yaml"
    path.write_bytes(SEED_CABLE.read_bytes())
    cfg = config.load_cable(path)
    assert Path(cfg.aero_path) == (tmp_path / "aero" / "seed_2c.yaml").resolve()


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
    ("step-not-dividing-180", "direction_step_deg: 0.1", "direction_step_deg: 0.7",
     "model.direction_step_deg", "must divide 180"),
    ("collocation-not-whole", "collocation_order: 64", "collocation_order: 64.5",
     "model.collocation_order", "whole number"),
    ("bad-mode-label", "modes: [v1, v2, w1, w2]", "modes: [v1, x1]",
     "model.modes", "unknown mode label 'x1'"),
    ("duplicate-mode", "modes: [v1, v2, w1, w2]", "modes: v1,v1",
     "model.modes", "duplicate"),
    ("empty-name", "name: seed_2c", "name: ''", "name", "non-empty string"),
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


BAD_AERO = [
    ("wrong-schema", _wrong_aero_schema, ["field 'schema'", "cable_gallop_ros/aero/1"]),
    ("beta-not-increasing", _swap_first_two_beta, ["beta", "strictly increasing"]),
    ("length-mismatch", _drop_last_cd, ["cd", "same length"]),
    ("validity-outside-table", _widen_validity,
     ["validity range", "inside the tabulated beta range"]),
    ("cd-not-positive", _negative_cd_at_validity_edge, ["cd", "positive", "validity range"]),
    ("cl-nan", _non_finite_cl, ["field 'cl'", "finite"]),
    ("validity-three-values", _validity_with_three_values,
     ["field 'valid_beta_deg'", "[beta_min, beta_max]"]),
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
    direct = _load_error(aero_path, config.load_aero)
    via_cable = _load_error(_write(tmp_path, _cable_text(aero=aero_path)))
    for message in (direct, via_cable):
        assert str(aero_path) in message
        for text in expected:
            assert text in message


def test_unmodified_aero_data_round_trip_through_yaml_loads(tmp_path):
    """Guards the mutation tests above: the unmutated dump is valid."""
    data = _seed_aero_data()
    aero_path = _write(tmp_path, yaml.safe_dump(data, sort_keys=False), "aero.yaml")
    aero = config.load_aero(aero_path)
    assert aero.drag.tolist() == data["cd"]
    assert aero.lift.tolist() == data["cl"]


def test_cable_without_aero_loads_only_when_aero_not_wanted(tmp_path):
    path = _write(tmp_path, _cable_text((f"aero: {SEED_AERO}", "")))
    message = _load_error(path)
    assert "field 'aero'" in message
    assert "is required" in message
    cfg = config.load_cable(path, with_aero=False)
    assert cfg.aero is None
