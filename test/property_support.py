"""What the property-based tests (test_properties_*.py) share: their hypothesis settings, a
hard time limit per call, proof that no input was written, and strategies for damaged files.

The contract they check for every parser and loader: a result, or a
:class:`~cable_gallop_ros.errors.UserError` whose one-line message names the file; never
another exception, never a hang, never a write to an input.

Settings: no example database (the suite runs on clean clones with ``-p no:cacheprovider``;
a failure prints the example and the blob to reproduce it), a deadline per example, and
``max_examples`` sized so that all the property tests together take well under a minute on
two cores. ``CABLE_GALLOP_PROPERTY_SCALE=10`` runs ten times as many examples (a longer
search, by hand).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import stat
from datetime import timedelta
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st

from cable_gallop_ros.errors import UserError

REPO_ROOT = Path(__file__).resolve().parent.parent
#: Every property module's ``pytestmark``: a numpy warning is garbage computed from an
#: input that should have been refused.
NUMPY_WARNINGS_FAIL = pytest.mark.filterwarnings("error::RuntimeWarning")
SCALE = float(os.environ.get("CABLE_GALLOP_PROPERTY_SCALE", "1"))
MAX_MESSAGE_CHARS = 2000  # a "clear error" is a line a person reads, not a dump


def property_settings(max_examples: int, deadline_s: float = 5.0) -> settings:
    """Hypothesis settings of one property: ``max_examples`` (times SCALE), a deadline of
    ``deadline_s`` seconds per example, no database."""
    return settings(
        max_examples=max(1, int(max_examples * SCALE)),
        deadline=timedelta(seconds=deadline_s),
        database=None,
        print_blob=True,
        # No explain phase: it traces every line run, which makes a call tens of times
        # slower, so time limits would report hangs that are not there.
        phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink],
        # Examples share session fixtures read-only and make their own temporary folders.
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                               HealthCheck.data_too_large, HealthCheck.large_base_example],
    )


class _Hang(BaseException):
    """Raised by the alarm; a BaseException so that no ``except Exception`` in the code
    under test can swallow it."""


@contextlib.contextmanager
def time_limit(seconds: float, what: str):
    """Fail (AssertionError) if the body runs longer than ``seconds`` [s]: SIGALRM
    interrupts a hang wherever the interpreter is (the deadline alone only measures)."""
    def on_alarm(signum, frame):
        raise _Hang

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    except _Hang:
        raise AssertionError(f"{what} ran longer than {seconds} s (a hang)") from None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


# ---------------------------------------------------------------------------
# Never a write to an input


def _state(path: Path) -> dict:
    """What a write would change: for a file its inode, size, mtime, mode and content
    digest; for a folder the state of everything in it (a new or removed file too)."""
    info = path.lstat()
    if stat.S_ISDIR(info.st_mode):
        return {"folder": {child.name: _state(child) for child in sorted(path.iterdir())}}
    digest = hashlib.sha256(path.read_bytes()).hexdigest() if stat.S_ISREG(info.st_mode) else ""
    return {"inode": info.st_ino, "size": info.st_size, "mtime_ns": info.st_mtime_ns,
            "mode": info.st_mode, "sha256": digest}


def snapshot(paths) -> dict:
    """The state of every path (files or folders) in ``paths``."""
    return {str(p): _state(Path(p)) for p in paths}


@contextlib.contextmanager
def unchanged(*paths):
    """Assert that the body leaves every one of ``paths`` (files or folders) as it was."""
    before = snapshot(paths)
    yield
    after = snapshot(paths)
    for name in before:
        assert after[name] == before[name], f"{name} was written to"


# ---------------------------------------------------------------------------
# The outcome of one call


def outcome(call, seconds: float, what: str):
    """``("ok", result)`` or ``("error", UserError)`` of ``call()`` within ``seconds``;
    any other exception propagates (it is what the property looks for)."""
    with time_limit(seconds, what):
        try:
            return "ok", call()
        except UserError as exc:
            return "error", exc


def assert_clear_error(exc: UserError, *names) -> str:
    """``exc`` is one readable line that names one of ``names`` (files); its text."""
    text = str(exc)
    assert text, "an empty error message"
    assert "\n" not in text, f"a message of several lines: {text[:300]!r}"
    assert len(text) <= MAX_MESSAGE_CHARS, f"a message of {len(text)} characters: " \
                                           f"{text[:300]!r}..."
    assert any(str(n) in text for n in names), f"the message names no input: {text!r}"
    return text


# ---------------------------------------------------------------------------
# Damaged bytes


@st.composite
def byte_mutations(draw, size: int, hot_offsets=(), max_steps: int = 3):
    """A list of edits to apply with :func:`apply_mutations` to a file of ``size`` bytes:
    truncation, byte flips, inserted garbage, overwritten words (huge lengths), deletions.

    ``hot_offsets`` are places worth aiming at (record starts and length fields); offsets
    near them are drawn as often as offsets anywhere.
    """
    def offset():
        anywhere = st.integers(0, max(size - 1, 0))
        if not hot_offsets:
            return draw(anywhere)
        near = st.tuples(st.sampled_from(sorted(hot_offsets)), st.integers(-4, 12)).map(
            lambda pair: min(max(pair[0] + pair[1], 0), max(size - 1, 0)))
        return draw(st.one_of(anywhere, near))

    steps = []
    for _ in range(draw(st.integers(1, max_steps))):
        kind = draw(st.sampled_from(["truncate", "flip", "insert", "overwrite", "delete"]))
        if kind == "truncate":
            steps.append(("truncate", offset()))
            break  # later edits would land past the end
        if kind == "flip":
            steps.append(("flip", offset(), draw(st.integers(1, 255))))
        elif kind == "insert":
            steps.append(("insert", offset(), draw(st.binary(min_size=1, max_size=64))))
        elif kind == "overwrite":
            word = draw(st.sampled_from([b"\xff" * 8, b"\x00" * 8, b"\xff\xff\xff\x7f",
                                         (2**63 - 1).to_bytes(8, "little"),
                                         (2**31).to_bytes(4, "little"), b"\x00\x00\x00\x40"]))
            steps.append(("overwrite", offset(), word))
        else:
            steps.append(("delete", offset(), draw(st.integers(1, 64))))
    return steps


def apply_mutations(data: bytes, steps) -> bytes:
    """``data`` with the edits of :func:`byte_mutations` applied in order."""
    out = bytearray(data)
    for step in steps:
        kind, where = step[0], min(step[1], len(out))
        if kind == "truncate":
            del out[where:]
        elif kind == "flip" and where < len(out):
            out[where] ^= step[2]
        elif kind == "insert":
            out[where:where] = step[2]
        elif kind == "overwrite":
            out[where:where + len(step[2])] = step[2]
        elif kind == "delete":
            del out[where:where + step[2]]
    return bytes(out)


# ---------------------------------------------------------------------------
# Hostile values, as raw text of the file's own syntax


def _nested(depth: int, inner: str, open_: str, close: str) -> str:
    return open_ * depth + inner + close * depth


def _alias_bomb(levels: int, width: int) -> str:
    """A flow sequence whose anchors double up: ``width ** levels`` nodes once expanded,
    from ``levels * width`` aliases."""
    parts = ["&b0 [" + ", ".join(["x"] * width) + "]"]
    for level in range(1, levels):
        parts.append(f"&b{level} [" + ", ".join([f"*b{level - 1}"] * width) + "]")
    return "[" + ", ".join(parts) + "]"


#: YAML values (flow style, one line) that a parser or a validator must survive.
RAW_YAML_VALUES = st.one_of(
    st.sampled_from([
        ".nan", ".inf", "-.inf", "-1", "0", "-0.0", "1e400", "-1e400", "1.0e+400", "1e-400",
        "null", "~", "true", "no", "''", "'text'", "[]", "{}", "[1, 2]", "{a: 1}",
        "0x7fffffffffffffff", "-0x8000000000000001", "0o777", "1_000", "2.1e11", "12:30:00",
        "2001-12-14", "2001-12-14t21:59:43.10-05:00", "!!binary aGVsbG8=", "!!float 1",
        "!!str 1", "!!int '1'", "!!python/object/apply:os.system ['true']", "!!set {a, b}",
        "&r [*r]", "&r {k: *r}", "[&s [1], *s, *s]", "*undefined", "'a\\nb'", "\"\\u0000\"",
        "\"\\ud800\"", "=", "<<: {a: 1}", "? a", "[", "{", "'unterminated",
    ]),
    st.integers(1, 6000).map(lambda n: "9" * n),  # past 4300 digits Python will not read
    st.integers(300, 5000).map(lambda n: "1" + "0" * n + ".5"),
    st.integers(-(2**70), 2**70).map(str),
    st.floats().map(repr).map(lambda t: {"nan": ".nan", "inf": ".inf", "-inf": "-.inf"}
                                  .get(t, t)),
    st.integers(1, 3000).map(lambda d: _nested(d, "1", "[", "]")),
    st.integers(1, 3000).map(lambda d: _nested(d, "1", "{a: ", "}")),
    st.tuples(st.integers(2, 10), st.integers(2, 10)).map(lambda lw: _alias_bomb(*lw)),
    st.integers(1, 300_000).map(lambda n: "'" + "x" * n + "'"),
    st.text(max_size=40).map(json.dumps),
)


class Labelled:
    """A fixture's value that a falsifying example prints as its label, not in full."""

    def __init__(self, value, label: str) -> None:
        self.value = value
        self.label = label

    def __repr__(self) -> str:
        return f"<{self.label}>"


class Raw:
    """A value to be written into a YAML or JSON document as raw text."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:  # falsifying examples print this, not 300 000 characters
        shown = self.text if len(self.text) <= 60 else f"{self.text[:50]}... ({len(self.text)})"
        return f"Raw({shown!r})"


def _placeholders(tree, raws: list):
    """``tree`` with each :class:`Raw` replaced by a unique placeholder string."""
    if isinstance(tree, Raw):
        raws.append(tree.text)
        return f"RAWVALUE{len(raws) - 1:06d}X"
    if isinstance(tree, dict):
        return {key: _placeholders(value, raws) for key, value in tree.items()}
    if isinstance(tree, list):
        return [_placeholders(value, raws) for value in tree]
    return tree


def _fill(text: str, raws: list, quoted: bool) -> str:
    for k, raw in enumerate(raws):
        mark = f"RAWVALUE{k:06d}X"
        text = text.replace(f'"{mark}"' if quoted else mark, raw)
    return text


def dump_yaml(tree) -> str:
    """YAML text of ``tree``, with :class:`Raw` values written as their raw text."""
    raws: list = []
    text = yaml.safe_dump(_placeholders(tree, raws), sort_keys=False, width=10**9,
                          allow_unicode=True)
    return _fill(text, raws, quoted=False)


def dump_json(tree) -> str:
    """JSON text of ``tree``, with :class:`Raw` values written as their raw text."""
    raws: list = []
    text = json.dumps(_placeholders(tree, raws), separators=(",", ":"))
    return _fill(text, raws, quoted=True)


# ---------------------------------------------------------------------------
# Edits of a parsed document


def _children(node):
    if isinstance(node, dict):
        return list(node)
    if isinstance(node, list):
        return list(range(len(node)))
    return []


@st.composite
def tree_path(draw, tree, max_depth: int = 12):
    """A path (keys and indices) to a node of ``tree``: it goes down one random child at a
    time and may stop anywhere below the root (mostly at a leaf)."""
    path, node = [], tree
    for _ in range(max_depth):
        children = _children(node)
        if not children or (path and draw(st.integers(0, 3)) == 0):
            break  # stop early a quarter of the time: leaves are where the values are
        key = draw(st.sampled_from(children))
        path.append(key)
        node = node[key]
    return path


def get_at(tree, path):
    for key in path:
        tree = tree[key]
    return tree


def set_at(tree, path, value) -> None:
    get_at(tree, path[:-1])[path[-1]] = value


def delete_at(tree, path) -> None:
    del get_at(tree, path[:-1])[path[-1]]


def plausible_changes(value):
    """Values a slip of the hand (or of a program) could put where ``value`` was: same type
    but wrong in size or sign, or another type altogether."""
    choices = [None, True, "text", [], {}, [value], {"x": value}]
    if isinstance(value, bool):
        choices += [not value, 1, "yes"]
    elif isinstance(value, (int, float)):
        # An earlier edit may have put an integer beyond float range here.
        number = float(value) if isinstance(value, float) or abs(value) < 2**1000 else 1e300
        choices += [-value, 0, 0.0, number * 1e300 if number else 1e300, number * 1e-300,
                    value + 1, value - 1, number + 0.5, int(number) if
                    number == number and abs(number) < 1e300 else 0, str(value), 1e308,
                    -1e308, 5e-324, 2**64, -(2**63) - 1, 10**400]
    elif isinstance(value, str):
        choices += ["", value.upper(), value + "x", value[:-1], value * 2, 1.0, value + "\x00",
                    "package://cable_gallop_ros/nothing", "package://", "/dev/zero", "/",
                    "2c", "a b", "ü"]
    elif isinstance(value, list):
        choices += [value[:-1], value + value[-1:], value[::-1], value[:1], value * 3,
                    [None] * len(value)]
    elif isinstance(value, dict):
        choices += [dict(list(value.items())[:-1]), {**value, "unknown_key": 1}, list(value)]
    return st.sampled_from(choices)


class Edited:
    """A document after :func:`document_edits`: ``tree`` and the ``edits`` made (only the
    edits are printed with a falsifying example)."""

    def __init__(self, tree, edits: list) -> None:
        self.tree = tree
        self.edits = edits

    def __repr__(self) -> str:
        return f"Edited({self.edits!r})"


@st.composite
def document_edits(draw, tree, raw=RAW_YAML_VALUES, max_edits: int = 3):
    """A copy of the parsed document ``tree`` with 1 to ``max_edits`` edits: a value
    replaced by a plausible mistake or by raw hostile text, a key dropped, an unknown key
    added. Returns an :class:`Edited`; each edit is (what, path, new value)."""
    import copy

    tree = copy.deepcopy(tree)
    edits = []
    for _ in range(draw(st.integers(1, max_edits))):
        path = draw(tree_path(tree))
        if not path:
            continue
        kind = draw(st.sampled_from(["plausible", "raw", "drop", "add"]))
        parent = get_at(tree, path[:-1])
        new = None
        if kind == "plausible":
            new = draw(plausible_changes(get_at(tree, path)))
            set_at(tree, path, new)
        elif kind == "raw":
            new = Raw(draw(raw))
            set_at(tree, path, new)
        elif kind == "drop":
            delete_at(tree, path)
        elif isinstance(parent, dict):
            key = draw(st.sampled_from(["unknown", "Schema", "name ", "x" * 300, 1, -2.5,
                                        None, True]))
            new = draw(plausible_changes(1.0))
            parent[key] = new
            path = [*path[:-1], key]
        else:
            new = draw(plausible_changes(1.0))
            parent.append(new)
        shown = repr(new)
        edits.append((kind, path, shown if len(shown) < 80 else shown[:70] + "..."))
    return Edited(tree, edits)
