"""Reference runs of the project's master, shared by tests/test_ssp.py and tests/test_container.py.

A run of the demo experiment costs several seconds; each (FMU folder, order)
is run once per test session.
"""
from __future__ import annotations

import dataclasses
import functools
import os

import numpy as np

from build_fmu.ssp import experiment
from cosim.engine.master import simulate
from maglev.timing import JACOBI
from system.wiring import FmuSet

#: Signals compared between the masters (all Real outputs that matter for the claim).
SIGNALS = ("plant.z", "plant.theta", "plant.phi", *(f"plant.gap{k}" for k in range(1, 5)),
           *(f"plant.i{k}" for k in range(1, 5)), *(f"controller.e{k}" for k in range(1, 5)),
           "controller.Fd_hat", "controller.z_star", "plant.F_mag", "plant.P_coil", "disturbance.F_z")

#: Allowed difference, relative to the largest magnitude of the signal in the
#: reference run. The masters compared make the same FMI calls with the same
#: values on the same FMUs, so the floating-point operations inside are the
#: same and the results are equal to the bit (what is measured here). The one
#: input that may differ is the communication-point time: fmpy.ssp
#: accumulates t += h (an error of at most ~1e-11 s after 8000 steps),
#: cosim.engine.master and the container compute t = n h. The plant and controller
#: only use h; the disturbance uses t to switch its step at t_step, so a time
#: difference shows either as nothing or as a whole step of 20 N (a relative
#: difference of order 1). 1e-9 separates "the same computation" from "a
#: different system" (wiring, parameter, order or delay) by many orders of
#: magnitude on both sides.
REL_TOL = 1e-9


@functools.lru_cache(maxsize=None)
def _run(fmu_dir: str, native: tuple, order: str, stop_time: float | None):
    # the SSP's and the container's defaults (delay_steps: the controller's default, auto)
    scenario = experiment(order=order)
    if stop_time is not None:
        scenario = dataclasses.replace(scenario, stop_time=stop_time)
    return simulate(scenario, FmuSet(fmu_dir, native))


def master_run(fmu_dir, order: str = JACOBI, stop_time: float | None = None):
    """cosim.engine.master's run of the demo experiment in ``order`` with the controller's default
    delay_steps (-1, auto), the defaults of the SSP and the container, on the FMUs in ``fmu_dir``:
    a folder (the pythonfmu FMUs) or a ``system.wiring.FmuSet``."""
    return _run(os.fspath(fmu_dir), getattr(fmu_dir, "native", ()), order, stop_time)


def max_differences(a, b, names=SIGNALS) -> dict:
    """{name: (max |a - b|, max |b|)} over aligned rows."""
    return {n: (float(np.max(np.abs(np.asarray(a[n], float) - np.asarray(b[n], float)))),
                float(np.max(np.abs(np.asarray(b[n], float))))) for n in names}


def assert_same(a, b, names=SIGNALS, rel=REL_TOL) -> dict:
    """Assert that every signal agrees within ``rel`` of its largest magnitude; returns the differences."""
    diffs = max_differences(a, b, names)
    bad = {n: d for n, d in diffs.items() if d[0] > rel * max(d[1], 1e-30)}
    assert not bad, "signals differ: " + ", ".join(f"{n}: {d:.3g} (scale {s:.3g})" for n, (d, s) in bad.items())
    return diffs
