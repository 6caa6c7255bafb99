"""One FMU instance behind one checked door.

Every call into an FMU goes through ``CheckedFMU.call``: it runs the fmpy call,
and when the FMU answers with an error (or fatal or discard) status, or the
call raises, it raises ``CosimError`` naming the FMU, the call, the simulated
time and the FMU's own log messages. Warnings are kept in the log.
"""
from __future__ import annotations

import ctypes
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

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


class CheckedFMU:
    """An instantiated FMU 2.0 co-simulation slave with checked calls and a captured log.

    Parameters
    ----------
    path : path of the .fmu
    instance_name : name of the instance (used in messages)
    unzip_dir : an already extracted copy, or None to extract now
    """

    def __init__(self, path, instance_name: str, unzip_dir=None):
        self.path = Path(path)
        self.name = instance_name
        self.md = read_model_description(str(self.path))
        self.unzip_dir = unzip_dir or extract(str(self.path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log: list[str] = []
        self.time = None

        def logger(env, instance, status, category, message):
            self.log.append(f"[{_LABELS[status] if 0 <= status < 6 else status}] "
                            f"{message.decode('utf-8', 'replace')}")

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.call("instantiate", callbacks=self._callbacks, loggingOn=True)
        self._alive = True

    # -- the one door ------------------------------------------------------------
    def call(self, method: str, *args, **kwargs):
        """Call ``method`` of the fmpy FMU object; raise CosimError if it fails."""
        before = len(self.log)
        try:
            result = getattr(self.fmu, method)(*args, **kwargs)
            # pythonfmu cannot return fmi2Error from every call (e.g.
            # exitInitializationMode): this project's FMUs log the error and
            # return; an error logged during a call is that call's failure.
            errors = [m for m in self.log[before:] if m.startswith(("[ERROR]", "[FATAL]"))]
            if not errors:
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

    # -- by name -----------------------------------------------------------------
    def vr(self, name: str) -> int:
        try:
            return self.vars[name].valueReference
        except KeyError:
            raise KeyError(f"{self.name} has no variable {name!r}") from None

    def type_of(self, name: str) -> str:
        return self.vars[name].type

    def set(self, values: dict) -> None:
        """Set variables by name, each with the call its type needs."""
        reals = {self.vr(n): float(v) for n, v in values.items() if self.type_of(n) == "Real"}
        ints = {self.vr(n): int(v) for n, v in values.items() if self.type_of(n) in ("Integer", "Enumeration")}
        bools = {self.vr(n): bool(v) for n, v in values.items() if self.type_of(n) == "Boolean"}
        if reals:
            self.call("setReal", list(reals), list(reals.values()))
        if ints:
            self.call("setInteger", list(ints), list(ints.values()))
        if bools:
            self.call("setBoolean", list(bools), list(bools.values()))

    def get(self, names) -> dict:
        """Values of variables by name."""
        out = {}
        for typ, getter in (("Real", "getReal"), ("Integer", "getInteger"), ("Boolean", "getBoolean")):
            sel = [n for n in names if self.type_of(n) == typ]
            if sel:
                out.update(zip(sel, self.call(getter, [self.vr(n) for n in sel])))
        return {n: out[n] for n in names}

    def link(self, names, kind: str = "Real"):
        """A preallocated (value references, values) pair for a block of variables.

        The master moves values between FMUs through such blocks: the values
        array read from one FMU is passed as it is to the other, no copy.
        """
        ctype = ctypes.c_double if kind == "Real" else ctypes.c_int
        vrs = (ctypes.c_uint * len(names))(*[self.vr(n) for n in names])
        return vrs, (ctype * len(names))()

    def read(self, block, kind: str = "Real") -> None:
        """Fill a block's values from the FMU (fmi2GetReal / fmi2GetInteger)."""
        vrs, vals = block
        try:
            (self.fmu.fmi2GetReal if kind == "Real" else self.fmu.fmi2GetInteger)(
                self.fmu.component, vrs, len(vrs), vals)
        except FMICallException as err:
            raise CosimError(self.name, "fmi2Get" + kind, self.time, str(err), self.log) from None

    def write(self, block, vals=None, kind: str = "Real") -> None:
        """Set a block's variables from ``vals`` (default: the block's own values)."""
        vrs, own = block
        try:
            (self.fmu.fmi2SetReal if kind == "Real" else self.fmu.fmi2SetInteger)(
                self.fmu.component, vrs, len(vrs), own if vals is None else vals)
        except FMICallException as err:
            raise CosimError(self.name, "fmi2Set" + kind, self.time, str(err), self.log) from None

    def do_step(self, t: float, h: float) -> None:
        """fmi2DoStep(t, h), checked."""
        self.time = t
        try:
            self.fmu.fmi2DoStep(self.fmu.component, t, h, 1)
        except FMICallException as err:
            raise CosimError(self.name, "fmi2DoStep", t, str(err), self.log) from None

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
