"""The host table of docs/hosts.md, checked against what the host tests measure.

Each row of the page's table starts with a key in backticks (`` `omsimulator/ssp-C` ``) and
its result cell with a status in bold (**levitates**, **runs**, **aborts**, **refused**,
**not supported**). A host test calls ``check(key, status, **figures)`` with what it measured:
the row must exist and say that status, and each figure it names (``gap=4.5335e-3`` ->
"4.5335 mm") must be in the row as written; the measurement also goes into
``build/host-results.json`` (``{key: {"status": ..., figures ...}}``), the machine-readable
result the page is written from. A test that skips records nothing; the page's row for it
stays as last measured.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "hosts.md"
RESULTS = ROOT / "build" / "host-results.json"
STATUSES = ("levitates", "runs", "aborts", "refused", "not supported")

_ROW = re.compile(r"^\|\s*`(?P<key>[^`]+)`\s*\|(?P<rest>.*)\|\s*$")


def rows() -> dict:
    """{key: the row's text after the key} of the page's table."""
    out = {}
    for line in PAGE.read_text().splitlines():
        m = _ROW.match(line)
        if m:
            out[m["key"]] = m["rest"]
    return out


def _figure_text(name: str, value) -> str:
    if name == "gap":
        return f"{value * 1e3:.4f} mm"
    if name == "crashes":
        return f"{value[0]} of {value[1]}"
    return str(value)


def check(key: str, status: str, **figures) -> None:
    """Record the measurement of row ``key`` and assert that the page says it."""
    assert status in STATUSES, status
    record = {"status": status, **{k: (list(v) if isinstance(v, tuple) else v) for k, v in figures.items()}}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    try:
        results = json.loads(RESULTS.read_text())
    except (OSError, ValueError):
        results = {}
    results[key] = record
    RESULTS.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
    table = rows()
    assert key in table, f"docs/hosts.md has no row `{key}` (measured: {record})"
    row = table[key]
    said = re.findall(r"\*\*([a-z ]+)\*\*", row)
    assert said and said[0] == status, (f"docs/hosts.md row `{key}` says {said[:1]}, the test measured "
                                        f"{status!r} ({record})")
    for name, value in figures.items():
        text = _figure_text(name, value)
        assert text in row, f"docs/hosts.md row `{key}` should say {text!r} ({name} measured), it reads: {row}"
