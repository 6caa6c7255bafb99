"""The co-simulation master: steps the three FMUs with fmpy and records the results.

``simulate(scenario, fmu_dir)`` instantiates the FMUs named in
``system.wiring``, sets the scenario's parameters and inputs by name, and steps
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
import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from maglev.timing import GAUSS_SEIDEL
from system.scenario import Scenario, schedule, value_at
from system.wiring import COMPONENTS, ORDER, blocks, fmu_paths

from .fmu import CheckedFMU, CosimError
from .record import Recorder
from .validation import validate_scenario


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
            scheds[(inst, var)] = schedule(value)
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
            f.set({var: value_at(s, t) for (i, var), s in scheds.items() if i == inst})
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
        rec = Recorder(columns, csv, keep)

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
                v = value_at(s, tt)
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


