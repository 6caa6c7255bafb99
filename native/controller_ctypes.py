"""The native controller law (native/controller, native/common) driven from Python through ctypes.

For the equivalence tests: ``build()`` compiles the C sources into a shared library
(``cc -shared -fPIC``, the flags the FMUs use plus optional sanitizers; the optimisation level
``-O2`` unless ``build(opt=...)`` or the environment's ``MAGLEV_C_OPT`` says another, so that the
twin tests run against ``-O0`` too), ``CController`` has the
interface of ``maglev.controller.MaglevController`` that the tests and ``maglev.closed_loop`` use
(``step``, ``sample``, ``voltages``, ``Fd_hat``, ``z_star``, ``gap_hat``, ...), and
``c_design_dof`` returns the C design of one degree of freedom as a dict of the fields of
``maglev.design.DofDesign``.

Not bundled into any FMU; plain Python with numpy and ``maglev.observer_states``.
"""
from __future__ import annotations

import ctypes as C
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from maglev.observer_states import MAX as _NO     # the observer's layout, declared once

HERE = Path(__file__).resolve().parent
def _is_program(path: Path) -> bool:
    """Whether a C file defines ``main`` (a benchmark): no part of the law's library."""
    return re.search(r"^\s*int\s+main\s*\(", path.read_text(encoding="utf-8"), re.M) is not None


SOURCES = [p for p in sorted((HERE / "common").glob("*.c")) + sorted((HERE / "controller").glob("*.c"))
           if not _is_program(p)]
HEADERS = sorted((HERE / "common").glob("*.h")) + sorted((HERE / "controller").glob("*.h"))
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-ffp-contract=off", "-O2")
#: Optimisation levels ``build`` accepts (``opt``, or ``MAGLEV_C_OPT``).
OPT_LEVELS = ("-O0", "-O1", "-O2", "-O3", "-Os")
SANITIZE = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all")

# a few lines the test library adds: the size of the state, for copies from Python
_SHIM = r"""
#include <stddef.h>
#include "maglev_controller.h"
size_t mgl_test_controller_size(void) { return sizeof(MglController); }
size_t mgl_test_params_size(void) { return sizeof(MglControllerParams); }
size_t mgl_test_design_size(void) { return sizeof(MglDofDesign); }
void mgl_test_controller_coil(const MglController *c, double out[2])
{
    out[0] = c->supervisor.coil[0];
    out[1] = c->supervisor.coil[1];
}
size_t mgl_test_timing_size(void) { return sizeof(MglDelayEstimator); }
const MglDelayEstimator *mgl_test_timing(const MglController *c) { return &c->supervisor.timing; }
void mgl_test_controller_timing(const MglController *c, int out[3])
{
    out[0] = c->supervisor.delay;
    out[1] = c->supervisor.late;
    out[2] = c->supervisor.cell[0] * 1000 + c->supervisor.cell[1];
}
void mgl_test_controller_sched(const MglController *c, double out[2])
{
    out[0] = c->supervisor.sched[0];
    out[1] = c->supervisor.sched[1];
}
"""


def compiler() -> str | None:
    """The system's C compiler (``$CC``, cc, gcc or clang), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def opt_level(opt: str | None = None) -> str:
    """The optimisation flag: ``opt``, else ``$MAGLEV_C_OPT``, else -O2; ValueError if unknown."""
    opt = opt or os.environ.get("MAGLEV_C_OPT") or "-O2"
    if opt not in OPT_LEVELS:
        raise ValueError(f"optimisation level {opt!r} is not one of {', '.join(OPT_LEVELS)}")
    return opt


def compile_command(out: Path, sanitize: bool = False, extra=(), opt: str | None = None) -> list[str]:
    """The command that builds the shared library ``out`` from the sources (``opt``: the
    optimisation flag, ``opt_level``)."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC, or install cc/gcc/clang)")
    flags = [f for f in CFLAGS if not f.startswith("-O")] + [opt_level(opt)]
    return [cc, *flags, *(SANITIZE if sanitize else ()), "-shared", "-fPIC",
            f"-I{HERE / 'common'}", f"-I{HERE / 'controller'}", *map(str, SOURCES), *extra,
            "-o", str(out), "-lm"]


def build(out_dir: Path | None = None, sanitize: bool = False,
          opt: str | None = None) -> tuple[Path, str]:
    """Compile the law into a shared library; returns (path, compiler's warnings/errors text).

    The library's name carries a hash of the sources, the flags and the compiler, so a changed
    source or another optimisation level (``opt_level(opt)``) is built apart.
    """
    opt = opt_level(opt)
    digest = hashlib.sha1()
    for f in (*SOURCES, *HEADERS):
        digest.update(f.read_bytes())
    digest.update(_SHIM.encode() + bytes(sanitize) + opt.encode() + str(compiler()).encode())
    out_dir = Path(out_dir or tempfile.gettempdir()) / "maglev_native_test"
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / f"libmaglev_controller_{digest.hexdigest()[:12]}{'_san' if sanitize else ''}.so"
    shim = out_dir / f"shim_{digest.hexdigest()[:12]}.c"   # one per build: builds may run at once
    shim.write_text(_SHIM)
    cmd = compile_command(lib, sanitize, extra=(str(shim),), opt=opt)
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")
    return lib, res.stderr


# -- the C structs ------------------------------------------------------------------------
PLANT_FIELDS = ("m", "J_alpha", "J_beta", "N", "R", "L", "S", "E_PM", "l_PM", "z0", "d", "k_force")


class PlantParams(C.Structure):
    _fields_ = [(n, C.c_double) for n in PLANT_FIELDS]


class TimingSettings(C.Structure):
    """MglTimingSettings (maglev.delay.TimingSettings)."""
    _fields_ = [(n, C.c_double) for n in ("excitation", "forgetting", "ridge", "margin",
                                          "dead_band", "identified")] + [("persistence", C.c_int)]


class SensorSettings(C.Structure):
    """MglSensorSettings (maglev.sensors.SensorSettings)."""
    _fields_ = [(n, C.c_double) for n in ("range_tol", "parity_tol", "jump_tol", "frozen_eps",
                                          "move_eps", "frozen_time", "recover_time",
                                          "persist_time")]


class CoilSettings(C.Structure):
    """MglCoilSettings (maglev.coil.CoilSettings; its factor_range is factor_min, factor_max)."""
    _fields_ = [("tolerance", C.c_double * 2), ("least", C.c_double * 2)] + \
               [(n, C.c_double) for n in ("forgetting", "information", "confidence", "agreement",
                                          "factor_min", "factor_max")] + \
               [("evidence", C.c_double * 2)] + \
               [(n, C.c_double) for n in ("evidence_max", "step_evidence", "stability",
                                          "consistency", "fit", "exact", "samples", "noisy_agreement",
                                          "excitation")]


#: ControllerConfig's fields of the design's tunables, as MglControllerParams holds them.
DESIGN_FIELDS = ("observer_speeds", "cell_gap", "cell_current", "hysteresis", "schedule_gaps",
                 "schedule_tau", "current_limit_tau")
#: ControllerConfig's fields of the estimators' settings -> the C struct.
SETTINGS_STRUCTS = {"timing": TimingSettings, "sensors": SensorSettings, "coil": CoilSettings}


class ControllerParams(C.Structure):
    _fields_ = [("Ts", C.c_double), ("tau", C.c_double), ("fc", C.c_double), ("e_max", C.c_double),
                ("delay_steps", C.c_int), ("observer", C.c_int), ("integral", C.c_int),
                ("adapt_coil", C.c_int), ("z_min", C.c_double), ("z_max", C.c_double), ("i_min", C.c_double),
                ("i_max", C.c_double), ("gap_sensor_min", C.c_double),
                ("gap_sensor_max", C.c_double), ("nominal", PlantParams),
                ("observer_speeds", C.c_double * 5), ("cell_gap", C.c_double),
                ("cell_current", C.c_double), ("hysteresis", C.c_double),
                ("schedule_gaps", C.c_double * 2), ("schedule_tau", C.c_double),
                ("current_limit_tau", C.c_double), ("timing", TimingSettings),
                ("sensors", SensorSettings), ("coil", CoilSettings)]


class DofModel(C.Structure):
    _fields_ = [(n, C.c_double) for n in ("m", "K_A", "K_B", "R", "L", "f_off")]


class DofDesign(C.Structure):
    _fields_ = [("no", C.c_int), ("Phi", C.c_double * (_NO * _NO)), ("Gam", C.c_double * _NO),
                ("off", C.c_double * _NO), ("M", C.c_double * (2 * _NO)), ("Fx", C.c_double * 3)] + \
               [(n, C.c_double) for n in ("Fu", "Fw", "Kr", "K_A", "K_B", "f_off")]


class DelayEstimator(C.Structure):
    """MglDelayEstimator (maglev.delay.DelayEstimator), read for the decisions' statistics."""
    _fields_ = [("f0", C.c_double), ("lPM", C.c_double), ("pm", C.c_double),
                ("settings", TimingSettings), ("has_prev", C.c_int),
                ("prev_g", C.c_double * 4), ("prev_i", C.c_double * 4), ("n_out", C.c_int),
                ("e1", C.c_double * 4), ("e2", C.c_double * 4), ("S", C.c_double * 10),
                ("q", C.c_double * 4), ("count", C.c_int), ("favour", C.c_int),
                ("updates", C.c_long), ("lead", C.c_double), ("info", C.c_double),
                ("S5", C.c_double * 15), ("q5", C.c_double * 5), ("late_count", C.c_int),
                ("late_favour", C.c_int), ("late_updates", C.c_long), ("late_found", C.c_int),
                ("late_lead", C.c_double), ("late_info", C.c_double)]


class Outputs(C.Structure):
    """MglControllerOutputs (every other mirror is named as its C struct without Mgl)."""
    _c_name_ = "MglControllerOutputs"
    _fields_ = [("e", C.c_double * 4)] + \
               [(n, C.c_double) for n in ("Fd_hat", "z_star", "z_hat", "dz_hat", "T_alpha_hat",
                                          "T_beta_hat", "gap_residual")] + \
               [("sensor_fault", C.c_int)]


class Library:
    """The loaded library with its function signatures."""

    def __init__(self, path: Path):
        self.path = Path(path)
        lib = self.lib = C.CDLL(str(path))
        D, P, I, S = C.c_double, C.c_void_p, C.c_int, C.c_size_t
        sig = {
            "mgl_controller_default_params": (None, [P]),
            "mgl_controller_init": (I, [P, P, C.c_char_p, S]),
            "mgl_controller_step": (I, [P, D, P, P, D, I, C.c_char_p, S]),
            "mgl_controller_sample": (I, [P, P, P, D, I, C.c_char_p, S]),
            "mgl_controller_outputs": (None, [P, P]),
            "mgl_controller_next_event": (I, [P, C.c_char_p, S]),
            "mgl_dof_model": (None, [P, I, D, D, P]),
            "mgl_design_dof": (I, [P, D, D, I, I, I, I, P, P, C.c_char_p, S]),
            "mgl_plant_params_default": (None, [P]),
            "mgl_design_nodes": (I, [D, D, D, D, P, P]),
            "mgl_test_controller_size": (S, []),
            "mgl_test_params_size": (S, []),
            "mgl_test_design_size": (S, []),
            "mgl_test_controller_coil": (None, [P, P]),
            "mgl_test_timing_size": (S, []),
            "mgl_test_timing": (C.POINTER(DelayEstimator), [P]),
            "mgl_test_controller_timing": (None, [P, P]),
            "mgl_test_controller_sched": (None, [P, P]),
        }
        for name, (res, args) in sig.items():
            f = getattr(lib, name)
            f.restype, f.argtypes = res, args
        assert lib.mgl_test_params_size() == C.sizeof(ControllerParams)
        assert lib.mgl_test_design_size() == C.sizeof(DofDesign)
        assert lib.mgl_test_timing_size() == C.sizeof(DelayEstimator)
        self.state_size = lib.mgl_test_controller_size()


def settings_struct(settings):
    """The C struct of a ``TimingSettings``, ``SensorSettings`` or ``CoilSettings`` (same fields)."""
    import dataclasses
    struct = {"TimingSettings": TimingSettings, "SensorSettings": SensorSettings,
              "CoilSettings": CoilSettings}[type(settings).__name__]()
    for f in dataclasses.fields(settings):
        v = getattr(settings, f.name)
        if f.name == "factor_range":
            struct.factor_min, struct.factor_max = v
        elif isinstance(v, tuple):
            getattr(struct, f.name)[:] = v
        else:
            setattr(struct, f.name, v)
    return struct


def _params(lib: Library, params=None, **kw) -> ControllerParams:
    """MglControllerParams: the defaults, the nominal plant ``params`` (MagnetParameters) and ``kw``:
    the FMU's parameters, ``DESIGN_FIELDS`` (tuples for the arrays) and the settings dataclasses
    (``timing``, ``sensors``, ``coil``), as ``ControllerConfig`` names them."""
    p = ControllerParams()
    lib.lib.mgl_controller_default_params(C.byref(p))
    if params is not None:
        for n in PLANT_FIELDS:
            setattr(p.nominal, n, getattr(params, n))
    for k, v in kw.items():
        if k == "disturbance_observer":
            k, v = "observer", int(bool(v))
        elif k in ("integral", "adapt_coil"):
            v = int(bool(v))
        elif k in SETTINGS_STRUCTS:
            v = settings_struct(v)
        if isinstance(v, tuple):
            getattr(p, k)[:] = v
        else:
            setattr(p, k, v)
    return p


class NativeError(ValueError):
    """A call of the C law refused, with its message."""


class CController:
    """The C law with the interface of ``maglev.controller.MaglevController`` (what the tests use).

    Parameters are those of ``MaglevController`` plus ``gap_sensor_min``/``gap_sensor_max``; a
    refused parameter raises ``NativeError`` (a ValueError) with the C message.
    """

    def __init__(self, lib: Library, params=None, **kw):
        self._lib = lib
        self._p = _params(lib, params, **kw)
        self._buf = C.create_string_buffer(lib.state_size)
        self._msg = C.create_string_buffer(512)
        if lib.lib.mgl_controller_init(self._buf, C.byref(self._p), self._msg, 512):
            raise NativeError(self._msg.value.decode())
        self.Ts = self._p.Ts
        self._gaps = (C.c_double * 4)()
        self._cur = (C.c_double * 4)()
        self._out = Outputs()

    def _call(self, fn, *args):
        if fn(self._buf, *args, self._msg, 512):
            raise NativeError(self._msg.value.decode())
        self._lib.lib.mgl_controller_outputs(self._buf, C.byref(self._out))
        return tuple(self._out.e)

    def sample(self, gaps, currents, z_ref: float, mode: int):
        self._gaps[:] = gaps
        self._cur[:] = currents
        return self._call(self._lib.lib.mgl_controller_sample, self._gaps, self._cur,
                          float(z_ref), int(mode))

    def step(self, h: float, gaps, currents, z_ref: float, mode: int):
        self._gaps[:] = gaps
        self._cur[:] = currents
        return self._call(self._lib.lib.mgl_controller_step, float(h), self._gaps, self._cur,
                          float(z_ref), int(mode))

    # -- state ---------------------------------------------------------------------------
    def get_state(self) -> bytes:
        return self._buf.raw

    def set_state(self, state: bytes) -> None:
        C.memmove(self._buf, state, len(state))
        self._lib.lib.mgl_controller_outputs(self._buf, C.byref(self._out))

    @property
    def coil(self) -> tuple[float, float]:
        """The adopted coil's (L, R) as factors of the nominal [-] (``ControllerState.coil``)."""
        out = (C.c_double * 2)()
        self._lib.lib.mgl_test_controller_coil(self._buf, out)
        return (out[0], out[1])

    @property
    def timing(self) -> DelayEstimator:
        """A copy of the delay estimator's struct (its counts, favours, leads, identifications)."""
        p = self._lib.lib.mgl_test_timing(self._buf)
        return DelayEstimator.from_buffer_copy(p.contents)

    @property
    def schedule(self) -> tuple[int, int, int]:
        """(delay, late, cell as 1000 gap index + current index) the present designs are for."""
        out = (C.c_int * 3)()
        self._lib.lib.mgl_test_controller_timing(self._buf, out)
        return tuple(out)

    @property
    def sched(self) -> tuple[float, float]:
        """The low-passed scheduling variables (gap [m], current [A])."""
        out = (C.c_double * 2)()
        self._lib.lib.mgl_test_controller_sched(self._buf, out)
        return (out[0], out[1])

    def drain_events(self) -> list[str]:
        ev = []
        while self._lib.lib.mgl_controller_next_event(self._buf, self._msg, 512):
            ev.append(self._msg.value.decode())
        return ev

    # -- outputs, as MaglevController's -----------------------------------------------------
    def outputs(self) -> Outputs:
        self._lib.lib.mgl_controller_outputs(self._buf, C.byref(self._out))
        return self._out

    @property
    def voltages(self):
        return tuple(self.outputs().e)

    @property
    def Fd_hat(self):
        return self.outputs().Fd_hat

    @property
    def z_star(self):
        return self.outputs().z_star

    @property
    def gap_hat(self):
        return self.outputs().z_hat

    @property
    def gap_rate_hat(self):
        return self.outputs().dz_hat

    @property
    def torque_hat(self):
        o = self.outputs()
        return (o.T_alpha_hat, o.T_beta_hat)

    @property
    def sensor_fault(self):
        return self.outputs().sensor_fault

    @property
    def gap_residual(self):
        return self.outputs().gap_residual


def c_design_dof(lib: Library, params, dof: int, g_op: float, i_op: float, Ts: float, tau: float,
                 mode: int, delay_steps: int = 0, disturbance_observer: bool = True,
                 integral: bool = True, observer_speeds=None) -> dict:
    """The C design of ``dof_model(params, dof, g_op, i_op)``: the fields of DofDesign as arrays
    (``observer_speeds``: by default the C configuration's, mgl_controller_default_params)."""
    if observer_speeds is None:
        observer_speeds = tuple(_params(lib).observer_speeds)
    p = PlantParams(*(getattr(params, n) for n in PLANT_FIELDS))
    m = DofModel()
    lib.lib.mgl_dof_model(C.byref(p), dof, g_op, i_op, C.byref(m))
    d = DofDesign()
    msg = C.create_string_buffer(256)
    if lib.lib.mgl_design_dof(C.byref(m), Ts, tau, mode, delay_steps, int(bool(disturbance_observer)),
                              int(bool(integral)), (C.c_double * 5)(*observer_speeds),
                              C.byref(d), msg, 256):
        raise NativeError(msg.value.decode())
    no = d.no
    return {"Phi": np.array(d.Phi).reshape(_NO, _NO)[:no, :no], "Gam": np.array(d.Gam)[:no],
            "off": np.array(d.off)[:no], "M": np.array(d.M).reshape(_NO, 2)[:no],
            "Fx": np.array(d.Fx), "Fu": d.Fu, "Fw": d.Fw, "Kr": d.Kr, "K_A": d.K_A,
            "K_B": d.K_B, "f_off": d.f_off}


def c_design_nodes(lib: Library, period: float, Ts: float, h_min: float, h_max: float):
    """``maglev.timing.design_nodes`` of the C (``mgl_design_nodes``): None, or (nodes, weights)."""
    nodes, weights = (C.c_double * 8)(), (C.c_double * 8)()
    n = lib.lib.mgl_design_nodes(period, Ts, h_min, h_max, nodes, weights)
    return None if n == 0 else (tuple(nodes[:n]), tuple(weights[:n]))
