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
from maglev.config import TUNING_PARAMETERS, TUNING_PATHS, ControllerConfig, _get, _parts
from maglev.parameters import CONTROLLER_PARAMETERS

#: Every parameter of the controller FMUs but the nominal plant's.
ALL = CONTROLLER_PARAMETERS + TUNING_PARAMETERS


def test_the_checked_in_files_are_the_generated_ones():
    for path, text in table.generated().items():
        assert path.read_text(encoding="utf-8") == text, (
            f"{path} is not what build_fmu/controller_table.py generates: run python -m build_fmu")


def test_the_fmu_declares_each_parameter_as_the_metadata_does():
    have = {v.name: v for v in read_config("controller").variables}
    for p in ALL:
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
    for p in ALL:
        for end in () if p.range is None else (p.range.lo, p.range.hi):
            if isinstance(end, Bound):
                assert end.c and all(name in end.c for name in end.names), (p.name, end.text)
                assert end.static is None or math.isfinite(end.static)


def test_each_tunable_s_default_is_the_configuration_s_at_each_of_its_paths():
    """A tunable's declared default is what ControllerConfig() holds where the tunable writes
    (so the FMU's start values leave the controller as the Python's default), and every path
    names a field of the configuration."""
    config = ControllerConfig()
    assert list(TUNING_PATHS) == TUNING_PARAMETERS.names()     # in the order of the checks
    for name, paths in TUNING_PATHS.items():
        for path in paths:
            assert _get(config, _parts(path)) == TUNING_PARAMETERS[name].default, (name, path)


def test_the_native_fmu_reads_and_checks_every_tunable_at_each_path():
    """parameters.h reads each tunable into each of its paths, parameter_checks.h checks each path
    (the C expressions are p-> + the path, the same text as the Python's)."""
    rows, checks = table.rows_header(), table.checks_header()
    for name, paths in TUNING_PATHS.items():
        for path in paths:
            kind = "I" if TUNING_PARAMETERS[name].integer else "R"
            assert f"(p)->{path} = {kind}({name});" in rows, (name, path)
            tuning = checks[checks.index("mgl_check_controller_tuning"):]
            assert f"p->{path}" in tuning, (name, path)
