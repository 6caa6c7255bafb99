"""``python -m cosim.bench.controller``: what one sample of the Python controller costs, old against new.

    python -m cosim.bench.controller [--against REV] [--repeat 5] [--seconds 2]

Measures, in one run and interleaved, the plain-Python ``MaglevController`` of this checkout
and of the git revision ``--against`` (default ``main``; extracted with ``git archive`` into a
temporary folder), each in a child process of its own so that each imports its own ``maglev``:

1. **fixed step**: the zero-power experiment of Fig. 7's kind (20 N step at 0.5 s, coil
   adaptation on, the defaults) run by ``maglev.closed_loop.run`` with a 1 ms step for
   ``--seconds`` after a warm-up run of the same (so the designs of the cells the magnet visits
   are cached, as in a long run); the time of ``MaglevController.step`` alone, per sample;
2. **mixed steps**: a host whose step changes every step: ``--steps`` steps drawn uniformly
   from 0.5 to 2 ms (seeded), Gauss-Seidel, zero-power, the plant ``maglev.plant.MaglevPlant``;
   the time of ``MaglevController.step`` per step, designs included (none cached before: a
   host that runs once).

Each figure is the CPU time of the child's own thread (``time.thread_time``), which a loaded
machine disturbs less than the wall time (printed beside it). The fastest of ``--repeat`` runs
counts, as timeit does. Every figure is printed; nothing is asserted.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: The child: runs one measurement with the ``maglev`` of its working folder; prints JSON.
CHILD = r"""
import json, random, sys, time
sys.path.insert(0, ".")
from maglev.closed_loop import run
from maglev.controller import MaglevController
from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
from maglev.plant import MaglevPlant, PlantInputs
kind, seconds, n_steps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
step = MaglevController.step
spent = [0.0, 0.0, 0]
def timed(self, *a, **k):
    c0, w0 = time.thread_time(), time.perf_counter()
    out = step(self, *a, **k)
    spent[0] += time.thread_time() - c0
    spent[1] += time.perf_counter() - w0
    spent[2] += 1
    return out
if kind == "fixed":
    def once(t):
        d = LinearMotorDisturbance(DisturbanceParameters(F_step=20.0, t_step=0.5))
        run(t, controller=MaglevController(), mode=1, disturbance=d)
    once(seconds)                 # warm-up: imports, the designs of the cells visited
    MaglevController.step = timed
    once(seconds)
else:
    rng = random.Random(16)
    plant, ctl = MaglevPlant(), MaglevController()
    MaglevController.step = timed
    for _ in range(n_steps):
        h = rng.uniform(0.5e-3, 2e-3)
        e = ctl.step(h, plant.gaps, plant.currents, 5.49e-3, 1)
        plant.step(h, PlantInputs(e))
print(json.dumps({"cpu_us": 1e6 * spent[0] / spent[2], "wall_us": 1e6 * spent[1] / spent[2],
                  "samples": spent[2]}))
"""


def extract(rev: str, into: Path) -> Path:
    """The tree of git revision ``rev`` of this checkout, extracted into ``into``."""
    tar = into / "tree.tar"
    with open(tar, "wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=f, check=True)
    with tarfile.open(tar) as t:
        t.extractall(into / "tree", filter="data")
    return into / "tree"


def measure(tree: Path, kind: str, seconds: float, steps: int) -> dict:
    """One child's measurement (``CHILD``) with the ``maglev`` of ``tree``."""
    out = subprocess.run([sys.executable, "-c", CHILD, kind, str(seconds), str(steps)], cwd=tree,
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"the measurement in {tree} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="main", help="git revision to compare with (default main)")
    ap.add_argument("--repeat", type=int, default=5, help="runs of each, interleaved (default 5)")
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated time of the fixed-step run")
    ap.add_argument("--steps", type=int, default=5000, help="steps of the mixed-step host")
    ap.add_argument("--kinds", default="fixed,mixed", help="which measurements (fixed, mixed)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-controller-") as tmp:
        trees = {f"{args.against}": extract(args.against, Path(tmp)), "this checkout": ROOT}
        for kind in args.kinds.split(","):
            runs = {name: [] for name in trees}
            for _ in range(args.repeat):
                for name, tree in trees.items():
                    runs[name].append(measure(tree, kind, args.seconds, args.steps))
            what = ("fixed 1 ms step, zero-power, 20 N step, adaptation on" if kind == "fixed"
                    else f"{args.steps} random steps in 0.5-2 ms, zero-power, designs included")
            print(f"{kind}: {what}: MaglevController.step per sample")
            for name, rs in runs.items():
                best = min(rs, key=lambda r: r["cpu_us"])
                every = ", ".join(f"{r['cpu_us']:.1f}" for r in rs)
                print(f"  {name:>14}: {best['cpu_us']:9.1f} us CPU (fastest of {len(rs)}; all: "
                      f"{every}), wall {best['wall_us']:.1f} us, {best['samples']} samples")
    return 0


if __name__ == "__main__":
    sys.exit(main())
