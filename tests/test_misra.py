"""cppcheck's MISRA C:2012 addon over the controller's C: no rule's count of findings grows past
native/embedded/misra-baseline.txt, and docs/embedded.md justifies every rule of the baseline
(native.embedded.misra; issue 24 item 4). Skips without cppcheck. About 10 s."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from native.embedded import misra

DOC = Path(__file__).resolve().parents[1] / "docs" / "embedded.md"


def test_no_rule_has_more_findings_than_its_baseline():
    if not misra.cppcheck():
        pytest.skip(f"cppcheck not found: {misra.INSTALL_HINT}")
    found = misra.findings()
    got, base = misra.counts(found), misra.read_baseline()
    grown = {r: (n, base.get(r, 0)) for r, n in got.items() if n > base.get(r, 0)}
    where = [f"{f}:{line} {r}" for f, line, r in found if r in grown]
    assert not grown, f"findings past the baseline (rule: now, baseline): {grown}\n" + "\n".join(where[:40])
    fallen = {r: (got.get(r, 0), n) for r, n in base.items() if got.get(r, 0) < n}
    if fallen:
        print(f"fewer findings than the baseline, lower it (--write-baseline): {fallen}")


def test_the_docs_justify_every_rule_of_the_baseline():
    text = DOC.read_text()
    rows = dict(re.findall(r"^\| (\S+) \| [^|]*\| (\d+) \|", text, re.M))
    base = misra.read_baseline()
    assert set(base) <= set(rows), f"rules without a row in {DOC.name}: {sorted(set(base) - set(rows))}"
    assert {r: int(rows[r]) for r in base} == base, "the table's counts are the baseline's"
