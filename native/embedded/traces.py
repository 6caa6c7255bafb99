"""Input traces of the controller, recorded from the closed loop with the native C law.

    python -m native.embedded.traces [--out build/embedded/traces] [NAME ...]

Each trace is the C controller's inputs at every sample (h, gaps, currents, z_ref, mode) and its
outputs as the host's C build gives them (mgl_controller_outputs: voltages and estimates),
recorded from ``maglev.closed_loop.steps`` with ``native.controller_ctypes.CController`` (the law
of native/controller and native/common, built for the host with the FMUs' flags) in the place of
the Python controller, the Python plant and loads, Gauss-Seidel at Ts = 1 ms: the loop the
twin tests run. The settings are those of the project's scenarios (``system.scenarios``: the
controller's, plant's and loads' parameters and the scheduled mode and gap command), cut to the
first seconds that hold each trace's event, so that the QEMU replays stay short:

- ``fig7``: zero-power, 20 N from 1 s; 1.5 s;
- ``fig11``: semi-zero-power (fc 0.5 Hz), 20 N from 1 s; 1.5 s;
- ``fig19``: fig. 19a, gap-length, the command 5 -> 7 mm at 1 s: the schedule's cells change;
  1.6 s;
- ``coil``: zero-power, adapt_coil on, the plant's L x0.7 (the nominal design falls short): the
  coil adaptation adopts; 0.4 s;
- ``fault``: semi-zero-power, 1 kg from 0.3 s, gap sensor 2 stuck from 0.2 s (the sensor monitor
  excludes it and reconstructs gap2); 0.5 s.

The files are little-endian doubles (the layout is harness.c's): 23 doubles a sample, 3 to 300
kB each, made again in a few seconds rather than committed. ``record`` checks what each trace must
hold (the cell change, the adoption, the fault).
"""
from __future__ import annotations

import argparse
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE.parent.parent / "build" / "embedded" / "traces"
MAGIC = 1296518228.0          # "MGLT"
VERSION = 1.0
TRACE_IN, TRACE_EXPECTED = 11, 12
#: harness.c's parameter codes
PARAM_CODES = {"Ts": 1, "tau": 2, "fc": 3, "e_max": 4, "delay_steps": 5, "observer": 6,
               "integral": 7, "adapt_coil": 8}
OUTPUT_NAMES = ("e1", "e2", "e3", "e4", "Fd_hat", "z_star", "z_hat", "dz_hat", "T_alpha_hat",
                "T_beta_hat", "gap_residual", "sensor_fault")


@dataclass(frozen=True)
class TraceSpec:
    scenario: str                 #: the function of system.scenarios
    seconds: float
    controller: dict = field(default_factory=dict)   #: over the scenario's
    plant_L: float = 1.0          #: the plant's coil L as a factor of Table 1's
    stuck_sensor: int = 0         #: a gap sensor that sticks at z0 ...
    stuck_from: float = 0.0       #: ... from this time [s]
    extra: dict = field(default_factory=dict)        #: parameters over the scenario's


TRACES = {
    "fig7": TraceSpec("fig7", 1.5),
    "fig11": TraceSpec("fig11", 1.5),
    "fig19": TraceSpec("fig19a", 1.6),
    "coil": TraceSpec("fig7", 0.4, controller={"adapt_coil": 1}, plant_L=0.7,
                      extra={"disturbance.F_step": 0.0}),
    "fault": TraceSpec("fig20", 0.5, stuck_sensor=2, stuck_from=0.2,
                       extra={"disturbance.t_load": 0.3}),
}


def _schedule(value):
    """A callable of time from a scenario's input: a constant or [(t, v), ...] held from each t."""
    if isinstance(value, (list, tuple)):
        pts = sorted(value)
        return lambda t: [v for (ti, v) in pts if ti <= t + 1e-12][-1]
    return lambda t: value


class Recorder:
    """A controller that records what it is given and what it gives."""

    def __init__(self, ctrl):
        self.c, self.rows = ctrl, []

    def step(self, h, gaps, currents, z_ref, mode):
        e = self.c.step(h, gaps, currents, z_ref, mode)
        o = self.c.outputs()
        self.rows.append((h, *gaps, *currents, z_ref, mode, *o.e, o.Fd_hat, o.z_star, o.z_hat,
                          o.dz_hat, o.T_alpha_hat, o.T_beta_hat, o.gap_residual, o.sensor_fault))
        self.c.drain_events()
        return e

    def __getattr__(self, name):
        return getattr(self.c, name)


def record(name: str, lib=None):
    """(params {code name: value}, rows (n, 23), checks {what: bool}) of the trace ``name``."""
    from maglev.closed_loop import steps
    from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
    from maglev.parameters import MagnetParameters
    from maglev.plant import MaglevPlant
    from native import controller_ctypes as cc
    from system import scenarios

    spec = TRACES[name]
    sc = getattr(scenarios, spec.scenario)()
    pars = {**sc.parameters, **spec.extra}
    ckw = {k.split(".", 1)[1]: v for k, v in pars.items() if k.startswith("controller.")}
    ckw.update(spec.controller)
    pkw = {k.split(".", 1)[1]: v for k, v in pars.items() if k.startswith("plant.")}
    dkw = {k.split(".", 1)[1]: v for k, v in pars.items() if k.startswith("disturbance.")}
    P = MagnetParameters()
    lib = lib or cc.Library(cc.build()[0])
    ctrl = Recorder(cc.CController(lib, P, **ckw))
    plant = MaglevPlant(P.with_(L=P.L * spec.plant_L), **pkw)
    dist = LinearMotorDisturbance(DisturbanceParameters(**dkw))
    mode = _schedule(sc.inputs.get("controller.mode", 0))
    z_ref = _schedule(sc.inputs.get("controller.z_ref", P.z0))
    measure = None
    if spec.stuck_sensor:
        def measure(t, g, k=spec.stuck_sensor - 1):
            g = list(g)
            if t >= spec.stuck_from:
                g[k] = P.z0
            return g
    h = ctrl.Ts
    n = int(round(spec.seconds / h))
    cells, coils = [], []
    for _ in steps(n, plant, ctrl, dist, h, z_ref, mode, measure=measure):
        if ctrl.rows:
            cells.append(ctrl.schedule[2])
            coils.append(ctrl.coil)
    rows = np.array(ctrl.rows, dtype=float)
    params = {k: float(v) for k, v in ckw.items() if k in PARAM_CODES}
    unknown = set(ckw) - set(PARAM_CODES)
    if unknown:
        raise ValueError(f"trace {name}: parameters the harness does not set: {sorted(unknown)}")
    checks = {"levitates": bool(np.all(rows[:, 1:5] > 1e-3))}
    if name == "fig19":
        checks["the schedule's cell changes"] = len(set(cells)) > 1
    if name == "coil":
        checks["a coil is adopted"] = coils[-1] != (1.0, 1.0)
    if name == "fault":
        checks["the sensor fault is flagged"] = bool(np.any(rows[:, -1] != 0))
    return params, rows, checks


def write(path: Path, params: dict, rows: np.ndarray) -> None:
    head = [MAGIC, VERSION, float(len(params)), float(len(rows))]
    for k, v in params.items():
        head += [float(PARAM_CODES[k]), v]
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        f.write(struct.pack(f"<{len(head)}d", *head))
        f.write(np.ascontiguousarray(rows, dtype="<f8").tobytes())


def read(path: Path):
    """(params {code: value}, rows (n, 23)) of a trace file."""
    b = Path(path).read_bytes()
    magic, version, n_params, n = struct.unpack_from("<4d", b)
    assert magic == MAGIC and version == VERSION, f"{path}: not a trace"
    pairs = struct.unpack_from(f"<{2 * int(n_params)}d", b, 32)
    off = 32 + 16 * int(n_params)
    rows = np.frombuffer(b, dtype="<f8", offset=off).reshape(int(n), TRACE_IN + TRACE_EXPECTED)
    return dict(zip(pairs[::2], pairs[1::2])), rows


def cut(path: Path, n: int, out: Path) -> Path:
    """The first ``n`` samples of the trace ``path``, written to ``out``."""
    codes, rows = read(path)
    names = {c: k for k, c in PARAM_CODES.items()}
    write(out, {names[int(c)]: v for c, v in codes.items()}, rows[:n])
    return out


def make(names=None, out: Path = OUT, lib=None) -> dict:
    """Record and write the traces ``names`` (default all); returns {name: path}. Raises when a
    trace lacks its event."""
    paths = {}
    for name in names or TRACES:
        params, rows, checks = record(name, lib)
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise RuntimeError(f"trace {name}: {', '.join(bad)}: not so")
        paths[name] = out / f"{name}.bin"
        write(paths[name], params, rows)
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help=f"of {', '.join(TRACES)} (default all)")
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    for name, p in make(a.names or None, a.out).items():
        print(f"{name}: {p} ({p.stat().st_size // 1024} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
