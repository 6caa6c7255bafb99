"""Hooks into the master's loop: one told about every call, one that sees the values in flight,
one called after every communication step.

In the manner of FMPy's ``fmiCallLogger`` (a callable that ``simulate_fmu``
tells about every FMI call), ``cosim.engine.master.simulate`` takes

- ``call_hook(instance, call, t, seconds)``: called after every call the
  master makes on an FMU, with the instance name (``system.wiring.COMPONENTS``),
  the call, the simulated time of the call [s] (None for ``"instantiate"``) and
  its wall-clock duration [s] (``time.perf_counter``). The calls are ``"instantiate"``
  (``"reset"`` instead for an instance lent with ``simulate(fmus=...)`` that ran before), fmpy's names of
  the set-up calls (``"setupExperiment"``, ``"enterInitializationMode"``,
  ``"exitInitializationMode"``), ``"set"`` (variables by name: the
  parameters, and a scheduled input when its value changes), and the loop's
  block calls ``"fmi2DoStep"``, ``"fmi2GetReal"``, ``"fmi2GetInteger"``
  (the recorded outputs) and ``"fmi2SetReal"`` (a connection, reported for its
  destination); for an FMI 3.0 FMU the set-up is ``"enterInitializationMode"`` and
  ``"exitInitializationMode"`` and the block calls are ``"fmi3DoStep"``,
  ``"fmi3GetFloat64"``, ``"fmi3GetInt32"`` and ``"fmi3SetFloat64"``
  (``cosim.engine.fmu.CALLS``); a run with ``scenario.clocked`` adds, for a clocked
  FMU, ``"getIntervalDecimal"`` at initialisation and, at each tick, ``"fmi3EnterEventMode"``
  (not at the first: initialisation ends in Event Mode), ``"fmi3SetClock"``,
  ``"fmi3UpdateDiscreteStates"`` and ``"fmi3EnterStepMode"``, each with the tick's time. The master reports its own stages as instance ``MASTER``:
  ``"initialise"`` (instantiation to the first recorded row, once),
  ``"inputs"`` (the scheduled inputs at a communication point), ``"record"``
  (one row) and ``"step"`` (one whole communication step, everything in it).
- ``exchange_hook(t, src, dst, names, values)``: called for every connection
  block (``system.wiring.blocks``) each time its values go from ``src`` to
  ``dst``, with the time the values are for [s] (the communication point at
  which ``dst`` uses them), the destination's variable names and the values
  as a float64 array that the hook may change in place: ``dst`` gets the
  changed values, ``src``'s recorded outputs stay as they were (a
  measurement fault, noise).
- ``step_hook(steps, t)``: called after every communication step with the
  steps done and the simulated time reached [s]. A ``CosimError`` it raises
  ends the run as an FMU's failure does (rows so far written, the partial
  result on the error); ``TimeLimit`` is one: a wall-clock limit per run.

Without hooks the master's loop runs on the bare ``CheckedFMU`` objects and
links, at no cost; a hook puts a wrapper in their place, so the loop is the
same code with or without it.
"""
from __future__ import annotations

import ctypes
import time

import numpy as np

from .fmu import CheckedFMU, CosimError

#: The instance name under which the master reports its own stages to a call hook.
MASTER = "master"


class TimedFMU:
    """A ``CheckedFMU`` whose calls are timed and told to a call hook; otherwise the same door.

    Parameters
    ----------
    fmu : CheckedFMU
        The instance; every call still goes through it.
    hook : callable (instance, call, t, seconds)
        Told about every call after it returned.
    """

    def __init__(self, fmu: CheckedFMU, hook):
        self.fmu, self.hook, self.name = fmu, hook, fmu.name

    def __getattr__(self, name):        # md, vars, log, link, ...: the FMU's own
        return getattr(self.fmu, name)

    def call(self, method: str, *args, **kwargs):
        t0 = time.perf_counter()
        result = self.fmu.call(method, *args, **kwargs)
        self.hook(self.name, method, self.fmu.time, time.perf_counter() - t0)
        return result

    def set(self, values: dict) -> None:
        if values:
            t0 = time.perf_counter()
            self.fmu.set(values)
            self.hook(self.name, "set", self.fmu.time, time.perf_counter() - t0)

    def read(self, block, kind: str = "Real") -> None:
        t0 = time.perf_counter()
        self.fmu.read(block, kind)
        self.hook(self.name, self.fmu.calls["get_" + kind], self.fmu.time, time.perf_counter() - t0)

    def write(self, block, vals=None, kind: str = "Real") -> None:
        t0 = time.perf_counter()
        self.fmu.write(block, vals, kind)
        self.hook(self.name, self.fmu.calls["set_" + kind], self.fmu.time, time.perf_counter() - t0)

    def do_step(self, t: float, h: float) -> None:
        t0 = time.perf_counter()
        self.fmu.do_step(t, h)
        self.hook(self.name, self.fmu.calls["do_step"], t, time.perf_counter() - t0)


def timed_stage(stage, hook, name: str):
    """``stage(t, ...)`` timed and told to ``hook`` as (MASTER, name, t, seconds)."""
    def run(t, *args):
        t0 = time.perf_counter()
        stage(t, *args)
        hook(MASTER, name, t, time.perf_counter() - t0)
    return run


class TimeLimitExceeded(CosimError):
    """A run went past its wall-clock limit; ``time`` is the simulated time reached [s], ``limit`` [s]."""

    def __init__(self, time_reached: float, limit: float):
        self.limit = limit
        super().__init__(MASTER, "time limit", time_reached,
                         f"the run went past its time limit of {limit:g} s of wall time", [])


class TimeLimit:
    """A step hook that stops a run past ``seconds`` of wall time from its creation.

    Checked at every communication point (one ``time.perf_counter`` call), so a
    run overshoots the limit by at most one step's wall time.

    Parameters
    ----------
    seconds : float
        The limit [s], > 0.
    """

    def __init__(self, seconds: float):
        seconds = float(seconds)
        if not seconds > 0.0:
            raise ValueError(f"a time limit must be > 0 s, got {seconds!r}")
        self.limit = seconds
        self.deadline = time.perf_counter() + seconds

    def __call__(self, steps: int, t: float) -> None:
        if time.perf_counter() > self.deadline:
            raise TimeLimitExceeded(t, self.limit)


class Link:
    """One connection block: the source's output values (a view into its block), sent as they are.

    Parameters
    ----------
    src, dst : str
        Instance names.
    names : tuple of str
        The destination's variables, in the block's order.
    values : ctypes array
        The source's values, a view into the block it reads its outputs into.
    door : CheckedFMU or TimedFMU
        The destination.
    """

    def __init__(self, src: str, dst: str, names, values, door):
        self.src, self.dst, self.names, self.values = src, dst, tuple(names), values
        self.write = door.write
        self.block = door.link(self.names)

    def send(self, t: float) -> None:
        """Set the destination's inputs to the source's values (``t``: the time they are for)."""
        self.write(self.block, self.values)


class InterceptedLink(Link):
    """A ``Link`` whose values pass through an exchange hook on their way (see the module docstring)."""

    def __init__(self, src: str, dst: str, names, values, door, hook):
        super().__init__(src, dst, names, values, door)
        self.hook = hook
        self.source = np.ctypeslib.as_array(values)
        self.flight = (ctypes.c_double * len(self.names))()
        self.in_flight = np.ctypeslib.as_array(self.flight)

    def send(self, t: float) -> None:
        self.in_flight[:] = self.source
        self.hook(t, self.src, self.dst, self.names, self.in_flight)
        self.write(self.block, self.flight)


class GapNoise:
    """An exchange hook that adds the gap sensors' white noise to the gaps the plant sends the
    controller (``Scenario.gap_noise``), then calls ``inner`` (another exchange hook, or None).

    Parameters
    ----------
    rms : float
        Standard deviation of the noise on each gap [m].
    seed : int
        Seed of numpy's default generator: 4 draws (gap1 .. gap4) per exchange, in order.
    inner : callable or None
        An exchange hook the noisy values go on to.
    """

    GAPS = ("gap1", "gap2", "gap3", "gap4")

    def __init__(self, rms: float, seed: int = 0, inner=None):
        self.rms, self.inner = float(rms), inner
        self.rng = np.random.default_rng(seed)

    def __call__(self, t, src, dst, names, values):
        if (src, dst) == ("plant", "controller"):
            idx = [names.index(g) for g in self.GAPS]
            values[idx] += self.rms * self.rng.standard_normal(4)
        if self.inner is not None:
            self.inner(t, src, dst, names, values)
