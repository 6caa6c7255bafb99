"""Checks of a scenario against the FMUs' model descriptions, before anything is loaded."""
from __future__ import annotations

import difflib
import math
import numbers
from pathlib import Path

from fmpy import read_model_description

from maglev.timing import ORDERS, STEP_SLACK, served_steps
from system.scenario import Scenario
from system.wiring import COMPONENTS, CONNECTIONS, fmu_paths

from .fmu import KINDS


class ScenarioError(ValueError):
    """A scenario that cannot run. ``problems``: one message per problem, each saying
    what is wrong and what is allowed."""

    def __init__(self, name: str | None, problems):
        self.problems = list(problems)
        if name is None:
            super().__init__("; ".join(self.problems))
        else:
            super().__init__(f"scenario {name!r} cannot run:\n" +
                             "\n".join(f"  - {p}" for p in self.problems))


def unknown_name(kind: str, name, allowed) -> str:
    """'unknown <kind> <name>; did you mean ...? (allowed: ...)', close matches by difflib."""
    allowed = sorted(allowed)
    close = difflib.get_close_matches(str(name), allowed, n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    return f"unknown {kind} {name!r}{hint} (allowed: {', '.join(allowed)})"


_TYPE_NEEDS = {"Real": "a finite number", "Integer": "an int", "Enumeration": "an int",
               "Boolean": "a bool", "String": "a str"}


def _type_ok(typ: str, value) -> bool:
    if typ == "Real":
        return (isinstance(value, numbers.Real) and not isinstance(value, bool)
                and math.isfinite(value))
    if typ in ("Integer", "Enumeration"):
        return isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if typ == "Boolean":
        return isinstance(value, bool)
    return isinstance(value, str)


#: (path, size, mtime) -> its model description: a sweep validates thousands of cases against the
#: same files, and reading the three descriptions from their zips took 17 ms a case
_DESCRIBED: dict = {}


def described_by(path):
    """fmpy's model description of the FMU at ``path``, read once per file version."""
    st = Path(path).stat()
    key = (str(path), st.st_size, st.st_mtime_ns)
    md = _DESCRIBED.get(key)
    if md is None:
        if len(_DESCRIBED) > 64:
            _DESCRIBED.clear()
        md = _DESCRIBED[key] = read_model_description(str(path))
    return md


def validate_scenario(scenario: Scenario, fmu_dir) -> None:
    """Check ``scenario`` against the FMUs' modelDescription.xml, before anything runs.

    Every "instance.variable" must name an instance of ``system.wiring`` and a
    variable of its FMU: a parameter in ``parameters``, an input that no
    connection drives in ``inputs``; every value must have the variable's type
    (Real: a finite number, Integer: an int, Boolean: a bool), an input's
    schedule being a constant or a list of (time, value) pairs; the times, the
    step (one the controller serves, ``maglev.timing.served_steps``) and the order must make
    sense. Raises ``ScenarioError`` listing every problem, each with what is
    allowed (close matches of a misspelt name by difflib). Reads only the
    modelDescription.xml files: no FMU is instantiated.
    """
    problems = []
    name = getattr(scenario, "name", "?")
    paths = fmu_paths(fmu_dir)
    missing = [str(p) for p in paths.values() if not p.is_file()]
    if missing:
        raise ScenarioError(name, [f"no FMU {p} (build them with python -m build_fmu)" for p in missing])
    described = {inst: described_by(p) for inst, p in paths.items()}
    mds = {inst: {v.name: v for v in md.modelVariables} for inst, md in described.items()}
    driven = {(d, dv): f"{s}.{sv}" for s, sv, d, dv in CONNECTIONS}

    def number(what, value, positive=False):
        ok = (isinstance(value, numbers.Real) and not isinstance(value, bool)
              and math.isfinite(value) and (value > 0 or not positive))
        if not ok:
            problems.append(f"{what} = {value!r}: must be a finite{' positive' if positive else ''} number")
        return ok

    if number("gap_noise", scenario.gap_noise) and scenario.gap_noise < 0.0:
        problems.append(f"gap_noise = {scenario.gap_noise!r} m: must be >= 0 (rms of the noise)")
    if not isinstance(scenario.noise_seed, numbers.Integral) or scenario.noise_seed < 0:
        problems.append(f"noise_seed = {scenario.noise_seed!r}: must be an integer >= 0")
    if scenario.order not in ORDERS:
        problems.append(f"order {scenario.order!r}: allowed {' or '.join(map(repr, ORDERS))}")
    if (number("start_time", scenario.start_time) and number("stop_time", scenario.stop_time)
            and scenario.stop_time < scenario.start_time):
        problems.append(f"stop_time = {scenario.stop_time!r} s is before start_time = "
                        f"{scenario.start_time!r} s")

    def lookup(key, causality):
        inst, dot, var = str(key).partition(".") if isinstance(key, str) else ("", "", "")
        if not isinstance(key, str) or not dot or not var:
            problems.append(f"{key!r} is not 'instance.variable' (instances: {', '.join(COMPONENTS)})")
            return None
        if inst not in mds:
            problems.append(f"{key!r}: " + unknown_name("instance", inst, COMPONENTS))
            return None
        allowed = [n for n, v in mds[inst].items() if v.causality == causality and
                   (causality != "input" or (inst, n) not in driven) and v.type != "Clock"]
        v = mds[inst].get(var)
        if v is None:
            problems.append(f"{key!r}: " + unknown_name(f"{causality} of {inst}", var, allowed))
            return None
        if v.type == "Clock":
            problems.append(f"{key!r} is a clock: the master ticks it (simulate(..., clocked=True)), "
                            f"a scenario cannot give it; allowed: {', '.join(sorted(allowed))}")
            return None
        if v.causality != causality:
            where = {"parameter": "parameters", "input": "inputs"}.get(v.causality)
            hint = f" (put it in the scenario's {where})" if where else ""
            problems.append(f"{key!r} is {'an' if v.causality[0] in 'aeiou' else 'a'} "
                            f"{v.causality}, not {'an' if causality == 'input' else 'a'} "
                            f"{causality}{hint}; allowed: {', '.join(sorted(allowed))}")
            return None
        if causality == "input" and (inst, var) in driven:
            problems.append(f"{key!r} is driven by {driven[(inst, var)]} and cannot be given; "
                            f"inputs that can be given: {', '.join(sorted(allowed)) or 'none'}")
            return None
        return v

    def typed(key, v, value):
        kind = KINDS.get(v.type, v.type)
        if not _type_ok(kind, value):
            problems.append(f"{key} = {value!r} ({type(value).__name__}): wrong type, "
                            f"{key} is {v.type} and needs {_TYPE_NEEDS.get(kind, kind)}")

    for key, value in scenario.parameters.items():
        v = lookup(key, "parameter")
        if v is not None:
            typed(key, v, value)
    for key, value in scenario.inputs.items():
        v = lookup(key, "input")
        if v is None:
            continue
        if isinstance(value, (list, tuple)):
            for point in value:
                if not (isinstance(point, (list, tuple)) and len(point) == 2):
                    problems.append(f"{key}: schedule point {point!r} is not a (time, value) pair")
                    continue
                number(f"{key}: time of {point!r}", point[0])
                typed(key, v, point[1])
        else:
            typed(key, v, value)
    if scenario.step is not None:
        number("step", scenario.step, positive=True)
    ts_var = mds["controller"].get("Ts")
    ts = scenario.parameters.get("controller.Ts", ts_var.start if ts_var is not None else None)
    h = scenario.step if scenario.step is not None else ts
    def setting(name):
        var = mds["controller"].get(name)
        return scenario.parameters.get(f"controller.{name}", var.start if var is not None else None)

    clocked = getattr(scenario, "clocked", False)
    if not isinstance(clocked, bool):
        problems.append(f"clocked = {clocked!r}: must be True or False")
        clocked = False
    clocks = {inst: [v for v in md.modelVariables if v.type == "Clock" and v.causality == "input"]
              for inst, md in described.items()}
    if clocked and not any(clocks.values()):
        problems.append("clocked = True, but no FMU of the set has an input clock (clocks are FMI 3.0: "
                        + ", ".join(f"{inst} is {p.name}, FMI {described[inst].fmiVersion}"
                                    for inst, p in paths.items())
                        + "); the native FMI 3.0 controller has one (the FMU set native3)")
    try:
        ts, h = float(ts), float(h)
        if clocked and clocks["controller"]:
            # the controller samples at its clock's ticks, every Ts: the steps must fit in it
            n = round(ts / h)
            if n < 1 or abs(n * h - ts) > 1e-9 * ts:
                problems.append(f"step = {h!r} s does not divide the controller's clock interval Ts = "
                                f"{ts!r} s: with clocked = True the master ticks the clock every whole "
                                f"number of steps (e.g. step = {ts / 4!r} s, 4 steps a tick)")
        else:
            h_min, h_max = served_steps(ts, float(setting("tau")), float(setting("fc")))
            if not h_min * (1.0 - STEP_SLACK) <= h <= h_max * (1.0 + STEP_SLACK):
                problems.append(f"step = {h!r} s is not served by the controller: with Ts = {ts!r} s "
                                f"it serves steps from {h_min!r} s to {h_max!r} s")
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        pass   # reported above as a bad number
    if problems:
        raise ScenarioError(name, problems)
