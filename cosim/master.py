"""The co-simulation master: steps the three FMUs with fmpy and records the results.

``simulate(scenario, fmu_dir)`` instantiates the FMUs named in
``cosim.system``, sets the scenario's parameters and inputs by name, and steps
them with a fixed communication step (default: the controller's Ts), either

- Gauss-Seidel (default): disturbance, controller, plant at each
  communication point, each getting the values its predecessors just
  computed, so the voltages computed from the samples at t act over
  [t, t + h] (the controller's ``delay_steps`` = 0); or
- Jacobi: all values exchanged first, then every FMU stepped, so the plant
  gets the voltages one step late (set the controller's ``delay_steps`` = 1).

Before anything is loaded, ``validate_scenario`` checks the scenario against
the FMUs' modelDescription.xml: an unknown instance or variable, a value of
the wrong type, an input that a connection drives, or a step that is not a
whole number of the controller's Ts raises ``ScenarioError`` saying which and
what is allowed.

Results are streamed to a CSV file in fmpy's layout (``fmpy.util.read_csv``
reads it back) and, unless ``keep=False``, returned as a structured array.
An FMU that fails stops the run: the rows up to that point are written and
``CosimError`` (naming the FMU, the call, the time and the FMU's log) is
raised.
"""
from __future__ import annotations

import ctypes
import difflib
import math
import numbers
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmpy import read_model_description

from .fmu import CheckedFMU, CosimError
from .system import COMPONENTS, CONNECTIONS, GAUSS_SEIDEL, JACOBI, ORDER, blocks, fmu_paths

CHUNK = 4096


@dataclass
class Scenario:
    """What to simulate.

    Attributes
    ----------
    name : str
    stop_time : float
        End of the run [s].
    parameters : dict
        "instance.variable" -> value, set before initialisation.
    inputs : dict
        "instance.variable" -> a constant, or a list of (time, value) steps,
        for inputs that no connection drives (controller.z_ref, controller.mode).
    step : float or None
        Communication step [s]; default: the controller's Ts.
    order : str
        "gauss-seidel" or "jacobi".
    start_time : float
    """

    name: str
    stop_time: float
    parameters: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)
    step: float | None = None
    order: str = GAUSS_SEIDEL
    start_time: float = 0.0


@dataclass
class Result:
    """What a run gave: ``data`` (structured array, None if not kept), ``csv``, ``error``."""

    scenario: Scenario
    data: np.ndarray | None
    csv: Path | None
    error: CosimError | None = None
    wall_time: float = 0.0
    steps: int = 0

    def __getitem__(self, name):
        return self.data[name]


def _split(name: str):
    inst, _, var = name.partition(".")
    if inst not in COMPONENTS or not var:
        raise KeyError(f"{name!r} is not 'instance.variable' with instance one of {sorted(COMPONENTS)}")
    return inst, var


def _schedule(value):
    """(times, values) of a piecewise-constant input."""
    if isinstance(value, (list, tuple)):
        pts = sorted((float(t), v) for t, v in value)
        return [t for t, _ in pts], [v for _, v in pts]
    return [-math.inf], [value]


class _Recorder:
    """Rows of the result, streamed to CSV in fmpy's layout, optionally kept."""

    def __init__(self, columns, csv: Path | None, keep: bool):
        self.columns = columns
        self.buf = np.empty((CHUNK, len(columns)))
        self.n = 0
        self.kept = [] if keep else None
        self.file = None
        if csv is not None:
            csv.parent.mkdir(parents=True, exist_ok=True)
            self.file = open(csv, "w")
            self.file.write(",".join(f'"{c}"' for c in columns) + "\n")

    def row(self):
        if self.n == CHUNK:
            self.flush()
        r = self.buf[self.n]
        self.n += 1
        return r

    def flush(self):
        if self.n:
            chunk = self.buf[: self.n]
            if self.file:
                np.savetxt(self.file, chunk, fmt="%.16g", delimiter=",")
            if self.kept is not None:
                self.kept.append(chunk.copy())
            self.n = 0

    def close(self):
        self.flush()
        if self.file:
            self.file.close()
        if self.kept is None:
            return None
        data = np.concatenate(self.kept) if self.kept else np.empty((0, len(self.columns)))
        return np.rec.fromarrays(data.T, names=self.columns) if len(self.columns) else None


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


def check_name(kind: str, name, allowed) -> None:
    """Raise ``ScenarioError`` if ``name`` is not one of ``allowed`` (e.g. an experiment's name)."""
    if name not in allowed:
        raise ScenarioError(None, [unknown_name(kind, name, allowed)])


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


def validate_scenario(scenario: Scenario, fmu_dir) -> None:
    """Check ``scenario`` against the FMUs' modelDescription.xml, before anything runs.

    Every "instance.variable" must name an instance of ``cosim.system`` and a
    variable of its FMU: a parameter in ``parameters``, an input that no
    connection drives in ``inputs``; every value must have the variable's type
    (Real: a finite number, Integer: an int, Boolean: a bool), an input's
    schedule being a constant or a list of (time, value) pairs; the times, the
    step (a whole number of the controller's Ts) and the order must make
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
    mds = {inst: {v.name: v for v in read_model_description(str(p)).modelVariables}
           for inst, p in paths.items()}
    driven = {(d, dv): f"{s}.{sv}" for s, sv, d, dv in CONNECTIONS}

    def number(what, value, positive=False):
        ok = (isinstance(value, numbers.Real) and not isinstance(value, bool)
              and math.isfinite(value) and (value > 0 or not positive))
        if not ok:
            problems.append(f"{what} = {value!r}: must be a finite{' positive' if positive else ''} number")
        return ok

    if scenario.order not in (GAUSS_SEIDEL, JACOBI):
        problems.append(f"order {scenario.order!r}: allowed {GAUSS_SEIDEL!r} or {JACOBI!r}")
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
                   (causality != "input" or (inst, n) not in driven)]
        v = mds[inst].get(var)
        if v is None:
            problems.append(f"{key!r}: " + unknown_name(f"{causality} of {inst}", var, allowed))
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
        if not _type_ok(v.type, value):
            problems.append(f"{key} = {value!r} ({type(value).__name__}): wrong type, "
                            f"{key} is {v.type} and needs {_TYPE_NEEDS.get(v.type, v.type)}")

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
    try:
        ts, h = float(ts), float(h)
        n = round(h / ts)
        if n < 1 or abs(n * ts - h) > 1e-9 * max(1.0, h):
            problems.append(f"step = {h!r} s is not a whole number of the controller's sample "
                            f"periods Ts = {ts!r} s")
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        pass   # reported above as a bad number
    if problems:
        raise ScenarioError(name, problems)


def simulate(scenario: Scenario, fmu_dir, csv=None, keep: bool = True,
             progress: bool = False) -> Result:
    """Co-simulate ``scenario`` with the FMUs in ``fmu_dir``; see the module docstring.

    The scenario is checked first (``validate_scenario``): a misspelt name or a
    value of the wrong type raises ``ScenarioError`` before any FMU is loaded.
    """
    validate_scenario(scenario, fmu_dir)
    csv = Path(csv) if csv is not None else None
    paths = fmu_paths(fmu_dir)
    fmus: dict[str, CheckedFMU] = {}
    rec = None
    t = scenario.start_time
    k = 0
    wall0 = _time.perf_counter()
    error = None
    try:
        for inst in ORDER:
            fmus[inst] = CheckedFMU(paths[inst], inst)
        params: dict = {inst: {} for inst in fmus}
        for name, value in scenario.parameters.items():
            inst, var = _split(name)
            fmus[inst].vr(var)
            params[inst][var] = value
        scheds = {}
        for name, value in scenario.inputs.items():
            inst, var = _split(name)
            fmus[inst].vr(var)
            scheds[(inst, var)] = _schedule(value)
        h = scenario.step
        if h is None:
            h = params["controller"].get("Ts", fmus["controller"].vars["Ts"].start)
            h = float(h)
        # initialisation
        for inst, f in fmus.items():
            f.time = t
            f.call("setupExperiment", startTime=t, stopTime=scenario.stop_time)
            f.call("enterInitializationMode")
            f.set(params[inst])
            f.set({var: _value_at(s, t) for (i, var), s in scheds.items() if i == inst})
        for inst in ORDER:
            fmus[inst].call("exitInitializationMode")
        # output blocks (recorded) and links (views into them)
        outs, ints = {}, {}
        columns = ["time"]
        for inst, f in fmus.items():
            reals = [v.name for v in f.md.modelVariables if v.causality == "output" and v.type == "Real"]
            integ = [v.name for v in f.md.modelVariables if v.causality == "output" and v.type != "Real"]
            outs[inst] = (reals, f.link(reals))
            ints[inst] = (integ, f.link(integ, "Integer")) if integ else None
            columns += [f"{inst}.{n}" for n in reals] + [f"{inst}.{n}" for n in integ]
        sched_cols = [f"{i}.{v}" for (i, v) in scheds]
        columns += sched_cols
        links = []
        for src, dst, pairs in blocks():
            names, (vrs, vals) = outs[src]
            first = names.index(pairs[0][0])
            if [p[0] for p in pairs] != names[first:first + len(pairs)]:
                raise ValueError(f"connections {src} -> {dst} are not a contiguous run of {src}'s outputs")
            view = (ctypes.c_double * len(pairs)).from_buffer(vals, first * ctypes.sizeof(ctypes.c_double))
            dst_block = fmus[dst].link([p[1] for p in pairs])
            links.append((src, fmus[dst], dst_block, view))
        views = {inst: np.ctypeslib.as_array(outs[inst][1][1]) for inst in fmus}
        iviews = {inst: np.ctypeslib.as_array(ints[inst][1][1]) for inst in fmus if ints[inst]}
        sched_state = {key: None for key in scheds}
        rec = _Recorder(columns, csv, keep)

        def read_all():
            for inst, f in fmus.items():
                f.read(outs[inst][1])
                if ints[inst]:
                    f.read(ints[inst][1], "Integer")

        def record(tt):
            r = rec.row()
            r[0] = tt
            i = 1
            for inst in fmus:
                v = views[inst]
                r[i:i + len(v)] = v
                i += len(v)
                if inst in iviews:
                    iv = iviews[inst]
                    r[i:i + len(iv)] = iv
                    i += len(iv)
            for key in scheds:
                r[i] = sched_state[key]
                i += 1

        def apply_inputs(tt):
            for key, s in scheds.items():
                v = _value_at(s, tt)
                if v != sched_state[key]:
                    fmus[key[0]].set({key[1]: v})
                    sched_state[key] = v

        read_all()
        for src, dst, blk, view in links:
            dst.write(blk, view)
        apply_inputs(t)
        record(t)
        n_steps = max(0, round((scenario.stop_time - scenario.start_time) / h))
        by_src = {}
        for src, dst, blk, view in links:
            by_src.setdefault(src, []).append((dst, blk, view))
        gs = scenario.order == GAUSS_SEIDEL
        next_report = 0.1
        for k in range(n_steps):
            t = scenario.start_time + k * h
            apply_inputs(t)
            if gs:
                for inst in ORDER:
                    f = fmus[inst]
                    f.do_step(t, h)
                    f.read(outs[inst][1])
                    for dst, blk, view in by_src.get(inst, ()):
                        dst.write(blk, view)
            else:
                for inst in ORDER:
                    fmus[inst].do_step(t, h)
                for inst in ORDER:
                    fmus[inst].read(outs[inst][1])
                for inst in ORDER:
                    for dst, blk, view in by_src.get(inst, ()):
                        dst.write(blk, view)
            for inst, blk in ints.items():
                if blk:
                    fmus[inst].read(blk[1], "Integer")
            record(t + h)
            if progress and (k + 1) / n_steps >= next_report:
                print(f"  {scenario.name}: {100 * (k + 1) / n_steps:3.0f} % "
                      f"(t = {t + h:.3f} s of {scenario.stop_time:g} s)", file=sys.stderr)
                next_report += 0.1
        k = n_steps
    except CosimError as err:
        error = err
    finally:
        data = rec.close() if rec is not None else None
        for f in fmus.values():
            f.free()
    result = Result(scenario, data, csv, error, _time.perf_counter() - wall0, k)
    if error is not None:
        raise error
    return result


def _value_at(sched, t):
    """The value of a piecewise-constant input at t: the last step at or before t (1e-12 s slack)."""
    times, values = sched
    v = values[0]
    for tt, vv in zip(times, values):
        if tt <= t + 1e-12:
            v = vv
        else:
            break
    return v
