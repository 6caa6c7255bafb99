"""Figs. 13 and 14 of the paper: Bode diagrams from the disturbance force F_d.

For gap-length, zero-power and semi-zero-power control, the frequency
responses from F_d (downward, N) to the centre gap (m) and to the coil
current (A), with the semi-zero-power low-pass filter at fc = 0.5 Hz
(Fig. 13) and fc = 0.1 Hz (Fig. 14).

Two sources, compared point by point:

- the curves: the linear discrete closed loop of ``maglev.analysis``, the
  controller's own designs at the operating point it is at, the plant
  linearised there, and the master's timing;
- the points: co-simulations of the three FMUs (``cosim.engine.master.simulate``,
  Gauss-Seidel) under a sinusoidal force F_amp sin(2 pi f t) from t = 0. The
  response is read off after the loop's fast transients have settled (a time
  derived from the closed loop's eigenvalues), over whole periods, by a
  least-squares fit of sin, cos and a constant (plus, in semi-zero-power
  mode, a decaying exponential with the filter's own rate 2 pi fc, so that
  the filter's slow start-up transient does not have to be waited out); the
  gain is the ratio of the output's phasor to that of the force as the
  disturbance FMU reported it. The amplitude is at most 2 N and small enough
  that the magnet stays in the controller's gain-schedule cell (the
  linearised loop is then the implemented one).

The two agree when the FMUs implement what ``maglev.analysis`` models
(observer, integral part, filter, zero-power calculator) and the response is
linear; the tolerance is ``TOL_DB`` in magnitude and ``TOL_DEG`` in phase.
"""
from __future__ import annotations

import csv
import math
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from maglev import analysis
from maglev.analysis import db
from maglev.controller import CELL_CURRENT, CELL_GAP, HYSTERESIS, MaglevController
from maglev.modes import GAP_LENGTH, MODES, SEMI_ZERO_POWER, ZERO_POWER
from maglev.parameters import Z0
from maglev.plant import MaglevPlant

from .experiment import Finding, Outcome, current_hooks
from .overrides import apply_overrides
from cosim.runner import simulate      # the C runner where the case allows it, else the master
from system.scenario import Scenario
from system.wiring import fmu_paths

#: Cut-offs of the semi-zero-power low-pass filter of Figs. 13 and 14 [Hz].
FC_FIG13, FC_FIG14 = 0.5, 0.1
#: Agreement demanded between co-simulated points and the linear curves.
TOL_DB, TOL_DEG = 1.0, 5.0
#: Largest force amplitude of a measurement [N].
F_MAX = 2.0
#: Share of the gain schedule's hysteresis band a measurement may use [-].
CELL_MARGIN = 0.5
#: Decades of decay of the fast transients waited out before the fit [-]:
#: the slowest fast mode has decayed by exp(-SETTLE_DECAY).
SETTLE_DECAY = 12.0
#: Shortest fit window [s] (whole periods, at least one).
MIN_WINDOW = 1.0
#: Frequencies of the curves [Hz].
CURVE_F = analysis.frequency_grid(0.01, 100.0, 400)
#: Measured frequencies [Hz] per mode, for each figure. Gap-length and
#: zero-power control do not depend on fc: the two figures share their points
#: (and, in one process, their co-simulations).
FREQS_FIG13 = {GAP_LENGTH: (0.2, 0.5, 1.0, 2.0, 5.0), ZERO_POWER: (0.2, 0.5, 1.0, 2.0, 5.0),
               SEMI_ZERO_POWER: (0.1, 0.2, 0.5, 1.0, 2.0, 5.0)}
FREQS_FIG14 = {GAP_LENGTH: (0.2, 0.5, 1.0, 2.0, 5.0), ZERO_POWER: (0.2, 0.5, 1.0, 2.0, 5.0),
               SEMI_ZERO_POWER: (0.05, 0.1, 0.2, 0.5, 2.0, 5.0)}
#: Highest frequency at which a measured point stands for the static gain [Hz]: well below
#: the gap loop's natural frequency sqrt(8) / (2 pi tau) = 9 Hz (tau = 0.05 s).
QUASI_STATIC_F = 0.2
#: Band over which the paper's ordering of the gap responses is checked [Hz].
ORDER_BAND = (0.01, 10.0)

_LABEL = {GAP_LENGTH: "gap-length", ZERO_POWER: "zero-power", SEMI_ZERO_POWER: "semi-zero-power"}
_COLOR = {GAP_LENGTH: "C0", ZERO_POWER: "C1", SEMI_ZERO_POWER: "C2"}
_INPUTS = ("controller.mode", "controller.z_ref")
#: The run's settings a Bode point's overrides may change (its duration is planned).
_RUN_KEYS = ("scenario.order", "scenario.step")
_CONTROLLER_KW = ("Ts", "tau", "fc", "e_max", "delay_steps", "z_min", "z_max", "i_min", "i_max")


# -- scenarios and their linear model --------------------------------------------------
def scenario(mode: int, f: float, fc: float, overrides: dict | None = None,
             F_amp: float | None = None, stop_time: float = 1.0) -> Scenario:
    """The co-simulation of one measured point, ``overrides`` applied last.

    Parameters
    ----------
    mode : int
        0 gap-length (command z0), 1 zero-power, 2 semi-zero-power.
    f : float
        Frequency of the sinusoidal force [Hz].
    fc : float
        Cut-off of the low-pass filter [Hz] (set for semi-zero-power only, so
        that the other modes' runs are the same in both figures).
    overrides : dict
        "instance.variable" -> value, routed by
        ``cosim.paper.overrides.apply_overrides``: controller.mode and
        controller.z_ref replace the inputs, "scenario.order" and
        "scenario.step" the run's settings, everything else is a parameter.
        "scenario.stop_time" is refused (ValueError): every point's duration
        is planned.
    F_amp : float
        Amplitude [N]; None leaves it to ``plan``.
    stop_time : float
        End of the run [s].
    """
    params = {"disturbance.F_amp": F_MAX if F_amp is None else F_amp,
              "disturbance.f_dist": f, "disturbance.t_periodic": 0.0}
    if mode == SEMI_ZERO_POWER:
        params["controller.fc"] = fc
    inputs = {"controller.mode": mode}
    if mode == GAP_LENGTH:
        inputs["controller.z_ref"] = Z0
    planned = [k for k in (overrides or {}) if k.startswith("scenario.") and k not in _RUN_KEYS]
    if planned:
        raise ValueError(f"override {planned[0]!r}: a Bode point's run is planned from its frequency; "
                         "only scenario.order and scenario.step can be set")
    base = Scenario(f"bode_{MODES[mode]}_{f:g}Hz", stop_time, parameters=params, inputs=inputs)
    return apply_overrides(base, overrides, inputs=_INPUTS)


def _const(value, what):
    if isinstance(value, (list, tuple)):
        raise ValueError(f"{what} must be a constant for a frequency response, got a schedule")
    return value


def loop_of(scn: Scenario) -> analysis.ClosedLoop:
    """The linear closed loop (``maglev.analysis``) of a scenario, its overrides included.

    Controller parameters go to the ``MaglevController`` whose designs are
    analysed, plant parameters to the true plant, each mapped as its FMU maps
    them (``maglev.controller.MaglevController.from_parameters``,
    ``maglev.plant.MaglevPlant.from_parameters``); pm_scale1..4 act as a common
    scaling of E_PM, their mean (exact when they are equal); the mode and the
    gap command come from the inputs.
    """
    inp = scn.inputs
    ctl = MaglevController.from_parameters(scn.parameters_of("controller"))
    true = MaglevPlant.from_parameters(scn.parameters_of("plant"))
    plant = true.p
    scale = float(np.mean(true.pm_scale))
    if scale != 1.0:
        plant = plant.with_(E_PM=plant.E_PM * scale)
    mode = int(_const(inp.get("controller.mode", GAP_LENGTH), "controller.mode"))
    z_ref = float(_const(inp.get("controller.z_ref", Z0), "controller.z_ref"))
    return analysis.closed_loop(mode, plant=plant, z_ref=z_ref, order=scn.order, controller=ctl)


def _lpf_rate(loop: analysis.ClosedLoop) -> float:
    """Decay rate of the semi-zero-power filter's own mode [1/s] (0 in the other modes)."""
    if loop.mode != SEMI_ZERO_POWER or "Flpf" not in loop.states:
        return 0.0
    return 2.0 * math.pi * loop.fc       # Flpf+ = (1 - a) Flpf + ..., 1 - a = exp(-2 pi fc Ts)


def settle_time(loop: analysis.ClosedLoop) -> float:
    """Time [s] after which the fast transients have decayed by exp(-SETTLE_DECAY).

    The filter's slow mode (semi-zero-power) is left out: the fit models it.
    """
    s = np.log(loop.eigenvalues().astype(complex)) / loop.Ts
    rate = -s.real
    lpf = _lpf_rate(loop)
    if lpf:
        rate = np.delete(rate, np.argmin(np.abs(rate - lpf)))
    return math.ceil(10.0 * SETTLE_DECAY / float(rate.min())) / 10.0


@dataclass
class Plan:
    """How one point is measured: scenario, its linear loop, and the fit window."""

    mode: int
    f: float
    scenario: Scenario
    loop: analysis.ClosedLoop
    settle: float
    periods: int
    F_amp: float


def plan(mode: int, f: float, fc: float, overrides: dict | None = None) -> Plan:
    """Choose amplitude and duration of the measurement of one point.

    The run lasts ``settle_time`` plus a whole number of periods (at least one,
    at least MIN_WINDOW). The amplitude is F_MAX, or less if the linear loop's
    response to the run's force (transient included) would take the centre
    gap or the current more than CELL_MARGIN of the way to where the gain
    schedule changes cell. An override of disturbance.F_amp wins.
    """
    base = scenario(mode, f, fc, overrides)
    f = float(base.parameters["disturbance.f_dist"])
    loop = loop_of(base)
    if base.step is not None and abs(base.step - loop.Ts) > 1e-9 * loop.Ts:
        raise ValueError(f"scenario.step = {base.step!r} s: the linear loop models a communication "
                         f"step of one sample period (Ts = {loop.Ts!r} s)")
    settle = settle_time(loop)
    periods = max(1, math.ceil(MIN_WINDOW * f - 1e-9))
    stop = settle + periods / f
    if overrides and "disturbance.F_amp" in overrides:
        F_amp = float(overrides["disturbance.F_amp"])
    else:
        t = np.arange(int(round(stop / loop.Ts)) + 1) * loop.Ts
        y = loop.simulate(np.sin(2.0 * np.pi * f * t))
        room_g = HYSTERESIS * CELL_GAP - abs(loop.gap0 - loop.g_op)
        room_i = HYSTERESIS * CELL_CURRENT - abs(loop.i0 - loop.i_op)
        F_amp = min(F_MAX, CELL_MARGIN * room_g / np.abs(y[0]).max(),
                    CELL_MARGIN * room_i / np.abs(y[1]).max())
        F_amp = float(f"{F_amp:.2g}")
    scn = scenario(mode, f, fc, overrides, F_amp=F_amp, stop_time=stop)
    return Plan(mode, f, scn, loop, settle, periods, F_amp)


# -- measurement --------------------------------------------------------------------------
def phasor(t, y, f: float, t0: float, decay: float = 0.0) -> complex:
    """Complex amplitude a + j b of y ~ a sin(2 pi f t) + b cos(2 pi f t) + c [+ d exp(-decay (t - t0))].

    Least squares over the samples with t >= t0 (``t0`` should start whole
    periods up to the end).
    """
    t = np.asarray(t, dtype=float)
    m = t >= t0 - 1e-9
    tt, yy = t[m], np.asarray(y, dtype=float)[m]
    w = 2.0 * np.pi * f
    cols = [np.sin(w * tt), np.cos(w * tt), np.ones_like(tt)]
    if decay > 0.0:
        cols.append(np.exp(-decay * (tt - tt[0])))
    c = np.linalg.lstsq(np.column_stack(cols), yy, rcond=None)[0]
    return complex(c[0], c[1])


@dataclass
class Point:
    """One co-simulated point of a Bode diagram.

    Attributes
    ----------
    mode : int
    f : float
        Frequency [Hz].
    F_amp : float
        Force amplitude [N].
    measured, model : numpy.ndarray, complex, shape (2,)
        Gap [m/N] and current [A/N] per force: co-simulated and linear.
    gap_excursion, current_excursion : float
        Largest |gap - g_op| [m] and |i - i_op| [A] over the fit window, g_op
        and i_op the centre of the cell the linear loop is designed in (the
        start-up, e.g. to the equilibrium of a heavier plant, may cross cells).
    gap_room, current_room : float
        Where the schedule would change cell: the hysteresis band [m], [A].
    sim_time, wall_time : float
        Simulated and wall-clock time of the run [s].
    """

    mode: int
    f: float
    F_amp: float
    measured: np.ndarray
    model: np.ndarray
    gap_excursion: float
    current_excursion: float
    gap_room: float
    current_room: float
    sim_time: float
    wall_time: float

    @property
    def error_db(self) -> np.ndarray:
        """Magnitude error measured - model [dB], (gap, current)."""
        return db(self.measured) - db(self.model)

    @property
    def error_deg(self) -> np.ndarray:
        """Phase error measured - model [deg], wrapped to (-180, 180]."""
        return np.degrees(np.angle(self.measured / self.model))

    @property
    def in_cell(self) -> bool:
        """True if the run never reached a change of the gain schedule's cell."""
        return self.gap_excursion < self.gap_room and self.current_excursion < self.current_room


_CACHE: dict = {}
#: Points remembered at the most (Figs. 13 and 14 take a few dozen); beyond it the oldest goes,
#: so that a long-lived process (the tuning page's server) does not grow with every run.
CACHE_SIZE = 256


def _cache_key(fmu_dir, scn: Scenario):
    files = tuple((str(p.resolve()), p.stat().st_mtime_ns, p.stat().st_size)
                  for p in fmu_paths(fmu_dir).values())
    return (files, scn.stop_time, scn.step, scn.order, scn.start_time,
            tuple(sorted((k, repr(v)) for k, v in scn.parameters.items())),
            tuple(sorted((k, repr(v)) for k, v in scn.inputs.items())))


def measure(fmu_dir, pl: Plan) -> Point:
    """Co-simulate one planned point and fit its gains.

    Runs are remembered within the process (keyed by the FMU files and the
    whole scenario; the last ``CACHE_SIZE``): the gap-length and zero-power points of Fig. 14
    are those of Fig. 13.
    """
    hooks = current_hooks()
    if hooks.on_start is not None:
        hooks.on_start(pl.scenario)
    key = _cache_key(fmu_dir, pl.scenario)
    if key in _CACHE:
        return _CACHE[key]
    w0 = time.perf_counter()
    res = simulate(pl.scenario, fmu_dir, step_hook=hooks.step_hook, fmus=hooks.fmus)
    wall = time.perf_counter() - w0
    if hooks.on_result is not None:
        hooks.on_result(res)
    d = res.data
    t = d["time"]
    gap = d["plant.z"]
    cur = 0.25 * (d["plant.i1"] + d["plant.i2"] + d["plant.i3"] + d["plant.i4"])
    F = d["disturbance.F_z"]
    t0 = pl.scenario.stop_time - pl.periods / pl.f + 0.5 * pl.loop.Ts
    decay = _lpf_rate(pl.loop)
    Fp = phasor(t, F, pl.f, t0)
    meas = np.array([phasor(t, gap, pl.f, t0, decay), phasor(t, cur, pl.f, t0, decay)]) / Fp
    model = pl.loop.frequency_response([pl.f])[:, 0]
    win = t >= t0
    point = Point(pl.mode, pl.f, pl.F_amp, meas, model,
                  float(np.abs(gap[win] - pl.loop.g_op).max()),
                  float(np.abs(cur[win] - pl.loop.i_op).max()),
                  HYSTERESIS * CELL_GAP, HYSTERESIS * CELL_CURRENT,
                  float(t[-1] - t[0]), wall)
    _remember(key, point)
    return point


def _remember(key, point) -> None:
    """Keep ``point`` under ``key``, the oldest dropped beyond ``CACHE_SIZE``."""
    while len(_CACHE) >= CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = point


def measure_all(fmu_dir, plans) -> list[Point]:
    """Measure several points, one after the other (a run takes about half its simulated time)."""
    return [measure(fmu_dir, pl) for pl in plans]


# -- the figure ---------------------------------------------------------------------------
def curves(fc: float, overrides: dict | None = None, f=CURVE_F) -> dict:
    """Linear responses of the three modes: {mode: (loop, H (2, len(f)))}, overrides applied."""
    out = {}
    for mode in MODES:
        loop = loop_of(scenario(mode, 1.0, fc, overrides))
        out[mode] = (loop, loop.frequency_response(f))
    return out


def _plot(path: Path, title: str, fc: float, f, cur: dict, points: list[Point]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(7.5, 11.0), sharex=True,
                             gridspec_kw={"height_ratios": [3, 2, 3, 2]})
    what = [("(a) F_d to gap length", "|gap / F_d| [dB re 1 m/N]"),
            ("(b) F_d to current", "|i / F_d| [dB re 1 A/N]")]
    for row, (sub, ylabel) in enumerate(what):
        ax_m, ax_p = axes[2 * row], axes[2 * row + 1]
        for mode, (loop, H) in cur.items():
            ph = analysis.phase_deg(H[row])
            ax_m.semilogx(f, db(H[row]), color=_COLOR[mode], label=_LABEL[mode])
            ax_p.semilogx(f, ph, color=_COLOR[mode])
            pts = [p for p in points if p.mode == mode]
            if pts:
                fp = np.array([p.f for p in pts])
                ax_m.semilogx(fp, [db(p.measured[row]) for p in pts], "o", mfc="none",
                              color=_COLOR[mode])
                # the measured phase on the branch of the curve
                ref = np.interp(np.log(fp), np.log(f), ph)
                ax_p.semilogx(fp, ref + [p.error_deg[row] for p in pts], "o", mfc="none",
                              color=_COLOR[mode])
        for ax in (ax_m, ax_p):
            ax.axvline(fc, color="0.6", ls=":", lw=1)
            ax.grid(True, which="both", alpha=0.3)
        ax_m.set_ylabel(ylabel)
        ax_p.set_ylabel("phase [deg]")
        ax_m.set_title(sub, loc="left", fontsize=10)
    handles, labels = axes[0].get_legend_handles_labels()
    handles.append(plt.Line2D([], [], ls="none", marker="o", mfc="none", color="0.3"))
    labels.append("co-simulated FMUs")
    handles.append(plt.Line2D([], [], ls=":", color="0.6"))
    labels.append(f"fc = {fc:g} Hz")
    axes[-1].set_xlabel("frequency [Hz]")
    fig.suptitle(textwrap.fill(title, 95), fontsize=10)
    fig.legend(handles, labels, loc="upper center", ncol=5, fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 0.965))
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _write_curves(path: Path, f, cur: dict) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        head = ["f_Hz"]
        for mode in cur:
            n = MODES[mode]
            head += [f"{n}_gap_dB_re_1m_per_N", f"{n}_gap_deg", f"{n}_current_dB_re_1A_per_N",
                     f"{n}_current_deg"]
        w.writerow(head)
        cols = [f]
        for loop, H in cur.values():
            cols += [db(H[0]), analysis.phase_deg(H[0]), db(H[1]), analysis.phase_deg(H[1])]
        for row in zip(*cols):
            w.writerow([f"{v:.8g}" for v in row])


def _write_points(path: Path, points: list[Point]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["mode", "f_Hz", "F_amp_N",
                    "gap_measured_dB", "gap_model_dB", "gap_error_dB", "gap_error_deg",
                    "current_measured_dB", "current_model_dB", "current_error_dB", "current_error_deg",
                    "gap_measured_m_per_N_re", "gap_measured_m_per_N_im",
                    "current_measured_A_per_N_re", "current_measured_A_per_N_im",
                    "gap_excursion_m", "current_excursion_A", "sim_time_s", "wall_time_s"])
        for p in points:
            md, mm, ed, eg = db(p.measured), db(p.model), p.error_db, p.error_deg
            w.writerow([MODES[p.mode], f"{p.f:g}", f"{p.F_amp:g}",
                        f"{md[0]:.4f}", f"{mm[0]:.4f}", f"{ed[0]:.4f}", f"{eg[0]:.3f}",
                        f"{md[1]:.4f}", f"{mm[1]:.4f}", f"{ed[1]:.4f}", f"{eg[1]:.3f}",
                        f"{p.measured[0].real:.6e}", f"{p.measured[0].imag:.6e}",
                        f"{p.measured[1].real:.6e}", f"{p.measured[1].imag:.6e}",
                        f"{p.gap_excursion:.4e}", f"{p.current_excursion:.4e}",
                        f"{p.sim_time:.3f}", f"{p.wall_time:.2f}"])


def findings(fc: float, cur: dict, points: list[Point]) -> tuple[list[Finding], dict]:
    """The paper's statements about Figs. 13/14, checked on the curves and the points."""
    out: list[Finding] = []
    metrics: dict = {"fc_Hz": fc}
    gl, zp, szp = (cur[m][0] for m in (GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER))
    KA, KB = gl.K_A, gl.K_B
    # 1. agreement
    if points:
        e_db = np.array([np.abs(p.error_db) for p in points])
        e_deg = np.array([np.abs(p.error_deg) for p in points])
        k_db = np.unravel_index(np.argmax(e_db), e_db.shape)
        k_deg = np.unravel_index(np.argmax(e_deg), e_deg.shape)
        sig = ("gap", "current")
        worst = lambda k: f"{MODES[points[k[0]].mode]} {sig[k[1]]} at {points[k[0]].f:g} Hz"
        # simulated and wall time of the runs behind the points (a run shared with the other
        # figure and reused from earlier in the process counts in both)
        metrics.update(max_error_dB=float(e_db.max()), max_error_deg=float(e_deg.max()),
                       points=len(points), simulated_s=float(sum(p.sim_time for p in points)),
                       cosim_wall_s=float(sum(p.wall_time for p in points)))
        out.append(Finding(
            f"The co-simulated FMUs follow the linear discrete closed loop of the implemented "
            f"controller (maglev.analysis) within {TOL_DB:g} dB and {TOL_DEG:g} deg",
            f"{len(points)} points x (gap, current), force amplitudes "
            f"{min(p.F_amp for p in points):g}..{max(p.F_amp for p in points):g} N: largest "
            f"magnitude error {e_db.max():.3f} dB ({worst(k_db)}), largest phase error "
            f"{e_deg.max():.2f} deg ({worst(k_deg)})",
            bool(e_db.max() <= TOL_DB and e_deg.max() <= TOL_DEG)))
        cells = all(p.in_cell for p in points)
        metrics.update(max_gap_excursion_m=max(p.gap_excursion for p in points),
                       max_current_excursion_A=max(p.current_excursion for p in points))
        out.append(Finding(
            "The measurement is small-signal: the magnet stays in the controller's gain-schedule "
            "cell, so the linearised loop is the implemented one",
            f"largest |gap - g_op| {1e3 * metrics['max_gap_excursion_m']:.3f} mm (cell change at "
            f"{1e3 * HYSTERESIS * CELL_GAP:.4g} mm), largest |i - i_op| "
            f"{metrics['max_current_excursion_A']:.3f} A (at {HYSTERESIS * CELL_CURRENT:g} A)",
            cells))
    # 2. stability, and the filter leaves the gap-length loop's poles alone (section 4.3, 3)
    rho = {MODES[m]: cur[m][0].spectral_radius() for m in cur}
    metrics.update({f"spectral_radius_{k}": v for k, v in rho.items()})
    z_lpf = math.exp(-2.0 * math.pi * fc * gl.Ts)
    ev_s = list(szp.eigenvalues())
    if "Flpf" in szp.states:
        ev_s.pop(int(np.argmin(np.abs(np.array(ev_s) - z_lpf))))
    ev_g = gl.eigenvalues()
    shift = max(float(np.min(np.abs(ev_g - e))) for e in ev_s) if len(ev_s) == len(ev_g) else math.inf
    metrics["lpf_pole_shift_of_gap_loop"] = shift
    out.append(Finding(
        "All three closed loops are stable, and the low-pass filter adds its own pole "
        "exp(-2 pi fc Ts) without moving the gap-length loop's (the parts are designed "
        "independently, section 4.3)",
        "largest |eigenvalue|: " + ", ".join(f"{k} {v:.5f}" for k, v in rho.items())
        + f"; semi-zero-power's other eigenvalues lie within {shift:.1e} of gap-length's",
        bool(max(rho.values()) < 1.0 and shift < 1e-3)))
    # 3. DC gains: gap-length and zero-power, eqs. (18), (21); semi-zero-power's, eq. (25)
    dc = {m: cur[m][0].dc_gain() for m in cur}
    for m, (g, i) in dc.items():
        metrics[f"dc_gap_{MODES[m]}_m_per_N"] = float(g)
        metrics[f"dc_current_{MODES[m]}_A_per_N"] = float(i)
    lo = {m: min((p for p in points if p.mode == m and p.f <= QUASI_STATIC_F), key=lambda p: p.f,
                 default=None) for m in cur}
    txt = (f"DC gains: gap {dc[GAP_LENGTH][0]:.1e} m/N, current {dc[GAP_LENGTH][1]:.5f} A/N "
           f"(1/K_B = {1 / KB:.5f} A/N)")
    ok = abs(dc[GAP_LENGTH][0]) * KA < 1e-6 and abs(dc[GAP_LENGTH][1] * KB - 1.0) < 1e-6
    p = lo[GAP_LENGTH]
    if p is not None:
        txt += (f"; co-simulated at {p.f:g} Hz: current {db(p.measured[1] * KB):+.2f} dB re 1/K_B, "
                f"gap {db(p.measured[0] * KA):+.1f} dB re 1/K_A")
        ok = ok and abs(db(p.measured[1] * KB)) < TOL_DB and db(p.measured[0] * KA) < -20.0
    out.append(Finding("Gap-length control: the integral of the gap deviation leaves no steady gap "
                       "deviation, the current carries the force (DC gain 1/K_B)", txt, bool(ok)))
    txt = (f"DC gains: gap {dc[ZERO_POWER][0]:.4e} m/N (-1/K_A = {-1 / KA:.4e} m/N), current "
           f"{dc[ZERO_POWER][1]:.1e} A/N")
    ok = abs(dc[ZERO_POWER][0] * KA + 1.0) < 1e-6 and abs(dc[ZERO_POWER][1]) * KB < 1e-6
    p, q = lo[ZERO_POWER], lo[GAP_LENGTH]
    if p is not None:
        txt += f"; co-simulated at {p.f:g} Hz: gap {db(p.measured[0] * KA):+.2f} dB re 1/K_A"
        ok = ok and abs(db(p.measured[0] * KA)) < TOL_DB
        if q is not None and q.f == p.f:
            d_i = db(p.measured[1]) - db(q.measured[1])
            txt += f", current {d_i:+.1f} dB re gap-length control's"
            ok = ok and d_i < -10.0
    out.append(Finding("Zero-power control: the integral of the current leaves no steady current; "
                       "the magnet moves instead (gap DC gain -1/K_A)", txt, bool(ok)))
    # 4. semi-zero-power in between
    f = CURVE_F
    band = (f >= ORDER_BAND[0]) & (f <= ORDER_BAND[1])
    Hg = {m: np.abs(cur[m][1][0]) for m in cur}
    Hi = {m: np.abs(cur[m][1][1]) for m in cur}
    between = np.all((Hg[GAP_LENGTH] < Hg[SEMI_ZERO_POWER]) & (Hg[SEMI_ZERO_POWER] < Hg[ZERO_POWER]),
                     where=band)
    below = f <= fc / 2.0
    cur_between = np.all((Hi[ZERO_POWER] < Hi[SEMI_ZERO_POWER]) & (Hi[SEMI_ZERO_POWER] < Hi[GAP_LENGTH]),
                         where=below)
    ok = bool(between and cur_between)
    txt = (f"linear: |gap| GL < SZP < ZP at every frequency of {ORDER_BAND[0]:g}..{ORDER_BAND[1]:g} Hz: "
           f"{bool(between)}; |current| ZP < SZP < GL at every frequency up to fc/2: {bool(cur_between)}")
    by = {(p.mode, p.f): p for p in points}
    common = sorted({p.f for p in points if all((m, p.f) in by for m in cur)})
    if common:
        m_ok = all(abs(by[GAP_LENGTH, x].measured[0]) < abs(by[SEMI_ZERO_POWER, x].measured[0])
                   < abs(by[ZERO_POWER, x].measured[0]) for x in common)
        txt += (f"; co-simulated |gap| GL < SZP < ZP at {', '.join(f'{x:g}' for x in common)} Hz: {m_ok}")
        ok = ok and m_ok
    out.append(Finding("Semi-zero-power control lies between gap-length and zero-power control "
                       "(Figs. 13, 14: intermediate performance)", txt, ok))
    # 5. well below fc like zero-power, well above like gap-length
    fl, fh = fc / 10.0, 10.0 * fc
    Hl = {m: cur[m][0].frequency_response([fl])[:, 0] for m in cur}
    Hh = {m: cur[m][0].frequency_response([fh])[:, 0] for m in cur}
    d_gap_lo = float(db(Hl[SEMI_ZERO_POWER][0]) - db(Hl[ZERO_POWER][0]))
    d_cur_lo = float(db(Hl[SEMI_ZERO_POWER][1]) - db(Hl[GAP_LENGTH][1]))
    d_cur_hi = float(db(Hh[SEMI_ZERO_POWER][1]) - db(Hh[GAP_LENGTH][1]))
    # above fc the filter passes about fc/f of F_d to the gap command: the gap differs from
    # gap-length control's by about (fc/f)/K_A (a factor 2 allows for the gap loop's tracking)
    d_gap_hi = float(abs(Hh[SEMI_ZERO_POWER][0] - Hh[GAP_LENGTH][0]) * KA / (fc / fh))
    ok = abs(d_gap_lo) < TOL_DB and d_cur_lo < -14.0 and abs(d_cur_hi) < TOL_DB and d_gap_hi < 2.0
    txt = (f"linear, at fc/10 = {fl:g} Hz: gap {d_gap_lo:+.2f} dB re zero-power, current "
           f"{d_cur_lo:+.1f} dB re gap-length (first-order filter: about -20 dB); at 10 fc = {fh:g} Hz: "
           f"current {d_cur_hi:+.2f} dB re gap-length, gap differs from gap-length's by "
           f"{d_gap_hi:.2f} x (fc/f)/K_A")
    hi_pts = [x for x in common if x >= fh - 1e-12]
    if hi_pts:
        d = [float(db(by[SEMI_ZERO_POWER, x].measured[1]) - db(by[GAP_LENGTH, x].measured[1]))
             for x in hi_pts]
        txt += ("; co-simulated current re gap-length's at "
                + ", ".join(f"{x:g} Hz {v:+.2f} dB" for x, v in zip(hi_pts, d)))
        ok = ok and max(abs(v) for v in d) < TOL_DB
    metrics.update(szp_gap_re_zp_at_fc_over_10_dB=d_gap_lo, szp_current_re_gl_at_fc_over_10_dB=d_cur_lo,
                   szp_current_re_gl_at_10fc_dB=d_cur_hi)
    out.append(Finding("Well below fc semi-zero-power control acts like zero-power control, well "
                       "above like gap-length control", txt, bool(ok)))
    return out, metrics


def bode_figure(name: str, fc: float, freqs: dict, fmu_dir, out_dir,
                overrides: dict | None = None) -> Outcome:
    """Curves, co-simulated points, figure, CSVs and findings of one Bode figure.

    Parameters
    ----------
    name : str
        Base name of the files ("fig13").
    fc : float
        Cut-off of the semi-zero-power filter [Hz] (an override of
        controller.fc wins).
    freqs : dict
        Mode -> frequencies to co-simulate [Hz].
    fmu_dir, out_dir : path
        The FMUs; where the PNG and CSVs go.
    overrides : dict
        "instance.variable" -> value, applied to every scenario and to the
        linear model.
    """
    overrides = dict(overrides or {})
    fc = float(overrides.get("controller.fc", fc))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cur = curves(fc, overrides)
    plans = [plan(m, f, fc, overrides) for m, fs in freqs.items() for f in fs]
    points = measure_all(fmu_dir, plans)
    title = f"Fig. {name[3:]}: Bode diagrams from F_d, LPF cut-off fc = {fc:g} Hz"
    if overrides:
        title += " (" + ", ".join(f"{k}={v}" for k, v in sorted(overrides.items())) + ")"
    png, c_csv, p_csv = (out_dir / f"{name}.png", out_dir / f"{name}_curves.csv",
                         out_dir / f"{name}_points.csv")
    figures = []
    if current_hooks().figures:
        _plot(png, title, fc, CURVE_F, cur, points)
        figures.append(png)
    _write_curves(c_csv, CURVE_F, cur)
    _write_points(p_csv, points)
    fnd, metrics = findings(fc, cur, points)
    return Outcome(name, title, figures, [c_csv, p_csv], fnd, metrics)


def fig13(fmu_dir, out_dir, overrides: dict | None = None) -> Outcome:
    """Fig. 13: Bode diagrams from F_d to gap and current, fc = 0.5 Hz."""
    return bode_figure("fig13", FC_FIG13, FREQS_FIG13, fmu_dir, out_dir, overrides)


def fig14(fmu_dir, out_dir, overrides: dict | None = None) -> Outcome:
    """Fig. 14: Bode diagrams from F_d to gap and current, fc = 0.1 Hz."""
    return bode_figure("fig14", FC_FIG14, FREQS_FIG14, fmu_dir, out_dir, overrides)
