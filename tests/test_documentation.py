"""Every .fmu carries documentation/index.html saying what it does, its variables (with units and
defaults) and what a host needs."""
from __future__ import annotations

import html
import math
import re
import zipfile
from html.parser import HTMLParser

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
