"""What gating the timing decisions on identified data would cost (``maglev.delay.IDENTIFIED``).

``DelayEstimator`` decides on the lead of a ridge regression; on its first samples the data are
rank-deficient (the four coils share one voltage, so a sample adds one row) and the ridge's
solution is proportional to the regressor: the lead says nothing of the response. A gate
(``TimingSettings.identified`` > 0) lets only data that determine every coefficient decide.
This script runs the plain-Python closed loop (``maglev.closed_loop``) on the hosts that need a
timing decision, with the gate off (the default) and on, and prints when the delay switch and
late sampling come, whether the magnet touched, and the largest gap excursion.

    python studies/decision_gate.py [--identified 1e-6] [--persistence 3]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from maglev.closed_loop import steps                                     # noqa: E402
from maglev.controller import MaglevController                           # noqa: E402
from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance  # noqa: E402
from maglev.modes import GAP_LENGTH, SEMI_ZERO_POWER, ZERO_POWER         # noqa: E402
from maglev.parameters import MagnetParameters                           # noqa: E402
from maglev.plant import MaglevPlant                                     # noqa: E402
from maglev.delay import TimingSettings   # noqa: E402
from maglev.timing import JACOBI, REVERSE_GAUSS_SEIDEL   # noqa: E402

P = MagnetParameters()
MIXED = [1e-3, 2e-3, 3e-3] * 400


def gap_step(t):
    return 5e-3 if t < 0.5 else 7e-3


#: name: (order, steps, mode, gap command, plant start gap, disturbance kwargs, plant params)
CASES = {
    "Jacobi, h = 3 ms, gap step 5 -> 7 mm": (JACOBI, [3e-3] * 500, GAP_LENGTH, gap_step, 5e-3, {}, P),
    "Jacobi, h = 5 ms, gap step 5 -> 7 mm": (JACOBI, [5e-3] * 300, GAP_LENGTH, gap_step, 5e-3, {}, P),
    "Jacobi, 1 ms, zero-power, 20 N": (JACOBI, [1e-3] * 2000, ZERO_POWER, P.z0, P.z0,
                                       {"F_step": 20.0, "t_step": 0.5}, P),
    "reverse GS, mixed 1, 2, 3 ms, gap step": (REVERSE_GAUSS_SEIDEL, MIXED[:750], GAP_LENGTH,
                                               gap_step, 5e-3, {}, P),
    "reverse GS, mixed 1, 2, 3 ms, zero-power, 20 N": (REVERSE_GAUSS_SEIDEL, MIXED, ZERO_POWER, P.z0,
                                                       P.z0, {"F_step": 20.0, "t_step": 0.5}, P),
    "reverse GS, mixed 1, 2, 3 ms, semi-zero-power, 1 kg": (
        REVERSE_GAUSS_SEIDEL, MIXED, SEMI_ZERO_POWER, P.z0, P.z0, {"load_mass": 1.0, "t_load": 0.5}, P),
}


def run(case, settings: TimingSettings) -> dict:
    order, hs, mode, z_ref, z_start, dist_kw, params = case
    plant = MaglevPlant(params, z_start=z_start)
    ctrl = MaglevController(P)
    ctrl.timing.settings = settings
    dist = LinearMotorDisturbance(DisturbanceParameters(**dist_kw))
    switch = late = None
    contact, excursion, t_ref = 0, 0.0, 0.25
    for t, _, _ in steps(len(hs), plant, ctrl, dist, hs, z_ref, mode, order):
        st = ctrl.state
        if switch is None and st.delay == 1:
            switch = t
        if late is None and st.late:
            late = t
        contact = max(contact, plant.contact)
        if t > t_ref:
            zr = z_ref(t) if callable(z_ref) else z_ref
            excursion = max(excursion, max(abs(g - zr) for g in plant.gaps))
    return {"delay 1 at": switch, "late at": late, "contact": contact, "excursion": excursion}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--identified", type=float, default=1e-6, help="the gate's threshold (> 0)")
    ap.add_argument("--persistence", type=int, default=TimingSettings().persistence,
                    help="the persistence with the gate on")
    args = ap.parse_args(argv)
    gates = {"off (default)": TimingSettings(),
             f"identified {args.identified:g}, persistence {args.persistence}":
             TimingSettings(identified=args.identified, persistence=args.persistence)}
    ms = lambda t: "-" if t is None else f"{1e3 * t:.0f} ms"                # noqa: E731
    print(f"{'case':52s} {'gate':34s} {'delay 1 at':>10s} {'late at':>8s} {'contact':>7s} "
          f"{'max |gap - command| after 0.25 s':>34s}")
    for name, case in CASES.items():
        for gate, s in gates.items():
            r = run(case, s)
            print(f"{name:52s} {gate:34s} {ms(r['delay 1 at']):>10s} {ms(r['late at']):>8s} "
                  f"{r['contact']:7d} {1e3 * r['excursion']:31.3f} mm")


if __name__ == "__main__":
    main()
