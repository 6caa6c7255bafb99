"""The C engine for the native FMU set: the closed loop stepped in C, the master's rows bit for bit.

``cosim.engine.master.simulate`` steps the three FMUs from Python through fmpy: every call of
every step crosses ctypes, and that crossing is most of what a native case costs (the do-nothing
native FMUs reach only 65x real time there). The runner (``runner.c``, compiled on first use:
``cosim.runner.build``) makes the same FMI calls, in the same order, with the same arguments,
from C: it dlopens each FMU's own binary (an extracted .fmu), sets the case's parameters and
inputs, steps Gauss-Seidel or Jacobi and writes every communication point's row into a numpy
array. A run gives the master's ``Result`` (its columns, its rows to the bit, its logs) and a
refused call the master's ``CosimError`` (the FMU, the call, the time, the FMU's messages),
with the rows up to it (``tests/test_runner.py`` checks both on FMI 2.0 and 3.0 sets, both
orders).

What the master does per step in Python the runner takes as data:

- the scheduled inputs (``Scenario.inputs``): a table of (time, value) steps;
- the gap sensors' noise (``Scenario.gap_noise``, ``noise_seed``): the draws are made in Python
  with the master's generator and added in C as ``cosim.engine.hooks.GapNoise`` adds them;
- a wall-clock time limit (``time_limit``): checked in C at every communication point;
- a step hook (cancel, progress): called every ``HOOK_EVERY`` steps instead of every step.

What it does not take falls back to the master, and ``why_master`` says why: a call hook or an
exchange hook (Python sees every call or every value), a clocked scenario (FMI 3.0 Event Mode),
an FMU that is not a native one (pythonfmu FMUs run Python inside), no C compiler,
``COSIM_ENGINE=master`` in the environment, or instances lent as ``CheckedFMU`` objects.

``simulate(scenario, fmu_dir, ...)`` is the master's signature and picks the engine;
``Runner(fmu_dir)`` keeps one set of C instances from run to run, reset before each, and
``cosim.sweep.pool.FMUPool`` holds one for the cases the runner takes beside the ``CheckedFMU``
ones for those that need the master, as a sweep's worker and the tuning page do. ``Result.engine`` says which engine ran ("runner", or "master: <why>").

The library never exits or aborts the process for an FMU's fault: a refused call is returned
and raised here. A crash inside an FMU's own code (a segfault) still takes the process with it,
as it does with fmpy; a sweep's worker is a separate process, and its case is then a
``crashed`` row (``tests/test_runner.py`` kills a worker in the middle of a C run).
"""
from __future__ import annotations

import ctypes
import os
import pathlib
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from cosim.engine.fmu import CosimError, KINDS
from cosim.engine.hooks import TimeLimitExceeded
from cosim.engine.record import CHUNK, Recorder
from maglev.timing import GAUSS_SEIDEL
from system.scenario import schedule, value_at
from system.wiring import ORDER, blocks, fmu_paths

from .build import RunnerUnavailable, library_path

#: A step hook is called every this many communication steps (and after the last).
HOOK_EVERY = 64
#: The environment variable that picks the engine: "auto" (default), "runner" or "master".
ENGINE_ENV = "COSIM_ENGINE"

_LABELS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]
_FMPY_LABELS = ["ok", "warning", "discard", "error", "fatal"]
_KIND = {"Real": 0, "Integer": 1, "Boolean": 2}

_P = ctypes.POINTER
_i = _P(ctypes.c_int)
_u = _P(ctypes.c_uint)
_d = _P(ctypes.c_double)


class _Case(ctypes.Structure):
    _fields_ = [("n_fmus", ctypes.c_int), ("fmus", _P(ctypes.c_void_p)),
                ("t0", ctypes.c_double), ("h", ctypes.c_double), ("stop", ctypes.c_double),
                ("n_steps", ctypes.c_long), ("jacobi", ctypes.c_int), ("deadline", ctypes.c_double),
                ("n_sets", ctypes.c_int), ("set_fmu", _i), ("set_kind", _i), ("set_n", _i), ("set_off", _i),
                ("set_vrs", _u), ("set_vals", _d),
                ("out_nreal", _i), ("out_roff", _i), ("out_nint", _i), ("out_ioff", _i),
                ("col_real", _i), ("col_int", _i), ("out_vrs", _u),
                ("n_links", ctypes.c_int), ("link_src", _i), ("link_first", _i), ("link_n", _i),
                ("link_dst", _i), ("link_voff", _i), ("link_vrs", _u),
                ("noise_link", ctypes.c_int), ("noise_n", ctypes.c_int), ("noise_idx", _i),
                ("noise_rms", ctypes.c_double), ("noise", _d), ("noise_len", ctypes.c_long),
                ("n_inputs", ctypes.c_int), ("in_fmu", _i), ("in_kind", _i), ("in_n", _i), ("in_off", _i),
                ("in_vr", _u), ("in_times", _d), ("in_values", _d),
                ("col_inputs", ctypes.c_int), ("ncols", ctypes.c_int)]


class _Error(ctypes.Structure):
    _fields_ = [("failed", ctypes.c_int), ("fmu", ctypes.c_int), ("status", ctypes.c_int),
                ("logged_error", ctypes.c_int), ("log_mark", ctypes.c_long), ("has_time", ctypes.c_int),
                ("time", ctypes.c_double), ("call", ctypes.c_char * 64), ("function", ctypes.c_char * 64),
                ("detail", ctypes.c_char * 256)]


_LIB = None
_LIB_PATH: Path | None = None


def use_library(path) -> None:
    """Load the runner from ``path`` (a worker given the driver's build) instead of building it;
    a library already loaded in this process stays."""
    global _LIB_PATH
    if _LIB is None:
        _LIB_PATH = Path(path)


def library() -> ctypes.CDLL:
    """The runner's library, compiled on first use; raises ``RunnerUnavailable``."""
    global _LIB, _LIB_PATH
    if _LIB is not None:
        return _LIB
    path = _LIB_PATH
    if path is None or not path.is_file():
        path = library_path()
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as err:
        if path == _LIB_PATH:           # a shipped build that does not load here: build our own
            _LIB_PATH = None
            return library()
        raise RunnerUnavailable(f"cannot load {path}: {err}") from None
    vp, cp, sz = ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t
    sig = {"rn_load": (vp, [cp, ctypes.c_int, cp, sz]), "rn_unload": (None, [vp]),
           "rn_instantiate": (vp, [vp, cp, cp, cp]), "rn_instantiated": (ctypes.c_int, [vp]),
           "rn_log": (vp, [vp, _P(sz)]), "rn_log_clear": (None, [vp]),
           "rn_reset": (ctypes.c_int, [vp]), "rn_free": (None, [vp]),
           "rn_start": (vp, [_P(_Case), _d, _i]), "rn_advance": (ctypes.c_long, [vp, ctypes.c_long, _d]),
           "rn_error": (_P(_Error), [vp]), "rn_steps": (ctypes.c_long, [vp]),
           "rn_run_free": (None, [vp]), "rn_now": (ctypes.c_double, [])}
    for name, (res, args) in sig.items():
        f = getattr(lib, name)
        f.restype, f.argtypes = res, args
    _LIB, _LIB_PATH = lib, path
    return lib


def available() -> str | None:
    """None if the runner can run here, else why not."""
    try:
        library()
        return None
    except RunnerUnavailable as err:
        return str(err).splitlines()[0]


def shippable() -> dict | None:
    """The runner as bytes for a worker elsewhere (``cosim.sweep.worker.FMUSet``): its source and
    this machine's build; None if there is none."""
    try:
        library()
    except RunnerUnavailable:
        return None
    from .build import SOURCE
    return {"source": SOURCE.read_text(), "library": _LIB_PATH.read_bytes(), "name": _LIB_PATH.name}


def _status_detail(function: str, status: int) -> str:
    """fmpy's message for a refused call (``fmpy.fmi1.FMICallException``)."""
    label = _FMPY_LABELS[status] if status in range(5) else "illegal return code"
    return f"{function} failed with status {status} ({label})."


def _arr(ctype, values):
    values = list(values)
    return (ctype * max(1, len(values)))(*values)


def _is_native(md) -> bool:
    return not str(md.generationTool or "").lower().startswith("pythonfmu")


class _Fmu:
    """One FMU's binary loaded and one C instance of it, with the model description."""

    def __init__(self, lib, path: Path, inst: str, work: Path, md=None):
        from fmpy import extract, read_model_description
        self.path, self.name = Path(path), inst
        self.md = md or read_model_description(str(path))
        version = str(self.md.fmiVersion)
        self.version = 3 if version.startswith("3.") else 2
        self.unzip = work / inst
        if not self.unzip.is_dir():
            extract(str(path), unzipdir=str(self.unzip))
        ident = self.md.coSimulation.modelIdentifier
        plat = ("linux64" if self.version == 2 else "x86_64-linux") if os.uname().machine == "x86_64" \
            else f"{os.uname().machine}-linux"
        binary = self.unzip / "binaries" / plat / f"{ident}.so"
        err = ctypes.create_string_buffer(1024)
        self.lib = lib
        self.handle = lib.rn_load(str(binary).encode(), self.version, err, len(err))
        if not self.handle:
            raise RunnerUnavailable(f"{self.path.name}: {err.value.decode(errors='replace')}")
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.inst = None
        self.log: list[str] = []
        self.ran = False
        self.instantiate()

    def instantiate(self) -> None:
        if self.version == 2:
            resources = pathlib.Path(self.unzip, "resources").as_uri()
            token = self.md.guid
        else:
            resources = os.path.join(self.unzip, "resources") + os.path.sep
            token = self.md.instantiationToken
        self.log = []
        self.inst = self.lib.rn_instantiate(self.handle, self.name.encode(), token.encode(), resources.encode())
        self.ran = False
        if not self.lib.rn_instantiated(self.inst):
            self.pull_log()
            log = list(self.log)
            self.lib.rn_free(self.inst)
            self.inst = None
            raise CosimError(self.name, "instantiate", None, "Exception: Failed to instantiate FMU", log)

    def pull_log(self, mark: int = 0) -> list[str]:
        """Move the C log into ``self.log``; returns the messages from byte ``mark`` on (decoded)."""
        n = ctypes.c_size_t()
        p = self.lib.rn_log(self.inst, ctypes.byref(n))
        if not p or not n.value:
            return []
        raw = ctypes.string_at(p, n.value)
        self.lib.rn_log_clear(self.inst)
        out, since, pos = [], [], 0
        while pos < len(raw):
            status = raw[pos]
            end = raw.index(b"\0", pos + 1)
            label = _LABELS[status] if 0 <= status < 6 else status
            line = f"[{label}] {raw[pos + 1:end].decode('utf-8', 'replace')}"
            out.append(line)
            if pos >= mark:
                since.append(line)
            pos = end + 1
        self.log.extend(out)
        return since

    def kind(self, name: str) -> str:
        return KINDS.get(self.vars[name].type, self.vars[name].type)

    def variables(self, causality: str, kind: str | None = None) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == causality
                and KINDS.get(v.type) != "Clock" and (kind is None or KINDS.get(v.type) == kind)]

    def renew(self) -> None:
        """As the master's ``_renew``: an instance that ran is reset (its log emptied first)."""
        if not self.ran:
            return
        self.log.clear()
        self.lib.rn_log_clear(self.inst)
        s = self.lib.rn_reset(self.inst)
        if s > 1:
            self.pull_log()
            raise CosimError(self.name, "reset", None, _status_detail(
                "fmi2Reset" if self.version == 2 else "fmi3Reset", s), self.log) from None
        errors = [m for m in self.pull_log() if m.startswith(("[ERROR]", "[FATAL]"))]
        if errors:
            raise CosimError(self.name, "reset", None, f"the FMU logged an error: {errors[0]}", self.log)
        self.ran = False

    def free(self) -> None:
        if self.inst:
            self.lib.rn_free(self.inst)
            self.inst = None

    def unload(self) -> None:
        self.free()
        if self.handle:
            self.lib.rn_unload(self.handle)
            self.handle = None


class Runner:
    """One C instance of each FMU of ``system.wiring`` in ``fmu_dir``, reused from run to run.

    Raises ``RunnerUnavailable`` when the set cannot run in C (a pythonfmu FMU, no binary for
    this platform, no compiler) and ``CosimError`` when an FMU refuses its instantiation.
    """

    def __init__(self, fmu_dir, work_dir=None):
        from fmpy import read_model_description
        self.fmu_dir = fmu_dir
        self.lib = library()
        paths = fmu_paths(fmu_dir)
        mds = {}
        for inst in ORDER:
            md = read_model_description(str(paths[inst]))
            if not _is_native(md):
                raise RunnerUnavailable(f"{paths[inst].name} is a {md.generationTool} FMU: Python runs "
                                        f"inside it, the C runner drives native FMUs only")
            if md.coSimulation is None:
                raise RunnerUnavailable(f"{paths[inst].name} has no co-simulation interface")
            mds[inst] = md
        self._own = work_dir is None
        self.work = Path(tempfile.mkdtemp(prefix="cosim-runner-") if work_dir is None else work_dir)
        self.fmus: dict[str, _Fmu] = {}
        try:
            for inst in ORDER:
                self.fmus[inst] = _Fmu(self.lib, paths[inst], inst, self.work, mds[inst])
            self._layout()
        except BaseException:
            self.close()
            raise
        self.cases = 0

    def _layout(self) -> None:
        """The outputs, the links and the row's columns (the master's ``_wire``), made once."""
        fm = [self.fmus[i] for i in ORDER]
        columns = ["time"]
        out_vrs, nreal, roff, nint, ioff, creal, cint = [], [], [], [], [], [], []
        self.reals = {}
        for f in fm:
            reals = f.variables("output", "Real")
            ints = [n for n in f.variables("output") if f.kind(n) != "Real"]
            self.reals[f.name] = reals
            roff.append(len(out_vrs))
            nreal.append(len(reals))
            out_vrs += [f.vars[n].valueReference for n in reals]
            creal.append(len(columns))
            columns += [f"{f.name}.{n}" for n in reals]
            ioff.append(len(out_vrs))
            nint.append(len(ints))
            out_vrs += [f.vars[n].valueReference for n in ints]
            cint.append(len(columns))
            columns += [f"{f.name}.{n}" for n in ints]
        self.columns = columns
        links = []
        lvrs = []
        for src, dst, pairs in blocks():
            names = self.reals[src]
            first = names.index(pairs[0][0])
            if [p[0] for p in pairs] != names[first:first + len(pairs)]:
                raise ValueError(f"connections {src} -> {dst} are not a contiguous run of {src}'s outputs")
            links.append((ORDER.index(src), first, len(pairs), ORDER.index(dst), len(lvrs), src, dst,
                          [p[1] for p in pairs]))
            lvrs += [self.fmus[dst].vars[p[1]].valueReference for p in pairs]
        self.links = links
        i = _arr
        self._static = dict(
            fmus=_arr(ctypes.c_void_p, [f.inst for f in fm]),
            out_nreal=i(ctypes.c_int, nreal), out_roff=i(ctypes.c_int, roff), out_nint=i(ctypes.c_int, nint),
            out_ioff=i(ctypes.c_int, ioff), col_real=i(ctypes.c_int, creal), col_int=i(ctypes.c_int, cint),
            out_vrs=i(ctypes.c_uint, out_vrs),
            link_src=i(ctypes.c_int, [l[0] for l in links]), link_first=i(ctypes.c_int, [l[1] for l in links]),
            link_n=i(ctypes.c_int, [l[2] for l in links]), link_dst=i(ctypes.c_int, [l[3] for l in links]),
            link_voff=i(ctypes.c_int, [l[4] for l in links]), link_vrs=i(ctypes.c_uint, lvrs))

    def _refresh_handles(self) -> None:
        self._static["fmus"] = _arr(ctypes.c_void_p, [self.fmus[i].inst for i in ORDER])

    def replace(self, inst: str) -> None:
        """Free instance ``inst`` and instantiate it anew (it refused its reset)."""
        f = self.fmus[inst]
        f.free()
        f.instantiate()
        self._refresh_handles()

    # -- one run ------------------------------------------------------------------------------
    def simulate(self, scenario, csv=None, keep: bool = True, progress: bool = False, *,
                 step_hook=None, time_limit: float | None = None, validated: bool = False):
        """Run ``scenario`` (checked first, as the master does, unless ``validated``: a sweep's
        spec checked every case when it was loaded) on these instances; returns the master's
        ``Result`` (``engine`` "runner"). An instance that refuses its reset is made anew and the
        run started again (once), as ``cosim.sweep.pool.FMUPool`` does."""
        if not validated:
            from cosim.engine.validation import validate_scenario
            validate_scenario(scenario, self.fmu_dir)
        deadline = 0.0 if time_limit is None else time.perf_counter() + float(time_limit)
        for attempt in (1, 2):
            try:
                return self._run(scenario, csv, keep, progress, step_hook, deadline, time_limit)
            except CosimError as err:
                if attempt == 2 or err.call != "reset" or err.fmu not in self.fmus:
                    raise
                self.replace(err.fmu)

    def _run(self, sc, csv, keep, progress, step_hook, deadline, time_limit):
        from cosim.engine.master import Result, _Progress, _watch
        lib = self.lib
        csv = Path(csv) if csv is not None else None
        wall0 = time.perf_counter()
        self.cases += 1
        for inst in ORDER:
            self.fmus[inst].renew()
        for inst in ORDER:
            self.fmus[inst].ran = True
        fm = [self.fmus[i] for i in ORDER]
        params: dict = {inst: {} for inst in ORDER}
        for name, value in sc.parameters.items():
            inst, _, var = name.partition(".")
            params[inst][var] = value
        t0 = sc.start_time
        inputs = []
        for name, value in sc.inputs.items():
            inst, _, var = name.partition(".")
            inputs.append((ORDER.index(inst), var, schedule(value)))
        # the set-up sets: per instance its parameters, then its inputs at t0, each by type
        sets = []
        for k, inst in enumerate(ORDER):
            f = self.fmus[inst]
            for values in (params[inst], {var: value_at(s, t0) for j, var, s in inputs if j == k}):
                for kind, conv in (("Real", float), ("Integer", int), ("Boolean", bool)):
                    sel = {f.vars[n].valueReference: conv(v) for n, v in values.items() if f.kind(n) == kind}
                    if sel:
                        sets.append((k, _KIND[kind], list(sel), [float(x) for x in sel.values()]))
        ctrl = self.fmus["controller"]
        h = float(sc.step if sc.step is not None else params["controller"].get("Ts", ctrl.vars["Ts"].start))
        n_steps = max(0, round((sc.stop_time - sc.start_time) / h))
        st = self._static
        case = _Case(n_fmus=len(fm), fmus=st["fmus"], t0=t0, h=h, stop=sc.stop_time, n_steps=n_steps,
                     jacobi=int(sc.order != GAUSS_SEIDEL), deadline=deadline)
        offs, acc = [], 0
        for s in sets:
            offs.append(acc)
            acc += len(s[2])
        keepalive = []

        def put(name, ctype, values):
            a = _arr(ctype, values)
            keepalive.append(a)
            setattr(case, name, ctypes.cast(a, _P(ctype)))

        case.n_sets = len(sets)
        put("set_fmu", ctypes.c_int, [s[0] for s in sets])
        put("set_kind", ctypes.c_int, [s[1] for s in sets])
        put("set_n", ctypes.c_int, [len(s[2]) for s in sets])
        put("set_off", ctypes.c_int, offs)
        put("set_vrs", ctypes.c_uint, [v for s in sets for v in s[2]])
        put("set_vals", ctypes.c_double, [v for s in sets for v in s[3]])
        for name in ("out_nreal", "out_roff", "out_nint", "out_ioff", "col_real", "col_int", "link_src",
                     "link_first", "link_n", "link_dst", "link_voff"):
            setattr(case, name, ctypes.cast(st[name], _i))
        case.fmus = ctypes.cast(st["fmus"], _P(ctypes.c_void_p))
        case.out_vrs = ctypes.cast(st["out_vrs"], _u)
        case.link_vrs = ctypes.cast(st["link_vrs"], _u)
        case.n_links = len(self.links)
        # the gap noise: the draws of GapNoise's generator, one block of 4 per exchange
        case.noise_link = -1
        if sc.gap_noise:
            from cosim.engine.hooks import GapNoise
            j = next(j for j, l in enumerate(self.links) if (l[5], l[6]) == ("plant", "controller"))
            names = tuple(self.links[j][7])
            idx = [names.index(g) for g in GapNoise.GAPS]
            draws = np.random.default_rng(sc.noise_seed).standard_normal(4 * (n_steps + 1))
            keepalive.append(draws)
            case.noise_link, case.noise_n, case.noise_rms = j, 4, float(sc.gap_noise)
            put("noise_idx", ctypes.c_int, idx)
            case.noise = draws.ctypes.data_as(_d)
            case.noise_len = len(draws)
        # the scheduled inputs
        case.n_inputs = len(inputs)
        times, vals, ioffs = [], [], []
        for j, var, (ts, vs) in inputs:
            ioffs.append(len(times))
            times += [float(t) for t in ts]
            vals += [float(v) for v in vs]
        put("in_fmu", ctypes.c_int, [j for j, _, _ in inputs])
        put("in_kind", ctypes.c_int, [_KIND.get(fm[j].kind(var), 0) for j, var, _ in inputs])
        put("in_n", ctypes.c_int, [len(s[0]) for _, _, s in inputs])
        put("in_off", ctypes.c_int, ioffs)
        put("in_vr", ctypes.c_uint, [fm[j].vars[var].valueReference for j, var, _ in inputs])
        put("in_times", ctypes.c_double, times)
        put("in_values", ctypes.c_double, vals)
        columns = self.columns + [f"{ORDER[j]}.{var}" for j, var, _ in inputs]
        case.col_inputs = len(self.columns)
        case.ncols = len(columns)

        rec = None
        done, error = 0, None
        run = None
        watch = _watch(_Progress(sc, n_steps) if progress else None, step_hook)
        # rows kept and no CSV: the C loop writes every row straight into the result's own memory
        # (a structured array of float64 fields is, row by row, a 2-D float64 array); else the
        # master's Recorder, in chunks (the CSV streamed, nothing kept with keep=False)
        direct = keep and csv is None
        rows = flat = None
        first_ok = False
        try:
            first = np.empty(len(columns))
            started = ctypes.c_int()
            run = lib.rn_start(ctypes.byref(case), first.ctypes.data_as(_d), ctypes.byref(started))
            if not run:
                raise MemoryError("the runner could not allocate its run")
            error = self._error(run, sc)
            first_ok = error is None            # the first row recorded
            if started.value and not direct:
                rec = Recorder(columns, csv, keep)
            if started.value and direct:
                rows = np.empty(n_steps + 1, dtype=[(c, "<f8") for c in columns])
                flat = rows.view(np.float64).reshape(n_steps + 1, len(columns))
            if error is None:
                every = HOOK_EVERY if watch is not None else (n_steps if direct else CHUNK)
                if direct:
                    flat[0] = first
                else:
                    rec.row()[:] = first
                while done < n_steps:
                    if direct:
                        n = min(max(every, 1), n_steps - done)
                        out = flat[1 + done:]
                    else:
                        if rec.n == CHUNK:
                            rec.flush()
                        n = min(every, CHUNK - rec.n, n_steps - done)
                        out = rec.buf[rec.n:]
                    got = lib.rn_advance(run, n, out.ctypes.data_as(_d))
                    if not direct:
                        rec.n += got
                    done += got
                    error = self._error(run, sc, time_limit)
                    if error is not None:
                        break
                    if watch is not None:
                        try:
                            watch(done, t0 + done * h)
                        except CosimError as err:
                            error = err
                            break
        finally:
            if run:
                lib.rn_run_free(run)
            if rows is not None:
                data = rows[:done + 1 if first_ok else 0].view(np.recarray)
            else:
                data = rec.close() if rec is not None else None
            for f in fm:
                f.pull_log()
        result = Result(sc, data, csv, time.perf_counter() - wall0, done, {f.name: list(f.log) for f in fm})
        result.engine = "runner"
        if error is not None:
            error.result = result
            raise error
        return result

    def _error(self, run, sc, time_limit=None):
        """The run's failure as the master raises it, or None."""
        e = self.lib.rn_error(run).contents
        if not e.failed:
            return None
        if e.failed == 2:
            return TimeLimitExceeded(e.time, time_limit)
        if e.failed == 3:
            return RuntimeError(f"the runner: {e.detail.decode()}")
        f = self.fmus[ORDER[e.fmu]]
        call, when = e.call.decode(), (e.time if e.has_time else None)
        since = f.pull_log(e.log_mark) if e.logged_error else f.pull_log()
        if e.failed == 4:
            detail = e.detail.decode()
        elif e.logged_error:
            errors = [m for m in since if m.startswith(("[ERROR]", "[FATAL]"))]
            detail = f"the FMU logged an error: {errors[0] if errors else '?'}"
        else:
            detail = _status_detail(e.function.decode(), e.status)
        return CosimError(f.name, call, when, detail, f.log)

    def close(self) -> None:
        for f in self.fmus.values():
            f.unload()
        self.fmus.clear()
        if self._own:
            shutil.rmtree(self.work, ignore_errors=True)


# -- which engine -----------------------------------------------------------------------------

def why_master(scenario, fmu_dir, *, call_hook=None, exchange_hook=None, fmus=None,
               check_set: bool = True) -> str | None:
    """None if the C runner can run ``scenario`` on ``fmu_dir``, else why the master must
    (``check_set=False``: leave out what depends on the files alone, the caller knows it)."""
    choice = os.environ.get(ENGINE_ENV, "auto").strip().lower()
    if choice == "master":
        return f"{ENGINE_ENV}=master"
    if call_hook is not None:
        return "a call hook (every FMI call timed in Python)"
    if exchange_hook is not None:
        return "an exchange hook (every value in flight seen by Python)"
    if getattr(scenario, "clocked", False):
        return "a clocked scenario (FMI 3.0 Event Mode: the master ticks the clock)"
    if isinstance(fmus, dict):
        return "instances lent as CheckedFMU objects"
    if not check_set:
        return None
    why = _set_reason(fmu_dir)
    if why:
        return why
    return available()


def describe_engines(engines) -> str:
    """One line for the engines of some runs (``Result.engine`` each): which ran how many."""
    from collections import Counter
    c = Counter(engines)
    parts = []
    for e, n in c.items():
        what = "the C runner (cosim.runner)" if e == "runner" else \
            "the master" + ("" if e == "master" else f" ({e.partition(': ')[2]})")
        parts.append(f"{what}, {n} run{'s' if n != 1 else ''}")
    return "; ".join(parts)


def engine_of_set(fmu_dir) -> str:
    """Which engine runs a plain (unclocked, hook-free) case of the set in ``fmu_dir``, and why."""
    if os.environ.get(ENGINE_ENV, "auto").strip().lower() == "master":
        return f"the master ({ENGINE_ENV}=master)"
    why = _set_reason(fmu_dir) or available()
    return "the C runner (cosim.runner) where a case allows it" if why is None else f"the master ({why})"


_SET_REASONS: dict = {}


def _set_reason(fmu_dir) -> str | None:
    """Why the set in ``fmu_dir`` cannot run in C (not native), or None; cached per file set."""
    paths = fmu_paths(fmu_dir)
    key = tuple((str(p), p.stat().st_mtime_ns if p.is_file() else 0) for p in paths.values())
    if key not in _SET_REASONS:
        from fmpy import read_model_description
        why = None
        for inst, p in paths.items():
            if not p.is_file():
                why = f"{p.name} not found"
                break
            md = read_model_description(str(p))
            if not _is_native(md):
                why = f"{p.name} is not a native FMU ({md.generationTool})"
                break
        _SET_REASONS[key] = why
    return _SET_REASONS[key]


def simulate(scenario, fmu_dir, csv=None, keep: bool = True, progress: bool = False, *,
             call_hook=None, exchange_hook=None, step_hook=None, fmus=None, engine: str | None = None):
    """``cosim.engine.master.simulate``'s call, on the C runner wherever it can run the case
    (``why_master``), else on the master; ``Result.engine`` says which.

    ``fmus`` may be a ``cosim.sweep.pool.FMUPool`` (instances kept from run to run for either
    engine), or the master's dict of ``CheckedFMU`` (then the master runs). ``engine``: "auto" (default, or ``$COSIM_ENGINE``),
    "runner" (``RunnerUnavailable`` if it cannot) or "master".
    """
    from cosim.engine import master
    engine = (engine or os.environ.get(ENGINE_ENV, "auto")).strip().lower()
    from cosim.sweep.pool import FMUPool
    if isinstance(fmus, FMUPool):
        return fmus.simulate(scenario, keep=keep, csv=csv, step_hook=step_hook, progress=progress,
                             call_hook=call_hook, exchange_hook=exchange_hook)
    why = "asked for" if engine == "master" else why_master(
        scenario, fmu_dir, call_hook=call_hook, exchange_hook=exchange_hook, fmus=fmus)
    if engine == "runner" and why is not None:
        raise RunnerUnavailable(f"the runner cannot run {scenario.name}: {why}")
    if why is None:
        from cosim.engine.validation import validate_scenario
        validate_scenario(scenario, fmu_dir)
        try:
            r = Runner(fmu_dir)
        except RunnerUnavailable as err:
            why = str(err)
        else:
            try:
                return r.simulate(scenario, csv, keep, progress, step_hook=step_hook, validated=True)
            finally:
                r.close()
    res = master.simulate(scenario, fmu_dir, csv, keep, progress, call_hook=call_hook,
                          exchange_hook=exchange_hook, step_hook=step_hook, fmus=fmus)
    res.engine = f"master: {why}"
    return res
