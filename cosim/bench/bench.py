"""``python -m cosim.bench``: what the FMUs cost, how exact they are, and how much memory a long run takes.

The experiment is the zero-power one of Fig. 7 (``system.scenarios.fig7``: a 20 N
step force from t = 1 s), run for 10 s with a 1 ms communication step. One run
of the benchmark measures, side by side:

1. **FMUs**: the three FMUs, freshly built from this checkout (``python -m
   build_fmu`` in a child process, so that this process imports the slaves
   from the extracted FMUs as any host does) unless ``--fmu-dir`` is given,
   co-simulated by ``cosim.engine.master.simulate``
   (Gauss-Seidel), end to end (instantiation, initialisation, stepping,
   recording every step in memory, freeing).
2. **Python**: the same three plain-Python models (``maglev.plant.MaglevPlant``,
   ``maglev.controller.MaglevController``,
   ``maglev.disturbance.LinearMotorDisturbance``) stepped in one process without
   FMI by ``maglev.closed_loop.steps``, in the master's order and timing: at
   each communication point t the disturbance is evaluated at t + h, the
   controller samples the plant's outputs at t, the plant steps over [t, t + h]
   with the new voltages. It computes every output the FMU slaves compute
   (``fmu_src``) and keeps a row of them per step in memory, as the master does
   with ``keep=True``.
3. **Reference**: the same sampled closed loop solved tightly: the same
   controller, sampled every h, and between samples the plant's ODE
   (``MaglevPlant.derivative``, inputs held) integrated by
   ``scipy.integrate.solve_ivp`` (DOP853 by default) with rtol = 1e-10 and a
   per-state atol = rtol * a typical magnitude of that state (``state_scales``):
   ``maglev.closed_loop.steps`` with ``Reference`` as its ``advance`` hook.
   Its convergence is checked by running it again at rtol = 1e-8, with the
   step bounded to h / 10, and with the other method (Radau; ``--no-radau``
   skips that one, the slowest).
4. **Floor**: three trivial pythonfmu FMUs (``cosim.bench.floor``) with the real
   FMUs' variables, names and file names, whose doStep does nothing, driven by
   the same master: what FMI (fmpy + ctypes + pythonfmu) costs with no model.

Before the timed runs a 10 ms run of each warms the imports and the first
instantiation up. 1, 2 and the floor then run ``--repeat`` times (default 3),
interleaved, and the fastest run of each counts, as timeit does: the machine
is shared, and a burst of load elsewhere then spoils one repeat rather than
the figure (every wall time is printed, and CPU times beside them). The
first full run of the FMUs and of the Python models pays the controller's
designs of the cells the magnet visits after the step
(``maglev.controller.cell_designs``, one cache per copy of the code); the
repeats find them cached, both alike.

Time per call is measured by ``instrumented_run``: the master's own loop
(``cosim.engine.master.simulate``) with a call hook (``cosim.engine.hooks``,
``CallTimes`` here) that the master tells, after every doStep, every block
get/set, the scheduled inputs, the recording of the row and the whole step,
how long it took by ``time.perf_counter``. The benchmark checks that the
hooked run reproduces the unhooked master's results bit for bit. It runs on
the real FMUs and on the floor, so the model's own cost per FMU is the
difference.

Memory: a run of ``--hours`` simulated hours (default 1) that streams every
step to a CSV file (``simulate(..., csv=path, keep=False)``) in a subprocess;
its peak resident set (VmHWM of the child, cross-checked with
``getrusage(RUSAGE_CHILDREN).ru_maxrss``) and its resident set sampled every
second, from which the growth rate is fitted. A run shorter than one hour
is extrapolated linearly to one hour; the printout says so.

Where a target is missed, a cProfile of a short co-simulation run shows where
the time goes: the top functions by own and by cumulative time, and the own
time summed per source file.

Targets (on the project's 2-core machine): the FMUs run at least 10 times
faster than real time; they cost at most 2 times the plain-Python models
and at most 2.5 times the floor; gap error against the reference below
1 um and current error below 1 mA; the one-hour run's peak memory below
300 MB. Timing targets are judged here, never in tests.

``--quick`` shortens everything for a smoke run (0.3 s simulated with the
step moved to 0.1 s, a 3.6 s memory run); ``--hours 0`` skips the memory run.
"""
from __future__ import annotations

import argparse
import cProfile
import dataclasses
import json
import math
import os
import platform
import pstats
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.engine.fmu import CALLS
from cosim.engine.hooks import MASTER
from cosim.engine.master import simulate
from system.scenario import Scenario, schedule, value_at  # the master's input-schedule rule
from system.scenarios import fig7
from system.wiring import ORDER, fmu_paths, given_path

#: The checkout: the children (FMU builds, the memory run) run there, on its sources.
ROOT = Path(__file__).resolve().parents[2]

#: The targets: (key, label, comparison, limit, unit).
TARGETS = (
    ("rtf_fmu", "FMUs run >= 10x real time", ">=", 10.0, "x"),
    ("ratio_fmu_python", "FMUs cost <= 2x the plain-Python models", "<=", 2.0, "x"),
    ("ratio_fmu_floor", "FMUs cost <= 2.5x the floor", "<=", 2.5, "x"),
    ("gap_err_fmu", "gap error vs reference < 1 um", "<", 1e-6, "m"),
    ("current_err_fmu", "current error vs reference < 1 mA", "<", 1e-3, "A"),
    ("peak_rss_hour_MB", "one-hour run peak memory < 300 MB", "<", 300.0, "MB"),
)


# -- the experiment ------------------------------------------------------------------
def experiment(stop_time: float = 10.0, step: float = 1e-3, quick: bool = False) -> Scenario:
    """Fig. 7 (zero-power, 20 N step) over ``stop_time`` with communication step ``step``.

    ``quick``: 0.3 s with the step force at 0.1 s (so a smoke run sees it).
    """
    sc = fig7()
    sc = dataclasses.replace(sc, name="bench_fig7", stop_time=stop_time, step=step,
                             parameters=dict(sc.parameters), inputs=dict(sc.inputs))
    if quick:
        sc.stop_time = min(stop_time, 0.3)
        sc.parameters["disturbance.t_step"] = 0.1
    return sc


def _n_steps(sc: Scenario) -> int:
    return max(0, round((sc.stop_time - sc.start_time) / sc.step))


def plain_models(sc: Scenario):
    """(plant, controller, disturbance, z_ref schedule, mode schedule) of a scenario, as plain Python.

    Each model is made from the scenario's parameters of its instance as its
    FMU makes it (the model classes' ``from_parameters``); the scheduled inputs
    are the controller's z_ref and mode.
    """
    from maglev.controller import MaglevController
    from maglev.disturbance import LinearMotorDisturbance
    from maglev.parameters import Z0
    from maglev.plant import MaglevPlant

    models = {"plant": MaglevPlant, "controller": MaglevController,
              "disturbance": LinearMotorDisturbance}
    for name in sc.parameters:
        if name.partition(".")[0] not in models:
            raise ValueError(f"parameter {name!r} names no instance of the closed loop "
                             f"({', '.join(models)})")
    for name in sc.inputs:
        if name not in ("controller.z_ref", "controller.mode"):
            raise NotImplementedError(f"the plain-Python runs take controller.z_ref / mode inputs only, not {name!r}")
    zref = schedule(sc.inputs.get("controller.z_ref", Z0))
    mode = schedule(sc.inputs.get("controller.mode", 0))
    plant, controller, disturbance = (cls.from_parameters(sc.parameters_of(instance))
                                      for instance, cls in models.items())
    return plant, controller, disturbance, zref, mode


# -- runs ------------------------------------------------------------------------------
@dataclass
class Run:
    """What one run gave: gaps and currents at every communication point, and its cost."""

    name: str
    sim_time: float
    steps: int
    wall: float
    cpu: float
    t: np.ndarray
    gaps: np.ndarray        # (steps + 1, 4) [m]
    currents: np.ndarray    # (steps + 1, 4) [A]
    extra: dict = field(default_factory=dict)

    @property
    def rtf(self) -> float:
        """Real-time factor: simulated seconds per wall second."""
        return self.sim_time / self.wall

    @property
    def us_per_step(self) -> float:
        return 1e6 * self.wall / max(1, self.steps)


def _from_result(name, sc, res, wall, cpu) -> Run:
    d = res.data
    gaps = np.column_stack([d[f"plant.gap{k}"] for k in range(1, 5)])
    cur = np.column_stack([d[f"plant.i{k}"] for k in range(1, 5)])
    return Run(name, sc.stop_time - sc.start_time, res.steps, wall, cpu, np.asarray(d["time"]), gaps, cur)


def run_master(sc: Scenario, fmu_dir, name: str = "FMUs") -> Run:
    """1 (or the floor): ``cosim.engine.master.simulate`` end to end, results kept in memory."""
    c0 = time.process_time()
    res = simulate(sc, fmu_dir)
    cpu = time.process_time() - c0
    return _from_result(name, sc, res, res.wall_time, cpu)


class _Stopwatch:
    """Stands in for a plain model in the closed loop: its method ``method`` timed into
    ``seconds[key]`` [s]; every other attribute is the model's own."""

    def __init__(self, model, method: str, seconds: dict, key: str):
        self._model, self._fn, self._seconds, self._key = model, getattr(model, method), seconds, key
        setattr(self, method, self._timed)

    def _timed(self, *args):
        t0 = time.perf_counter()
        out = self._fn(*args)
        self._seconds[self._key] += time.perf_counter() - t0
        return out

    def __getattr__(self, name):
        return getattr(self._model, name)


def run_python(sc: Scenario, instrument: bool = False) -> Run:
    """2: the plain-Python models in the master's order and timing (``maglev.closed_loop``), no FMI.

    With ``instrument``, ``extra["us"]`` has the mean microseconds per step of
    the disturbance, the controller (step and outputs) and the plant (step
    and outputs); the RTF figure is taken from a run without it.
    """
    from maglev.closed_loop import steps

    wall0, c0 = time.perf_counter(), time.process_time()
    plant, ctrl, dist, zref, mode = plain_models(sc)
    n = _n_steps(sc)
    # one row per point like the master's: 6 disturbance, 10 controller, 15 plant outputs
    rows = np.empty((n + 1, 1 + 6 + 10 + 15))
    acc = {"disturbance": 0.0, "controller": 0.0, "plant": 0.0}
    pc = time.perf_counter
    loop_models = (plant, ctrl, dist)
    if instrument:
        loop_models = (_Stopwatch(plant, "step", acc, "plant"), _Stopwatch(ctrl, "step", acc, "controller"),
                       _Stopwatch(dist, "at", acc, "disturbance"))
    for k, (t, d, e) in enumerate(steps(n, *loop_models, sc.step, lambda t: value_at(zref, t),
                                        lambda t: value_at(mode, t), sc.order, t0=sc.start_time)):
        r = rows[k]
        r[0] = t
        r[1:7] = (d.F_z, d.T_alpha, d.T_beta, d.m_load, d.x_load, d.y_load)
        a = pc()
        r[7:17] = (*e, ctrl.Fd_hat, ctrl.z_star, ctrl.gap_hat, ctrl.gap_rate_hat, *ctrl.torque_hat)
        b = pc()
        x = plant.x
        r[17:] = (*plant.gaps, *plant.currents, x[0], x[1], x[2], x[3], plant.F_mag, plant.P_coil,
                  plant.contact)
        if instrument and k:        # the outputs after each step, as the slaves compute them
            acc["controller"] += b - a
            acc["plant"] += pc() - b
    wall, cpu = time.perf_counter() - wall0, time.process_time() - c0
    run = Run("Python", sc.stop_time - sc.start_time, n, wall, cpu, rows[:, 0].copy(),
              rows[:, 17:21].copy(), rows[:, 21:25].copy())
    if instrument:
        run.extra["us"] = {key: 1e6 * v / max(1, n) for key, v in acc.items()}
    return run


def state_scales(plant=None) -> np.ndarray:
    """Typical magnitudes of the plant's 10 states, for the reference's atol.

    z: z0; theta, phi: z0 / d (the tilt that moves a pole by z0); the rates:
    those over 0.05 s (the controller's Kessler time constant tau); the flux
    linkages: a pole's flux linkage at z0 with zero current.
    """
    from maglev import magnet
    from maglev.plant import MaglevPlant

    p = (plant or MaglevPlant()).p
    z, ang, tau = p.z0, p.z0 / p.d, 0.05
    flux = magnet.flux_from_current(p, 0.0, p.z0)
    return np.array([z, ang, ang, z / tau, ang / tau, ang / tau, flux, flux, flux, flux])


class Reference:
    """The reference integrator: ``maglev.closed_loop``'s ``advance`` hook that solves the plant's
    ODE over each step with ``scipy.integrate.solve_ivp``, inputs held.

    Parameters
    ----------
    plant : MaglevPlant
    rtol : float
        Relative tolerance; atol = rtol * ``state_scales(plant)``.
    method : str
        solve_ivp's method.
    substeps : int
        > 0: solve_ivp's step bounded to h / substeps.
    """

    def __init__(self, plant, rtol: float = 1e-10, method: str = "DOP853", substeps: int = 0):
        self.rtol, self.method, self.substeps = rtol, method, substeps
        self.atol = rtol * state_scales(plant)
        self.y = np.array(plant.x, dtype=float)
        self.nfev = 0
        self.t = 0.0    # simulated time advanced [s]

    def __call__(self, plant, h: float, u) -> None:
        from scipy.integrate import solve_ivp

        deriv = plant.derivative
        bound = {"max_step": h / self.substeps} if self.substeps else {}
        # the plant is autonomous under held inputs: integrate over (0, h) exactly
        sol = solve_ivp(lambda _t, x: deriv(x.tolist(), u), (0.0, h), self.y, method=self.method,
                        rtol=self.rtol, atol=self.atol, **bound)
        if not sol.success:
            raise RuntimeError(f"reference: solve_ivp failed {self.t:.6g} s into the run: {sol.message}")
        self.nfev += sol.nfev
        self.t += h
        self.y = sol.y[:, -1]
        plant.x = self.y.tolist()


def run_reference(sc: Scenario, rtol: float = 1e-10, method: str = "DOP853", substeps: int = 0) -> Run:
    """3: the sampled closed loop (``maglev.closed_loop``) with the plant's ODE solved by solve_ivp
    between samples (``Reference``).

    ``substeps`` > 0 bounds solve_ivp's step to h / substeps (a step-size
    convergence check: DOP853 at rtol 1e-10 takes one step per 1 ms sample).
    """
    from maglev.closed_loop import steps

    wall0, c0 = time.perf_counter(), time.process_time()
    plant, ctrl, dist, zref, mode = plain_models(sc)
    reference = Reference(plant, rtol, method, substeps)
    n = _n_steps(sc)
    t_out = np.empty(n + 1)
    gaps = np.empty((n + 1, 4))
    cur = np.empty((n + 1, 4))
    for k, (t, _, _) in enumerate(steps(n, plant, ctrl, dist, sc.step, lambda t: value_at(zref, t),
                                        lambda t: value_at(mode, t), sc.order, advance=reference,
                                        t0=sc.start_time)):
        t_out[k], gaps[k], cur[k] = t, plant.gaps, plant.currents
    wall, cpu = time.perf_counter() - wall0, time.process_time() - c0
    name = f"reference ({method}, rtol {rtol:g}" + (f", h/{substeps})" if substeps else ")")
    return Run(name, sc.stop_time - sc.start_time, n, wall, cpu, t_out, gaps, cur,
               {"nfev": reference.nfev, "rtol": rtol, "method": method, "substeps": substeps})


def errors(a: Run, b: Run) -> dict:
    """Largest |gap| and |current| differences of two runs over all points and poles."""
    if a.gaps.shape != b.gaps.shape or np.max(np.abs(a.t - b.t)) > 1e-9:
        raise ValueError(f"{a.name} and {b.name} do not have the same communication points")
    dg = np.abs(a.gaps - b.gaps)
    di = np.abs(a.currents - b.currents)
    kg, ki = np.unravel_index(np.argmax(dg), dg.shape), np.unravel_index(np.argmax(di), di.shape)
    return {"gap": float(dg.max()), "gap_t": float(a.t[kg[0]]), "gap_pole": int(kg[1]) + 1,
            "current": float(di.max()), "current_t": float(a.t[ki[0]]), "current_pole": int(ki[1]) + 1}


# -- the instrumented run -------------------------------------------------------------
class CallTimes:
    """A call hook (``cosim.engine.hooks``) that sums, per communication step, the seconds of each
    FMU's doStep, get (fmi2GetReal and fmi2GetInteger of its recorded outputs) and set (fmi2SetReal
    of the connections into it), and of the master's scheduled inputs, row recording and whole step.

    ``rows``: one list of seconds per step, in the order of ``columns``; the set-up is left out.
    """

    def __init__(self):
        self.columns = ([f"doStep {i}" for i in ORDER] + [f"get {i}" for i in ORDER]
                        + [f"set {i}" for i in ORDER] + ["inputs", "record", "step"])
        col = {c: j for j, c in enumerate(self.columns)}
        self.index = {(MASTER, c): col[c] for c in ("inputs", "record", "step")}
        for i in ORDER:
            for calls in CALLS.values():        # FMI 2.0 and FMI 3.0 FMUs alike
                self.index[(i, calls["do_step"])] = col[f"doStep {i}"]
                self.index[(i, calls["get_Real"])] = self.index[(i, calls["get_Integer"])] = col[f"get {i}"]
                self.index[(i, calls["set_Real"])] = col[f"set {i}"]
        self._zeros = [0.0] * len(self.columns)
        self._row = list(self._zeros)
        self.rows: list = []

    def __call__(self, instance: str, call: str, t, seconds: float) -> None:
        j = self.index.get((instance, call))
        if j is not None:
            self._row[j] += seconds
        if instance == MASTER:
            if call == "step":
                self.rows.append(self._row)
                self._row = list(self._zeros)
            elif call == "initialise":      # the set-up's calls are not a step's
                self._row = list(self._zeros)


def instrumented_run(sc: Scenario, fmu_dir) -> dict:
    """``simulate(sc, fmu_dir)`` with ``CallTimes`` as its call hook.

    Returns mean and median microseconds per communication step of each
    doStep, of each FMU's get (fmi2GetReal, fmi2GetInteger of the recorded
    outputs), of each destination's set (fmi2SetReal of the connections), of
    the scheduled inputs, of the recording of the row, and of the whole step;
    plus the gaps and currents (to check against the master's without the
    hook) and the cost of one perf_counter call.
    """
    times = CallTimes()
    res = simulate(sc, fmu_dir, call_hook=times)
    n = len(times.rows)
    if n != res.steps:
        raise RuntimeError(f"the call hook saw {n} steps of the master's {res.steps}")
    T = np.array(times.rows, dtype=float).reshape(n, len(times.columns))
    us = {c: float(1e6 * T[:, j].mean()) if n else 0.0 for j, c in enumerate(times.columns)}
    med = {c: float(1e6 * np.median(T[:, j])) if n else 0.0 for j, c in enumerate(times.columns)}
    # cost of one perf_counter call, to read the figures against
    pc, m = time.perf_counter, 100000
    p0 = pc()
    for _ in range(m):
        pc()
    pc_cost = (pc() - p0) / m
    d = res.data
    return {"mean_us": us, "median_us": med, "steps": n, "perf_counter_us": 1e6 * pc_cost,
            "t": np.asarray(d["time"]).copy(),
            "gaps": np.column_stack([d[f"plant.gap{k}"] for k in range(1, 5)]),
            "currents": np.column_stack([d[f"plant.i{k}"] for k in range(1, 5)])}


def exchange_us(us: dict) -> float:
    """The master's exchange per step: every get and set and the scheduled inputs [us]."""
    return sum(v for k, v in us.items() if k.startswith(("get ", "set "))) + us["inputs"]


# -- profile -----------------------------------------------------------------------------
def profile(sc: Scenario, fmu_dir, top: int = 20) -> dict:
    """cProfile of ``simulate(sc, fmu_dir)``: top functions by own and cumulative time, own time per file."""
    pr = cProfile.Profile()
    pr.enable()
    simulate(sc, fmu_dir)
    pr.disable()
    st = pstats.Stats(pr)
    total = st.total_tt
    per_file: dict = {}
    rows = []
    for (fname, line, func), (cc, nc, tt, ct, _) in st.stats.items():
        base = "built-ins (C functions called from Python)" if fname == "~" else _short(fname)
        per_file[base] = per_file.get(base, 0.0) + tt
        rows.append((tt, ct, nc, f"{base}:{line}({func})" if fname != "~" else func))
    steps = _n_steps(sc)
    # per slave: doStep (the slave plumbing's, fmu_src/fmi_slave.py), its compute (the model and the
    # outputs; the FMU packs the slave's module as <name>_lib/slave.py) and its state snapshot for
    # a rollback (_step_snapshot), cumulative
    slaves: dict = {}
    for (fname, line, func), (cc, nc, tt, ct, _) in st.stats.items():
        p = Path(fname)
        lib = next((part for part in p.parts if part.endswith("_slave_lib")), None)
        if lib is None:
            continue
        if (p.name == "fmi_slave.py" and func in ("do_step", "_step_snapshot")) or (
                p.name == "slave.py" and func == "compute"):
            d = slaves.setdefault(lib[:-len("_lib")], {})
            d[func] = d.get(func, 0.0) + ct
    return {"total": total, "steps": steps, "sim_time": sc.stop_time - sc.start_time, "slaves": slaves,
            "own": sorted(rows, reverse=True)[:top],
            "cumulative": sorted(rows, key=lambda r: r[1], reverse=True)[:top],
            "per_file": sorted(per_file.items(), key=lambda kv: kv[1], reverse=True)[:top]}


def _short(fname: str) -> str:
    """A source path shortened to what tells the reader where it is."""
    p = Path(fname)
    parts = p.parts
    for i, part in enumerate(parts):
        if part.endswith("_slave_lib"):           # a copy bundled in an FMU
            return "/".join(parts[i:])
    for anchor in ("site-packages", "resources"):
        if anchor in parts:
            return "/".join(parts[parts.index(anchor) + 1:])
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        pass
    if any(part.startswith("python3") for part in parts):
        return "stdlib/" + p.name
    return p.name


# -- memory ------------------------------------------------------------------------------
def _status_kb(pid, key: str):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def memory_run(fmu_dir, hours: float, work_dir, quick: bool = False, poll: float = 1.0) -> dict:
    """Peak memory of a run of ``hours`` simulated hours streamed to CSV, in a subprocess."""
    csv = Path(work_dir) / "memory_run.csv"
    cmd = [sys.executable, "-m", "cosim.bench", "--memory-child", "--fmu-dir", str(fmu_dir),
           "--hours", repr(hours), "--csv", str(csv)] + (["--quick"] if quick else [])
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    w0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=str(ROOT), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    samples = []        # (wall s, RSS MB, CSV bytes so far)
    while proc.poll() is None:
        rss = _status_kb(proc.pid, "VmRSS")
        if rss is not None:
            size = csv.stat().st_size if csv.exists() else 0
            samples.append((time.perf_counter() - w0, rss / 1024.0, size))
        try:
            proc.wait(timeout=poll)
        except subprocess.TimeoutExpired:
            pass
    out, err = proc.communicate()
    wall = time.perf_counter() - w0
    try:
        child = json.loads(out.strip().splitlines()[-1])
    except (IndexError, ValueError):
        raise RuntimeError(f"memory run failed (exit {proc.returncode}):\n{err[-4000:]}") from None
    ru = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0   # kB on Linux
    peak = child["VmHWM_kB"] / 1024.0
    # growth while stepping: a straight line through the samples taken after the first
    # rows reached the CSV (the master flushes every 4096 steps), the first of them left out
    stepping = [(w, r) for w, r, size in samples if size > 0]
    growth_per_h = float("nan")
    if len(stepping) >= 5 and child["sim_time"] > 0:
        s = np.array(stepping[1:])
        slope = np.polyfit(s[:, 0], s[:, 1], 1)[0]                  # MB per wall second
        growth_per_h = float(slope * child["wall"] / (child["sim_time"] / 3600.0))
    sim_h = child["sim_time"] / 3600.0
    extrapolated = peak
    if sim_h < 1.0 and math.isfinite(growth_per_h):
        extrapolated = peak + max(0.0, growth_per_h) * (1.0 - sim_h)
    return {"hours": sim_h, "steps": child["steps"], "exit_code": proc.returncode,
            "wall": wall, "child_wall": child["wall"],
            "peak_MB": peak, "ru_maxrss_children_MB": ru, "rss_start_MB": samples[0][1] if samples else None,
            "rss_end_MB": samples[-1][1] if samples else None,
            "rss_stepping_first_MB": stepping[0][1] if stepping else None,
            "stepping_samples": len(stepping), "growth_MB_per_h": growth_per_h,
            "peak_hour_MB": extrapolated, "csv_MB": child["csv_bytes"] / 2 ** 20,
            "samples": len(samples)}


def _memory_child(args) -> int:
    """The subprocess of ``memory_run``: run, then print what it took as JSON."""
    sc = experiment(stop_time=args.hours * 3600.0, step=args.step)
    csv = Path(args.csv)
    try:
        res = simulate(sc, args.fmu_dir, csv=csv, keep=False)
        size = csv.stat().st_size
    finally:
        if csv.exists():
            csv.unlink()
    print(json.dumps({"VmHWM_kB": _status_kb("self", "VmHWM"),
                      "ru_maxrss_self_kB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                      "wall": res.wall_time, "steps": res.steps, "sim_time": sc.stop_time - sc.start_time,
                      "csv_bytes": size}))
    return 0


# -- the whole benchmark ---------------------------------------------------------------
def _cpu_jiffies():
    """The machine's aggregate CPU times from /proc/stat (user, nice, system, idle, iowait, irq,
    softirq, steal, ...), or None."""
    try:
        with open("/proc/stat") as f:
            return [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None


def machine_load(before, after) -> dict | None:
    """Cores busy (all processes, this one included) and steal between two ``_cpu_jiffies``."""
    if not before or not after:
        return None
    d = [b - a for a, b in zip(before, after)]
    total = sum(d[:8])
    if total <= 0:
        return None
    busy = d[0] + d[1] + d[2] + d[5] + d[6]
    return {"busy_cores": (os.cpu_count() or 1) * busy / total, "steal_pct": 100.0 * d[7] / total}


def machine() -> dict:
    """CPU model, cores, Python and library versions, load."""
    from .result import cpu_model
    cpu = cpu_model()
    versions = {}
    for mod in ("numpy", "scipy", "fmpy", "pythonfmu"):
        try:
            versions[mod] = __import__(mod).__version__
        except Exception:  # noqa: BLE001 - a missing version is not an error here
            versions[mod] = "?"
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {"cpu": cpu, "cores": os.cpu_count(), "usable_cores": usable,
            "python": platform.python_version(), "implementation": platform.python_implementation(),
            "platform": platform.platform(), **versions,
            "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
            "loadavg": os.getloadavg() if hasattr(os, "getloadavg") else None}


def judge(figures: dict) -> list[dict]:
    """Each target with its value, PASS/MISS and by how much (a factor)."""
    out = []
    for key, label, op, limit, unit in TARGETS:
        v = figures.get(key)
        if v is None or not math.isfinite(v):
            out.append({"key": key, "label": label, "value": v, "limit": limit, "unit": unit,
                        "ok": None, "factor": None})
            continue
        if op == ">=":
            ok = v >= limit
            factor = (v / limit) if ok else (limit / v if v > 0 else math.inf)
        else:
            ok = v < limit if op == "<" else v <= limit
            factor = (limit / v if v > 0 else math.inf) if ok else v / limit
        out.append({"key": key, "label": label, "value": v, "limit": limit, "unit": unit, "ok": ok,
                    "factor": factor, "op": op})
    return out


def _subprocess(cmd) -> None:
    """Run a helper (the FMU builds) in a child, so that this process imports the slaves from the
    extracted FMUs, as any host does, and not from the build's staging folder."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    done = subprocess.run(cmd, cwd=str(ROOT), env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:3])} ... failed (exit {done.returncode}):\n{done.stderr[-4000:]}")


def run_benchmark(stop_time: float = 10.0, step: float = 1e-3, quick: bool = False, hours: float = 1.0,
                  fmu_dir=None, ref_method: str = "DOP853", do_profile: bool | None = None,
                  profile_time: float = 1.5, ref_checks: bool = True, repeat: int | None = None,
                  log=None) -> dict:
    """Every measurement of the benchmark; returns the figures (see ``report``).

    ``repeat``: timed runs of 1, 2 and the floor (default 3, 1 with ``quick``).
    """
    repeat = (1 if quick else 3) if repeat is None else repeat
    log = log or (lambda msg: None)
    figs: dict = {"machine": machine(), "quick": quick}
    sc = experiment(stop_time, step, quick)
    figs["experiment"] = {"name": "fig7 zero-power, F_step = 20 N", "stop_time": sc.stop_time, "step": sc.step,
                          "t_step": sc.parameters["disturbance.t_step"], "steps": _n_steps(sc)}
    with tempfile.TemporaryDirectory(prefix="cosim_bench_") as tmp:
        tmp = Path(tmp)
        from .floor import counts

        if fmu_dir is None:
            log("building the FMUs from this checkout ...")
            fmu_dir = tmp / "fmus"
            _subprocess([sys.executable, "-m", "build_fmu", "--out", str(fmu_dir)])
        fmu_dir = Path(fmu_dir).resolve()    # the floor is built in a child that runs in ROOT
        log("building the floor FMUs ...")
        floor_dir = tmp / "floor"
        _subprocess([sys.executable, "-c", "import sys; from cosim.bench.floor import build_floor; "
                     "build_floor(sys.argv[1], sys.argv[2])", str(fmu_dir), str(floor_dir)])
        figs["fmu_dir"] = str(fmu_dir)
        figs["interfaces"] = {inst: counts(p) for inst, p in fmu_paths(fmu_dir).items()}
        figs["floor_interfaces"] = {inst: counts(p) for inst, p in fmu_paths(floor_dir).items()}

        # warm-up: imports, first instantiation and the controller's first designs, out of the timings
        warm = experiment(0.01, step)
        simulate(warm, fmu_dir)
        simulate(warm, floor_dir)
        run_python(warm)

        # the three timed runs, interleaved, `repeat` times; the fastest of each counts (as timeit does),
        # so that a burst of load from another process on the machine spoils one repeat, not the figure
        jiffies0 = _cpu_jiffies()
        walls: dict = {"FMUs": [], "Python": [], "floor": []}
        best: dict = {}
        for i in range(max(1, repeat)):
            log(f"run {i + 1} of {repeat}: 1: FMUs by the master, {sc.stop_time:g} s; 2: plain Python; floor ...")
            for r in (run_master(sc, fmu_dir), run_python(sc), run_master(sc, floor_dir, "floor")):
                walls[r.name].append(r.wall)
                if r.name not in best or r.wall < best[r.name].wall:
                    best[r.name] = r
        fmu, py, floor = best["FMUs"], best["Python"], best["floor"]
        figs["repeats"] = walls
        py_i = run_python(sc, instrument=True)
        log("instrumented loop on the FMUs and on the floor ...")
        ins = instrumented_run(sc, fmu_dir)
        ins_floor = instrumented_run(sc, floor_dir)
        figs["machine"]["during_timing"] = machine_load(jiffies0, _cpu_jiffies())
        log(f"3: reference ({ref_method}, rtol 1e-10) ...")
        ref = run_reference(sc, 1e-10, ref_method)
        log("   convergence checks: rtol 1e-8, step bound h/10, the other method ...")
        checks = [run_reference(sc, 1e-8, ref_method), run_reference(sc, 1e-10, ref_method, substeps=10)]
        if ref_checks:
            checks.append(run_reference(sc, 1e-10, "Radau" if ref_method == "DOP853" else "DOP853"))

        figs["runs"] = {r.name: {"wall": r.wall, "cpu": r.cpu, "steps": r.steps, "sim_time": r.sim_time,
                                 "rtf": r.rtf, "us_per_step": r.us_per_step, **r.extra}
                        for r in (fmu, py, floor, ref, *checks)}
        figs["rtf_fmu"], figs["rtf_python"], figs["rtf_floor"] = fmu.rtf, py.rtf, floor.rtf
        figs["ratio_fmu_python"] = fmu.wall / py.wall
        figs["ratio_fmu_floor"] = fmu.wall / floor.wall
        figs["ratio_fmu_python_cpu"] = fmu.cpu / py.cpu
        figs["ratio_fmu_floor_cpu"] = fmu.cpu / floor.cpu
        for key, d in (("fmu", ins), ("floor", ins_floor)):
            figs[f"rtf_{key}_stepping"] = sc.step / (1e-6 * d["mean_us"]["step"])
            figs[f"rtf_{key}_stepping_median"] = sc.step / (1e-6 * d["median_us"]["step"])
        figs["python_us"] = py_i.extra["us"]
        figs["instrumented"] = {k: v for k, v in ins.items() if k not in ("t", "gaps", "currents")}
        figs["instrumented_floor"] = {k: v for k, v in ins_floor.items() if k not in ("t", "gaps", "currents")}
        figs["instrumented_matches_master"] = float(max(np.max(np.abs(ins["gaps"] - fmu.gaps)),
                                                        np.max(np.abs(ins["currents"] - fmu.currents))))
        e1, e2, e12 = errors(fmu, ref), errors(py, ref), errors(fmu, py)
        figs["err_fmu_ref"], figs["err_python_ref"], figs["err_fmu_python"] = e1, e2, e12
        figs["reference"] = ref.name
        figs["err_ref_checks"] = {c.name: errors(c, ref) for c in checks}
        figs["gap_err_fmu"], figs["current_err_fmu"] = e1["gap"], e1["current"]
        figs["gap_range"] = [float(fmu.gaps.min()), float(fmu.gaps.max())]
        figs["current_range"] = [float(fmu.currents.min()), float(fmu.currents.max())]

        if hours > 0:
            log(f"memory: {hours:g} simulated hours streamed to CSV in a subprocess (long) ...")
            mem = memory_run(fmu_dir, hours, tmp, quick)
            figs["memory"] = mem
            figs["peak_rss_hour_MB"] = mem["peak_hour_MB"]
        figs["targets"] = judge(figs)
        missed = any(t["ok"] is False for t in figs["targets"])
        if do_profile or (do_profile is None and missed):
            log("profile ...")
            figs["profile"] = profile(experiment(min(profile_time, sc.stop_time), step, quick), fmu_dir)
    figs["machine"]["loadavg_end"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    return figs


# -- the printout ------------------------------------------------------------------------
def _fmt_target(t: dict) -> str:
    v, unit = t["value"], t["unit"]
    if t["ok"] is None:
        return f"  ----  {t['label']}: not measured"
    vs = f"{v:.3g} {unit}" if unit != "x" else f"{v:.3g}x"
    ls = f"{t['limit']:g} {unit}" if unit != "x" else f"{t['limit']:g}x"
    if t["ok"]:
        how = f"margin {t['factor']:.3g}x"
    elif t["op"] == ">=":
        how = f"MISSED by a factor {t['factor']:.3g} (needs {t['factor']:.3g}x faster)"
    else:
        how = f"MISSED by a factor {t['factor']:.3g} ({vs} is {t['factor']:.3g}x the limit)"
    return f"  {'PASS' if t['ok'] else 'MISS'}  {t['label']}: {vs} {t['op']} {ls} -- {how}"


def report(f: dict) -> str:
    """The printout of the figures ``run_benchmark`` gave."""
    m, ex = f["machine"], f["experiment"]
    L = []
    add = L.append
    add("maglev co-simulation benchmark" + ("  [--quick smoke run: figures not representative]" if f["quick"] else ""))
    add("=" * 78)
    add(f"machine: {m['cpu']}, {m['cores']} cores ({m['usable_cores']} usable); {m['platform']}")
    add(f"         {m['implementation']} {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}, "
        f"fmpy {m['fmpy']}, pythonfmu {m['pythonfmu']}; OPENBLAS_CORETYPE={m['OPENBLAS_CORETYPE']}")
    la0, la1 = m.get("loadavg"), m.get("loadavg_end")
    if la0:
        add(f"         load average at start {la0[0]:.2f} {la0[1]:.2f} {la0[2]:.2f}"
            + (f", at end {la1[0]:.2f} {la1[1]:.2f} {la1[2]:.2f}" if la1 else ""))
    lt = m.get("during_timing")
    if lt:
        add(f"         during the timed runs (1, 2, floor, instrumented): {lt['busy_cores']:.2f} of {m['cores']} cores "
            f"busy (this benchmark keeps 1 busy), steal {lt['steal_pct']:.1f} %")
    add(f"experiment: {ex['name']} (step at t = {ex['t_step']:g} s), {ex['stop_time']:g} s simulated, "
        f"communication step {1e3 * ex['step']:g} ms = {ex['steps']} steps, Gauss-Seidel")
    for inst, c in f["interfaces"].items():
        fl = f["floor_interfaces"][inst]
        same = "same as the floor's" if fl == c else f"FLOOR DIFFERS: {fl}"
        add(f"  {inst:11s} {', '.join(f'{v} {k}' for k, v in c.items())}  ({same})")
    add("")
    add("Speed (end to end: instantiation, initialisation, stepping, recording)")
    add(f"  {'run':38s} {'wall s':>8s} {'CPU s':>8s} {'us/step':>9s} {'RTF':>8s}")
    for name, r in f["runs"].items():
        add(f"  {name:38s} {r['wall']:8.3f} {r['cpu']:8.3f} {r['us_per_step']:9.1f} {r['rtf']:8.3f}")
    busy = [name for name, r in f["runs"].items() if r["wall"] > 1.15 * r["cpu"] and r["wall"] > 0.5]
    if busy:
        add(f"  WARNING: wall time exceeds CPU time by more than 15 % in {', '.join(busy)}: the machine was busy "
            f"(see the load average); those wall figures are pessimistic")
    rep = f["repeats"]
    add(f"  FMUs, Python, floor: fastest of {len(rep['FMUs'])} interleaved runs; all walls [s]: "
        + "; ".join(f"{k} " + " ".join(f"{w:.3f}" for w in v) for k, v in rep.items()))
    add(f"  ratio FMUs / Python (what FMI and the slaves cost): {f['ratio_fmu_python']:.2f}x  "
        f"(+{f['runs']['FMUs']['us_per_step'] - f['runs']['Python']['us_per_step']:.0f} us per step); "
        f"by CPU time {f['ratio_fmu_python_cpu']:.2f}x")
    add(f"  ratio FMUs / floor: {f['ratio_fmu_floor']:.2f}x (by CPU time {f['ratio_fmu_floor_cpu']:.2f}x);  "
        f"floor / Python: {f['runs']['floor']['wall'] / f['runs']['Python']['wall']:.2f}x")
    add(f"  stepping only (instrumented loop below): FMUs {f['rtf_fmu_stepping']:.3f}x real time by the mean step, "
        f"{f['rtf_fmu_stepping_median']:.3f}x by the median; floor {f['rtf_floor_stepping']:.3f}x, "
        f"{f['rtf_floor_stepping_median']:.3f}x")
    py = f["python_us"]
    add(f"  plain Python per step (perf_counter instrumented run): disturbance {py['disturbance']:.1f} us, "
        f"controller {py['controller']:.1f} us, plant {py['plant']:.1f} us (steps and outputs)")
    add("")
    ins, insf = f["instrumented"], f["instrumented_floor"]
    add("Per communication step, by call (the master's own loop with a call hook, cosim.engine.hooks;")
    add(f"  perf_counter around each call, one call costs {ins['perf_counter_us']:.3f} us; with the hook it gives the")
    add(f"  master's results to {f['instrumented_matches_master']:.3g} m / A)")
    add(f"  {'us per step':28s} {'FMUs mean':>10s} {'median':>8s} {'floor mean':>11s} {'median':>8s} {'model':>8s}")
    for key in ins["mean_us"]:
        a, am = ins["mean_us"][key], ins["median_us"][key]
        b, bm = insf["mean_us"][key], insf["median_us"][key]
        add(f"  {key:28s} {a:10.1f} {am:8.1f} {b:11.1f} {bm:8.1f} {a - b:8.1f}")
    xa, xb = exchange_us(ins["mean_us"]), exchange_us(insf["mean_us"])
    add(f"  {'master exchange (get+set+in)':28s} {xa:10.1f} {'':8s} {xb:11.1f} {'':8s} {xa - xb:8.1f}")
    add("  ('model' = FMUs - floor: what the project's own Python costs in that call)")
    add("")
    add("Accuracy: largest difference over all points and poles")
    gr, cr = f["gap_range"], f["current_range"]
    add(f"  (gaps span {1e3 * gr[0]:.3f} .. {1e3 * gr[1]:.3f} mm, currents {cr[0]:.3f} .. {cr[1]:.3f} A)")
    def err_line(label, e):
        add(f"  {label:38s} gap {e['gap']:.3e} m (t = {e['gap_t']:.3f} s, pole {e['gap_pole']}),  "
            f"current {e['current']:.3e} A (t = {e['current_t']:.3f} s, pole {e['current_pole']})")

    add(f"  reference = {f['reference']}")
    err_line("FMUs vs reference", f["err_fmu_ref"])
    err_line("Python vs reference", f["err_python_ref"])
    err_line("FMUs vs Python", f["err_fmu_python"])
    for name, e in f["err_ref_checks"].items():
        err_line(name.replace("reference ", "ref ") + " vs ref", e)
    ref = f["runs"][f["reference"]]
    add(f"  reference: atol = rtol * typical state magnitude (cosim.bench.state_scales), "
        f"{ref['nfev']} derivative evaluations ({ref['nfev'] / max(1, ref['steps']):.0f} per 1 ms sample)")
    add("")
    mem = f.get("memory")
    if mem:
        add(f"Memory: {mem['hours']:g} simulated hours ({mem['steps']} steps) streamed to CSV "
            f"({mem['csv_MB']:.0f} MB), keep=False, in a subprocess")
        add(f"  peak RSS (child's VmHWM) {mem['peak_MB']:.1f} MB; ru_maxrss of children {mem['ru_maxrss_children_MB']:.1f} MB")
        if mem["stepping_samples"]:
            add(f"  RSS sampled every 1 s: {mem['stepping_samples']} samples while stepping, from "
                f"{mem['rss_stepping_first_MB']:.1f} MB to {mem['rss_end_MB']:.1f} MB; "
                f"fitted growth {mem['growth_MB_per_h']:.2f} MB per simulated hour")
        else:
            add("  RSS growth not measurable: the run is too short to sample while stepping")
        add(f"  run took {mem['wall']:.0f} s wall ({mem['hours'] * 3600 / mem['child_wall']:.3f}x real time with CSV)")
        if mem.get("exit_code"):
            add(f"  (the child exited with status {mem['exit_code']} after printing its figures)")
        if mem["hours"] < 1.0:
            add(f"  SHORTENED RUN: one-hour peak extrapolated linearly: {mem['peak_hour_MB']:.1f} MB")
    else:
        add("Memory: not measured (--hours 0)")
    add("")
    add("Targets")
    for t in f["targets"]:
        add(_fmt_target(t))
    prof = f.get("profile")
    if prof:
        add("")
        add(f"Where the time goes: cProfile of simulate() over {prof['sim_time']:g} s ({prof['steps']} steps), "
            f"{prof['total']:.2f} s profiled")
        add("  (cProfile inflates the cost of small Python calls; read it for proportions)")
        add(f"  own time per source file:")
        for name, tt in prof["per_file"][:12]:
            add(f"    {100 * tt / prof['total']:5.1f} %  {1e6 * tt / max(1, prof['steps']):7.1f} us/step  {name}")
        if prof.get("slaves"):
            add("  each slave's doStep (cumulative, profiled), split into the model's compute() and the")
            add("  state snapshot fmu_src/fmi_slave.py takes before every step for a rollback (_step_snapshot):")
            for name, d in sorted(prof["slaves"].items(), key=lambda kv: -kv[1].get("do_step", 0.0)):
                ds = d.get("do_step", 0.0)
                if ds <= 0:
                    continue
                cp, sn = d.get("compute", 0.0), d.get("_step_snapshot", 0.0)
                add(f"    {name:31s} doStep {1e6 * ds / max(1, prof['steps']):6.1f} us/step: compute {100 * cp / ds:4.1f} %, "
                    f"snapshot {100 * sn / ds:4.1f} %, rest {100 * (ds - cp - sn) / ds:4.1f} %")
        add(f"  top functions by own time:")
        add(f"    {'own s':>7s} {'cum s':>7s} {'calls':>9s}  function")
        for tt, ct, nc, name in prof["own"]:
            add(f"    {tt:7.3f} {ct:7.3f} {nc:9d}  {name}")
        add(f"  top functions by cumulative time:")
        for tt, ct, nc, name in prof["cumulative"]:
            add(f"    {tt:7.3f} {ct:7.3f} {nc:9d}  {name}")
    return "\n".join(L)


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke run: 0.3 s, step force at 0.1 s, 3.6 s memory run")
    ap.add_argument("--hours", type=float, default=None,
                    help="simulated hours of the memory run (default 1; 0.001 with --quick; 0: skip)")
    ap.add_argument("--stop-time", type=float, default=10.0, help="simulated seconds of the timed runs")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    ap.add_argument("--fmu-dir", type=given_path, default=None, help="use these FMUs instead of building them from the checkout")
    ap.add_argument("--ref-method", default="DOP853", choices=["DOP853", "Radau"])
    ap.add_argument("--profile", dest="profile", action="store_true", default=None,
                    help="always print the profile (default: when a target is missed)")
    ap.add_argument("--no-profile", dest="profile", action="store_false")
    ap.add_argument("--repeat", type=int, default=None,
                    help="timed runs of 1, 2 and the floor, interleaved; the fastest counts (default 3; 1 with --quick)")
    ap.add_argument("--no-radau", dest="ref_checks", action="store_false",
                    help="skip the cross-check of the reference with the other solve_ivp method")
    ap.add_argument("--json", type=given_path, default=None, help="also write the figures to this JSON file")
    ap.add_argument("--markdown", type=given_path, default=None, metavar="FILE",
                    help="also write the printout, with date, machine and load, to this Markdown file "
                         "(default: docs/results/bench.md; none with --quick)")
    ap.add_argument("--no-markdown", action="store_true", help="write no Markdown result file")
    ap.add_argument("--memory-child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--csv", type=given_path, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.hours is None:
        args.hours = 0.001 if args.quick else 1.0
    if args.repeat is None:
        args.repeat = 1 if args.quick else 3
    if args.memory_child:
        return _memory_child(args)
    from .result import RESULTS, recorded
    md = None if args.no_markdown or (args.quick and args.markdown is None) else \
        (args.markdown or RESULTS / "bench.md")
    with recorded(md, "Benchmark: the FMUs against plain Python and the floor", argv):
        figs = run_benchmark(args.stop_time, args.step, args.quick, args.hours, args.fmu_dir, args.ref_method,
                             args.profile, ref_checks=args.ref_checks, repeat=args.repeat,
                             log=lambda msg: print(msg, file=sys.stderr, flush=True))
        print(report(figs))
    if args.json:
        Path(args.json).write_text(json.dumps(_jsonable(figs), indent=1))
    return 0

