"""One sample of the Python controller, several revisions side by side in one process.

``python -m cosim.bench.controller --kinds sample --against REV[,REV...]`` runs this: each
revision's ``maglev`` package is copied under a name of its own (``maglev_<rev>``: the package
imports itself only relatively, so the copy is a second, independent package) and imported into
one process beside this checkout's. For each, the zero-power experiment of Fig. 7's kind (20 N
step at 0.5 s, coil adaptation on) is run by its own ``closed_loop.run`` at 1 ms steps, twice
(the first run makes the designs of the cells the magnet visits); the second run records every
``MaglevController.step``'s arguments and, every ``CHUNK`` samples, the controller's state
(``get_state``). The samples are then replayed chunk by chunk from those states, the revisions in
turn for each chunk, ``repeat`` times; a chunk's fastest replay counts (``time.thread_time``, as
timeit's minimum: a burst of load elsewhere spoils one replay, not the figure), and a revision's
figure is the sum of its chunks' over its samples.

Why in one process and interleaved: on a shared machine the load moves within seconds, and two
child processes measured one after the other (the ``fixed`` kind) differ by 20 % or more on the
same code; chunks of 50 samples of each revision, taken in turn, see the same load.
"""
from __future__ import annotations

import importlib
import shutil
import sys
import time
from pathlib import Path

#: Samples replayed from one saved state.
CHUNK = 50


def package_copy(tree: Path, name: str, into: Path) -> str:
    """Copy ``tree``'s ``maglev`` package to ``into/name``; the name to import it by."""
    shutil.copytree(tree / "maglev", into / name)
    return name


def _recording(pkg: str, seconds: float):
    """(controller, the unwrapped step, the recorded arguments, the saved states) of ``pkg``."""
    closed_loop = importlib.import_module(pkg + ".closed_loop")
    controller = importlib.import_module(pkg + ".controller")
    disturbance = importlib.import_module(pkg + ".disturbance")
    cls = controller.MaglevController
    step = cls.step

    def once(record=None, states=None):
        ctl = cls()
        if record is not None:
            def recorded(self, *args):
                if len(record) % CHUNK == 0:
                    states.append(self.get_state())
                record.append(args)
                return step(self, *args)
            cls.step = recorded
        try:
            closed_loop.run(seconds, controller=ctl, mode=1, disturbance=disturbance.LinearMotorDisturbance(
                disturbance.DisturbanceParameters(F_step=20.0, t_step=0.5)))
        finally:
            cls.step = step
        return ctl

    once()                              # the designs of the cells visited, cached
    record, states = [], []
    ctl = once(record, states)
    return ctl, step, record, states


def compare(packages: dict, seconds: float = 2.0, repeat: int = 8) -> dict:
    """Per package name (importable: ``sys.path`` holds it), the fastest CPU time of one
    ``MaglevController.step`` [us], replayed chunk by chunk in turn (module docstring)."""
    runs = {name: _recording(pkg, seconds) for name, pkg in packages.items()}
    n = min(len(r[3]) for r in runs.values())
    best = {name: [float("inf")] * n for name in runs}
    clock = time.thread_time
    for _ in range(repeat):
        for k in range(n):
            for name, (ctl, step, record, states) in runs.items():
                chunk = record[k * CHUNK:(k + 1) * CHUNK]
                ctl.set_state(states[k])
                t0 = clock()
                for args in chunk:
                    step(ctl, *args)
                dt = clock() - t0
                if dt < best[name][k]:
                    best[name][k] = dt
    return {name: 1e6 * sum(b) / min(n * CHUNK, len(runs[name][2])) for name, b in best.items()}


def run_in_process(checkout: Path, others: dict, into: Path, seconds: float, repeat: int) -> dict:
    """``compare`` of this checkout's ``maglev`` and the trees ``others`` (label -> tree)."""
    sys.path.insert(0, str(into))
    sys.path.insert(0, str(checkout))
    packages = {"this checkout": "maglev"}
    for label, tree in others.items():
        packages[label] = package_copy(tree, "maglev_" + "".join(c if c.isalnum() else "_"
                                                                  for c in label), into)
    return compare(packages, seconds, repeat)
