"""docs/interface.md is the generated page, and it says what the built FMUs and the contract say."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description

from build_fmu import FMUS

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "interface.md"
#: The contract of names, units and signs, beside the repository where it exists (not in a clone).
CONTRACT = ROOT.parent / "shared" / "interface.md"


def page_tables(text: str) -> dict:
    """FMU name -> {variable: (causality, unit)} of the page's tables (a clock: ("clock", ""))."""
    out, fmu, causality = {}, None, None
    for line in text.splitlines():
        if line.startswith("## "):
            fmu = line[3:].strip() if line[3:].strip() in FMUS else None
            if fmu:
                out[fmu] = {}
        elif fmu and re.fullmatch(r"(Input|Output|Parameter)s:", line.strip()):
            causality = line.strip()[:-2].lower()
        elif fmu and line.startswith("Clocks"):
            causality = "clock"
        elif fmu and causality and line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            unit = "" if causality == "clock" or cells[2] == "-" else cells[2]
            out[fmu][cells[0].strip("`")] = (causality, unit)
    return out


def test_the_committed_page_is_the_generated_one():
    done = subprocess.run([sys.executable, "-m", "build_fmu.interface_doc", "--check"], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_the_page_lists_every_variable_of_the_built_fmus(fmu_dir):
    tables = page_tables(PAGE.read_text())
    assert set(tables) == set(FMUS)
    for name in FMUS:
        clocks = {n for n, (c, _) in tables[name].items() if c == "clock"}
        for native in ("", "C", "C3"):
            md = read_model_description(str(fmu_dir / f"{name}{native}.fmu"))
            variables = {v.name: v for v in md.modelVariables if v.causality != "independent"}
            listed = set(tables[name]) - (clocks if native != "C3" else set())
            assert set(variables) == listed, f"{name}{native}"
            for v in variables.values():
                causality, unit = tables[name][v.name]
                if causality == "clock":            # FMI 3.0: an input Clock of the C3 FMU
                    assert v.type == "Clock" and v.causality == "input", f"{name}{native}.{v.name}"
                    continue
                assert causality == v.causality, f"{name}{native}.{v.name}"
                assert unit == (v.unit or ""), f"{name}{native}.{v.name}: {unit!r} vs {v.unit!r}"


def contract_rows(text: str) -> dict:
    """FMU name -> {variable: (causality, unit)} of the contract's tables ("e1 .. e4", "T_alpha, T_beta")."""
    out, fmu = {}, None
    for line in text.splitlines():
        if line.startswith("## "):
            fmu = line[3:].strip() if line[3:].strip() in FMUS else None
            if fmu:
                out[fmu] = {}
        elif fmu and line.startswith("| ") and not line.startswith("| name") and not line.startswith("|---"):
            names, causality, unit = [c.strip() for c in line.strip("|").split("|")[:3]]
            m = re.fullmatch(r"(\w*?)(\d) \.\. \w*?(\d)", names)
            expanded = [f"{m.group(1)}{k}" for k in range(int(m.group(2)), int(m.group(3)) + 1)] if m \
                else [n.strip() for n in names.split(",")]
            for n in expanded:
                out[fmu][n] = (causality, "" if unit == "-" else unit)
    return out


@pytest.mark.skipif(not CONTRACT.is_file(), reason="the contract is not beside this checkout")
def test_the_page_keeps_the_contracts_names_units_and_signs():
    contract = contract_rows(CONTRACT.read_text())
    text = PAGE.read_text()
    tables = page_tables(text)
    assert set(contract) == set(FMUS)
    for fmu, rows in contract.items():
        assert rows, fmu
        for name, (causality, unit) in rows.items():
            assert name in tables[fmu], f"{fmu}.{name} of the contract is not on the page"
            assert tables[fmu][name] == (causality, unit), f"{fmu}.{name}"
    # the sign conventions the contract states
    for sign in ("positive downward", "gap_k = z - x_k theta - y_k phi", "lifts poles 2 and 3",
                 "i_k = i_z + s_a[k] i_alpha + s_b[k] i_beta"):
        assert sign in text, sign
