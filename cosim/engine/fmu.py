"""One FMU instance behind one checked door, FMI 2.0 or FMI 3.0 co-simulation.

Every call into an FMU goes through ``CheckedFMU.call``: it runs the fmpy call,
and when the FMU answers with an error (or fatal or discard) status, or the
call raises, it raises ``CosimError`` naming the FMU, the call, the simulated
time and the FMU's own log messages. Warnings are kept in the log.

The FMI version is read from the FMU's modelDescription.xml: an FMI 2.0 FMU is driven
through fmpy's ``FMU2Slave``, an FMI 3.0 one through ``FMU3Slave``. What the master needs
is the same for both and is asked of ``CheckedFMU`` in words of neither version: the
variables' kinds (``kind``: Real, Integer, Boolean, String, Clock), the set-up calls
(``initialization_calls``), the block calls (``read``, ``write``, ``do_step``; ``CALLS``
names them as the version does, for a call hook) and the FMU state (``get_state``,
``set_state``, ``free_state``, ``serialize_state``, ``deserialize_state``). An FMI 3.0
FMU instantiated with ``event_mode=True`` (``eventModeUsed``) is driven through its clocks
(``tick``).
"""
from __future__ import annotations

import ctypes
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64

_LABELS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]
_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


def exit_process(code: int = 0) -> None:
    """Leave the process with ``code`` without running the interpreter's exit handlers.

    pythonfmu 0.7.0's library registers a destructor that runs at process
    exit and reads memory that is already freed (valgrind shows it for every
    host); a process that has loaded one of its FMUs then may crash after all its
    work is done ("corrupted double-linked list", SIGABRT or SIGSEGV): measured 1 of
    60 Python processes, 13 of 40 fmusim runs with LD_PRELOAD of libpython
    (scripts/exit_crash_rate.py, docs/hosts.md). The
    command-line entry points and the test session end through here, after
    flushing their output, so their exit status is the one they meant.
    """
    import os
    import sys
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            pass
    os._exit(int(code))


class CosimError(RuntimeError):
    """An FMU refused a call. Attributes: fmu, call, time, log (list of str), and ``result``: the
    partial ``cosim.engine.master.Result`` (the rows up to the failure) when the master raised it."""

    result = None

    def __init__(self, fmu: str, call: str, time, detail: str, log):
        self.fmu, self.call, self.time, self.log = fmu, call, time, list(log)
        when = "" if time is None else f" at t = {time:.6g} s"
        tail = "\n".join(f"  {line}" for line in self.log[-20:]) or "  (the FMU logged nothing)"
        super().__init__(f"{fmu}: {call}{when} failed: {detail}\nlog of {fmu}:\n{tail}")


#: The most fmi3UpdateDiscreteStates calls in one tick (``run_tick``): an FMU that still says
#: discreteStatesNeedUpdate after them is taken to loop.
MAX_DISCRETE_UPDATES = 100


def run_tick(door, fmu: "CheckedFMU") -> None:
    """One tick of ``fmu``'s input clocks, the calls of its ``tick_calls`` made through ``door``
    (``fmu`` itself, or a master's door that tells a call hook).

    FMI 3.0 (section 3.2.4, Event Mode) has the importer call fmi3UpdateDiscreteStates again
    while the FMU answers discreteStatesNeedUpdate = true: the event iteration at one instant.
    It is repeated here, up to ``MAX_DISCRETE_UPDATES`` calls. ``CosimError`` when the FMU still
    asks after them, or answers terminateSimulation = true (the FMU ends the simulation; the
    master stops there, as at a failed call, with the rows up to it).
    """
    for method, args in door.tick_calls():
        door.call(method, *args)
        if method != "fmi3UpdateDiscreteStates":
            continue
        calls = 1
        need, stop = fmu.discrete_update_flags()
        while need and not stop:
            if calls == MAX_DISCRETE_UPDATES:
                raise CosimError(fmu.name, method, fmu.time,
                                 f"the FMU still says discreteStatesNeedUpdate after {calls} calls "
                                 f"at this instant (an event iteration that does not end)",
                                 fmu.log)
            door.call(method, *args)
            calls += 1
            need, stop = fmu.discrete_update_flags()
        if stop:
            raise CosimError(fmu.name, method, fmu.time,
                             "the FMU ends the simulation (terminateSimulation = true)", fmu.log)


#: The kind of each variable type of FMI 2.0 and FMI 3.0, as the master handles it.
KINDS = {"Real": "Real", "Float64": "Real", "Float32": "Real",
         "Integer": "Integer", "Enumeration": "Integer", "Int8": "Integer", "UInt8": "Integer",
         "Int16": "Integer", "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer",
         "Int64": "Integer", "UInt64": "Integer", "Boolean": "Boolean", "String": "String",
         "Binary": "Binary", "Clock": "Clock"}

#: The names of the block calls and the state calls in each FMI version (fmpy's method names
#: for the latter): what a call hook is told and what ``call`` runs. Rows: (key, FMI 2.0, FMI 3.0).
_CALL_NAMES = (
    ("do_step", "fmi2DoStep", "fmi3DoStep"),
    ("get_Real", "fmi2GetReal", "fmi3GetFloat64"),
    ("get_Integer", "fmi2GetInteger", "fmi3GetInt32"),
    ("set_Real", "fmi2SetReal", "fmi3SetFloat64"),
    ("set_Integer", "fmi2SetInteger", "fmi3SetInt32"),
    ("get_state", "getFMUstate", "getFMUState"),
    ("set_state", "setFMUstate", "setFMUState"),
    ("free_state", "freeFMUstate", "freeFMUState"),
    ("serialize_state", "serializeFMUstate", "serializeFMUState"),
    ("deserialize_state", "deSerializeFMUstate", "deserializeFMUState"),
    ("Real", ("getReal", "setReal"), ("getFloat64", "setFloat64")),
    ("Integer", ("getInteger", "setInteger"), ("getInt32", "setInt32")),
    ("Boolean", ("getBoolean", "setBoolean"), ("getBoolean", "setBoolean")),
)
CALLS = {version: {row[0]: row[version - 1] for row in _CALL_NAMES} for version in (2, 3)}


#: fmpy's methods that exist in one FMI version only, and what the other version calls instead.
ONLY_IN = {
    2: {"setupExperiment": "enterInitializationMode(startTime=..., stopTime=...)",
        "getReal": "getFloat64", "setReal": "setFloat64", "getInteger": "getInt32",
        "setInteger": "setInt32", "getFMUstate": "getFMUState", "setFMUstate": "setFMUState",
        "freeFMUstate": "freeFMUState", "serializeFMUstate": "serializeFMUState",
        "deSerializeFMUstate": "deserializeFMUState", "getTypesPlatform": "getVersion"},
    3: {"enterEventMode": None, "enterStepMode": None, "setClock": None, "getClock": None,
        "fmi3EnterEventMode": None, "fmi3EnterStepMode": None, "fmi3SetClock": None,
        "fmi3UpdateDiscreteStates": None,
        "updateDiscreteStates": None, "getIntervalDecimal": None, "setIntervalDecimal": None,
        "getShiftDecimal": None, "getFloat64": "getReal", "setFloat64": "setReal",
        "getInt32": "getInteger", "setInt32": "setInteger", "getFMUState": "getFMUstate",
        "setFMUState": "setFMUstate", "freeFMUState": "freeFMUstate",
        "serializeFMUState": "serializeFMUstate", "deserializeFMUState": "deSerializeFMUstate"},
}


#: The mode an instance with Event Mode is in after each of these calls succeeded (True: Event Mode).
_MODE_AFTER = {"exitInitializationMode": True, "enterEventMode": True, "enterStepMode": False,
               "fmi3EnterEventMode": True, "fmi3EnterStepMode": False, "reset": False}


#: hash of serialised FMU state bytes -> was that state in Event Mode (``serialize_state``)
_SERIALIZED_MODES: dict = {}


def _handle(state):
    """A hashable key of an fmpy FMU state (a ctypes pointer: its address)."""
    return getattr(state, "value", None) or id(state)


def input_clocks(md) -> list:
    """The input clocks of a model description (FMI 3.0 ``<Clock causality="input">``)."""
    return [v for v in md.modelVariables if v.type == "Clock" and v.causality == "input"]


class CheckedFMU:
    """An instantiated FMI 2.0 or FMI 3.0 co-simulation FMU with checked calls and a captured log.

    Parameters
    ----------
    path : path of the .fmu
    instance_name : name of the instance (used in messages)
    unzip_dir : an already extracted copy, or None to extract now
    event_mode : bool
        FMI 3.0 only: instantiate with ``eventModeUsed = true``, so that the FMU's input clocks
        are driven by the host (``tick_calls``). An FMI 2.0 FMU has no Event Mode in
        co-simulation, an FMU without an input clock nothing to tick: asking for it raises
        ``CosimError``.

    Attributes
    ----------
    version : int
        2 or 3, from the modelDescription.xml.
    calls : dict
        ``CALLS[version]``: the names of the block calls as a call hook is told them.
    """

    def __init__(self, path, instance_name: str, unzip_dir=None, event_mode: bool = False):
        self.path = Path(path)
        self.name = instance_name
        self.md = read_model_description(str(self.path))
        self.log: list[str] = []
        self.time = None
        self._alive = False
        version = str(self.md.fmiVersion)
        self.version = 3 if version.startswith("3.") else 2 if version == "2.0" else None
        if self.version is None or self.md.coSimulation is None:
            what = (f"an FMI {version} FMU" if self.version is None else
                    f"an FMI {version} FMU without co-simulation")
            raise CosimError(instance_name, "instantiate", None,
                             f"{self.path.name} is {what}; the master runs FMI 2.0 and FMI 3.0 "
                             f"co-simulation FMUs", [])
        if event_mode and self.version != 3:
            raise CosimError(instance_name, "instantiate", None,
                             f"{self.path.name} is an FMI 2.0 FMU: Event Mode and clocks are FMI 3.0 "
                             f"only (give an FMI 3.0 FMU, e.g. the native set native3)", [])
        self.clocks = input_clocks(self.md)
        if event_mode and not self.clocks:
            raise CosimError(instance_name, "instantiate", None,
                             f"{self.path.name} has no input clock: the master has nothing to tick in its "
                             f"Event Mode", [])
        self.event_mode = bool(event_mode)
        #: in Event Mode now (an instance with ``event_mode``): after exitInitializationMode and
        #: enterEventMode, until enterStepMode
        self.in_event_mode = False
        #: the mode (in Event Mode or not) of each FMU state got or serialised, by its handle
        self._state_modes: dict = {}
        self._tick_args = None      # tick_calls' arguments, made at the first tick
        self.calls = CALLS[self.version]
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.unzip_dir = unzip_dir or extract(str(self.path))
        ident = self.md.coSimulation.modelIdentifier
        if self.version == 2:
            def logger(env, instance, status, category, message):
                self._log(status, message)

            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                                 modelIdentifier=ident, instanceName=instance_name)
            self.call("instantiate", callbacks=self._callbacks, loggingOn=True)
            self._get = {"Real": self.fmu.fmi2GetReal, "Integer": self.fmu.fmi2GetInteger}
            self._set = {"Real": self.fmu.fmi2SetReal, "Integer": self.fmu.fmi2SetInteger}
        else:
            def logger(env, status, category, message):
                self._log(status, message)

            self.fmu = FMU3Slave(guid=self.md.instantiationToken, unzipDirectory=self.unzip_dir,
                                 modelIdentifier=ident, instanceName=instance_name)
            self.call("instantiate", loggingOn=True, eventModeUsed=self.event_mode, logMessage=logger)
            self._get = {"Real": self.fmu.fmi3GetFloat64, "Integer": self.fmu.fmi3GetInt32}
            self._set = {"Real": self.fmu.fmi3SetFloat64, "Integer": self.fmu.fmi3SetInt32}
            # fmi3DoStep's output arguments, made once
            self._step_out = (fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64())
            self._step_refs = tuple(ctypes.byref(x) for x in self._step_out)
        self._alive = True

    def _log(self, status, message) -> None:
        self.log.append(f"[{_LABELS[status] if 0 <= status < 6 else status}] "
                        f"{message.decode('utf-8', 'replace')}")

    # -- the one door ------------------------------------------------------------
    def call(self, method: str, *args, **kwargs):
        """Call ``method`` of the fmpy FMU object; raise CosimError if it fails."""
        before = len(self.log)
        other = 3 if self.version == 2 else 2
        if method in ONLY_IN[other]:
            instead = ONLY_IN[other][method]
            raise CosimError(self.name, method, self.time,
                             f"{method} is an FMI {other}.0 call and {self.path.name} is an FMI "
                             f"{self.version}.0 FMU" + (f": call {instead} instead" if instead else
                                                         f": FMI {self.version}.0 has no such call") +
                             " (nothing was called: the FMU's state is as it was)", self.log)
        try:
            result = getattr(self.fmu, method)(*args, **kwargs)
            # pythonfmu cannot return fmi2Error from every call (e.g.
            # exitInitializationMode): this project's FMUs log the error and
            # return; an error logged during a call is that call's failure.
            errors = [m for m in self.log[before:] if m.startswith(("[ERROR]", "[FATAL]"))]
            if not errors:
                if method in _MODE_AFTER and self.event_mode:
                    self.in_event_mode = _MODE_AFTER[method]
                return result
            detail = f"the FMU logged an error: {errors[0]}"
        except FMICallException as err:
            detail = str(err)
        except Exception as err:  # e.g. instantiate returning NULL
            detail = f"{type(err).__name__}: {err}"
        # raised outside the handler: the error keeps no traceback into fmpy's
        # ctypes frames (holding those past freeInstance crashed the interpreter
        # at exit)
        raise CosimError(self.name, method, self.time, detail, self.log)

    def initialization_calls(self, start_time: float, stop_time: float | None) -> list:
        """The calls, as (fmpy method, keyword arguments), that take the instance from
        instantiated to Initialization Mode: FMI 2.0 ``setupExperiment`` and
        ``enterInitializationMode``, FMI 3.0 ``enterInitializationMode`` with the times."""
        if self.version == 2:
            return [("setupExperiment", {"startTime": start_time, "stopTime": stop_time}),
                    ("enterInitializationMode", {})]
        return [("enterInitializationMode", {"startTime": start_time, "stopTime": stop_time})]

    def tick_calls(self) -> list:
        """The calls, as (fmpy function, positional arguments), of one tick of every input clock
        (an instance with ``event_mode``): ``fmi3EnterEventMode`` (unless in Event Mode already:
        after the initialisation), ``fmi3SetClock``, ``fmi3UpdateDiscreteStates`` and
        ``fmi3EnterStepMode``, their arguments made once (the C functions, called through
        ``call`` as every other: a tick costs four FMI calls and no allocation)."""
        if self._tick_args is None:
            n, c = len(self.clocks), self.fmu.component
            vrs = (ctypes.c_uint * n)(*[clock.valueReference for clock in self.clocks])
            flags = tuple(fmi3Boolean() for _ in range(5))
            # discreteStatesNeedUpdate and terminateSimulation, read after each update (run_tick)
            self._tick_flags = flags[:2]
            self._tick_args = (
                [("fmi3EnterEventMode", (c,))],
                [("fmi3SetClock", (c, vrs, n, (fmi3Boolean * n)(*[True] * n))),
                 ("fmi3UpdateDiscreteStates", (c, *(ctypes.byref(x) for x in flags),
                                               ctypes.byref(fmi3Float64()))),
                 ("fmi3EnterStepMode", (c,))])
        enter, rest = self._tick_args
        return rest if self.in_event_mode else enter + rest

    def tick(self) -> None:
        """One tick of the input clocks (``run_tick`` through this door), checked."""
        run_tick(self, self)

    def discrete_update_flags(self) -> tuple[bool, bool]:
        """(discreteStatesNeedUpdate, terminateSimulation) of the tick's last
        fmi3UpdateDiscreteStates."""
        need, stop = self._tick_flags
        return bool(need.value), bool(stop.value)

    def clock_intervals(self, call=None) -> list[float]:
        """The input clocks' intervals [s] (fmi3GetIntervalDecimal: in Initialization Mode they
        follow the parameters set, e.g. the controller's Ts), through ``call`` (default: this
        door; a master passes its own, so that a call hook sees it)."""
        n = len(self.clocks)
        vrs = (ctypes.c_uint * n)(*[c.valueReference for c in self.clocks])
        intervals, qualifiers = (ctypes.c_double * n)(), (ctypes.c_int * n)()
        (call or self.call)("getIntervalDecimal", vrs, intervals, qualifiers)
        return list(intervals)

    def initialize(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        """Enter Initialization Mode (``initialization_calls``), checked."""
        for method, kwargs in self.initialization_calls(start_time, stop_time):
            self.call(method, **kwargs)

    # -- by name -----------------------------------------------------------------
    def vr(self, name: str) -> int:
        try:
            return self.vars[name].valueReference
        except KeyError:
            raise KeyError(f"{self.name} has no variable {name!r}") from None

    def type_of(self, name: str) -> str:
        return self.vars[name].type

    def kind(self, name: str) -> str:
        """Real, Integer, Boolean, String, Binary or Clock: the variable's type as the master
        handles it (FMI 3.0 Float64 is Real, Int32 Integer, ...)."""
        return KINDS.get(self.vars[name].type, self.vars[name].type)

    def variables(self, causality: str, kind: str | None = None) -> list[str]:
        """Names of the variables of ``causality`` (and ``kind``, if given), in the model
        description's order; clocks never (they are not values)."""
        return [v.name for v in self.md.modelVariables if v.causality == causality
                and KINDS.get(v.type) != "Clock" and (kind is None or KINDS.get(v.type) == kind)]

    def set(self, values: dict) -> None:
        """Set variables by name, each with the call its type needs."""
        for kind in ("Real", "Integer", "Boolean"):
            conv = {"Real": float, "Integer": int, "Boolean": bool}[kind]
            sel = {self.vr(n): conv(v) for n, v in values.items() if self.kind(n) == kind}
            if sel:
                self.call(self.calls[kind][1], list(sel), list(sel.values()))

    def get(self, names) -> dict:
        """Values of variables by name."""
        out = {}
        for kind in ("Real", "Integer", "Boolean"):
            sel = [n for n in names if self.kind(n) == kind]
            if sel:
                out.update(zip(sel, self.call(self.calls[kind][0], [self.vr(n) for n in sel])))
        return {n: out[n] for n in names}

    def link(self, names, kind: str = "Real"):
        """A preallocated (value references, values) pair for a block of variables.

        The master moves values between FMUs through such blocks: the values
        array read from one FMU is passed as it is to the other, no copy.
        """
        ctype = ctypes.c_double if kind == "Real" else ctypes.c_int32
        vrs = (ctypes.c_uint * len(names))(*[self.vr(n) for n in names])
        return vrs, (ctype * len(names))()

    def read(self, block, kind: str = "Real") -> None:
        """Fill a block's values from the FMU (fmi2GetReal / fmi2GetInteger, fmi3GetFloat64 /
        fmi3GetInt32)."""
        vrs, vals = block
        try:
            if self.version == 2:
                self._get[kind](self.fmu.component, vrs, len(vrs), vals)
            else:
                self._get[kind](self.fmu.component, vrs, len(vrs), vals, len(vals))
        except FMICallException as err:
            raise CosimError(self.name, self.calls["get_" + kind], self.time, str(err), self.log) from None

    def write(self, block, vals=None, kind: str = "Real") -> None:
        """Set a block's variables from ``vals`` (default: the block's own values)."""
        vrs, own = block
        vals = own if vals is None else vals
        try:
            if self.version == 2:
                self._set[kind](self.fmu.component, vrs, len(vrs), vals)
            else:
                self._set[kind](self.fmu.component, vrs, len(vrs), vals, len(vals))
        except FMICallException as err:
            raise CosimError(self.name, self.calls["set_" + kind], self.time, str(err), self.log) from None

    def do_step(self, t: float, h: float) -> None:
        """fmi2DoStep(t, h) or fmi3DoStep(t, h), checked (an FMI 3.0 FMU that asks to end the
        simulation or returns early fails the step: the master steps by fixed steps)."""
        self.time = t
        try:
            if self.version == 2:
                self.fmu.fmi2DoStep(self.fmu.component, t, h, 1)
                return
            self.fmu.fmi3DoStep(self.fmu.component, t, h, True, *self._step_refs)
        except FMICallException as err:
            raise CosimError(self.name, self.calls["do_step"], t, str(err), self.log) from None
        _, terminate, early, last = self._step_out
        if terminate.value or early.value:
            why = "asked to terminate the simulation" if terminate.value else \
                f"returned early at t = {last.value:.17g} s"
            raise CosimError(self.name, "fmi3DoStep", t, f"the FMU {why}", self.log)

    # -- FMU state ---------------------------------------------------------------
    def get_state(self):
        """The FMU's state (fmi2GetFMUstate / fmi3GetFMUState), checked."""
        state = self.call(self.calls["get_state"])
        self._state_modes[_handle(state)] = self.in_event_mode
        return state

    def set_state(self, state) -> None:
        """Put a state got with ``get_state`` (or ``deserialize_state``) back. The state brings
        its mode with it (Event or Step Mode), and ``tick_calls`` follows it: a deserialised
        state is in the mode of the state a ``CheckedFMU`` of this process serialised it from
        (bytes from elsewhere: taken to be in the mode the instance is in)."""
        self.call(self.calls["set_state"], state)
        self.in_event_mode = self._state_modes.get(_handle(state), self.in_event_mode)

    def free_state(self, state) -> None:
        key = _handle(state)
        self.call(self.calls["free_state"], state)
        self._state_modes.pop(key, None)

    def serialize_state(self, state) -> bytes:
        data = self.call(self.calls["serialize_state"], state)
        _SERIALIZED_MODES[hash(bytes(data))] = self._state_modes.get(_handle(state), self.in_event_mode)
        return data

    def deserialize_state(self, data: bytes):
        state = self.call(self.calls["deserialize_state"], data)
        mode = _SERIALIZED_MODES.get(hash(bytes(data)))
        if mode is not None:
            self._state_modes[_handle(state)] = mode
        return state

    def free(self) -> None:
        """Terminate (if possible) and free the instance; never raises."""
        if not self._alive:
            return
        self._alive = False
        for method in ("terminate", "freeInstance"):
            try:
                getattr(self.fmu, method)()
            except Exception:
                pass
