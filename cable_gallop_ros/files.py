"""Reading the files a user hands the package, without letting a file hang or exhaust it.

Every config, params and model file goes through :func:`read_text`: only regular
files (a FIFO would block, /dev/zero would never end), at most a stated number of
bytes, UTF-8. YAML goes through :func:`load_yaml`: the safe loader, a bound on
aliases (an "alias bomb" of a few hundred bytes expands to gigabytes once anything
walks it) and on nesting; JSON through :func:`load_json`, with the same nesting
bound. Each failure is a :class:`FileInputError` naming the file and what is wrong.
"""

from __future__ import annotations

import json
import os
import re
import reprlib
import stat
from pathlib import Path

import yaml

from .errors import UserError

MAX_CONFIG_BYTES = 4 * 1024 * 1024  # cable, aero and params files
MAX_MODEL_BYTES = 256 * 1024 * 1024  # a model file (tables included)
MAX_YAML_ALIASES = 100  # anchors are rare in these files
MAX_YAML_EXPANDED_NODES = 1_000_000  # nodes once every alias is expanded (a bomb has 1e9)
MAX_NESTING = 64  # no file of the package nests deeper than a few levels


class FileInputError(UserError, ValueError):
    """A user file cannot be read: missing, not a regular file, too large, malformed."""


_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict = 2, 4, 3
_SHORT.maxstring, _SHORT.maxlong, _SHORT.maxother = 60, 40, 60


def shown(value) -> str:
    """``repr(value)`` cut to a few dozen characters, for error messages: a value from a
    file may be a string of megabytes or an alias bomb, and a message is one short line."""
    try:
        return _SHORT.repr(value)
    except ValueError:  # an int past Python's digit limit for conversion to text
        return "an integer of thousands of digits"


def _short_path(path: Path) -> str:
    """``path`` for a message: whole unless absurdly long (then its start and its end)."""
    text = str(path)
    return text if len(text) <= 300 else f"{text[:120]}...{text[-120:]}"


def read_text(path: str | Path, what: str, max_bytes: int = MAX_CONFIG_BYTES) -> str:
    """The text of a regular file of at most ``max_bytes`` bytes.

    Args:
        path: the file.
        what: what the file is, for messages ("cable description", "model file").
        max_bytes: largest size accepted [bytes].

    Raises:
        FileInputError: missing, a folder or device or FIFO, too large, not UTF-8.
    """
    path = Path(path)
    shown_path = _short_path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO must not block the open
    except FileNotFoundError:
        raise FileInputError(f"{what} file not found: {shown_path}") from None
    except OSError as exc:
        raise FileInputError(f"cannot read {what} file {shown_path}: {exc.strerror}"
                             ) from None
    except ValueError:  # a NUL character, which no file name holds
        raise FileInputError(f"{what} file name {shown(str(path))} holds a NUL character"
                             ) from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
        raise FileInputError(f"{what} file {shown_path} is {kind}")
    with os.fdopen(fd, "rb") as handle:
        if info.st_size > max_bytes:
            raise FileInputError(f"{what} file {shown_path} is too large ({info.st_size} bytes; "
                                 f"at most {max_bytes})")
        try:
            data = handle.read(max_bytes + 1)
        except OSError as exc:
            raise FileInputError(f"cannot read {what} file {shown_path}: {exc.strerror}") from None
    if len(data) > max_bytes:  # grew while being read
        raise FileInputError(f"{what} file {shown_path} is too large (more than {max_bytes} bytes)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise FileInputError(f"{shown_path} is not a {what} file (not UTF-8 text)") from None


class _BoundedLoader(yaml.SafeLoader):
    """The safe loader with a bound on aliases and on nesting depth."""

    def __init__(self, stream) -> None:
        super().__init__(stream)
        self._aliases = 0
        self._depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_YAML_ALIASES:
                raise yaml.composer.ComposerError(
                    None, None, f"more than {MAX_YAML_ALIASES} aliases (an alias bomb?)",
                    self.peek_event().start_mark)
        self._depth += 1
        try:
            if self._depth > MAX_NESTING:
                raise yaml.composer.ComposerError(
                    None, None, f"nested more than {MAX_NESTING} levels deep",
                    self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_document(self, node):
        expanded = _expanded_size(node, {}, set())
        if expanded > MAX_YAML_EXPANDED_NODES:
            raise yaml.constructor.ConstructorError(
                None, None, f"aliases expand to more than {MAX_YAML_EXPANDED_NODES} nodes "
                "(an alias bomb?)", node.start_mark)
        return super().construct_document(node)

    def construct_yaml_int(self, node):
        try:
            return super().construct_yaml_int(node)
        except ValueError:  # e.g. more digits than Python converts
            raise yaml.constructor.ConstructorError(
                None, None, "an integer too large to read", node.start_mark) from None


_BoundedLoader.add_constructor("tag:yaml.org,2002:int", _BoundedLoader.construct_yaml_int)


def _expanded_size(node, sizes: dict[int, int], inside: set[int]) -> int:
    """Number of nodes of ``node`` with every alias expanded (shared nodes counted each
    time they are used; computed once per node, so a bomb costs no time). ``inside``: the
    nodes being counted, to refuse a node that contains itself (``&a [*a]``), which has no
    finite expansion and would send every later walk of the data into endless recursion."""
    known = sizes.get(id(node))
    if known is not None:
        return known
    if id(node) in inside:
        raise yaml.constructor.ConstructorError(
            None, None, "an alias inside the node it refers to (a recursive alias)",
            node.start_mark)
    inside.add(id(node))
    size = 1
    if isinstance(node, yaml.SequenceNode):
        size += sum(_expanded_size(child, sizes, inside) for child in node.value)
    elif isinstance(node, yaml.MappingNode):
        size += sum(_expanded_size(k, sizes, inside) + _expanded_size(v, sizes, inside)
                    for k, v in node.value)
    inside.discard(id(node))
    sizes[id(node)] = size
    return size


_FLOW_MARKS = re.compile(r"""[\[\]{}"'#]""")


def _flow_nesting_exceeds(text: str, limit: int) -> bool:
    """Whether ``text`` opens more than ``limit`` flow collections ([ and {) at once,
    skipping quoted scalars and comments. PyYAML's scanner looks up to 1024 characters
    ahead for every open bracket before its composer can count depth, a few tenths of a
    second for each such document (a bag may hold thousands, one per channel); this
    count takes microseconds. Brackets in plain or block text count too, so free text with
    more than ``limit`` unclosed brackets is refused; an apostrophe in plain text skips to
    the next one (a lower count, left to the composer's own bound)."""
    if text.count("[") + text.count("{") <= limit:
        return False
    depth, position = 0, 0
    while (mark := _FLOW_MARKS.search(text, position)) is not None:
        char, position = mark.group(), mark.end()
        if char in "[{":
            depth += 1
            if depth > limit:
                return True
        elif char in "]}":
            depth = max(depth - 1, 0)
        elif char == "#":
            if mark.start() == 0 or text[mark.start() - 1] in " \t\r\n":
                position = text.find("\n", position)  # a comment, to the end of its line
                if position < 0:
                    return False
        else:  # a quoted scalar: to its closing quote (a backslash escapes in "...")
            while True:
                position = text.find(char, position)
                if position < 0:
                    return False
                back = position
                while char == '"' and back > 0 and text[back - 1] == "\\":
                    back -= 1
                position += 1
                if (position - 1 - back) % 2 == 0:
                    break
    return False


def load_yaml(text: str, path: str | Path):
    """The YAML document ``text`` (of the file ``path``, for messages).

    Raises:
        FileInputError: not valid YAML, too many aliases, too deep, an unreadable number;
            the message gives the line.
    """
    if _flow_nesting_exceeds(text, MAX_NESTING):
        raise FileInputError(f"{path}: not valid YAML: nested more than {MAX_NESTING} "
                             "levels deep")
    try:
        return yaml.load(text, Loader=_BoundedLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None)
        detail = f": {problem}" if problem else ""
        raise FileInputError(f"{path}: not valid YAML{where}{detail}") from None


def load_json(text: str, path: str | Path, what: str):
    """The JSON document ``text`` (of the ``what`` file ``path``).

    Raises:
        FileInputError: not JSON, nested too deep, or a number Python cannot read.
    """
    depth = deepest = 0
    in_string = escaped = False
    for char in text:  # a bound on nesting before the recursive parser sees it
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
            if deepest > MAX_NESTING:
                raise FileInputError(f"{path} is not a {what} (nested more than "
                                     f"{MAX_NESTING} levels deep)")
        elif char in "]}":
            depth -= 1
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileInputError(f"{path} is not a {what} (not JSON: error at line {exc.lineno})"
                             ) from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer of 5000 digits
        raise FileInputError(f"{path} is not a {what} ({exc})") from None


def check_outputs(outputs: dict[str, str | Path | None], inputs) -> None:
    """Refuse outputs that would overwrite an input, or each other.

    Args:
        outputs: option name -> path to be written (None: not written).
        inputs: paths being read.

    Raises:
        FileInputError: naming the option and the file it would destroy.
    """
    def same(a: Path, b: Path) -> bool:
        try:
            return a.exists() and b.exists() and os.path.samefile(a, b)
        except OSError:
            return False

    def key(path: Path) -> Path:
        return path.resolve() if path.exists() or path.parent.exists() else path.absolute()

    given = {name: Path(p) for name, p in outputs.items() if p is not None}
    for name, out in given.items():
        for source in (Path(p) for p in inputs):
            if key(out) == key(source) or same(out, source):
                raise FileInputError(f"{name} {out} is an input of this command; writing it "
                                     "would destroy it (choose another file)")
    seen: dict[Path, str] = {}
    for name, out in given.items():
        if key(out) in seen:
            raise FileInputError(f"{name} and {seen[key(out)]} name the same file {out}")
        seen[key(out)] = name


def check_output_files(outputs: dict[str, str | Path | None],
                       folders_made: bool = False) -> None:
    """Refuse, before any work is done, outputs that cannot be written as files: an
    existing folder, a path under a file, or (unless the command makes missing folders,
    ``folders_made``) a path whose folder does not exist.

    Args:
        outputs: option name -> path to be written (None: not written).
        folders_made: the command creates missing parent folders itself.

    Raises:
        FileInputError: naming the option and what is wrong with its path.
    """
    for name, path in outputs.items():
        if path is None:
            continue
        out = Path(path)
        if out.is_dir():
            raise FileInputError(f"{name} {out} is a folder; give a file to write")
        parent = next((p for p in out.parents if p.exists()), None)
        if parent is not None and not parent.is_dir():
            raise FileInputError(f"{name} {out}: {parent} is a file, not a folder")
        if not folders_made and not out.parent.is_dir():
            raise FileInputError(f"{name} {out}: the folder {out.parent} does not exist")
