"""The law's boundary: the law alone writes its state, the observer's layout is declared once, and
every change of design - the mode's included - is carried over by the law's one ``switch``.

The first two are read off the code (Python by its syntax tree, C by its text); the last is a
property of the closed loop: a change of mode adds no step to the voltage beyond the loop's own
rate of change.
"""
from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from maglev import closed_loop, law, observer_states
from maglev.controller import MaglevController
from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
from maglev.modes import GAP_LENGTH, SEMI_ZERO_POWER, ZERO_POWER

ROOT = Path(__file__).resolve().parent.parent
LAW_FIELDS = {f.name for f in dataclasses.fields(law.LawState)}
#: Python code that runs the controller (the law's callers among them).
PYTHON = [p for d in ("maglev", "fmu_src", "cosim", "system", "build_fmu") for p in (ROOT / d).rglob("*.py")]
PYTHON.append(ROOT / "native" / "controller_ctypes.py")
#: The C of the controller and its FMU.
C_FILES = sorted((ROOT / "native").rglob("*.[ch]"))


def _python_writes_of_law_state(path: Path) -> list[str]:
    """``X.field = ...`` (or augmented) where X's text names the law's state, and ``LawState(...)``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        for t in targets:
            for sub in ast.walk(t):
                if (isinstance(sub, ast.Attribute) and sub.attr in LAW_FIELDS
                        and "law" in ast.unparse(sub.value).split(".")):
                    found.append(f"{path.name}:{node.lineno}: {ast.unparse(t)}")
        if (isinstance(node, ast.Call) and isinstance(node.func, (ast.Name, ast.Attribute))
                and ast.unparse(node.func).split(".")[-1] == "LawState"):
            found.append(f"{path.name}:{node.lineno}: {ast.unparse(node)[:60]}")
    return found


def test_no_python_outside_the_law_writes_its_state():
    found = [w for p in PYTHON if p.name != "law.py" for w in _python_writes_of_law_state(p)]
    assert not found, found


def test_the_python_check_finds_a_write():
    """The check above is not blind: a write through ``state.law`` is found."""
    probe = ROOT / "tests" / "_probe_law_write.py"
    probe.write_text("def f(self):\n    self.state.law.xbar = ()\n    st.law.uI += 1\n")
    try:
        assert len(_python_writes_of_law_state(probe)) == 2
    finally:
        probe.unlink()


_C_LAW_WRITE = re.compile(r"\blaw\s*\.\s*(\w+)(\s*\[[^]]*\])*\s*(\+|-|\*|/)?=(?!=)")
_C_LAW_RAW = re.compile(r"\b(memcpy|memset|memmove)\s*\(\s*&?\s*\w+\s*(->|\.)\s*law\b")
_C_LAW_PARAM = re.compile(r"(?<!const )MglLawState\s*\*")


def test_no_c_outside_the_law_writes_its_state():
    found = []
    for path in C_FILES:
        if path.name in ("law.c", "law.h"):
            continue
        text = re.sub(r"/\*.*?\*/", "", path.read_text(encoding="utf-8"), flags=re.S)
        for rx in (_C_LAW_WRITE, _C_LAW_RAW, _C_LAW_PARAM):
            found += [f"{path.name}: {m.group(0)}" for m in rx.finditer(text)]
    assert not found, found


#: An observer state indexed by a number: the second index of a (dof, state) array, or the only
#: index of one degree of freedom's vector.
_PY_INDEX = re.compile(r"\b(xhat|xbar|x_hat|x_bar)\s*\[[^]\[]*\]\s*\[\s*\d+\s*[]:]|\b(xh|xb)\s*\[\s*\d+\s*[]:]")


@pytest.mark.parametrize("suffixes", [(".py",), (".c", ".h")], ids=["python", "c"])
def test_no_observer_index_literal_outside_the_layout(suffixes):
    files = [p for p in (*PYTHON, *C_FILES) if p.suffix in suffixes
             and p.stem not in ("observer_states",)]
    found = []
    for path in files:
        for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if _PY_INDEX.search(line):
                found.append(f"{path.name}:{k}: {line.strip()}")
    assert not found, found


def test_the_generated_layout_is_the_python_one():
    """observer_states.h carries the Python's indices (the generator's check of its file)."""
    text = (ROOT / "native" / "controller" / "observer_states.h").read_text()
    got = {m.group(1): int(m.group(2)) for m in re.finditer(r"MGL_OBS_(\w+) = (\d+)", text)}
    assert got == {"LIFT": observer_states.LIFT, "RATE": observer_states.RATE,
                   "DI": observer_states.DI, "FORCE": observer_states.FORCE,
                   "VOLT": observer_states.VOLT}
    assert f"#define MGL_NO_MAX {observer_states.MAX}" in text


# -- the one carry-over ---------------------------------------------------------------------
def test_a_sample_in_another_mode_is_refused_and_changes_nothing():
    """A change of mode is a change of design: ``law.sample`` refuses a mode the state is not
    in, and leaves the state as it was; ``law.switch`` carries it over."""
    c = MaglevController()
    gaps, currents = (c.p.z0,) * 4, (0.0,) * 4
    for _ in range(3):
        c.sample(gaps, currents, c.p.z0, GAP_LENGTH)
    st = c.state.law
    before = st.copy()
    gv = iv = (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="through switch"):
        law.sample(c.design(ZERO_POWER), st, gv, iv, currents, c.p.z0, ZERO_POWER)
    assert st == before
    law.switch(c.design(GAP_LENGTH), c.design(ZERO_POWER), st, ZERO_POWER)
    assert st.mode == ZERO_POWER
    with pytest.raises(ValueError, match="nothing to carry over"):
        law.switch(c.design(GAP_LENGTH), c.design(ZERO_POWER),
                   law.rest(c.g_op, c.i_op, c.p.z0, 0.0, 0.0, c.config.observer_states), ZERO_POWER)


def test_a_switch_to_the_same_design_changes_nothing_but_the_mode():
    """Carried over to the design it has, the law keeps its voltage law exactly: uI moves by
    F x - F x + e_op - e_op = 0."""
    c = MaglevController()
    for _ in range(50):
        c.sample((c.p.z0 - 1e-4,) * 4, (0.3,) * 4, c.p.z0, ZERO_POWER)
    st = c.state.law
    before = st.copy()
    d = c.design(ZERO_POWER)
    law.switch(d, d, st, ZERO_POWER)
    assert st == before


LOADED = DisturbanceParameters(F_step=20.0, t_step=0.2, F_amp=5.0, f_dist=2.0, t_periodic=0.2)
PAIRS = [(a, b) for a in (GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER)
         for b in (GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER) if a != b]


@pytest.mark.parametrize("before,after", PAIRS)
def test_a_change_of_mode_is_bumpless(before, after):
    """Under a 20 N step and a 5 N, 2 Hz force, the mode changes at t = 1 s. The voltage at the
    change moves by no more than it moved per sample over the 0.1 s before: the carry-over adds
    no step of its own (the new law's increment is all that follows)."""
    t_switch, h = 1.0, 1e-3
    r = closed_loop.run(1.2, disturbance=LinearMotorDisturbance(LOADED),
                        mode=lambda t: before if t < t_switch else after)
    k = int(round(t_switch / h))
    for name in ("e1", "e2", "e3", "e4"):
        de = np.abs(np.diff(r[name]))
        assert de[k] <= de[k - 100:k - 1].max(), (name, de[k], de[k - 100:k - 1].max())
    # and the loop holds the magnet afterwards, off the stops
    assert np.all(r.contact[k:] == 0)


# -- the estimators ---------------------------------------------------------------------------
ESTIMATORS = {"sensors", "delay", "coil"}


def _python_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            out.add((node.module or "").split(".")[0])
            out.update(a.name for a in node.names if node.module is None)
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[-1] for a in node.names)
    return out


def _c_includes(path: Path) -> set[str]:
    return {Path(m).stem for m in re.findall(r'#include "([^"]+)"', path.read_text(encoding="utf-8"))}


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_an_estimator_reads_nothing_of_the_others(name):
    """Each estimator reports to the supervisor and reads nothing of the other two, nor of the
    supervisor or the law (they share only ``numerics``, a library), in both languages."""
    forbidden = (ESTIMATORS - {name}) | {"supervisor", "law", "controller", "maglev_controller",
                                         "timing"}
    py = _python_imports(ROOT / "maglev" / f"{name}.py")
    c = _c_includes(ROOT / "native" / "controller" / f"{name}.c") | \
        _c_includes(ROOT / "native" / "controller" / f"{name}.h")
    assert not py & forbidden, (name, py & forbidden)
    assert not c & forbidden, (name, c & forbidden)


def test_no_part_of_the_c_controller_includes_the_facade():
    """The facade (maglev_controller.h) is included by the facade's code only, and the FMU's."""
    parts = [p for p in (ROOT / "native" / "controller").glob("*.[ch]")
             if p.name not in ("controller.c", "maglev_controller.h", "parameter_checks.h",
                               "bench_controller.c")]
    found = [p.name for p in parts if "maglev_controller" in _c_includes(p)]
    assert not found, found
