"""Every ctypes mirror of ``native/controller_ctypes.py`` against the compiled C layout.

A tiny C program, generated from the mirrors and compiled here, prints sizeof of each struct and
offsetof and sizeof of each of its fields; the mirror must give the same numbers. Generic: every
``ctypes.Structure`` of the module is checked, under its C name (``Mgl`` + its Python name, or its
``_c_name_``), so a struct changed in C and not in its mirror, or the other way round, fails here.
"""
from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import pytest

from native_ctypes import load

ROOT = Path(__file__).resolve().parent.parent


cc = load()
MIRRORS = {getattr(cls, "_c_name_", "Mgl" + name): cls for name, cls in vars(cc).items()
           if isinstance(cls, type) and issubclass(cls, ctypes.Structure) and cls is not ctypes.Structure}


def _program() -> str:
    lines = ["#include <stddef.h>", "#include <stdio.h>", '#include "maglev_controller.h"',
             "int main(void)", "{"]
    for c_name, cls in MIRRORS.items():
        lines.append(f'    printf("{c_name} . %zu %zu\\n", (size_t)0, sizeof({c_name}));')
        for field, *_ in cls._fields_:
            lines.append(f'    printf("{c_name} {field} %zu %zu\\n", offsetof({c_name}, {field}), '
                         f'sizeof((({c_name} *)0)->{field}));')
    return "\n".join(lines + ["    return 0;", "}", ""])


@pytest.fixture(scope="module")
def c_layout(tmp_path_factory):
    if cc.compiler() is None:
        pytest.skip("no C compiler on this machine")
    tmp = tmp_path_factory.mktemp("layout")
    src, exe = tmp / "layout.c", tmp / "layout"
    src.write_text(_program())
    subprocess.run([cc.compiler(), "-std=c99", f"-I{ROOT / 'native' / 'common'}",
                    f"-I{ROOT / 'native' / 'controller'}", str(src), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {(s, f): (int(o), int(n)) for s, f, o, n in (line.split() for line in out.splitlines())}


def test_every_mirror_is_found():
    assert {"MglControllerParams", "MglTimingSettings", "MglCoilSettings", "MglSensorSettings",
            "MglDofDesign", "MglDelayEstimator", "MglControllerOutputs", "MglPlantParams"} <= set(MIRRORS)


@pytest.mark.parametrize("c_name", sorted(MIRRORS))
def test_the_mirror_has_the_c_layout(c_layout, c_name):
    cls = MIRRORS[c_name]
    assert ctypes.sizeof(cls) == c_layout[c_name, "."][1], f"sizeof({c_name})"
    for field, *_ in cls._fields_:
        d = getattr(cls, field)
        assert (d.offset, d.size) == c_layout[c_name, field], f"{c_name}.{field}: (offset, size)"
