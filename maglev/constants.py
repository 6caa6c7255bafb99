"""The registry of the controller's fixed constants: every one the C twin uses, by its C name.

The value is defined once, in the module that uses it (``maglev.timing``, ``maglev.coil``,
``maglev.design``); this registry names each for the C side. ``build_fmu.controller_table``
writes ``native/controller/constants.h`` from it (``python -m build_fmu``), and a test checks that
no hand-written C macro defines one of them again. The controller's tunables are not here: they
are ``ControllerConfig``'s fields and its settings (``maglev.config``).
"""
from __future__ import annotations

from . import coil, design, timing

#: C macro -> (value, meaning). Ints and floats; a bool is written as 0 or 1.
CONSTANTS: dict = {
    "MGL_DELAY_AUTO": (timing.AUTO, "delay_steps value that lets the controller find the delay "
                       "itself (timing.AUTO)"),
    "MGL_HOLD_FRACTION": (timing.HOLD_FRACTION, "a step shorter than this fraction of Ts is a "
                          "hold [-] (timing.HOLD_FRACTION)"),
    "MGL_MIN_STEP_FRACTION": (timing.MIN_STEP_FRACTION, "the shortest step served, as a fraction "
                              "of Ts [-] (timing.MIN_STEP_FRACTION)"),
    "MGL_PERIOD_GRID": (timing.PERIOD_GRID, "designs are made for steps rounded to a multiple of "
                        "Ts / MGL_PERIOD_GRID (timing.PERIOD_GRID)"),
    "MGL_STEP_SLACK": (timing.STEP_SLACK, "relative slack on the ends of the served range [-] "
                       "(timing.STEP_SLACK)"),
    "MGL_NODES_PER_OCTAVE": (timing.NODES_PER_OCTAVE, "designs are computed at the nodes "
                             "Ts 2^(k / MGL_NODES_PER_OCTAVE) (timing.NODES_PER_OCTAVE)"),
    "MGL_INTERPOLATION_NODES": (timing.INTERPOLATION_NODES, "nodes a design between them is "
                                "interpolated from (timing.INTERPOLATION_NODES)"),
    "MGL_N_OBSERVER_SPEEDS": (len(design.OBSERVER_SPEEDS), "observer pole speeds, multiples of "
                              "|Kessler pole|: how many (design.OBSERVER_SPEEDS)"),
    "MGL_VOLTAGE_DISTURBANCE": (design.VOLTAGE_DISTURBANCE, "the disturbance observer also "
                                "estimates a constant coil voltage (design.VOLTAGE_DISTURBANCE)"),
    "MGL_KNV0_MAXITER": (design.KNV0_MAXITER, "KNV0 iterations of the observer's pole placement "
                         "(design.KNV0_MAXITER)"),
    "MGL_COIL_N_SCALES": (len(coil.SCALES), "the coil regressions (coil.SCALES)"),
    **{f"MGL_COIL_SCALE{j}_{part}": (v, f"coil.SCALES[{j}]: samples {what}")
       for j, scale in enumerate(coil.SCALES)
       for part, v, what in (("WINDOW", scale[0], "between the two means it differences"),
                             ("MEAN", scale[1], "in each mean"))},
    "MGL_COIL_N_MEANS": (len(coil.MEANS), "the lengths of the means the regressions use "
                         "(coil.MEANS)"),
    **{f"MGL_COIL_MEAN{j}": (m, f"coil.MEANS[{j}] [-]") for j, m in enumerate(coil.MEANS)},
    **{f"MGL_COIL_LOOKBACK{j}": (n, f"coil.LOOKBACK[{j}]: means back the regressions look [-]")
       for j, n in enumerate(coil.LOOKBACK)},
    "MGL_COIL_MEAN_MAX": (coil.MEANS[-1], "the longest mean (coil.MEANS[-1]) [-]"),
    "MGL_COIL_LOOKBACK_MAX": (max(coil.LOOKBACK), "the longest look back (max of coil.LOOKBACK) "
                              "[-]"),
    "MGL_COIL_RESUM": (coil.RESUM, "the running sums are summed afresh every this many samples "
                       "(coil.RESUM)"),
    "MGL_COIL_SAMPLE": (coil._SAMPLE, "a sample's running values (coil._SAMPLE): lambda, f(g), "
                        "the integrals of the last voltage, of the one before and of the current "
                        "(4 coils each), and time"),
    "MGL_COIL_RIDGE": (coil.RIDGE, "ridge on the coil regressions' normal equations [-] "
                       "(coil.RIDGE)"),
    "MGL_COIL_FACTOR_STEP": (coil.FACTOR_STEP, "identified factors are rounded to whole powers of "
                             "this ratio (coil.FACTOR_STEP)"),
}
