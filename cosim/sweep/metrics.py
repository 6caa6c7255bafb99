"""A case's outcome and metrics, from its trajectory.

The same function reads a sweep's run (``Result.data``) and a CSV that
``python -m cosim run`` wrote (``fmpy.util.read_csv``): both are structured
arrays with the master's columns. All gaps are the centre gap as the
controller sees it, the mean of the four pole gaps.

Outcome
    ``levitated``: the plant's ``contact`` output stayed 0 over the whole run;
    ``fell``: it did not, ``t_fall`` is the first time it was nonzero (1: a pole
    touched the track, 2: the magnet rests on its landing stops). The sweep
    adds ``fmu_error``, ``timed_out``, ``crashed`` (and ``error`` for a failure
    of the sweep's own code, which is a bug).

Event time t_e
    The last change of a scheduled ``controller.z_ref``, or the last disturbance
    event the scenario switches on (``t_step`` if ``F_step`` != 0, ``t_load``
    and ``t_unload`` if ``load_mass`` != 0, ``t_periodic`` if ``F_amp`` != 0),
    before the steady-state window; the start of the run if there is none.
"""
from __future__ import annotations

import math

import numpy as np

from maglev.parameters import G

#: Settling band: this fraction of the move of the gap, but at least SETTLE_ABS [-].
SETTLE_REL = 0.02
#: Smallest settling band [m].
SETTLE_ABS = 5e-6
#: A move of the gap smaller than this has no overshoot [m].
MIN_MOVE = 1e-6

#: Metric name -> (unit, meaning).
METRICS = {
    "settled_gap": ("m", "mean centre gap over the steady-state window"),
    "gap_pp_end": ("m", "peak-to-peak of the centre gap over the steady-state window"),
    "overshoot": ("1", "largest excursion of the gap beyond the settled gap, in the direction of its "
                       "move after the event, over the move (NaN for a move below 1 um)"),
    "gap_dev_peak": ("m", "largest |gap - settled gap| after the event"),
    "settling_time": ("s", "from the event until the gap stays within max(2 % of the move, 5 um) of "
                           "the settled gap (NaN: not settled by the end)"),
    "i_steady": ("A", "largest |mean coil current| over the steady-state window, of the four coils"),
    "i_peak": ("A", "largest |coil current| of the run"),
    "i_rms": ("A", "RMS of the four coil currents over the run"),
    "e_peak": ("V", "largest |coil voltage| of the run"),
    "energy": ("J", "copper energy, the integral of plant.P_coil over the run"),
    "fd_error": ("N", "mean of controller.Fd_hat minus the applied force (F_z + m_load g) over the "
                      "steady-state window"),
    "coil_adoptions": ("1", "coils the controller adopted (maglev.coil: its log's 'coil: the "
                            "measurements give' warnings; NaN without the log)"),
}

#: The text of the controller's log message on an adoption of a coil (``maglev.coil``).
ADOPTION_MESSAGE = "coil: the measurements give"


#: Metric name -> its resolution, in its unit: the smallest difference the figures draw as one.
#: A magnitude below it is drawn as "at zero", and a map whose values span less than it is drawn
#: in one colour, so that numerical noise (a steady current of 1e-15 A, a peak-to-peak gap of
#: 1e-17 m) is not shown as a result. They lie far below what the targets of the studies tell
#: apart (``cosim.sweep.report``: 10 mA of steady current, 10 um peak to peak) and far above the
#: integration's noise.
RESOLUTION = {
    "settled_gap": 1e-7, "gap_pp_end": 1e-7, "overshoot": 1e-4, "gap_dev_peak": 1e-7,
    "settling_time": 1e-3, "i_steady": 1e-4, "i_peak": 1e-4, "i_rms": 1e-4, "e_peak": 1e-3,
    "energy": 1e-6, "fd_error": 1e-3,
    "coil_adoptions": 1.0,      # a count: fewer than one is none
}
#: Metrics that are a level, not a magnitude: never "at zero" (a gap of 5 mm).
LEVELS = ("settled_gap",)
#: Metrics that count events (their resolution: one).
COUNTS = ("coil_adoptions",)


def event_time(scenario) -> float:
    """The event time t_e of the module docstring [s]."""
    p = scenario.parameters
    t_end = scenario.stop_time
    times = [scenario.start_time]
    z_ref = scenario.inputs.get("controller.z_ref")
    if isinstance(z_ref, (list, tuple)):
        pts = sorted((float(t), v) for t, v in z_ref)
        times += [t for (t, v), (_, v0) in zip(pts[1:], pts[:-1]) if v != v0]
    if p.get("disturbance.F_step", 0.0):
        times.append(float(p.get("disturbance.t_step", 0.0)))
    if p.get("disturbance.load_mass", 0.0):
        times.append(float(p.get("disturbance.t_load", 0.0)))
        if p.get("disturbance.t_unload", -1.0) >= 0.0:
            times.append(float(p["disturbance.t_unload"]))
    if p.get("disturbance.F_amp", 0.0):
        times.append(float(p.get("disturbance.t_periodic", 0.0)))
    return max(t for t in times if t < t_end)


def _col(data, name):
    return np.asarray(data[name], dtype=float)


def analyse(data, scenario, steady_window: float, logs=None) -> tuple[str, float, dict]:
    """Outcome, fall time and metrics of one run.

    Parameters
    ----------
    data : structured array
        The run's columns (``time``, ``plant.gap1..4``, ``plant.i1..4``, ``plant.contact``,
        ``plant.P_coil``, ``controller.e1..4``, ``controller.Fd_hat``, ``disturbance.F_z``,
        ``disturbance.m_load``).
    scenario : system.scenario.Scenario
        The scenario that was run (event times).
    steady_window : float
        Length of the steady-state window at the end of the run [s].
    logs : dict, optional
        Instance -> the messages its FMU logged (``Result.logs``): the controller's give
        ``coil_adoptions``.

    Returns
    -------
    outcome : str
        "levitated" or "fell".
    t_fall : float
        First time the plant was in contact [s] (NaN if levitated).
    metrics : dict
        ``METRICS`` name -> value (SI units).
    """
    t = _col(data, "time")
    gaps = np.stack([_col(data, f"plant.gap{k}") for k in range(1, 5)])
    cur = np.stack([_col(data, f"plant.i{k}") for k in range(1, 5)])
    volt = np.stack([_col(data, f"controller.e{k}") for k in range(1, 5)])
    z = gaps.mean(axis=0)
    contact = _col(data, "plant.contact")
    touched = np.nonzero(contact != 0)[0]
    outcome = "fell" if touched.size else "levitated"
    t_fall = float(t[touched[0]]) if touched.size else math.nan
    t_end = float(t[-1])
    steady = t >= t_end - steady_window - 1e-9
    z_final = float(np.mean(z[steady]))
    t_e = event_time(scenario)
    k_e = int(np.searchsorted(t, t_e - 1e-9))
    z_before = float(z[min(k_e, len(z) - 1)])
    move = z_final - z_before
    after = t > t_e + 1e-12
    dev = z[after] - z_final
    if abs(move) >= MIN_MOVE and dev.size:
        overshoot = max(0.0, float(np.max(math.copysign(1.0, move) * dev))) / abs(move)
    else:
        overshoot = math.nan
    band = max(SETTLE_REL * abs(move), SETTLE_ABS)
    outside = np.nonzero(np.abs(dev) > band)[0]
    if not dev.size:
        settling = math.nan
    elif not outside.size:
        settling = 0.0
    elif outside[-1] == dev.size - 1:
        settling = math.nan
    else:
        settling = float(t[after][outside[-1] + 1] - t_e)
    applied = _col(data, "disturbance.F_z") + _col(data, "disturbance.m_load") * G
    metrics = {
        "settled_gap": z_final,
        "gap_pp_end": float(np.ptp(z[steady])),
        "overshoot": overshoot,
        "gap_dev_peak": float(np.max(np.abs(dev))) if dev.size else math.nan,
        "settling_time": settling,
        "i_steady": float(np.max(np.abs(cur[:, steady].mean(axis=1)))),
        "i_peak": float(np.max(np.abs(cur))),
        "i_rms": float(np.sqrt(np.mean(cur ** 2))),
        "e_peak": float(np.max(np.abs(volt))),
        "energy": float(np.trapezoid(_col(data, "plant.P_coil"), t)),
        "fd_error": float(np.mean((_col(data, "controller.Fd_hat") - applied)[steady])),
        "coil_adoptions": (math.nan if logs is None or "controller" not in logs else
                           float(sum(ADOPTION_MESSAGE in m for m in logs["controller"]))),
    }
    return outcome, t_fall, metrics
