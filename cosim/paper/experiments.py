"""The paper's experiments, co-simulated on the FMUs and checked against the paper's claims.

Each experiment is a function ``figN(fmu_dir, out_dir, overrides=None) -> Outcome``
registered in ``EXPERIMENTS``. It co-simulates the scenario(s) of
``system.scenarios`` with the three FMUs (``cosim.engine.master.simulate``; the
plain Python models are never stepped here), writes one CSV per run and a PNG laid
out like the paper's figure into ``out_dir``, and returns an ``Outcome``
whose findings put each statement of the paper beside what the co-simulation
gave. ``fig13`` and ``fig14`` (Bode diagrams) live in ``cosim.paper.bode``.

Overrides map "instance.variable" to a value that replaces the scenario's
(a parameter, or a constant for a scheduled input such as controller.z_ref);
"scenario.stop_time", "scenario.step" and "scenario.order" change the run
itself (the rule: ``cosim.paper.overrides.apply_overrides``). An experiment of several runs applies them to every run. Event times
(t_step, t_load, ...) are read back from the scenario after the overrides, so
the analysis windows follow them.

Tolerances. Each claim is checked with a tolerance derived from the physics
of the experiment, never from a previous run, for a load W (the step force or
the payload's weight, N):

- current "back to zero": below 1 % of the current that would carry W at z0,
  i_tol = 0.01 W / K_B (K_B = 8.83 N/A: 22.6 mA for 20 N);
- voltage "back to zero": e_tol = R i_tol, the voltage that holds i_tol;
- a zero-power equilibrium gap: gap_tol = 0.01 W / K_A (K_A = 17.1 kN/m), the
  shift of the gap that 1 % of W makes against the permanent magnets'
  stiffness (11.7 um for 20 N);
- gap-length control "no steady error": 1 um (GAP_ACCURACY);
- a disturbance estimate: the linearisation error the force law allows
  within the controller's gain-scheduling cell (``cell_linearisation_bound``).

Predictions (equilibrium gaps, currents, modelling errors) come from the
force law of ``maglev.magnet`` with the plant's parameters of the scenario.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
from pathlib import Path

import numpy as np
import scipy.optimize

from maglev import magnet
from maglev.controller import (CELL_CURRENT, CELL_GAP, HYSTERESIS, ControllerConfig, cell_centre,
                               schedule_cell, schedule_coefficient, within_cell)
from maglev.geometry import S_A, S_B
from maglev.parameters import G, MagnetParameters
from maglev.plant import MaglevPlant

from system import scenarios

from . import bode, plots
from .experiment import Experiment, Finding, Outcome, current_hooks
from .overrides import apply_overrides, free_inputs
from cosim.engine.master import Result
from cosim.runner import simulate      # the C runner where the case allows it, else the master
from system.scenario import Scenario

#: Steady gap error taken as "none" in gap-length control [m].
GAP_ACCURACY = 1e-6
#: Fraction of the load a residual current or gap shift may stand for [-].
RESIDUAL = 0.01
#: Largest overshoot of a gap command step, requirement (1) of Section 3.1 [-].
MAX_OVERSHOOT = 0.10

_progress = False


@contextlib.contextmanager
def show_progress(on: bool = True):
    """Within this context the experiments' runs print their progress to stderr."""
    global _progress
    old, _progress = _progress, on
    try:
        yield
    finally:
        _progress = old


# -- running ----------------------------------------------------------------------

def simulate_scenario(sc: Scenario, fmu_dir, out_dir, overrides: dict | None = None) -> Result:
    """Co-simulate ``sc`` with ``overrides`` on the FMUs in ``fmu_dir``; CSV to out_dir/<name>.csv.

    Raises ``cosim.engine.validation.ScenarioError`` (before anything runs) for an
    override naming no variable of the FMUs or of the wrong type, and
    ``cosim.engine.fmu.CosimError`` when an FMU stops the run (the CSV then holds the
    rows up to that point).
    """
    sc = apply_overrides(sc, overrides, free_inputs(fmu_dir) if overrides else ())
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    hooks = current_hooks()
    if hooks.on_start is not None:
        hooks.on_start(sc)
    res = simulate(sc, fmu_dir, csv=out_dir / f"{sc.name}.csv" if hooks.csv else None, keep=True,
                   progress=_progress, step_hook=hooks.step_hook, fmus=hooks.fmus)
    if hooks.on_result is not None:
        hooks.on_result(res)
    return res


def single_run(name: str, sc: Scenario, fmu_dir, out_dir, overrides=None) -> tuple[Outcome, Result]:
    """A new ``Outcome`` of experiment ``name`` and its one run, of ``sc`` (CSV recorded)."""
    out = Outcome(name, TITLES[name])
    res = simulate_scenario(sc, fmu_dir, out_dir, overrides)
    if res.csv is not None:
        out.csvs.append(res.csv)
    return out, res


def save_figure(out: Outcome, fig, out_dir, axes=None) -> None:
    """Write ``fig`` as out_dir/<experiment>.png, after labelling the time axes of ``axes``'
    bottom row (``plots.finish``) if given; drops it where the run's hooks say no figures
    (``cosim.paper.experiment.run_hooks``)."""
    if not current_hooks().figures:     # a Figure without pyplot: nothing to close
        return
    if axes is not None:
        plots.finish(axes)
    out.figures.append(plots.save(fig, Path(out_dir) / f"{out.name}.png"))


# -- reading a run --------------------------------------------------------------------

def param(res: Result, name: str, default=0.0):
    """Value of parameter ``name`` of the run (the FMU's default if the scenario leaves it)."""
    return res.scenario.parameters.get(name, default)


def controller_config(res: Result) -> ControllerConfig:
    """The controller's settings in the run, mapped as the controller FMU maps its parameters."""
    return ControllerConfig.from_parameters(res.scenario.parameters_of("controller"))


def plant_parameters(res: Result, instance: str = "plant") -> MagnetParameters:
    """The ``MagnetParameters`` the run gave ``instance`` (plant: the truth, controller: its
    nominal model), mapped as that FMU maps its parameters (``from_parameters``)."""
    if instance == "controller":
        return controller_config(res).params
    if instance != "plant":
        raise ValueError(f"instance {instance!r} has no magnet parameters: plant or controller")
    return MaglevPlant.from_parameters(res.scenario.parameters_of("plant")).p


def window(res: Result, t0: float, t1: float) -> np.ndarray:
    """Mask of the samples with t0 <= t <= t1 [s]; raises if there are none."""
    t = res["time"]
    m = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    if not m.any():
        raise ValueError(f"{res.scenario.name}: no samples in [{t0:g}, {t1:g}] s (the run ends at "
                         f"{t[-1]:g} s); the scenario is too short for this experiment")
    return m


def mean(res: Result, col: str, t0: float, t1: float) -> float:
    """Mean of column ``col`` over [t0, t1]."""
    return float(np.mean(res[col][window(res, t0, t1)]))


def maxabs(res: Result, cols, t0: float, t1: float) -> float:
    """Largest |value| of the columns ``cols`` over [t0, t1]."""
    m = window(res, t0, t1)
    return float(max(np.max(np.abs(res[c][m])) for c in cols))


def z_centre(res: Result) -> np.ndarray:
    """Centre gap as the controller sees it, the mean of the four pole gaps [m]."""
    return sum(res[f"plant.gap{k}"] for k in range(1, 5)) / 4.0


def i_centre(res: Result) -> np.ndarray:
    """Virtual vertical current i_z, the mean of the four coil currents [A] (eq. 1)."""
    return sum(res[f"plant.i{k}"] for k in range(1, 5)) / 4.0


def e_centre(res: Result) -> np.ndarray:
    """Virtual vertical voltage e_z, the mean of the four coil voltages [V]."""
    return sum(res[f"controller.e{k}"] for k in range(1, 5)) / 4.0


def applied_force(res: Result) -> np.ndarray:
    """External vertical load on the magnet, downward positive [N]: F_z plus the payload's weight."""
    return res["disturbance.F_z"] + res["disturbance.m_load"] * G


def command_changes(res: Result, col: str = "controller.z_ref") -> list[float]:
    """Times [s] at which a scheduled input (recorded in column ``col``) changes."""
    if col not in res.data.dtype.names:
        return []
    v, t = res[col], res["time"]
    idx = np.nonzero(np.diff(v) != 0.0)[0] + 1
    return [float(t[k]) for k in idx]


def amplitude(res: Result, y: np.ndarray, f: float, t0: float, t1: float) -> float:
    """Amplitude of the f [Hz] component of ``y`` over the whole periods in [t0, t1]."""
    periods = math.floor((t1 - t0) * f + 1e-9)
    if periods < 1:
        raise ValueError(f"{res.scenario.name}: [{t0:g}, {t1:g}] s holds no whole period of {f:g} Hz")
    m = window(res, t0, t0 + periods / f)
    m &= res["time"] < t0 + periods / f - 1e-9
    t, x = res["time"][m], y[m] - np.mean(y[m])
    return float(2.0 * abs(np.mean(x * np.exp(-2j * math.pi * f * t))))


def levitation_finding(results) -> Finding:
    """The magnet stays off the track and the landing stops in every run."""
    bad = []
    for r in results:
        c = r["plant.contact"]
        if np.any(c != 0):
            k = int(np.argmax(c != 0))
            bad.append(f"{r.scenario.name}: contact {int(c[k])} at t = {r['time'][k]:.3f} s")
    n = sum(len(r["time"]) for r in results)
    return Finding("The magnet levitates throughout (contact = 0: off the track and the stops)",
                   "; ".join(bad) if bad else f"contact = 0 in all {n} samples", not bad)


# -- plotting a run --------------------------------------------------------------------

def plot_gap_and_command(ax, res: Result) -> None:
    """The centre gap and the gap command of a run, in mm."""
    t = res["time"]
    plots.trace(ax, t, z_centre(res), "gap z", 1e3)
    plots.trace(ax, t, res["controller.z_ref"], "command", 1e3, ls="--", color="k")


def plot_coil_voltages(ax, res: Result) -> None:
    """The four coil voltages of a run, in the poles' colours (equal ones as one line)."""
    plots.pole_traces(ax, res["time"], [res[f"controller.e{k}"] for k in range(1, 5)],
                      [f"e{k}" for k in range(1, 5)], lw=0.9)


# -- physics for the predictions and tolerances --------------------------------------

@dataclasses.dataclass(frozen=True)
class Tolerances:
    """Tolerances of the claims about a load ``load`` [N] (see the module docstring).

    Attributes
    ----------
    load : float
        The load W [N].
    i_tol : float
        Residual current taken as zero [A]: RESIDUAL W / K_B.
    e_tol : float
        Residual voltage taken as zero [V]: R i_tol.
    gap_tol : float
        Accuracy of a zero-power equilibrium gap [m]: RESIDUAL W / K_A.
    """

    load: float
    i_tol: float
    e_tol: float
    gap_tol: float

    @classmethod
    def of(cls, p: MagnetParameters, load: float) -> "Tolerances":
        K_A, K_B = magnet.force_slopes(p, p.z0, 0.0)
        i_tol = RESIDUAL * abs(load) / K_B
        return cls(load, i_tol, p.R * i_tol, RESIDUAL * abs(load) / K_A)


def zero_power_gaps(p: MagnetParameters, F_z: float = 0.0, m_load: float = 0.0,
                    x_load: float = 0.0, y_load: float = 0.0, pm_scale=(1.0, 1.0, 1.0, 1.0)):
    """Gaps of poles 1..4 [m] at which the permanent magnets alone (zero current) hold the magnet.

    Solves the statics of ``maglev.plant`` (force and the two moments) for
    the pose (z, theta, phi) with every coil current zero, for an external
    force F_z [N, downward] and a payload m_load [kg] at (x_load, y_load) [m].
    """
    xk = [p.d * s for s in S_A]
    yk = [p.d * s for s in S_B]
    W = (p.m + m_load) * G + F_z

    def gaps(q):
        z, th, ph = q
        return [z - x * th - y * ph for x, y in zip(xk, yk)]

    def residual(q):
        f = [magnet.pole_force(p, g, 0.0, s) for g, s in zip(gaps(q), pm_scale)]
        return [(sum(f) - W) / W,
                (sum(fk * x for fk, x in zip(f, xk)) - m_load * G * x_load) / (W * p.d),
                (sum(fk * y for fk, y in zip(f, yk)) - m_load * G * y_load) / (W * p.d)]

    q, info, ok, msg = scipy.optimize.fsolve(residual, [p.z0, 0.0, 0.0], xtol=1e-13, full_output=True)
    if ok != 1:
        raise ValueError(f"no zero-power equilibrium found: {msg}")
    return tuple(gaps(q))


def linear_force(p: MagnetParameters, gap, current, g_op, i_op):
    """The controller's linear model of the total force, eq. (4), about (g_op, i_op) [N].

    f(g_op, i_op) + K_A (g_op - gap) + K_B (current - i_op), all four poles at
    ``gap`` [m] carrying ``current`` [A].
    """
    g_op = np.asarray(g_op, dtype=float)
    i_op = np.asarray(i_op, dtype=float)
    f0 = np.vectorize(lambda g, i: 4.0 * magnet.pole_force(p, g, i))(g_op, i_op)
    KA, KB = np.vectorize(lambda g, i: magnet.force_slopes(p, g, i))(g_op, i_op)
    return f0 + KA * (g_op - np.asarray(gap)) + KB * (np.asarray(current) - i_op)


def nonlinear_force(p: MagnetParameters, gap, current):
    """Total force of four poles at ``gap`` [m] carrying ``current`` [A], eq. (3) calibrated [N]."""
    return np.vectorize(lambda g, i: 4.0 * magnet.pole_force(p, g, i))(gap, current)


def cell_linearisation_bound(p: MagnetParameters, gap: float, current: float) -> float:
    """Largest linearisation error [N] of an operating point the gain schedule may hold at (gap, current).

    The controller linearises at the centre of a cell of CELL_GAP x
    CELL_CURRENT and leaves it only when the operating point is HYSTERESIS cell
    widths away (``maglev.controller``), so its model of the force is off by
    up to the largest |f - f_lin| over operating points that far: the
    tolerance of a steady disturbance estimate.
    """
    f = 4.0 * magnet.pole_force(p, gap, current)
    worst = 0.0
    for dg in (-1.0, 0.0, 1.0):
        for di in (-1.0, 0.0, 1.0):
            g_op = gap + dg * HYSTERESIS * CELL_GAP
            i_op = current + di * HYSTERESIS * CELL_CURRENT
            worst = max(worst, abs(f - float(linear_force(p, gap, current, g_op, i_op))))
    return worst


def scheduled_operating_points(res: Result):
    """The operating points (g_op [m], i_op [A]) the controller's gain schedule used, row by row.

    Follows the rule of ``maglev.controller`` on the recorded measurements,
    with the run's controller settings (Ts, i_min, i_max: ``controller_config``):
    the centre gap and current, low-passed with SCHEDULE_TAU, select a cell of
    CELL_GAP x CELL_CURRENT, left when the low-passed point is more than
    HYSTERESIS cell widths from the centre. Entry k is the point of the
    samples taken at row k (whose estimates appear at row k + 1).
    """
    cfg = controller_config(res)
    Ts, i_min, i_max = cfg.Ts, cfg.i_min, cfg.i_max
    gz, iz = z_centre(res), i_centre(res)
    h = res.scenario.step or Ts
    n = max(1, round(h / Ts))
    a = schedule_coefficient(Ts)
    cell = schedule_cell(gz[0], iz[0], i_min, i_max)
    sg, si = float(gz[0]), float(iz[0])
    g_op, i_op = np.empty(len(gz)), np.empty(len(gz))
    for k in range(len(gz)):
        g_op[k], i_op[k] = cell_centre(cell)
        for _ in range(n):
            sg += a * (gz[k] - sg)
            si += a * (iz[k] - si)
            if not within_cell(cell, sg, si):
                cell = schedule_cell(sg, si, i_min, i_max)
    return g_op, i_op


# -- formatting ----------------------------------------------------------------------

def _num(x, scale: float, digits: int, unit: str) -> str:
    """``x * scale`` with ``digits`` decimals and its unit; a value that rounds to zero has no sign."""
    return f"{round(x * scale, digits) + 0.0:.{digits}f} {unit}"


def _mm(x):
    return _num(x, 1e3, 3, "mm")


def _um(x):
    return _num(x, 1e6, 2, "um")


def _ma(x):
    return _num(x, 1e3, 2, "mA")


def _mv(x):
    return _num(x, 1e3, 2, "mV")


# -- the experiments ------------------------------------------------------------------

def fig6(fmu_dir, out_dir, overrides=None) -> Outcome:
    """Fig. 6: gap-length control without (a) and with (b) the integral term, a 1 kg payload.

    Both runs step the command 5.49 mm -> 6 mm, then put a 1 kg payload on.
    Without the integral (controller.integral = 0, the preliminary gain of
    eq. 17) the gap takes a steady error under the load; with it (eq. 18) the
    error is zero.
    """
    out = Outcome("fig6", TITLES["fig6"])
    runs = [simulate_scenario(scenarios.fig6(integral), fmu_dir, out_dir, overrides)
            for integral in (False, True)]
    out.csvs += [r.csv for r in runs if r.csv is not None]
    res = {}
    for tag, r in zip("ab", runs):
        t_load, stop = param(r, "disturbance.t_load"), r.scenario.stop_time
        cmd = r["controller.z_ref"]
        z = z_centre(r)
        before = window(r, t_load - 0.3, t_load - 1e-6)
        after = window(r, stop - 0.3, stop)
        res[tag] = dict(err_unloaded=float(np.mean(z[before] - cmd[before])),
                        err_loaded=float(np.mean(z[after] - cmd[after])),
                        step=float(cmd[before][-1] - cmd[0]))
    a, b = res["a"], res["b"]
    out.metrics.update({f"{k}_{tag}": v for tag in "ab" for k, v in res[tag].items()})
    out.findings += [
        Finding("Without the integral term (Fig. 6 a) the gap follows the command when no load acts "
                "(tolerance: 10 % of the command step, as the overshoot requirement)",
                f"steady error {_um(a['err_unloaded'])} after a {_mm(a['step'])} step",
                abs(a["err_unloaded"]) < MAX_OVERSHOOT * abs(a["step"])),
        Finding("... but cannot keep the gap when a 1 kg load is given: a steady gap error "
                f"(more than 10 x the {_um(GAP_ACCURACY)} taken as none)",
                f"steady error under the load {_um(a['err_loaded'])}",
                abs(a["err_loaded"]) > 10 * GAP_ACCURACY),
        Finding(f"With the integral term (Fig. 6 b) the steady gap error is zero, with and without the "
                f"load (below {_um(GAP_ACCURACY)})",
                f"{_um(b['err_unloaded'])} unloaded, {_um(b['err_loaded'])} under 1 kg",
                max(abs(b["err_unloaded"]), abs(b["err_loaded"])) < GAP_ACCURACY),
        levitation_finding(runs),
    ]
    fig, axes = plots.new_figure(2, 2, "Fig. 6  Gap-length control: (a) without, (b) with the integral term",
                                 width=9.0)
    for col, (tag, r) in enumerate(zip("ab", runs)):
        plot_gap_and_command(axes[0, col], r)
        plots.trace(axes[1, col], r["time"], i_centre(r), "current i_z")
        plots.column(axes[:, col], ("gap [mm]", "current [A]"), [param(r, "disturbance.t_load")],
                     ["1 kg on"], f"({tag})")
    save_figure(out, fig, out_dir, axes)
    return out


def fig7(fmu_dir, out_dir, overrides=None) -> Outcome:
    """Fig. 7: zero-power control, a 20 N step force: the gap moves, the current returns to zero."""
    out, r = single_run("fig7", scenarios.fig7(), fmu_dir, out_dir, overrides)
    p = plant_parameters(r)
    F, t_step, stop = param(r, "disturbance.F_step"), param(r, "disturbance.t_step"), r.scenario.stop_time
    tol = Tolerances.of(p, F)
    K_A, _ = magnet.force_slopes(p, p.z0, 0.0)
    z = z_centre(r)
    z_before = float(np.mean(z[window(r, t_step - 0.3, t_step - 1e-6)]))
    z_after = float(np.mean(z[window(r, stop - 0.5, stop)]))
    z_pred = float(np.mean(zero_power_gaps(p, F_z=F)))
    z_lin = p.z0 - F / K_A
    i_res = maxabs(r, [f"plant.i{k}" for k in range(1, 5)], stop - 0.5, stop)
    e_res = maxabs(r, [f"controller.e{k}" for k in range(1, 5)], stop - 0.5, stop)
    out.metrics.update(z_before=z_before, z_after=z_after, z_predicted=z_pred, z_linear=z_lin,
                       i_residual=i_res, e_residual=e_res, **dataclasses.asdict(tol))
    out.findings += [
        Finding("Before the force the magnet levitates at about 5.5 mm (z0 = 5.49 mm, Table 1), "
                f"the permanent magnets alone holding it (tolerance {_um(tol.gap_tol)})",
                f"{_mm(z_before)}", abs(z_before - p.z0) < tol.gap_tol),
        Finding(f"F_d = {F:g} N from t = {t_step:g} s: the gap changes to compensate the load (the paper, "
                "for 20 N: from 5.5 mm to 4.2 mm); checked against the gap where the calibrated force law's "
                f"permanent magnets alone hold m g + F_d (tolerance {_um(tol.gap_tol)})",
                f"new gap {_mm(z_after)}; force law: {_mm(z_pred)}. The paper's 4.2 mm is not reproduced, "
                f"as expected: the linear model z0 - F_d / K_A gives {_mm(z_lin)}, and the PM force, "
                "stiffening as the gap shrinks, holds the load higher up",
                abs(z_after - z_pred) < tol.gap_tol),
        Finding(f"The steady current of the coils converges to zero (below 1 % of the current that "
                f"would carry F_d: {_ma(tol.i_tol)}; voltages below R i_tol = {_mv(tol.e_tol)})",
                f"largest |i_k| {_ma(i_res)}, largest |e_k| {_mv(e_res)} over the last 0.5 s",
                i_res < tol.i_tol and e_res < tol.e_tol),
        levitation_finding([r]),
    ]
    fig, axes = plots.new_figure(3, 1, "Fig. 7  Zero-power control, step force F_d = "
                                 f"{F:g} N at t = {t_step:g} s")
    t = r["time"]
    plots.trace(axes[0, 0], t, applied_force(r), "F_d applied")
    plots.trace(axes[0, 0], t, r["controller.Fd_hat"], "F_d estimated", ls="--")
    plots.trace(axes[1, 0], t, z, "gap z", 1e3)
    axes[1, 0].axhline(z_pred * 1e3, color="0.4", ls=":", lw=1, label="force law")
    axes[1, 0].axhline(z_lin * 1e3, color="0.7", ls=":", lw=1, label="linear model")
    plots.trace(axes[2, 0], t, i_centre(r), "current i_z")
    plots.column(axes[:, 0], ("force [N]", "gap [mm]", "current [A]"), [t_step])
    save_figure(out, fig, out_dir, axes)
    return out


def fig9(fmu_dir, out_dir, overrides=None) -> Outcome:
    """Fig. 9: the velocity estimate of a Luenberger observer takes an offset under a 20 N load;
    the disturbance observer's does not, and it estimates the force.

    Runs (a) controller.observer = 0 and (b) observer = 1; gap commands at
    0.5 s and 2.5 s, the load from 1.5 s to 3.5 s. The estimate
    controller.dz_hat is compared with the plant's true rate plant.dz; an
    offset counts when it exceeds 10 % of the peak rate of the command step,
    none when it is below 1 % of it.
    """
    out = Outcome("fig9", TITLES["fig9"])
    runs = [simulate_scenario(scenarios.fig9(dob), fmu_dir, out_dir, overrides) for dob in (False, True)]
    out.csvs += [r.csv for r in runs if r.csv is not None]
    vals = {}
    for tag, r in zip("ab", runs):
        t_load, t_unload = param(r, "disturbance.t_load"), param(r, "disturbance.t_unload", -1.0)
        end = t_unload if t_unload > t_load else r.scenario.stop_time
        t_cmd = (command_changes(r) or [0.0])[0]
        v_peak = maxabs(r, ["plant.dz"], t_cmd, t_load - 1e-6)
        m = window(r, end - 0.4, end - 1e-6)
        off = float(np.mean(r["controller.dz_hat"][m] - r["plant.dz"][m]))
        W = float(np.mean(applied_force(r)[m]))
        vals[tag] = dict(v_peak=v_peak, offset=off, dz_true=float(np.mean(r["plant.dz"][m])),
                         Fd_hat=float(np.mean(r["controller.Fd_hat"][m])), load=W,
                         gap=float(np.mean(z_centre(r)[m])), current=float(np.mean(i_centre(r)[m])))
    a, b = vals["a"], vals["b"]
    pc = plant_parameters(runs[1], "controller")
    bound = cell_linearisation_bound(pc, b["gap"], b["current"])
    out.metrics.update({f"{k}_{tag}": v for tag in "ab" for k, v in vals[tag].items()})
    out.metrics["Fd_bound"] = bound
    out.findings += [
        Finding("Luenberger observer (Fig. 9 c): an offset appears in the estimated gap velocity while "
                "the disturbance force acts (more than 10 % of the command step's peak rate, "
                f"{a['v_peak'] * 1e3:.2f} mm/s)",
                f"estimate - true rate = {a['offset'] * 1e3:.3f} mm/s while the true rate is "
                f"{a['dz_true'] * 1e3:.4f} mm/s", abs(a["offset"]) > 0.1 * a["v_peak"]),
        Finding("Disturbance observer (Fig. 9 d): the state estimate is correct under the force "
                f"(offset below 1 % of the peak rate, {b['v_peak'] * 1e3:.2f} mm/s)",
                f"estimate - true rate = {b['offset'] * 1e3:.4f} mm/s", abs(b["offset"]) < 0.01 * b["v_peak"]),
        Finding("The disturbance observer estimates the disturbance force at the same time (tolerance: "
                f"the force law's linearisation error within a scheduling cell, {bound:.3f} N)",
                f"F_d estimate {b['Fd_hat']:.3f} N for a load of {b['load']:.3f} N",
                abs(b["Fd_hat"] - b["load"]) < bound),
        levitation_finding(runs),
    ]
    fig, axes = plots.new_figure(4, 1, "Fig. 9  Effect of the disturbance observer", row_height=1.7)
    ra, rb = runs
    t = ra["time"]
    plots.trace(axes[0, 0], t, applied_force(ra), "F_d applied", color="k")
    plots.trace(axes[0, 0], rb["time"], rb["controller.Fd_hat"], "F_d estimated (disturbance observer)", ls="--")
    plots.label(axes[0, 0], "force [N]", "(a)")
    plots.trace(axes[1, 0], t, z_centre(ra), "gap (Luenberger)", 1e3)
    plots.trace(axes[1, 0], rb["time"], z_centre(rb), "gap (disturbance obs.)", 1e3, ls="--")
    plots.trace(axes[1, 0], t, ra["controller.z_ref"], "command", 1e3, color="k", lw=0.8)
    plots.label(axes[1, 0], "gap [mm]", "(b)")
    for ax, r, name, panel in ((axes[2, 0], ra, "Luenberger observer", "(c)"),
                               (axes[3, 0], rb, "disturbance observer", "(d)")):
        plots.trace(ax, r["time"], r["plant.dz"], "true gap rate", 1e3, color="k")
        plots.trace(ax, r["time"], r["controller.dz_hat"], f"estimate, {name}", 1e3, ls="--")
        plots.label(ax, "gap rate [mm/s]", panel)
    for ax in axes[:, 0]:
        plots.events(ax, [param(ra, "disturbance.t_load"), param(ra, "disturbance.t_unload", None)])
    save_figure(out, fig, out_dir, axes)
    return out


def fig11(fmu_dir, out_dir, overrides=None) -> Outcome:
    """Fig. 11: semi-zero-power control (fc = 0.5 Hz), a step force: the current decays to zero slowly.

    "Slowly" is measured as the decay time constant of i_z between 50 % and 5 %
    of its peak; the low-pass filter sets it, 1 / (2 pi fc), and the claim
    holds when the measured one is within a factor of 2 of that.
    """
    out, r = single_run("fig11", scenarios.fig11(), fmu_dir, out_dir, overrides)
    p = plant_parameters(r)
    F, t_step, stop = param(r, "disturbance.F_step"), param(r, "disturbance.t_step"), r.scenario.stop_time
    fc = param(r, "controller.fc", 0.5)
    tau_lpf = 1.0 / (2.0 * math.pi * fc)
    tol = Tolerances.of(p, F)
    t, iz = r["time"], np.abs(i_centre(r))
    after = t >= t_step
    k_pk = int(np.argmax(np.where(after, iz, -1.0)))
    i_pk = float(iz[k_pk])
    t50 = _first_below(t, iz, 0.5 * i_pk, k_pk)
    t05 = _first_below(t, iz, 0.05 * i_pk, k_pk)
    tau = (t05 - t50) / math.log(10.0) if t50 is not None and t05 is not None else math.nan
    i_res = maxabs(r, [f"plant.i{k}" for k in range(1, 5)], stop - 0.5, stop)
    e_res = maxabs(r, [f"controller.e{k}" for k in range(1, 5)], stop - 0.5, stop)
    z_end = mean(r, "plant.z", stop - 0.5, stop)
    z_pred = float(np.mean(zero_power_gaps(p, F_z=F)))
    out.metrics.update(i_peak=i_pk, t_peak=float(t[k_pk]), t50=t50, t05=t05, tau_decay=tau, tau_lpf=tau_lpf,
                       i_residual=i_res, e_residual=e_res, z_end=z_end, z_predicted=z_pred)
    out.findings += [
        Finding(f"With fc = {fc:g} Hz the current of the electromagnet converges to zero slowly, at the "
                f"pace of the LPF (decay time constant within a factor 2 of 1/(2 pi fc) = {tau_lpf:.3f} s)",
                f"peak i_z {i_pk:.3f} A at t = {t[k_pk]:.3f} s, then 50 % -> 5 % with a time constant of "
                f"{tau:.3f} s", 0.5 * tau_lpf <= tau <= 2.0 * tau_lpf),
        Finding(f"The steady current converges to zero (below {_ma(tol.i_tol)}, voltages below "
                f"{_mv(tol.e_tol)})", f"largest |i_k| {_ma(i_res)}, |e_k| {_mv(e_res)} over the last 0.5 s",
                i_res < tol.i_tol and e_res < tol.e_tol),
        Finding("The gap goes to where the permanent magnets alone carry the load (zero-power equilibrium, "
                f"tolerance {_um(tol.gap_tol)})", f"{_mm(z_end)}; force law {_mm(z_pred)}",
                abs(z_end - z_pred) < tol.gap_tol),
        levitation_finding([r]),
    ]
    fig, axes = plots.new_figure(3, 1, f"Fig. 11  Semi-zero-power control (fc = {fc:g} Hz), step force "
                                 f"{F:g} N at t = {t_step:g} s")
    plots.trace(axes[0, 0], t, applied_force(r), "F_d applied", color="k")
    plots.trace(axes[0, 0], t, r["controller.Fd_hat"], "F_d estimated", ls="--")
    plots.trace(axes[1, 0], t, z_centre(r), "gap z", 1e3)
    plots.trace(axes[1, 0], t, r["controller.z_star"], "command z*", 1e3, ls="--")
    plots.trace(axes[2, 0], t, i_centre(r), "current i_z")
    plots.column(axes[:, 0], ("force [N]", "gap [mm]", "current [A]"), [t_step])
    save_figure(out, fig, out_dir, axes)
    return out


def _first_below(t, y, level, start):
    """First time at or after index ``start`` at which y falls below ``level`` (None if never)."""
    idx = np.nonzero(y[start:] < level)[0]
    return float(t[start + idx[0]]) if len(idx) else None


def fig12(fmu_dir, out_dir, overrides=None) -> Outcome:
    """Fig. 12: a 2 Hz periodic force: semi-zero-power control lets the magnet vibrate less than
    zero-power control, at the price of more current.

    Both modes are run; the amplitudes of the f_dist component of the gap and
    of i_z are taken over the whole periods after 5 / (2 pi fc) of settling.
    "Less" and "more" mean by at least 10 %, so that no tie counts.
    """
    out = Outcome("fig12", TITLES["fig12"])
    modes = ((scenarios.SEMI_ZERO_POWER, "semi-zero-power"), (scenarios.ZERO_POWER, "zero-power"))
    runs = [simulate_scenario(scenarios.fig12(mode), fmu_dir, out_dir, overrides) for mode, _ in modes]
    out.csvs += [r.csv for r in runs if r.csv is not None]
    vals = []
    for r in runs:
        f, t_p, fc = param(r, "disturbance.f_dist"), param(r, "disturbance.t_periodic"), param(r, "controller.fc", 0.5)
        t0 = t_p + 5.0 / (2.0 * math.pi * fc)
        vals.append(dict(z_amp=amplitude(r, z_centre(r), f, t0, r.scenario.stop_time),
                         i_amp=amplitude(r, i_centre(r), f, t0, r.scenario.stop_time),
                         P_mean=mean(r, "plant.P_coil", t0, r.scenario.stop_time), t0=t0, f=f))
    s, zp = vals
    out.metrics.update({f"{k}_{tag}": v for tag, d in zip(("semi", "zero"), vals) for k, v in d.items()})
    F_amp = param(runs[0], "disturbance.F_amp")
    out.findings += [
        Finding(f"The vibration caused by the periodic force ({F_amp:g} N, {s['f']:g} Hz, above fc) is "
                "suppressed: semi-zero-power control moves the magnet less than zero-power control "
                "(gap amplitude at least 10 % smaller)",
                f"gap amplitude {_um(s['z_amp'])} (semi-zero-power) vs {_um(zp['z_amp'])} (zero-power), "
                f"ratio {s['z_amp'] / zp['z_amp']:.2f}", s["z_amp"] < 0.9 * zp["z_amp"]),
        Finding("The control current, however, increased (current amplitude at least 10 % larger)",
                f"i_z amplitude {s['i_amp']:.3f} A vs {zp['i_amp']:.3f} A (ratio {s['i_amp'] / zp['i_amp']:.2f}); "
                f"mean copper loss {s['P_mean']:.2f} W vs {zp['P_mean']:.2f} W",
                s["i_amp"] > 1.1 * zp["i_amp"]),
        levitation_finding(runs),
    ]
    fig, axes = plots.new_figure(3, 1, f"Fig. 12  Periodic disturbance {F_amp:g} N at {s['f']:g} Hz: "
                                 "semi-zero-power vs zero-power control")
    t_p = param(runs[0], "disturbance.t_periodic")
    plots.trace(axes[0, 0], runs[0]["time"], applied_force(runs[0]), "F_d applied", color="k")
    for r, (_, name), c in zip(runs, modes, plots.RUN_COLOURS):
        plots.trace(axes[1, 0], r["time"], z_centre(r), name, 1e3, color=c)
        plots.trace(axes[2, 0], r["time"], i_centre(r), name, color=c)
    plots.column(axes[:, 0], ("force [N]", "gap [mm]", "current i_z [A]"), [t_p, s["t0"]],
                 ["", "analysed from here"])
    save_figure(out, fig, out_dir, axes)
    return out


def fig15(fmu_dir, out_dir, overrides=None) -> Outcome:
    """Fig. 15: the disturbance observer's estimate against the real force, and its nonlinear error.

    Semi-zero-power control, a 20 N step force. In steady state the observer
    (eq. 22, linear about its operating point) estimates F_d as the linear
    force model minus m g, while the real force is the nonlinear one, so the
    estimate minus the applied force equals the linear model minus the force
    law at the operating point (Section 4.2, Fig. 16). The controller here
    re-linearises on a schedule (``scheduled_operating_points``), so that
    error is that of its cell; the paper's observer, linearised at (z0, 0),
    would carry the error of the nominal point, also computed.
    """
    out, r = single_run("fig15", scenarios.fig15(), fmu_dir, out_dir, overrides)
    pc = plant_parameters(r, "controller")
    F, t_step, stop = param(r, "disturbance.F_step"), param(r, "disturbance.t_step"), r.scenario.stop_time
    t = r["time"]
    gz, iz = z_centre(r), i_centre(r)
    g_op, i_op = scheduled_operating_points(r)
    f_true = nonlinear_force(pc, gz, iz)
    err_sched = _shift(linear_force(pc, gz, iz, g_op, i_op) - f_true)   # estimate - real, predicted
    err_nom = _shift(linear_force(pc, gz, iz, pc.z0, 0.0) - f_true)
    Fa = applied_force(r)
    est_err = r["controller.Fd_hat"] - Fa
    m = window(r, stop - 0.5, stop)
    e_meas, e_pred, e_nom = (float(np.mean(x[m])) for x in (est_err, err_sched, err_nom))
    K_A, _ = magnet.force_slopes(pc, pc.z0, 0.0)
    tol = K_A * GAP_ACCURACY
    k_end = int(np.nonzero(m)[0][-1]) - 1
    op = (float(g_op[k_end]), float(i_op[k_end]))
    out.metrics.update(error_measured=e_meas, error_predicted=e_pred, error_nominal=e_nom, tolerance=tol,
                       gap=float(np.mean(gz[m])), current=float(np.mean(iz[m])), g_op=op[0], i_op=op[1],
                       Fd_hat=float(np.mean(r["controller.Fd_hat"][m])), F_applied=float(np.mean(Fa[m])))
    out.findings += [
        Finding("Subtracting the modelling error (the linear model's force minus the nonlinear force, at "
                "the new operating point) from the real force gives the estimated force (Fig. 15 a); "
                f"tolerance K_A x {_um(GAP_ACCURACY)} = {tol:.4f} N",
                f"estimate - applied = {e_meas:+.4f} N; modelling error at the scheduled operating point "
                f"({_mm(op[0])}, {op[1]:.2f} A) = {e_pred:+.4f} N", abs(e_meas - e_pred) < tol),
        Finding("There is a considerable error between the estimated and real force for an observer "
                "designed at the nominal point (z0, 0), as the paper's (more than 5 % of F_d)",
                f"the force law gives {e_nom:+.3f} N ({100 * e_nom / F:+.1f} % of F_d) at the co-simulated "
                f"operating point {_mm(float(np.mean(gz[m])))}, {float(np.mean(iz[m])):.4f} A",
                abs(e_nom) > 0.05 * abs(F)),
        Finding("Not in the paper: this controller's observer re-linearises on its gain schedule, which "
                "shrinks that error to a tenth or less",
                f"measured {e_meas:+.4f} N against {e_nom:+.3f} N", abs(e_meas) < 0.1 * abs(e_nom)),
        levitation_finding([r]),
    ]
    fig, ax = plots.mosaic_figure([["force", "curve"], ["error", "curve"]], (9.0, 6.0),
                                  f"Fig. 15  Estimation error of the disturbance observer "
                                  f"(semi-zero-power, F_d = {F:g} N)", width_ratios=[1.6, 1])
    plots.trace(ax["force"], t, Fa, "real force", color="k")
    plots.trace(ax["force"], t, r["controller.Fd_hat"], "estimated force", ls="--")
    plots.trace(ax["force"], t, Fa + err_sched, "real - modelling error (scheduled model)", ls=":")
    plots.trace(ax["force"], t, Fa + err_nom, "real - modelling error (nominal-point model)", ls="-.")
    plots.label(ax["force"], "force [N]", "(a)")
    plots.trace(ax["error"], t, est_err, "estimate - real (co-simulated)")
    plots.trace(ax["error"], t, err_sched, "modelling error, scheduled model", ls=":")
    plots.trace(ax["error"], t, err_nom, "modelling error, nominal-point model", ls="-.")
    ax["error"].set_ylim(min(-0.5, 1.5 * e_nom), max(0.5, -1.5 * e_nom))
    plots.label(ax["error"], "error [N]", "(b)")
    ax["error"].set_xlabel("time [s]", fontsize=8)
    for a_ in (ax["force"], ax["error"]):
        plots.events(a_, [t_step])
    # Fig. 16: the nonlinear force against the planes of the linear models, at zero current
    zz = np.linspace(min(float(gz.min()), pc.z0) - 0.5e-3, max(float(gz.max()), pc.z0) + 0.5e-3, 200)
    c = ax["curve"]
    c.plot(zz * 1e3, nonlinear_force(pc, zz, 0.0), "k", label="force law f(z, 0)")
    c.plot(zz * 1e3, linear_force(pc, zz, 0.0, pc.z0, 0.0), "-.", label="linear at (z0, 0)")
    c.plot(zz * 1e3, linear_force(pc, zz, 0.0, op[0], op[1]), ":", label="linear at the scheduled point")
    c.plot([pc.z0 * 1e3], [pc.m * G], "ko", ms=4)
    c.plot([float(np.mean(gz[m])) * 1e3], [float(np.mean(f_true[m]))], "rs", ms=4, label="new operating point")
    c.set_xlabel("gap [mm]", fontsize=8)
    plots.label(c, "attractive force [N]", "(c) cf. Fig. 16", legend=False)
    c.legend(fontsize=7, loc="lower left")
    save_figure(out, fig, out_dir)
    return out


def _shift(x):
    """The value computed from row k's samples, placed at row k + 1 where its estimate appears."""
    x = np.asarray(x, dtype=float)
    return np.concatenate([x[:1], x[:-1]])


def fig19(fmu_dir, out_dir, overrides=None) -> Outcome:
    """Fig. 19: gap-length control, (a) a command step 5 mm -> 7 mm, (b) a 1 kg payload."""
    out = Outcome("fig19", TITLES["fig19"])
    ra = simulate_scenario(scenarios.fig19a(), fmu_dir, out_dir, overrides)
    rb = simulate_scenario(scenarios.fig19b(), fmu_dir, out_dir, overrides)
    out.csvs += [r.csv for r in (ra, rb) if r.csv is not None]
    # (a) step
    t_cmd = (command_changes(ra) or [0.0])[0]
    cmd = ra["controller.z_ref"]
    z = z_centre(ra)
    z_from, z_to = float(cmd[0]), float(cmd[-1])
    after = window(ra, t_cmd, ra.scenario.stop_time)
    sgn = 1.0 if z_to >= z_from else -1.0
    overshoot = max(0.0, float(np.max(sgn * (z[after] - z_to)))) / abs(z_to - z_from)
    err_a = mean(ra, "plant.z", ra.scenario.stop_time - 0.3, ra.scenario.stop_time) - z_to
    # (b) payload
    pb = plant_parameters(rb)
    t_load, stop = param(rb, "disturbance.t_load"), rb.scenario.stop_time
    m_load = param(rb, "disturbance.load_mass")
    tol = Tolerances.of(pb, m_load * G)
    zb = z_centre(rb)
    mb = window(rb, stop - 0.3, stop)
    err_b = float(np.mean(zb[mb] - rb["controller.z_ref"][mb]))
    i_b = float(np.mean(i_centre(rb)[mb]))
    i_pred = magnet.equilibrium_current(pb, float(np.mean(zb[mb])), (pb.m + m_load) * G)
    out.metrics.update(overshoot=overshoot, err_step=err_a, err_load=err_b, i_load=i_b, i_predicted=i_pred,
                       e_load=float(np.mean(e_centre(rb)[mb])))
    out.findings += [
        Finding(f"Step response {_mm(z_from)} -> {_mm(z_to)} (Fig. 19 a): overshoot under 10 % "
                "(requirement 1)", f"overshoot {100 * overshoot:.1f} %", overshoot < MAX_OVERSHOOT),
        Finding(f"... settling at the command (steady error below {_um(GAP_ACCURACY)})",
                f"steady error {_um(err_a)}", abs(err_a) < GAP_ACCURACY),
        Finding(f"A {m_load:g} kg mass loaded (Fig. 19 b): the gap is kept at the command, no steady error "
                f"(requirement 3, below {_um(GAP_ACCURACY)})", f"steady error {_um(err_b)}",
                abs(err_b) < GAP_ACCURACY),
        Finding("... the coil voltage, not the gap, takes the load: the steady current is the one the force "
                f"law needs to hold m g + the payload there (tolerance {_ma(tol.i_tol)})",
                f"i_z {i_b:.4f} A (force law {i_pred:.4f} A), e_z {out.metrics['e_load']:.3f} V",
                abs(i_b - i_pred) < tol.i_tol),
        levitation_finding([ra, rb]),
    ]
    fig, axes = plots.new_figure(2, 2, "Fig. 19  Gap-length control: (a) step 5 mm -> 7 mm, "
                                 f"(b) {m_load:g} kg payload", width=9.0)
    for col, (r, tag, ev) in enumerate(((ra, "(a)", [t_cmd]), (rb, "(b)", [t_load]))):
        plot_gap_and_command(axes[0, col], r)
        plot_coil_voltages(axes[1, col], r)
        plots.column(axes[:, col], ("gap [mm]", "voltage [V]"), ev, panel=tag)
    save_figure(out, fig, out_dir, axes)
    return out


def fig20(fmu_dir, out_dir, overrides=None) -> Outcome:
    """Fig. 20: semi-zero-power control, a 1 kg payload: the gap shrinks, the voltages return to zero."""
    out, r = single_run("fig20", scenarios.fig20(), fmu_dir, out_dir, overrides)
    p = plant_parameters(r)
    t_load, stop, m_load = param(r, "disturbance.t_load"), r.scenario.stop_time, param(r, "disturbance.load_mass")
    tol = Tolerances.of(p, m_load * G)
    z = z_centre(r)
    z_before = float(np.mean(z[window(r, t_load - 0.3, t_load - 1e-6)]))
    z_end = float(np.mean(z[window(r, stop - 0.5, stop)]))
    z_pred = float(np.mean(zero_power_gaps(p, m_load=m_load)))
    e_res = maxabs(r, [f"controller.e{k}" for k in range(1, 5)], stop - 0.5, stop)
    i_res = maxabs(r, [f"plant.i{k}" for k in range(1, 5)], stop - 0.5, stop)
    out.metrics.update(z_before=z_before, z_end=z_end, z_predicted=z_pred, e_residual=e_res, i_residual=i_res)
    out.findings += [
        Finding(f"A {m_load:g} kg mass loaded: the suspended body decreases the gap length to compensate the "
                f"load, to where the permanent magnets alone carry it (tolerance {_um(tol.gap_tol)})",
                f"{_mm(z_before)} -> {_mm(z_end)}; force law {_mm(z_pred)}",
                z_end < z_before and abs(z_end - z_pred) < tol.gap_tol),
        Finding(f"The input voltages converge to zero (below R i_tol = {_mv(tol.e_tol)}; currents below "
                f"{_ma(tol.i_tol)})", f"largest |e_k| {_mv(e_res)}, |i_k| {_ma(i_res)} over the last 0.5 s",
                e_res < tol.e_tol and i_res < tol.i_tol),
        levitation_finding([r]),
    ]
    fig, axes = plots.new_figure(2, 1, f"Fig. 20  Semi-zero-power control, {m_load:g} kg payload at "
                                 f"t = {t_load:g} s")
    plots.trace(axes[0, 0], r["time"], z, "gap z", 1e3)
    plot_coil_voltages(axes[1, 0], r)
    plots.column(axes[:, 0], ("gap [mm]", "voltage [V]"), [t_load])
    save_figure(out, fig, out_dir, axes)
    return out


def fig21(fmu_dir, out_dir, overrides=None) -> Outcome:
    """Fig. 21: semi-zero-power control, 0.4 kg at the midpoint of poles 1 and 4.

    Poles 1 and 4 close their gaps, poles 2 and 3 stay (the statics of the
    rigid magnet with zero currents: the moment of the load is taken by poles
    1 and 4 alone), the currents return to zero, and every gap returns when
    the load is taken off. Predictions: ``zero_power_gaps``.
    """
    out, r = single_run("fig21", scenarios.fig21(), fmu_dir, out_dir, overrides)
    p = plant_parameters(r)
    pm = tuple(float(param(r, f"plant.pm_scale{k}", 1.0)) for k in range(1, 5))
    t_load, t_unload, stop = (param(r, "disturbance.t_load"), param(r, "disturbance.t_unload", -1.0),
                              r.scenario.stop_time)
    m_load, x_l, y_l = (param(r, "disturbance.load_mass"), param(r, "disturbance.load_x"),
                        param(r, "disturbance.load_y"))
    tol = Tolerances.of(p, m_load * G)
    loaded_end = t_unload if t_unload > t_load else stop
    g = [r[f"plant.gap{k}"] for k in range(1, 5)]
    before = [float(np.mean(x[window(r, t_load - 0.3, t_load - 1e-6)])) for x in g]
    loaded = [float(np.mean(x[window(r, loaded_end - 0.5, loaded_end - 1e-6)])) for x in g]
    pred = zero_power_gaps(p, m_load=m_load, x_load=x_l, y_load=y_l, pm_scale=pm)
    i_res = maxabs(r, [f"plant.i{k}" for k in range(1, 5)], loaded_end - 0.5, loaded_end - 1e-6)
    d = [lo - b for lo, b in zip(loaded, before)]
    out.metrics.update({f"gap{k + 1}_before": before[k] for k in range(4)})
    out.metrics.update({f"gap{k + 1}_loaded": loaded[k] for k in range(4)})
    out.metrics.update({f"gap{k + 1}_predicted": pred[k] for k in range(4)})
    out.metrics["i_residual"] = i_res
    out.findings += [
        Finding(f"Pole 1 and pole 4 decrease their gaps to compensate the unbalanced {m_load:g} kg load, to "
                f"where their permanent magnets alone carry it (tolerance {_um(tol.gap_tol)})",
                f"pole 1: {_mm(before[0])} -> {_mm(loaded[0])}, pole 4: {_mm(before[3])} -> {_mm(loaded[3])}; "
                f"force law {_mm(pred[0])}, {_mm(pred[3])}",
                d[0] < 0 and d[3] < 0 and all(abs(loaded[k] - pred[k]) < tol.gap_tol for k in (0, 3))),
        Finding(f"The gaps of pole 2 and pole 3 almost do not change (within {_um(tol.gap_tol)})",
                f"pole 2 moved {_um(d[1])}, pole 3 {_um(d[2])} (force law: {_um(pred[1] - before[1])}, "
                f"{_um(pred[2] - before[2])})", abs(d[1]) < tol.gap_tol and abs(d[2]) < tol.gap_tol),
        Finding(f"Unbalanced zero-power control: the currents converge to zero under the load (below "
                f"{_ma(tol.i_tol)})", f"largest |i_k| {_ma(i_res)} over the last 0.5 s of the load",
                i_res < tol.i_tol),
    ]
    if t_unload > t_load:
        end = [float(np.mean(x[window(r, stop - 0.5, stop)])) for x in g]
        back = max(abs(e - b) for e, b in zip(end, before))
        out.metrics["gap_return_error"] = back
        out.findings.append(Finding(
            f"The gaps return to their original values after the load is removed (within {_um(tol.gap_tol)})",
            f"largest difference from before the load {_um(back)}", back < tol.gap_tol))
    out.findings.append(levitation_finding([r]))
    fig, ax = plots.mosaic_figure([["layout", "gap"], ["layout", "cur"]], (10.0, 5.2),
                                  f"Fig. 21  Unbalanced load {m_load:g} kg, semi-zero-power control",
                                  width_ratios=[1, 2.2])
    plots.pole_layout(ax["layout"], p.d, (x_l, y_l), f"{m_load:g} kg", side=math.sqrt(p.S))
    ax["layout"].set_title("(a) load position (plan view)", fontsize=9)
    t = r["time"]
    names = [f"pole {k + 1}" for k in range(4)]
    plots.pole_traces(ax["gap"], t, g, names, 1e3)
    plots.pole_traces(ax["cur"], t, [r[f"plant.i{k + 1}"] for k in range(4)], names)
    plots.column((ax["gap"], ax["cur"]), ("gap [mm]", "current [A]"),
                 [t_load, t_unload if t_unload > t_load else None], ["load on", "load off"], "(b)")
    ax["cur"].set_xlabel("time [s]", fontsize=8)
    save_figure(out, fig, out_dir)
    return out


# -- registry ---------------------------------------------------------------------

TITLES = {
    "fig6": "Gap-length control without and with the integral term, 1 kg load",
    "fig7": "Zero-power control, 20 N step force",
    "fig9": "Luenberger vs disturbance observer under a 20 N load",
    "fig11": "Semi-zero-power control (fc = 0.5 Hz), step force",
    "fig12": "Semi-zero-power vs zero-power control, 2 Hz periodic force",
    "fig13": "Bode diagrams F_d -> gap and current, fc = 0.5 Hz",
    "fig14": "Bode diagrams F_d -> gap and current, fc = 0.1 Hz",
    "fig15": "Disturbance observer: estimate vs real force, nonlinear modelling error",
    "fig19": "Gap-length control: 5 mm -> 7 mm step and 1 kg payload",
    "fig20": "Semi-zero-power control, 1 kg payload",
    "fig21": "Semi-zero-power control, unbalanced 0.4 kg load at poles 1 and 4",
}


_FUNCTIONS = {"fig6": fig6, "fig7": fig7, "fig9": fig9, "fig11": fig11, "fig12": fig12,
              "fig13": bode.fig13, "fig14": bode.fig14,
              "fig15": fig15, "fig19": fig19, "fig20": fig20, "fig21": fig21}

#: The paper's experiments by name, in the order of the paper.
EXPERIMENTS: dict[str, Experiment] = {name: Experiment(name, TITLES[name], fn) for name, fn in _FUNCTIONS.items()}


def run(name: str, fmu_dir, out_dir, overrides: dict | None = None) -> Outcome:
    """Run experiment ``name`` (a key of EXPERIMENTS) into ``out_dir``."""
    try:
        exp = EXPERIMENTS[name]
    except KeyError:
        raise KeyError(f"no experiment {name!r}; there are {', '.join(EXPERIMENTS)}") from None
    return exp.run(Path(fmu_dir), Path(out_dir), dict(overrides or {}))
