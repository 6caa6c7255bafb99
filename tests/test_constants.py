"""The registry of the controller's fixed constants (maglev.constants) and the C it generates.

- every constant the issue found unreachable is in the registry, with its module's value;
- ``native/controller/constants.h`` is written from it (``tests/test_controller_table.py`` checks
  the checked-in file is the generated one);
- no hand-written C macro defines a registry constant again, or copies a registry float.
"""
from __future__ import annotations

import re
from pathlib import Path

from maglev import coil, design, timing
from maglev.constants import CONSTANTS, TABLE1

ROOT = Path(__file__).resolve().parent.parent
GENERATED = {"constants.h", "table1.h", "settings_defaults.h", "parameter_checks.h", "parameters.h",
             "observer_states.h"}
C_FILES = [p for d in ("native/controller", "native/common", "native/models/controller",
                         "native/models/plant", "native/models/disturbance")
           for p in sorted((ROOT / d).glob("*.[ch]")) if p.name not in GENERATED]


def test_the_unreachable_constants_are_registered_with_their_values():
    values = {name: v for name, (v, _) in CONSTANTS.items()}
    assert values["MGL_HOLD_FRACTION"] == timing.HOLD_FRACTION
    assert values["MGL_MIN_STEP_FRACTION"] == timing.MIN_STEP_FRACTION
    assert values["MGL_PERIOD_GRID"] == timing.PERIOD_GRID
    assert values["MGL_STEP_SLACK"] == timing.STEP_SLACK
    assert values["MGL_NODES_PER_OCTAVE"] == timing.NODES_PER_OCTAVE
    assert values["MGL_INTERPOLATION_NODES"] == timing.INTERPOLATION_NODES
    assert tuple((values[f"MGL_COIL_SCALE{j}_WINDOW"], values[f"MGL_COIL_SCALE{j}_MEAN"])
                 for j in range(values["MGL_COIL_N_SCALES"])) == coil.SCALES
    assert values["MGL_COIL_RESUM"] == coil.RESUM
    assert values["MGL_COIL_RIDGE"] == coil.RIDGE
    assert values["MGL_COIL_FACTOR_STEP"] == coil.FACTOR_STEP
    # the observer's layout is its own generated header (maglev.observer_states)
    layout = (ROOT / "native" / "controller" / "observer_states.h").read_text()
    assert f"#define MGL_VOLTAGE_DISTURBANCE {int(design.VOLTAGE_DISTURBANCE)}" in layout


def test_the_generated_headers_define_every_registry_constant():
    for registry, path in ((CONSTANTS, "native/controller/constants.h"),
                           (TABLE1, "native/common/table1.h")):
        text = (ROOT / path).read_text()
        assert set(re.findall(r"^#define (MGL_\w+) ", text, re.M)) == set(registry), path


def test_no_hand_written_macro_duplicates_a_registry_value():
    registry = {**CONSTANTS, **TABLE1}
    floats = {float(v) for v, _ in registry.values()
              if isinstance(v, float) and not float(v).is_integer()}
    found = []
    for path in C_FILES:
        for name, value in re.findall(r"^\s*#define (MGL_\w+)[ \t]+([^\s/]+)", path.read_text(), re.M):
            if name in registry:
                found.append(f"{path.name}: {name} is the registry's")
            try:
                x = float(value.strip("()"))
            except ValueError:
                continue
            if x in floats:
                found.append(f"{path.name}: {name} = {value} copies a registry value")
    assert not found, "; ".join(found)
