"""Every .fmu carries documentation/index.html saying what it does, its variables (with units and
defaults) and what a host needs."""
from __future__ import annotations

import html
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
    assert header == ["name", "causality", "type", "unit", "start", "description"]
    table = {r[0]: r for r in rows}
    assert set(table) == {v.name for v in md.modelVariables}
    for v in md.modelVariables:
        row = table[v.name]
        assert row[1] == v.causality and row[2] == v.type, v.name
        assert row[3] == (v.unit or ""), v.name
        if v.causality in ("parameter", "input"):
            assert row[4] != "" and float(row[4]) == float(v.start), v.name
        if v.type == "Real" and v.causality != "independent":
            assert row[3] != "", f"{v.name} has no unit"
