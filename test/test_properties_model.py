"""Property-based tests of the model file reader (model_file.load_model) and of what a
loaded model feeds: the margin lookup.

Inputs: a real precomputed model file (the seed stay, calibrated set only) with its
payload edited (values replaced by huge, NaN, infinite or wrong-typed ones, 5000-digit
integers, nesting 200 000 deep, arrays cut or grown, keys dropped) and its checksum made
to match, so that the edit reaches the validation; and the file's bytes damaged
(truncated, flipped, garbage inserted) as a disk or a copy would. Contract: the model
loads and every lookup on it works, or a ModelFileError (a UserError) of one line names
the file; never another exception, never a hang, never a write to an input.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import event, given
from hypothesis import strategies as st
from property_support import (
    NUMPY_WARNINGS_FAIL,
    Labelled,
    Raw,
    apply_mutations,
    assert_clear_error,
    byte_mutations,
    document_edits,
    dump_json,
    outcome,
    property_settings,
    time_limit,
    unchanged,
)

from cable_gallop_ros import cli, model_file
from cable_gallop_ros.margin import MarginEvaluator
from cable_gallop_ros.mechanics.angles import TWO_PI

pytestmark = NUMPY_WARNINGS_FAIL

SECONDS = 20.0


def _nest(depth: int, inner: str = "1") -> str:
    return "[" * depth + inner + "]" * depth


#: JSON values (raw text) that a reader or a validator must survive.
RAW_JSON_VALUES = st.one_of(
    st.sampled_from(["NaN", "Infinity", "-Infinity", "1e400", "-1e400", "1e-400", "-0.0",
                     "null", "true", "false", '"inf"', '"-inf"', '"nan"', '""', "[]", "{}",
                     '{"a":1}', "[null]", '["inf"]', "[[]]", "0", "-1", "1.5", "2",
                     "9007199254740993", "18446744073709551616", '"\\ud800"', "[1,", "{",
                     '"\\u0000"']),
    st.integers(300, 6000).map(lambda n: "9" * n),
    st.integers(1, 200_000).map(_nest),
    st.integers(1, 5000).map(lambda d: '{"a":' * d + "1" + "}" * d),
    st.integers(0, 50_000).map(lambda n: "[" + ",".join(["0.5"] * n) + "]"),
    st.floats().map(lambda x: json.dumps(x)),
    st.integers(-(2**80), 2**80).map(str),
    st.text(max_size=30).map(json.dumps),
)


@pytest.fixture(scope="module")
def original(seed_only_model_path):
    """(file bytes, parsed payload) of the real model file."""
    data = seed_only_model_path.read_bytes()
    return Labelled((data, json.loads(data)["payload"]), "the seed model file")


def _envelope(payload_text: str) -> str:
    """A model file around ``payload_text`` whose checksum matches it where one can be
    computed (so that the payload's own validation is reached)."""
    try:
        payload = json.loads(payload_text)
        digest = hashlib.sha256(model_file.canonical_json(payload).encode()).hexdigest()
    except (ValueError, RecursionError):
        digest = "0" * 64  # the loader refuses such a payload before the checksum anyway
    return (f'{{"format":"{model_file.MODEL_FORMAT}","payload":{payload_text},'
            f'"schema_version":{model_file.MODEL_SCHEMA_VERSION},"sha256":"{digest}"}}')


def _load(data: bytes):
    """Write ``data`` as a model file in a new folder and load it (and, if it loads, look
    margins up on it). Returns (outcome, path)."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder).resolve() / "stay.model.json"
        path.write_bytes(data)
        with unchanged(path.parent):
            result = outcome(lambda: model_file.load_model(path), SECONDS, "load_model")
            if result[0] == "ok":
                outcome(lambda: _lookups(result[1]), SECONDS, "margin lookups")
        return result, path


def _lookups(model: model_file.PrecomputedModel) -> None:
    """What the monitor does with a model: build the evaluator and look margins up at
    directions around the circle and speeds over the whole range; every answer is either
    assessed with a positive V_cr or says it is not."""
    evaluator = MarginEvaluator(model)
    for theta in (0.0, 0.3, 1.0, math.pi / 2, 2.0, math.pi, 4.0, 5.9, TWO_PI - 1e-12):
        for speed in (0.0, 0.5, 12.0, 45.0, 150.0, 1e4):
            m = evaluator.evaluate(theta, speed)
            assert math.isfinite(m.alpha) and math.isfinite(m.beta)
            if m.assessed:
                assert m.critical_speed > 0.0 and not math.isnan(m.margin), m
                assert m.utilization >= 0.0
            else:
                assert math.isnan(m.critical_speed) and m.reason, m
            least, _ = evaluator.least_critical_speed(theta, 0.4, speed)
            assert math.isnan(least) or least > 0.0


def _check(result, path: Path) -> None:
    kind, value = result
    event(kind)  # --hypothesis-show-statistics: how many examples load
    if kind == "error":
        assert isinstance(value, model_file.ModelFileError), type(value)
        assert_clear_error(value, path)


def test_the_real_model_file_loads_and_looks_up(seed_only_model_path):
    data = seed_only_model_path.read_bytes()
    (kind, model), _ = _load(data)
    assert kind == "ok"
    assert model.cable_name == "seed_2c" and model.table.assessed.any()
    assert seed_only_model_path.read_bytes() == data


@property_settings(max_examples=120, deadline_s=10.0)
@given(st.data())
def test_edited_model_payloads_load_or_are_refused_naming_the_file(original, data):
    edited = data.draw(document_edits(original.value[1], raw=RAW_JSON_VALUES), label="edited")
    result, path = _load(_envelope(dump_json(edited.tree)).encode("utf-8"))
    _check(result, path)


@property_settings(max_examples=60, deadline_s=10.0)
@given(st.data())
def test_damaged_model_files_are_refused_naming_the_file(original, data):
    raw = original.value[0]
    steps = data.draw(byte_mutations(len(raw)), label="mutations")
    damaged = apply_mutations(raw, steps)
    result, path = _load(damaged)
    _check(result, path)
    if damaged != raw:  # the checksum sees every change to the payload
        assert result[0] == "error" or json.loads(damaged)["payload"] == original.value[1]


@property_settings(max_examples=40, deadline_s=10.0)
@given(st.data())
def test_damaged_payload_bytes_with_a_matching_checksum_load_or_are_refused(original, data):
    payload = model_file.canonical_json(original.value[1]).encode("utf-8")
    steps = data.draw(byte_mutations(len(payload)), label="mutations")
    text = apply_mutations(payload, steps).decode("utf-8", "replace")
    result, path = _load(_envelope(text).encode("utf-8"))
    _check(result, path)


@property_settings(max_examples=40, deadline_s=10.0)
@given(st.sampled_from(["format", "schema_version", "sha256", "payload"]), RAW_JSON_VALUES)
def test_edited_envelopes_are_refused_naming_the_file(original, key, raw):
    envelope = json.loads(original.value[0])
    envelope[key] = Raw(raw)
    result, path = _load(dump_json(envelope).encode("utf-8"))
    _check(result, path)


@property_settings(max_examples=60, deadline_s=10.0)
@given(st.data(), st.sampled_from(["12", "0", "45"]), st.sampled_from(["45", "120", "301.5"]))
def test_margin_command_on_an_edited_model_prints_or_exits_2(original, data, speed, direction):
    """`cable-gallop margin` (in process, on a copy): its report, or one error line and
    status 2; whatever the loader accepts, the command can use."""
    edited = data.draw(document_edits(original.value[1], raw=RAW_JSON_VALUES), label="edited")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder).resolve() / "stay.model.json"
        path.write_text(_envelope(dump_json(edited.tree)), encoding="utf-8")
        out, err = io.StringIO(), io.StringIO()
        with unchanged(path.parent), time_limit(SECONDS, "cable-gallop margin"), \
                contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = cli.main(["margin", str(path), "--speed", speed, "--direction",
                               direction, "--json"])
    event(f"status {status}")
    assert status in (0, 2), err.getvalue()
    if status == 2:
        lines = err.getvalue().strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("cable-gallop: error:"), lines
        assert len(lines[0]) < 2000
    else:
        report = json.loads(out.getvalue())
        assert report["assessed"] in (True, False)


# ---------------------------------------------------------------------------
# The smallest failing example the properties found, kept as a plain test.


def test_a_long_schema_version_is_named_in_a_short_line(original, tmp_path):
    envelope = json.loads(original.value[0])
    envelope["schema_version"] = [0.5] * 374
    path = tmp_path / "stay.model.json"
    path.write_text(json.dumps(envelope), encoding="utf-8")
    with pytest.raises(model_file.ModelFileError, match=r"schema version \[0.5, 0.5") as info:
        model_file.load_model(path)
    assert str(path) in str(info.value) and len(str(info.value)) < 400


def test_a_whole_number_too_large_for_an_integer_field_is_refused(original, tmp_path):
    payload = json.loads(original.value[0])["payload"]
    payload["direction_table"]["critical_branch"][0] = 1e300
    path = tmp_path / "stay.model.json"
    path.write_text(_envelope(json.dumps(payload)), encoding="utf-8")
    with pytest.raises(model_file.ModelFileError, match=r"field 'direction_table."
                       r"critical_branch' holds 1e\+300, expected a whole number"):
        model_file.load_model(path)
