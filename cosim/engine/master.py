"""The co-simulation master: steps the three FMUs with fmpy and records the results.

``simulate(scenario, fmu_dir)`` instantiates the FMUs named in
``system.wiring``, sets the scenario's parameters and inputs by name, and steps
them with a fixed communication step (default: the controller's Ts), either

- Gauss-Seidel (default): disturbance, controller, plant at each
  communication point, each getting the values its predecessors just
  computed, so the voltages computed from the samples at t act over
  [t, t + h]; or
- Jacobi: all values exchanged first, then every FMU stepped, so the plant
  gets the voltages one step late.
The controller's default ``delay_steps`` (auto) finds which from its
measurements (``maglev.timing``).

FMI 2.0 and FMI 3.0 co-simulation FMUs run alike, mixed as the folder holds them
(``cosim.engine.fmu.CheckedFMU``). With ``scenario.clocked`` the master drives the
FMUs' input clocks (FMI 3.0, Event Mode: the native FMI 3.0 controller's sample
clock, whose interval is its Ts, read with fmi3GetIntervalDecimal at initialisation):
such an FMU is instantiated with ``eventModeUsed = true``, and at each tick, in its
place in the order, the master enters its Event Mode, activates the clock, updates
the discrete states (the controller samples), reads its outputs, hands them on and
returns it to Step Mode; between ticks every FMU steps at the communication step,
which must divide the interval (multi-rate: the plant at 0.25 ms, the controller
sampling at 1 ms), and the clocked FMU's doStep only advances its time.

Before anything is loaded, ``validate_scenario`` checks the scenario against
the FMUs' modelDescription.xml: an unknown instance or variable, a value of
the wrong type, an input that a connection drives, or a step the controller
does not serve (``maglev.timing.served_steps``) raises ``ScenarioError`` saying which and
what is allowed.

Results are streamed to a CSV file in fmpy's layout (``fmpy.util.read_csv``
reads it back) and, unless ``keep=False``, returned as a structured array.
An FMU that fails stops the run: the rows up to that point are written and
``CosimError`` (naming the FMU, the call, the time and the FMU's log) is
raised, with the partial ``Result`` as its ``result`` attribute.

Optional hooks (``cosim.engine.hooks``) see inside the loop without copying
it: ``call_hook`` is told about every call on every FMU with its duration
(the benchmark's per-call timings), ``exchange_hook`` sees, and may change,
the values of every connection on their way (measurement faults), and
``step_hook`` is called after every communication step and may stop the run
(``hooks.TimeLimit``: a wall-clock limit).

Reuse: ``simulate(..., fmus=...)`` runs on instances the caller made and
keeps (``CheckedFMU``, one per instance of ``system.wiring.ORDER``), as a
sweep's worker does from case to case. The master resets an instance that
has run before (fmi2Reset: back to the state just after fmi2Instantiate,
FMI 2.0 section 2.1.6; its log emptied), then sets it up and steps it exactly
as a fresh one, and does not free it: the caller does. A reset instance gives
the fresh instance's result bit for bit (``tests/test_sweep.py``).
"""
from __future__ import annotations

import ctypes
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from maglev.timing import GAUSS_SEIDEL
from system.scenario import Scenario, schedule, value_at
from system.wiring import ORDER, blocks, fmu_paths

from .fmu import CheckedFMU, CosimError, run_tick
from .hooks import MASTER, GapNoise, InterceptedLink, Link, TimedFMU, timed_stage
from .record import Recorder
from .validation import validate_scenario


@dataclass
class Result:
    """What a run gave.

    Attributes
    ----------
    scenario : Scenario
    data : numpy.recarray or None
        One row per communication point, columns "time" and "instance.variable"
        (every output, then the scheduled inputs); None with ``keep=False``.
    csv : Path or None
        The CSV file written.
    wall_time : float
        Wall-clock time of the run [s], instantiation to freeing.
    steps : int
        Communication steps completed.
    logs : dict
        Instance -> the messages its FMU logged (``CheckedFMU.log``).
    engine : str
        What ran it: "master", or with ``cosim.runner.simulate`` "runner" (the C engine) or
        "master: <why the runner could not>".
    """

    scenario: Scenario
    data: np.ndarray | None
    csv: Path | None
    wall_time: float = 0.0
    steps: int = 0
    logs: dict = field(default_factory=dict)
    engine: str = "master"

    def __getitem__(self, name):
        return self.data[name]


def simulate(scenario: Scenario, fmu_dir, csv=None, keep: bool = True, progress: bool = False,
             *, call_hook=None, exchange_hook=None, step_hook=None, fmus=None) -> Result:
    """Co-simulate ``scenario`` with the FMUs in ``fmu_dir``; see the module docstring.

    Parameters
    ----------
    scenario : Scenario
        Checked first (``validate_scenario``): a misspelt name or a value of the
        wrong type raises ``ScenarioError`` before any FMU is loaded.
    fmu_dir : path
        Folder of the FMUs (``system.wiring.fmu_paths``).
    csv : path, optional
        Stream every row to this CSV file.
    keep : bool
        Return the rows in ``Result.data``.
    progress : bool
        Print the progress to stderr every 10 %.
    call_hook, exchange_hook, step_hook : callables, optional
        See ``cosim.engine.hooks``. ``step_hook(steps, t)`` is called after each
        communication step (steps done, simulated time reached [s]); a
        ``CosimError`` it raises ends the run as an FMU's failure does.
    fmus : dict, optional
        Instance name -> an instantiated ``CheckedFMU`` of that instance's FMU in
        ``fmu_dir``, for every instance of ``system.wiring.ORDER``: run on these
        (reset first if they ran before) and leave them alive; see the module
        docstring. None: instantiate the FMUs and free them at the end.
    """
    validate_scenario(scenario, fmu_dir)
    csv = Path(csv) if csv is not None else None
    wall0 = time.perf_counter()
    if scenario.gap_noise:
        exchange_hook = GapNoise(scenario.gap_noise, scenario.noise_seed, exchange_hook)
    loop = _Loop(scenario, fmu_dir, call_hook, exchange_hook, fmus)
    rec = None
    done, error = 0, None
    try:
        rec = loop.start(csv, keep)
        h, t0, n = loop.h, scenario.start_time, loop.n_steps
        advance = loop.advance
        watch = _watch(_Progress(scenario, n) if progress else None, step_hook)
        for k in range(n):
            advance(t0 + k * h, h)
            done = k + 1
            if watch is not None:
                watch(done, t0 + done * h)
    except CosimError as err:
        error = err
    finally:
        data = rec.close() if rec is not None else None
        loop.free()
    result = Result(scenario, data, csv, time.perf_counter() - wall0, done, loop.logs())
    if error is not None:
        error.result = result
        raise error
    return result


def _watch(*calls):
    """What the loop calls after each step: None, the one callable given, or one calling each in turn."""
    calls = [c for c in calls if c is not None]
    if len(calls) <= 1:
        return calls[0] if calls else None

    def every(done: int, t: float) -> None:
        for c in calls:
            c(done, t)
    return every


def _lent(fmus, paths) -> dict:
    """Check the caller's instances (``simulate(fmus=...)``); returns them as a dict in ORDER."""
    if not isinstance(fmus, dict) or set(fmus) != set(ORDER):
        got = sorted(fmus) if isinstance(fmus, dict) else type(fmus).__name__
        raise ValueError(f"fmus must map every instance {', '.join(ORDER)} to a CheckedFMU; got {got}")
    for inst in ORDER:
        f = fmus[inst]
        if not isinstance(f, CheckedFMU):
            raise ValueError(f"fmus[{inst!r}] is a {type(f).__name__}, not a CheckedFMU")
        if f.name != inst or Path(f.path).name != Path(paths[inst]).name:
            raise ValueError(f"fmus[{inst!r}] is instance {f.name!r} of {Path(f.path).name}; "
                             f"{inst!r} needs {Path(paths[inst]).name}")
        if not f._alive:
            raise ValueError(f"fmus[{inst!r}] has been freed")
    return {inst: fmus[inst] for inst in ORDER}


class _Progress:
    """Prints '<name>: 30 % (t = ... s of ... s)' to stderr every 10 % of the steps."""

    def __init__(self, scenario: Scenario, n: int):
        self.scenario, self.n, self.next = scenario, n, 0.1

    def __call__(self, done: int, t: float) -> None:
        if done / self.n >= self.next:
            print(f"  {self.scenario.name}: {100 * done / self.n:3.0f} % "
                  f"(t = {t:.3f} s of {self.scenario.stop_time:g} s)", file=sys.stderr)
            self.next += 0.1


class _Loop:
    """The FMUs of one run, instantiated, initialised and wired: what a communication step does.

    ``self.fmus`` are the ``CheckedFMU`` instances, ``self.doors`` what the loop
    calls them through (the same, or ``TimedFMU`` wrappers with a call hook);
    ``self.lent`` the caller's instances (``simulate(fmus=...)``) or None.
    """

    def __init__(self, scenario: Scenario, fmu_dir, call_hook=None, exchange_hook=None, fmus=None):
        self.scenario, self.paths = scenario, fmu_paths(fmu_dir)
        self.lent = None if fmus is None else _lent(fmus, self.paths)
        self.call_hook, self.exchange_hook = call_hook, exchange_hook
        self.fmus: dict[str, CheckedFMU] = {}
        self.doors: dict = {}
        gs = scenario.order == GAUSS_SEIDEL
        self.clocked = bool(getattr(scenario, "clocked", False))
        if self.clocked:
            self.advance = self.step_gauss_seidel_clocked if gs else self.step_jacobi_clocked
        else:
            self.advance = self.step_gauss_seidel if gs else self.step_jacobi
        if call_hook is not None:       # the same stages, timed
            self.apply_inputs = timed_stage(self.apply_inputs, call_hook, "inputs")
            self.record = timed_stage(self.record, call_hook, "record")
            self.advance = timed_stage(self.advance, call_hook, "step")

    # -- set-up ----------------------------------------------------------------------------
    def start(self, csv: Path | None, keep: bool) -> Recorder:
        """Instantiate and initialise the FMUs, wire them, exchange and record the first row."""
        sc, hook = self.scenario, self.call_hook
        t = sc.start_time
        t_start = time.perf_counter()
        for inst in ORDER:
            t0 = time.perf_counter()
            if self.lent is None:
                f = CheckedFMU(self.paths[inst], inst, event_mode=self.clocked and _has_clock(self.paths[inst]))
                what = "instantiate"
            else:
                f, what = self.lent[inst], _renew(self.lent[inst])
                if f.event_mode != (self.clocked and bool(f.clocks)):
                    raise ValueError(f"fmus[{inst!r}] was instantiated with event_mode={f.event_mode}; a run "
                                     f"with clocked={self.clocked} needs event_mode={not f.event_mode}")
            self.fmus[inst] = f
            self.doors[inst] = f if hook is None else TimedFMU(f, hook)
            if hook is not None and what is not None:
                hook(inst, what, None, time.perf_counter() - t0)
        params: dict = {inst: {} for inst in ORDER}
        for name, value in sc.parameters.items():
            inst, _, var = name.partition(".")
            params[inst][var] = value
        #: scheduled inputs: (door, variable, schedule), their present values, recorded
        self.inputs = []
        for name, value in sc.inputs.items():
            inst, _, var = name.partition(".")
            self.inputs.append((self.doors[inst], var, schedule(value)))
        self.input_values = [None] * len(self.inputs)
        self.input_row = np.zeros(len(self.inputs))
        self.h = float(sc.step if sc.step is not None else
                       params["controller"].get("Ts", self.fmus["controller"].vars["Ts"].start))
        self.n_steps = max(0, round((sc.stop_time - sc.start_time) / self.h))
        for inst, door in self.doors.items():
            self.fmus[inst].time = t
            for method, kwargs in self.fmus[inst].initialization_calls(t, sc.stop_time):
                door.call(method, **kwargs)
            door.set(params[inst])
            door.set({var: value_at(s, t) for d, var, s in self.inputs if d is door})
        #: instances whose clocks the master ticks, and every how many steps
        self.tick_every = {}
        for inst, f in self.fmus.items():
            if f.event_mode:
                self.tick_every[inst] = _steps_per_tick(f, self.doors[inst].call, self.h)
        self._k = 0
        for door in self.doors.values():
            door.call("exitInitializationMode")
        rec = Recorder(self._wire(), csv, keep)
        self.rec = rec
        for door, out, _ in self.chain:
            door.read(out)
        for door, block in self.integer_outputs:
            door.read(block, "Integer")
        for link in self.links:
            link.send(t)
        self.apply_inputs(t)
        self.record(t)
        if hook is not None:
            hook(MASTER, "initialise", t, time.perf_counter() - t_start)
        return rec

    def _wire(self) -> list:
        """Output blocks, links and the row layout; returns the columns."""
        columns = ["time"]
        outputs, self.integer_outputs, self.segments = {}, [], []
        for inst, f in self.fmus.items():
            reals = f.variables("output", "Real")
            ints = [n for n in f.variables("output") if f.kind(n) != "Real"]
            outputs[inst] = reals, f.link(reals)
            self._segment(outputs[inst][1][1], len(columns))
            columns += [f"{inst}.{n}" for n in reals]
            if ints:
                block = f.link(ints, "Integer")
                self.integer_outputs.append((self.doors[inst], block))
                self._segment(block[1], len(columns))
                columns += [f"{inst}.{n}" for n in ints]
        self.segments.append((len(columns), len(columns) + len(self.inputs), self.input_row))
        columns += [f"{door.name}.{var}" for door, var, _ in self.inputs]
        self.links, sends = [], {inst: [] for inst in ORDER}
        for src, dst, pairs in blocks():
            names, (_, values) = outputs[src]
            first = names.index(pairs[0][0])
            if [p[0] for p in pairs] != names[first:first + len(pairs)]:
                raise ValueError(f"connections {src} -> {dst} are not a contiguous run of {src}'s outputs")
            view = (ctypes.c_double * len(pairs)).from_buffer(values, first * ctypes.sizeof(ctypes.c_double))
            args = (src, dst, [p[1] for p in pairs], view, self.doors[dst])
            link = Link(*args) if self.exchange_hook is None else InterceptedLink(*args, self.exchange_hook)
            self.links.append(link)
            sends[src].append(link)
        #: per instance in ORDER: (door, its Real output block, the links it feeds)
        self.chain = [(self.doors[inst], outputs[inst][1], sends[inst]) for inst in ORDER]
        #: the same with, for a clocked instance, every how many steps it ticks (else 0)
        self.clocked_chain = [(d, out, links, self.tick_every.get(inst, 0), self.fmus[inst])
                              for inst, (d, out, links) in zip(ORDER, self.chain)]
        return columns

    def _segment(self, values, start: int) -> None:
        self.segments.append((start, start + len(values), np.ctypeslib.as_array(values)))

    # -- a communication step --------------------------------------------------------------
    def apply_inputs(self, t: float) -> None:
        """Set each scheduled input whose value at ``t`` differs from the one it has."""
        for j, (door, var, s) in enumerate(self.inputs):
            v = value_at(s, t)
            if v != self.input_values[j]:
                door.set({var: v})
                self.input_values[j] = v
                self.input_row[j] = v

    def record(self, t: float) -> None:
        """One row: ``t``, every output, the scheduled inputs."""
        row = self.rec.row()
        row[0] = t
        for a, b, values in self.segments:
            row[a:b] = values

    def step_gauss_seidel(self, t: float, h: float) -> None:
        """Step each FMU in ORDER over [t, t + h], each handing its outputs on at once."""
        self.apply_inputs(t)
        for door, out, links in self.chain:
            door.do_step(t, h)
            door.read(out)
            for link in links:
                link.send(t + h)
        for door, block in self.integer_outputs:
            door.read(block, "Integer")
        self.record(t + h)

    def step_jacobi(self, t: float, h: float) -> None:
        """Step every FMU over [t, t + h] with the values of t, then exchange."""
        self.apply_inputs(t)
        self._jacobi(t, h)

    def _jacobi(self, t: float, h: float) -> None:
        """Jacobi's step after the inputs: every FMU stepped, then every value exchanged, recorded."""
        for door, _, _ in self.chain:
            door.do_step(t, h)
        for door, out, _ in self.chain:
            door.read(out)
        for _, _, links in self.chain:
            for link in links:
                link.send(t + h)
        for door, block in self.integer_outputs:
            door.read(block, "Integer")
        self.record(t + h)

    @staticmethod
    def _tick(door, fmu: CheckedFMU, t: float) -> None:
        """One tick of ``fmu``'s clocks at ``t``, through its door."""
        fmu.time = t
        run_tick(door, fmu)

    def step_gauss_seidel_clocked(self, t: float, h: float) -> None:
        """Gauss-Seidel with the clocks driven: a clocked FMU, at a tick, ticks (Event Mode, the
        clock, the discrete states, Step Mode) and hands its outputs on before its doStep; between
        ticks it only steps (its outputs hold, the destinations keep the values they have)."""
        k = self._k
        self._k += 1
        self.apply_inputs(t)
        for door, out, links, every, fmu in self.clocked_chain:
            if not every:
                door.do_step(t, h)
                _hand_on(door, out, links, t + h)
                continue
            if k % every == 0:
                self._tick(door, fmu, t)
                _hand_on(door, out, links, t + h)
            door.do_step(t, h)
        for door, block in self.integer_outputs:
            door.read(block, "Integer")
        self.record(t + h)

    def step_jacobi_clocked(self, t: float, h: float) -> None:
        """Jacobi with the clocks driven: the clocked FMUs tick (at a tick) on the values of t, then
        every FMU steps over [t, t + h], then all values are exchanged."""
        k = self._k
        self._k += 1
        self.apply_inputs(t)
        for door, _, _, every, fmu in self.clocked_chain:
            if every and k % every == 0:
                self._tick(door, fmu, t)
        self._jacobi(t, h)

    # -- the end ----------------------------------------------------------------------------
    def free(self) -> None:
        """Free the instances the loop made; the caller's (``self.lent``) stay alive."""
        if self.lent is None:
            for f in self.fmus.values():
                f.free()

    def logs(self) -> dict:
        return {inst: list(f.log) for inst, f in self.fmus.items()}


def _hand_on(door, out, links, t: float) -> None:
    """Read ``door``'s Real outputs into ``out`` and send them on every link it feeds (for ``t``)."""
    door.read(out)
    for link in links:
        link.send(t)


def _has_clock(path) -> bool:
    """Has the FMU at ``path`` an input clock (FMI 3.0)?"""
    from fmpy import read_model_description

    from .fmu import input_clocks
    return bool(input_clocks(read_model_description(str(path))))


def _steps_per_tick(f: CheckedFMU, call, h: float) -> int:
    """Communication steps of ``h`` per tick of ``f``'s input clock (its interval, from the FMU
    in Initialization Mode, through ``call``: the door, so a call hook sees it); the interval
    must be a whole number of steps (``validate_scenario`` checks it with the parameters)."""
    (interval,) = f.clock_intervals(call)
    n = round(interval / h)
    if n < 1 or abs(n * h - interval) > 1e-9 * interval:
        raise CosimError(f.name, "getIntervalDecimal", f.time,
                         f"the clock interval {interval!r} s is not a whole number of communication steps "
                         f"of {h!r} s", f.log)
    return n


def _renew(f: CheckedFMU):
    """Make a lent instance ready to be set up: fmi2Reset if it was set up before.

    An instance that has been set up has a ``time``; one just instantiated has
    None and is used as it is. Returns "reset" or None (nothing done).
    """
    if f.time is None:
        return None
    f.log.clear()
    f.call("reset")
    f.time = None
    return "reset"
