"""The documentation's numbers and names cannot drift from the code.

- Every claim of ``tests/doc_claims.py`` (a page, the numbers it writes, their source in the
  code) holds: the page writes the code's value to the digits it gives.
- Every name of the code a page writes in backticks exists: a dotted name of the project's
  packages (``maglev.law.switch``), a class of ``maglev`` with its attribute
  (``CoilSettings.step_evidence``), a C name (``mgl_law_switch``, ``MglSupervisor``,
  ``MGL_NO_MAX``) in the native sources, a file of the repository (``maglev/schedule.py``).
"""
from __future__ import annotations

import importlib
import pkgutil
import re
from decimal import Decimal
from pathlib import Path

import pytest

import maglev
from doc_claims import CLAIMS, Claim

ROOT = Path(__file__).resolve().parent.parent
PAGES = [*sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md", ROOT / "studies" / "README.md"]

#: File names the pages write that are no file of this repository: inside an FMU, or another
#: project's (the pages say whose).
NOT_OURS = {"modelDescription.xml", "sources/buildDescription.xml", "container.c", "builder.py",
            "txt.py", "layout.py", "studies/NAME.toml", "_slave.py",
            "examples/omsimulator_loop.lua"}
#: What the project's commands write (``cosim report --out DIR``, a sweep's folder).
OUTPUTS = {"report.md", "results/report.md", "DIR/report.md", "_symbols.h"}


def _folded(page: str) -> str:
    return " ".join((ROOT / page).read_text(encoding="utf-8").split())


def _matches(written: str, value) -> bool:
    """Whether ``written`` (a number as the page writes it, or a name) is ``value`` to its digits."""
    if isinstance(value, str):
        return written == value
    d = Decimal(written)
    digits = d.as_tuple()
    if "e" in written.lower():      # 1e-6: its mantissa's digits
        mantissa = Decimal(written.lower().split("e")[0])
        unit = 10.0 ** (mantissa.as_tuple().exponent + int(written.lower().split("e")[1]))
    else:
        unit = 10.0 ** digits.exponent
    return abs(float(d) - float(value)) <= 0.5 * unit * (1.0 + 1e-9)


@pytest.mark.parametrize("claim", CLAIMS, ids=[f"{c.page}:{c.source[:40]}" for c in CLAIMS])
def test_a_claim_of_the_docs_is_the_code_s(claim: Claim):
    m = re.search(claim.pattern, _folded(claim.page))
    assert m, f"{claim.page} no longer says /{claim.pattern}/ (source: {claim.source})"
    values = claim.values()
    assert len(values) == len(m.groups()), claim
    for written, value in zip(m.groups(), values):
        assert _matches(written, value), (f"{claim.page} writes {written}, the code gives {value!r} "
                                          f"({claim.source})")


def test_the_claims_check_can_fail():
    """A wrong number and a vanished sentence are both found."""
    assert not _matches("0.12", 0.2828)
    assert _matches("0.28", 0.2828) and _matches("4", 4.0) and _matches("1e-6", 1e-6)
    assert not _matches("16", 4.0)


def _code_objects() -> dict:
    """Each ``maglev`` class by its name (the heads a page may write as ``Class.attr``)."""
    out = {}
    for info in pkgutil.iter_modules(maglev.__path__):
        mod = importlib.import_module(f"maglev.{info.name}")
        for name, obj in vars(mod).items():
            if isinstance(obj, type) and getattr(obj, "__module__", "").startswith("maglev"):
                out.setdefault(name, obj)
    return out


def _resolves(obj, parts) -> bool:
    for part in parts:
        if hasattr(obj, part):
            obj = getattr(obj, part)
        elif part in getattr(obj, "__dataclass_fields__", {}):
            return True     # a field without a class-level default
        else:
            return False
    return True


def _dotted(name: str) -> bool:
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        try:
            mod = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        return _resolves(mod, parts[k:])
    return False


def _names_missing(text: str, classes: dict, c_text: str, files: set, basenames: set) -> list:
    missing = []
    for m in re.finditer(r"`([^`\n]+)`", text):
        t = m.group(1)
        for name in re.findall(r"\b((?:maglev|cosim|build_fmu|system|fmu_src)(?:\.\w+)+)", t):
            if not _dotted(name):
                missing.append(name)
        for name in re.findall(r"(?<![\w.])([A-Z]\w*)((?:\.\w+)+)", t):
            head, rest = name
            if head in classes and not rest.endswith((".py", ".fmu", ".md")) \
                    and not _resolves(classes[head], rest.strip(".").split(".")):
                missing.append(head + rest)
        for name in re.findall(r"\b((?:mgl_|Mgl|MGL_)\w+)", t):
            if not re.search(rf"\b{re.escape(name)}\b", c_text):
                missing.append(name)
        for name in re.findall(r"(?<![\w/.])((?:[\w.-]+/)*[\w-]+\.(?:py|c|h|md|toml|lua))\b", t):
            if (name not in files and name not in basenames and name not in NOT_OURS | OUTPUTS
                    and not any(f.endswith("/" + name) for f in files)):
                missing.append(name)
    return missing


def _repository():
    skip = {".git", ".venv", "__pycache__"}
    top = {"build", "results"}      # what the commands write, not the repository's
    paths = [p for p in ROOT.rglob("*") if not skip.intersection(p.relative_to(ROOT).parts)
             and p.relative_to(ROOT).parts[0] not in top]
    files = {p.relative_to(ROOT).as_posix() for p in paths}
    c_text = "\n".join(p.read_text(encoding="utf-8", errors="replace")
                       for p in (ROOT / "native").rglob("*.[ch]"))
    return files, {Path(f).name for f in files}, c_text


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_name_a_page_writes_exists(page):
    files, basenames, c_text = _repository()
    missing = _names_missing(page.read_text(encoding="utf-8"), _code_objects(), c_text, files,
                             basenames)
    assert not missing, f"{page.relative_to(ROOT)} names what the code does not have: {missing}"


def test_the_names_check_can_fail():
    files, basenames, c_text = _repository()
    text = ("`maglev.supervisor.switch_design`, `CoilSettings.no_such`, `mgl_switch_design`, "
            "`maglev/nothing.py`, and `maglev.law.switch`, `CoilSettings.step_evidence`")
    assert _names_missing(text, _code_objects(), c_text, files, basenames) == [
        "maglev.supervisor.switch_design", "CoilSettings.no_such", "mgl_switch_design",
        "maglev/nothing.py"]
