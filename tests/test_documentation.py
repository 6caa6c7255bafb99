"""The documentation: every .fmu carries documentation/index.html saying what it does, its
variables (with units and defaults) and what a host needs; the README and docs/ pages have examples
that run, links that resolve, and cite nothing outside the repository."""
from __future__ import annotations

import html
import math
import os
import re
import subprocess
import sys
import zipfile
from html.parser import HTMLParser
from pathlib import Path

import pytest
from fmpy import read_model_description

from build_fmu import FMUS
from build_fmu.container import CONTAINER_NAME

ALL = [*FMUS, CONTAINER_NAME.removesuffix(".fmu")]


class _Table(HTMLParser):
    """Rows of the page's tables, as lists of cell texts."""

    def __init__(self):
        super().__init__()
        self.rows, self._row, self._cell = [], None, None

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = ""

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append(self._cell)
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.rows.append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


@pytest.mark.parametrize("name", ALL)
def test_documentation_in_the_fmu(fmu_dir, name):
    path = fmu_dir / f"{name}.fmu"
    with zipfile.ZipFile(path) as z:
        assert "documentation/index.html" in z.namelist()
        page = z.read("documentation/index.html").decode("utf-8")
    md = read_model_description(str(path))
    text = html.unescape(re.sub(r"<[^>]+>", " ", page))
    text = " ".join(text.split())
    # what it does
    assert f"<h1>{name}</h1>" in page
    assert md.description and " ".join(md.description.split()) in text
    # what a host needs
    for needed in ("numpy", "scipy", "Python 3", "LD_PRELOAD", "PYTHONPATH", "pythonfmu"):
        assert needed in text, needed
    # every variable, with its causality, unit and default
    parser = _Table()
    parser.feed(page)
    header, *rows = parser.rows
    columns = ["name", "causality", "type", "unit", "start", "description"]
    if name in FMUS:        # the three FMUs show the allowed values of their parameters
        columns.insert(5, "allowed")
    assert header == columns
    table = {r[0]: dict(zip(columns, r)) for r in rows}
    assert set(table) == {v.name for v in md.modelVariables}
    for v in md.modelVariables:
        row = table[v.name]
        assert row["causality"] == v.causality and row["type"] == v.type, v.name
        assert row["unit"] == (v.unit or ""), v.name
        assert row["description"] == v.description, v.name
        if v.causality in ("parameter", "input"):
            assert row["start"] != "" and float(row["start"]) == float(v.start), v.name
        if v.type == "Real" and v.causality != "independent":
            assert row["unit"] != "", f"{v.name} has no unit"
        if "allowed" in row:
            assert_allowed_agrees_with_min_max(f"{name}.{v.name}", row["allowed"], v)


def _bound(text):
    try:
        return float(text)
    except ValueError:
        return None       # an end that depends on other parameters (e.g. "10 Ts")


def assert_allowed_agrees_with_min_max(what, allowed, v):
    """The page's allowed values and the model description's min/max say the same."""
    lo = hi = None
    if " or " in allowed:                       # Integer choices, "0 or 1"
        choices = [int(c) for c in allowed.replace(" or ", ", ").split(", ")]
        assert choices == list(range(min(choices), max(choices) + 1)), what
        lo, hi = min(choices), max(choices)
    elif allowed:
        m = re.fullmatch(r"([\[(])(.+), (.+)([\])])", allowed)
        assert m, f"{what}: allowed {allowed!r} is not an interval"
        left, a, b, right = m.groups()
        a, b = _bound(a), _bound(b)
        if a is not None and math.isfinite(a):
            lo = a if left == "[" else math.nextafter(a, math.inf)
        if b is not None and math.isfinite(b):
            hi = b if right == "]" else math.nextafter(b, -math.inf)
    for bound, declared in ((lo, v.min), (hi, v.max)):
        if bound is None:
            assert declared is None, f"{what}: min/max {declared} but allowed {allowed!r}"
        else:
            assert declared is not None and float(declared) == bound, \
                f"{what}: min/max {declared} but allowed {allowed!r}"


def test_the_host_page_has_one_row_per_key_each_with_a_status():
    """docs/hosts.md: the rows the host tests check (tests/host_table.py) are unique and each
    starts its result with one of the statuses."""
    from host_table import PAGE, STATUSES, rows

    lines = [line for line in PAGE.read_text().splitlines() if line.startswith("| `")]
    table = rows()
    assert len(table) == len(lines) > 20
    for key, row in table.items():
        cells = [c.strip() for c in row.split("|")]
        assert len(cells) == 4, key                 # host, set, settings, result
        said = re.findall(r"\*\*([a-z ]+)\*\*", cells[-1])
        assert said and said[0] in STATUSES, key


# -- the README and docs/: examples that run, links that resolve, no citation of ../shared -------

ROOT = Path(__file__).resolve().parent.parent
#: The pages: the README and every Markdown file under docs/.
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
#: A fenced block right after this line is shown, not run (use sparingly, say why next to it).
NO_RUN = "<!-- no-run -->"
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", re.S | re.M)


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def python_examples():
    """(page, line, code) of every fenced ```python block of the pages not marked no-run."""
    out = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for m in FENCE.finditer(text):
            if m.group(1) != "python":
                continue
            before = text[:m.start()].rstrip("\n").rsplit("\n", 1)[-1].strip()
            if before == NO_RUN:
                continue
            out.append(pytest.param(page, text[:m.start()].count("\n") + 1, m.group(2),
                                    id=f"{_rel(page)}:{text[:m.start()].count(chr(10)) + 1}"))
    return out


def test_the_pages_have_examples():
    assert any(p.values[0].name == "README.md" for p in python_examples())


@pytest.mark.parametrize("page, line, code", python_examples())
def test_python_example_runs(fmu_dir, tmp_path, page, line, code):
    """The example runs as written, from the repository's root, on the FMUs of this session
    (its ``build/fmus`` is this session's build); it leaves through ``exit_process`` as the
    project's tools do (pythonfmu 0.7.0's exit-time abort, ``cosim.engine.fmu``)."""
    code = code.replace('"build/fmus', f'"{fmu_dir.as_posix()}')
    script = tmp_path / "example.py"
    script.write_text(code + "\n\nfrom cosim.engine.fmu import exit_process\nexit_process(0)\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, str(script)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, f"{_rel(page)}, line {line}:\n{done.stdout}\n{done.stderr[-3000:]}"


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]|<[^>]+>", "", heading).strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set:
    text = FENCE.sub("", page.read_text(encoding="utf-8"))
    return {_slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*?)\s*#*$", text, re.M)}


def links(page: Path) -> list:
    """The targets of the page's Markdown links and images, code left out."""
    text = FENCE.sub("", page.read_text(encoding="utf-8"))
    text = re.sub(r"`[^`\n]*`", "", text)
    return re.findall(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)", text)


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_relative_links_resolve(page):
    bad = []
    for target in links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):       # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            bad.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{target}: no heading #{anchor} in {_rel(dest)}")
    assert not bad, f"{_rel(page)}: " + "; ".join(bad)


def test_the_link_check_can_fail(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# A title\n\n[ok](#a-title) [bad](#nothing) [gone](missing.md) `[code](x.md)`\n")
    assert links(page) == ["#a-title", "#nothing", "missing.md"]
    assert anchors(page) == {"a-title"}


def test_the_readme_is_short_and_shows_the_two_commands_first():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 250, f"README.md has {len(lines)} lines"
    first_screen = "\n".join(lines[:60])
    for needed in ("bash scripts/main.sh", "bash scripts/test.sh", "![", "docs/"):
        assert needed in first_screen, needed


#: Where the repository's files may not cite the folder beside the checkout (a clone lacks it).
CITED_SUFFIXES = (".py", ".md", ".c", ".h", ".toml", ".sh")


def test_no_file_outside_tests_cites_the_shared_folder():
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if tracked.returncode != 0:
        pytest.skip("not a git checkout")
    bad = []
    for name in tracked.stdout.splitlines():
        if name.startswith("tests/") or not name.endswith(CITED_SUFFIXES) or not (ROOT / name).is_file():
            continue
        for k, line in enumerate((ROOT / name).read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if "shared/" in line:
                bad.append(f"{name}:{k}")
    assert not bad, "cite docs/ (or the paper by its title), not ../shared/: " + ", ".join(bad)
