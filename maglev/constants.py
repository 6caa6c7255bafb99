"""The registry of the fixed constants the C twins copy from the Python, by their C names.

Each value is defined once, in the module that uses it; ``build_fmu.controller_table`` writes
``native/controller/constants.h`` (``CONSTANTS``) and ``native/common/table1.h`` (``TABLE1``)
from it. Not here: the tunables (``ControllerConfig``) and the observer's layout.
"""
from __future__ import annotations

from . import coil, design, parameters, timing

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

#: C macro -> (value, meaning): the paper's machine (Table 1) and the constants beside it, as
#: floats (``maglev.parameters``).
TABLE1: dict = {
    "MGL_MU0": (parameters.MU0, "permeability of vacuum [H/m] (parameters.MU0 = 4e-7 pi)"),
    "MGL_G": (parameters.G, "gravity acceleration [m/s^2] (parameters.G)"),
    "MGL_M": (parameters.M, "mass of the electromagnet [kg] (parameters.M)"),
    "MGL_J": (parameters.J, "moment of inertia about either tilt axis [kg m^2] (parameters.J)"),
    "MGL_N_TURNS": (parameters.N_TURNS, "turns per coil [-] (parameters.N_TURNS)"),
    "MGL_R_COIL": (parameters.R_COIL, "coil resistance [ohm] (parameters.R_COIL)"),
    "MGL_L_COIL": (parameters.L_COIL, "coil inductance at z0, measured [H] (parameters.L_COIL)"),
    "MGL_Z0": (parameters.Z0, "equilibrium gap [m] (parameters.Z0)"),
    "MGL_I_Z0": (parameters.I_Z0, "equilibrium current [A] (parameters.I_Z0)"),
    "MGL_S_POLE": (parameters.S_POLE, "area of each pole [m^2] (parameters.S_POLE)"),
    "MGL_E_PM": (parameters.E_PM, "magnetomotive force of a permanent magnet [A] "
                 "(parameters.E_PM)"),
    "MGL_L_PM": (parameters.L_PM, "thickness of a permanent magnet [m] (parameters.L_PM)"),
    "MGL_D_POLE": (parameters.D_POLE, "distance of each pole from the two tilt axes [m], not in "
                   "the paper (parameters.D_POLE)"),
    "MGL_GAP_TRACK": (parameters.GAP_TRACK, "gap at which the poles touch the track [m] "
                      "(parameters.GAP_TRACK)"),
    "MGL_GAP_STOPS": (parameters.GAP_STOPS, "gap at which the magnet rests on its landing stops "
                      "[m] (parameters.GAP_STOPS)"),
}
