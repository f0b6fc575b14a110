"""The documentation: the README as the front door, the site in doc/ built warning-free,
the parameter table rendered from its schema, every relative link and figure resolved.

The shell commands of the pages are run by test_docs_commands.py; the JSON field tables are
checked against the writers by test_docs_json.py.
"""

from __future__ import annotations

import html
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cable_gallop_ros import parameters

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "doc"
README = REPO / "README.md"
#: Markdown files whose relative links are checked (the site's pages and the READMEs).
LINKED = [README, REPO / "config" / "README.md", REPO / "bags" / "README.md",
          *sorted(DOC.glob("*.md"))]
DEMO_COMMAND = ("python3 -m venv .venv && .venv/bin/python -m pip install -q -e '.[ros]' "
                "&& .venv/bin/cable-gallop demo")
TEST_COMMAND = ("python3 -m venv .venv && .venv/bin/python -m pip install -q -e "
                "'.[ros,test]' && .venv/bin/python -m pytest -q -n 2 --dist loadgroup test")


def github_slug(title: str) -> str:
    """A heading's anchor as GitHub (and MyST, with ``myst_heading_anchors``) makes it:
    lowercase, spaces to hyphens, every character but a letter, digit, ``_`` or ``-``
    dropped."""
    return re.sub(r"[^\w\- ]", "", title.lower().replace(" ", "-"))


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site built as .ci/run builds it: every warning an error. Sphinx and
    myst-parser come with the pip `test` extra (a rosdep install may lack them)."""
    for name in ("sphinx", "myst_parser"):
        if importlib.util.find_spec(name) is None:
            pytest.skip(f"{name} is not installed (pip install -e '.[test]' brings it)")
    out = tmp_path_factory.mktemp("site")
    result = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html",
                             str(DOC), str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return out


def test_the_site_builds_without_a_warning_and_holds_every_page(site):
    for page in DOC.glob("*.md"):
        assert (site / f"{page.stem}.html").is_file(), page.name


def test_the_parameter_table_is_rendered_from_the_schema(site):
    """The page holds the directive, not a typed table, and the built page shows every
    parameter of the schema with its default, range and meaning, in schema order."""
    source = (DOC / "node.md").read_text(encoding="utf-8")
    assert "```{parameter-table}" in source
    assert "| `window` |" not in source and "| `stay_names` *start*" not in source
    page = (site / "node.html").read_text(encoding="utf-8")
    (table,) = [t for t in re.findall(r"<table.*?</table>", page, flags=re.S)
                if re.search(r"<th[^>]*>\s*(<p>)?parameter(</p>)?\s*</th>", t)]
    rows = re.findall(r"<tr[^>]*>(.*?)</tr>", table, flags=re.S)
    cells = [[html.unescape(re.sub(r"<[^>]+>", "", c)).strip()
              for c in re.findall(r"<td[^>]*>(.*?)</td>", row, flags=re.S)] for row in rows]
    further = parameters.further_prefixes()
    specs = [(p, p.name) for p in parameters.SCHEMA] + [
        (p, f"stays.<name>.{p.name}") for p in parameters.STAY_SCHEMA
        if not p.name.startswith(further)]
    expected = [[name + (" start" if spec.read_only else ""), _default_text(spec),
                 spec.range_text(), spec.unit, spec.description.replace("`", "")]
                for spec, name in specs]
    rendered = [row for row in cells if row]  # the header row has <th> cells only
    assert [row[:5] for row in rendered[:len(expected)]] == expected
    (last,) = rendered[len(expected):]  # the further accelerometers, one row
    assert last[0] == f"stays.<name>.{further[0]}* ... {further[-1]}* start"
    assert all(p.startswith("accelerometer_") for p in further)  # no other kind has more


def _default_text(spec: parameters.Parameter) -> str:
    """A default as the table shows it."""
    if spec.kind is list:
        return "\u2014"
    if spec.kind is bool:
        return str(spec.default).lower()
    return "''" if spec.default == "" else str(spec.default)


def test_the_readme_is_the_front_door():
    text = README.read_text(encoding="utf-8")
    lines = text.splitlines()
    assert len(lines) <= 300, f"the README has {len(lines)} lines; the site holds the rest"
    # What it does, for whom, comes first; then the two commands, verbatim.
    first = text.split("\n\n")[1]
    assert "bridge engineers" in first and "dry galloping" in first
    assert lines.index(DEMO_COMMAND) < lines.index(TEST_COMMAND) < lines.index(
        "## Monitor your own stay")
    # .ci/run calls the test command verbatim, as its last command.
    ci = [line for line in (REPO / ".ci" / "run").read_text(encoding="utf-8").splitlines()
          if line.strip() and not line.startswith("#")]
    assert ci[-1] == TEST_COMMAND
    steps = re.findall(r"^\*\*(\d+)\. ", text, flags=re.M)
    assert steps == [str(k) for k in range(1, 11)], "the walkthrough has ten steps"


def test_ci_builds_the_site_before_the_tests():
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    build = re.search(r"^\.venv/bin/python -m sphinx -W .*\bdoc\b", ci, flags=re.M)
    assert build and build.start() < ci.index(TEST_COMMAND)


def _slugs(page: Path) -> set[str]:
    """The heading anchors of ``page`` as GitHub and MyST make them."""
    text = re.sub(r"^```.*?^```", "", page.read_text(encoding="utf-8"), flags=re.M | re.S)
    return {github_slug(m.group(1).strip()) for m in re.finditer(r"^#+ (.+)$", text,
                                                                     flags=re.M)}


@pytest.mark.parametrize("path", LINKED, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_and_image_resolves(path):
    """On GitHub and in the site alike: the file exists and so does the heading."""
    text = re.sub(r"^```.*?^```", "", path.read_text(encoding="utf-8"), flags=re.M | re.S)
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):
            continue  # a URL
        file, _, anchor = target.partition("#")
        linked = (path.parent / file).resolve() if file else path
        assert linked.exists(), f"{path.name}: {target} does not exist"
        if anchor:
            assert anchor in _slugs(linked), f"{path.name}: no heading #{anchor} in {file}"


def test_every_figure_is_shown_and_no_path_names_the_old_folder():
    """The figures moved with their pages into doc/figures: each is shown on a page, and
    nothing names the old folder (docs/), the package's docstrings included."""
    pages = "".join(p.read_text(encoding="utf-8") for p in DOC.glob("*.md"))
    for figure in sorted((DOC / "figures").glob("*.png")):
        assert f"(figures/{figure.name})" in pages, f"{figure.name} is shown on no page"
    old = re.compile(r"\bdocs/(figures|aerodynamics\.md|vibration\.md)")
    for path in [README, *DOC.rglob("*.md"), *DOC.rglob("*.py"), *(REPO / "test").glob("*.py"),
                 *(REPO / "cable_gallop_ros").rglob("*.py"),
                 *(REPO / "config").rglob("*.yaml"), *(REPO / "benchmarks").glob("*.py"),
                 *(REPO / ".ci").iterdir(), REPO / "setup.cfg", REPO / "MANIFEST.in",
                 REPO / ".gitignore"]:
        if path.is_file():
            assert not old.search(path.read_text(encoding="utf-8")), path
