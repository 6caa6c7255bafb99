"""The native controller's parameter rows and range checks are generated from maglev.parameters.

``build_fmu.controller_table`` writes ``native/models/controller/parameters.h`` and
``native/controller/parameter_checks.h`` on every ``python -m build_fmu``; the files in the
checkout must be what it writes, and they must say what the Python metadata says.
"""
from __future__ import annotations

import math

from build_fmu import controller_table as table
from build_fmu.native import read_config
from maglev.metadata import Bound
from maglev.parameters import CONTROLLER_PARAMETERS


def test_the_checked_in_files_are_the_generated_ones():
    for path, text in table.generated().items():
        assert path.read_text(encoding="utf-8") == text, (
            f"{path} is not what build_fmu/controller_table.py generates: run python -m build_fmu")


def test_the_fmu_declares_each_parameter_as_the_metadata_does():
    have = {v.name: v for v in read_config("controller").variables}
    for p in CONTROLLER_PARAMETERS:
        v = have[p.name]
        assert v.causality == "parameter" and v.description == p.description, p.name
        assert v.start == p.default and v.unit == p.unit, p.name
        if p.choices is not None:
            assert (v.min, v.max) == (min(p.choices), max(p.choices)), p.name
            continue
        for end, declared in ((p.range.lo, v.min), (p.range.hi, v.max)):
            static = end.static if isinstance(end, Bound) else end
            assert declared == static, (p.name, end, declared)
        # an exclusive constant lower end is declared exclusive
        if p.range.lo is not None and not isinstance(p.range.lo, Bound):
            assert v.min_exclusive == (not p.range.lo_inclusive), p.name


def test_every_dependent_end_has_its_c_expression():
    for p in CONTROLLER_PARAMETERS:
        for end in () if p.range is None else (p.range.lo, p.range.hi):
            if isinstance(end, Bound):
                assert end.c and all(name in end.c for name in end.names), (p.name, end.text)
                assert end.static is None or math.isfinite(end.static)
