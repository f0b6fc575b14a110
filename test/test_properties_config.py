"""Property-based tests of the YAML readers: cable descriptions, coefficient sets and the
bounded loader under them (files.load_yaml, files.read_text).

Inputs: edits of the shipped config/ files (keys dropped, values of the wrong type or
size, NaN, 5000-digit integers, deep nesting, aliases and alias bombs, unknown keys),
damaged bytes of the same files, and YAML texts made from scratch. Contract: the file
loads, or a ConfigError (a UserError) of one line names the file; never another
exception, never a hang, never a write to an input.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from property_support import (
    NUMPY_WARNINGS_FAIL,
    RAW_YAML_VALUES,
    REPO_ROOT,
    Raw,
    apply_mutations,
    assert_clear_error,
    byte_mutations,
    document_edits,
    dump_yaml,
    outcome,
    property_settings,
    snapshot,
    unchanged,
)

from cable_gallop_ros import aero_file, config, files, yaml_fields

pytestmark = NUMPY_WARNINGS_FAIL

CONFIG = REPO_ROOT / "config"
# The shipped files, laid out as in config/ so that the cable's relative aero paths hold.
FILES = {
    "cable": Path("cables") / "seed_2c.yaml",
    "aero_seed": Path("aero") / "seed_2c.yaml",
    "aero_smooth": Path("aero") / "smooth_cylinder.yaml",
}
TEXTS = {name: (CONFIG / rel).read_text(encoding="utf-8") for name, rel in FILES.items()}
TREES = {name: yaml.safe_load(text) for name, text in TEXTS.items()}
SECONDS = 10.0  # hard limit of one load


@pytest.fixture(scope="module", autouse=True)
def shipped_files_untouched():
    """The shipped config/ is never written, whatever the examples did."""
    before = snapshot([CONFIG])
    yield
    assert snapshot([CONFIG]) == before


def _load_copy(changed: str, text: str | bytes):
    """Lay the shipped files out in a new folder with ``changed`` replaced by ``text``;
    load the cable. Returns (outcome, the cable path, the changed file's path)."""
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder).resolve()
        for rel in FILES.values():
            (root / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(CONFIG / rel, root / rel)
        target = root / FILES[changed]
        if isinstance(text, bytes):
            target.write_bytes(text)
        else:
            target.write_text(text, encoding="utf-8")
        cable = root / FILES["cable"]
        with unchanged(root):
            result = outcome(lambda: config.load_cable(cable), SECONDS, f"load_cable {changed}")
        if changed != "cable" and result[0] == "ok":
            # A coefficient set that loads as part of the cable loads alone too.
            alone = outcome(lambda: aero_file.load_aero(target), SECONDS, "load_aero")
            assert alone[0] == "ok", alone[1]
        return result, cable, target


def _check(result, cable: Path, target: Path) -> None:
    kind, value = result
    if kind == "error":
        assert isinstance(value, yaml_fields.ConfigError), type(value)
        assert_clear_error(value, cable, target)
        return
    # Accepted: every number the monitor and the model builder use is finite.
    numbers = [value.damping_ratio, value.air_density, value.speed_factor, value.chord_bearing,
               value.cable.chord_length, value.cable.cable_length,
               value.cable.mass_per_length, value.cable.diameter,
               value.cable.elastic_modulus, value.scruton_number]
    assert all(isinstance(x, float) and math.isfinite(x) for x in numbers), numbers
    assert value.aero_sets and len(value.aero_sets) == len(value.aero_paths)


@property_settings(max_examples=150)
@given(st.sampled_from(sorted(FILES)), st.data())
def test_edited_config_files_load_or_are_refused_naming_the_file(changed, data):
    edited = data.draw(document_edits(TREES[changed]), label="edited")
    result, cable, target = _load_copy(changed, dump_yaml(edited.tree))
    _check(result, cable, target)


@property_settings(max_examples=100)
@given(st.sampled_from(sorted(FILES)), st.data())
def test_damaged_bytes_of_config_files_load_or_are_refused_naming_the_file(changed, data):
    original = TEXTS[changed].encode("utf-8")
    steps = data.draw(byte_mutations(len(original)), label="mutations")
    result, cable, target = _load_copy(changed, apply_mutations(original, steps))
    _check(result, cable, target)


#: One-line YAML documents: a mapping, a list or a scalar of hostile values.
_KEYS = st.sampled_from(["schema", "name", "geometry", "a", "<<", "? x", "1", "null", "&k k"])
_DOCUMENTS = st.one_of(
    RAW_YAML_VALUES,
    st.dictionaries(_KEYS, RAW_YAML_VALUES.map(Raw), max_size=4).map(dump_yaml),
    st.lists(RAW_YAML_VALUES, max_size=4).map(lambda items: "[" + ", ".join(items) + "]"),
    st.text(max_size=200),
)


@property_settings(max_examples=200)
@given(_DOCUMENTS)
def test_any_yaml_text_is_read_or_refused_by_the_bounded_loader(text):
    path = Path("/nonexistent/probe.yaml")  # named in messages only
    kind, value = outcome(lambda: files.load_yaml(text, path), SECONDS, "load_yaml")
    if kind == "error":
        assert isinstance(value, files.FileInputError)
        assert_clear_error(value, path)
        return
    # What it returns is plain data that can be walked (and printed) without blowing up.
    assert len(repr(value)) < 50_000_000


@property_settings(max_examples=60)
@given(_DOCUMENTS)
def test_any_yaml_file_as_a_cable_description_loads_or_is_refused(text):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "cable.yaml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        with unchanged(Path(folder)):
            kind, value = outcome(lambda: config.load_cable(path), SECONDS, "load_cable")
        assert kind == "error"  # no one-line document is a whole cable description
        assert isinstance(value, yaml_fields.ConfigError)
        assert_clear_error(value, path)


# ---------------------------------------------------------------------------
# The smallest failing examples the properties found, kept as plain tests.


def _cable_with(tmp_path: Path, section: str | None, key: str, raw: str) -> Path:
    """The shipped cable file (aero paths made absolute) with ``section.key: raw``."""
    tree = yaml.safe_load(TEXTS["cable"])
    tree["aero"] = [str(CONFIG / "aero" / "seed_2c.yaml"),
                    str(CONFIG / "aero" / "smooth_cylinder.yaml")]
    (tree[section] if section else tree)[key] = Raw(raw)
    path = tmp_path / "cable.yaml"
    path.write_text(dump_yaml(tree), encoding="utf-8")
    return path


def test_a_recursive_alias_is_refused_not_a_recursion_error(tmp_path):
    with pytest.raises(files.FileInputError, match="recursive alias"):
        files.load_yaml("&a [*a]", "probe.yaml")
    path = _cable_with(tmp_path, None, "description", "&r {k: *r}")
    with pytest.raises(yaml_fields.ConfigError, match="recursive alias") as info:
        config.load_cable(path)
    assert str(path) in str(info.value)


def test_an_integer_beyond_float_range_is_refused_naming_the_field(tmp_path):
    path = _cable_with(tmp_path, "air", "density", "1" + "0" * 400)
    with pytest.raises(yaml_fields.ConfigError, match=r"field 'air.density' must be finite, got "
                       "1000") as info:
        config.load_cable(path)
    assert len(str(info.value)) < 300


def test_an_alias_bomb_in_a_field_gives_a_short_message(tmp_path):
    path = _cable_with(tmp_path, None, "schema", "[&a [x, x, x, x, x, x, x, x, x], "
                       "&b [*a, *a, *a, *a, *a, *a, *a, *a, *a], [*b, *b, *b, *b, *b, *b]]")
    with pytest.raises(yaml_fields.ConfigError, match="field 'schema' must be") as info:
        config.load_cable(path)
    assert len(str(info.value)) < 300


def test_unknown_keys_of_mixed_types_are_named_not_a_type_error(tmp_path):
    path = _cable_with(tmp_path, None, "unknown", "1")
    path.write_text(path.read_text(encoding="utf-8") + "1: 2\n", encoding="utf-8")
    with pytest.raises(yaml_fields.ConfigError, match="is not a known field"):
        config.load_cable(path)


def test_a_huge_coefficient_is_refused_naming_the_field(tmp_path):
    aero = yaml.safe_load(TEXTS["aero_seed"])
    aero["cd"][0] = 1e308
    path = tmp_path / "aero.yaml"
    path.write_text(yaml.safe_dump(aero), encoding="utf-8")
    with pytest.raises(yaml_fields.ConfigError, match=r"field 'cd' holds 1e\+308; coefficients "
                       r"lie within \+/- 100") as info:
        aero_file.load_aero(path)
    assert str(path) in str(info.value)


def test_an_aero_path_with_a_nul_character_is_refused(tmp_path):
    path = _cable_with(tmp_path, None, "aero", '"\\u0000"')
    with pytest.raises(yaml_fields.ConfigError, match="field 'aero' must be a path"):
        config.load_cable(path)


def test_an_absurdly_long_aero_path_is_shortened_in_the_message(tmp_path):
    path = _cable_with(tmp_path, None, "aero", "'" + "x" * 2000 + "'")
    with pytest.raises(yaml_fields.ConfigError, match="cannot read aerodynamic data file") as info:
        config.load_cable(path)
    assert str(path) in str(info.value) and len(str(info.value)) < 600


def test_a_long_unknown_mode_label_is_one_short_line():
    """Found by the property test above: an unknown label of 1854 characters made a
    message of 2001; the label is cut to its start and its length."""
    from cable_gallop_ros.errors import InputError
    from cable_gallop_ros.mechanics.galerkin import parse_mode_labels

    with pytest.raises(InputError) as caught:
        parse_mode_labels("x" * 1854)
    assert len(str(caught.value)) < 200 and "1854 characters" in str(caught.value)
    with pytest.raises(InputError) as caught:
        parse_mode_labels(",".join(["v1"] * 5000))
    assert len(str(caught.value)) < 200 and "duplicate mode label v1" in str(caught.value)
