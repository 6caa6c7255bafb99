"""``python -m cosim.bench.controller``: what one sample of the controller costs, old against new.

    python -m cosim.bench.controller [--against REV] [--repeat 5] [--seconds 2]
        [--kinds fixed,mixed,steady,hold,sample] [--impl python,native]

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
   host that runs once);
3. **steady**: the mixed-step host of 2 once more, after a first run of another such host (other
   steps, seed 17) in the same process: the node designs (``maglev.timing``, "Varying steps") are
   made once per key and cached, so this is what such a host costs once they are made (as the
   fixed step's figure is taken after a warm-up run), against 2's first run, which pays them
   (the C controller's designs are its instance's own: its steady run pays them again);
4. **hold**: ``--steps`` steps of h = 0 (a hold: no sample): the call's own cost (for the C, what
   ctypes adds to every figure);
5. **sample**: the fixed-step run's samples of this checkout and of ``--baseline`` (default
   5802d9e, the revision of issue 16's figure of 52 .. 60 us) and ``--against``, replayed in one
   process, chunk by chunk in turn (``cosim.bench.interleaved``): the figure that a shared
   machine's load disturbs least, and the ratio to the baseline's.

With both fixed and mixed measured, the ratios mixed / fixed are printed: the fastest over the
fastest, and the median and range of each repeat's own ratio (a repeat runs every kind in turn,
so its two figures were taken side by side). For the Python the CPU time of the mixed run spent
in ``Supervisor._retime`` (the design for the step's period, made or interpolated, and its
bumpless switch) per step, over a fixed step's sample. ``--impl native``
times the C law (``native/controller_ctypes.py``) the same way.

Each figure is the CPU time of the child's own thread (``time.thread_time``), which a loaded
machine disturbs less than the wall time (printed beside it). The fastest of ``--repeat`` runs
counts, as timeit does. Every figure is printed; nothing is asserted.
"""
from __future__ import annotations

import argparse
import json
import statistics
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
kind, seconds, n_steps, impl = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
if impl == "native":
    from native import controller_ctypes as cc
    lib = cc.Library(cc.build()[0])
    Controller = cc.CController
    make = lambda: cc.CController(lib)
else:
    Controller = MaglevController
    make = MaglevController
step = Controller.step
spent = [0.0, 0.0, 0, 0.0]
def timed(self, *a, **k):
    c0, w0 = time.thread_time(), time.perf_counter()
    out = step(self, *a, **k)
    spent[0] += time.thread_time() - c0
    spent[1] += time.perf_counter() - w0
    spent[2] += 1
    return out
if impl != "native":
    # the design/switch path: the design for the step's period and its bumpless switch
    from maglev.supervisor import Supervisor
    retime = Supervisor._retime
    def timed_retime(self, *a, **k):
        c0 = time.thread_time()
        out = retime(self, *a, **k)
        spent[3] += time.thread_time() - c0
        return out
    Supervisor._retime = timed_retime
if kind == "fixed":
    def once(t):
        d = LinearMotorDisturbance(DisturbanceParameters(F_step=20.0, t_step=0.5))
        run(t, controller=make(), mode=1, disturbance=d)
    once(seconds)                 # warm-up: imports, the designs of the cells visited
    Controller.step = timed
    once(seconds)
elif kind == "hold":
    # the cost of a call that does nothing (a hold, h = 0): the call's own overhead
    plant, ctl = MaglevPlant(), make()
    ctl.step(1e-3, plant.gaps, plant.currents, 5.49e-3, 1)
    Controller.step = timed
    for _ in range(n_steps):
        ctl.step(0.0, plant.gaps, plant.currents, 5.49e-3, 1)
else:
    def host(seed):
        rng = random.Random(seed)
        plant, ctl = MaglevPlant(), make()
        for _ in range(n_steps):
            h = rng.uniform(0.5e-3, 2e-3)
            e = ctl.step(h, plant.gaps, plant.currents, 5.49e-3, 1)
            plant.step(h, PlantInputs(e))
    if kind == "steady":
        host(17)                  # another such host's run first: its designs are cached
        spent[3] = 0.0
    Controller.step = timed
    host(16)
print(json.dumps({"cpu_us": 1e6 * spent[0] / spent[2], "wall_us": 1e6 * spent[1] / spent[2],
                  "samples": spent[2], "retime_us": 1e6 * spent[3] / spent[2]}))
"""


def extract(rev: str, into: Path) -> Path:
    """The tree of git revision ``rev`` of this checkout, extracted into ``into``."""
    into.mkdir(parents=True, exist_ok=True)
    tar = into / "tree.tar"
    with open(tar, "wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=f, check=True)
    with tarfile.open(tar) as t:
        t.extractall(into / "tree", filter="data")
    return into / "tree"


def measure(tree: Path, kind: str, seconds: float, steps: int, impl: str = "python") -> dict:
    """One child's measurement (``CHILD``) with the ``maglev`` (or, ``impl`` "native", the C law
    of ``native/controller_ctypes.py``) of ``tree``."""
    out = subprocess.run([sys.executable, "-c", CHILD, kind, str(seconds), str(steps), impl],
                         cwd=tree, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"the measurement in {tree} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


WHAT = {"fixed": "fixed 1 ms step, zero-power, 20 N step, adaptation on",
        "mixed": "{steps} random steps in 0.5-2 ms, zero-power, designs included",
        "steady": "{steps} random steps in 0.5-2 ms after another such run (designs cached)",
        "hold": "{steps} holds (h = 0): the call's own cost",
        "sample": "the fixed-step run's samples replayed in one process, revisions in turn"}

#: The child of the ``sample`` kind: ``cosim.bench.interleaved`` on the trees of argv (JSON).
INTERLEAVED = r"""
import json, sys
from pathlib import Path
from cosim.bench.interleaved import run_in_process
root, into, seconds, repeat, *pairs = sys.argv[1:]
others = dict(zip(pairs[::2], map(Path, pairs[1::2])))
print(json.dumps(run_in_process(Path(root), others, Path(into), float(seconds), int(repeat))))
"""


def interleaved(trees: dict, into: Path, seconds: float, repeat: int) -> dict:
    """The ``sample`` kind's figures [us a sample], by name (``INTERLEAVED`` in a child)."""
    pairs = [str(x) for name, tree in trees.items() for x in (name, tree)]
    out = subprocess.run([sys.executable, "-c", INTERLEAVED, str(ROOT), str(into), str(seconds),
                          str(repeat), *pairs], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"the interleaved measurement failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="main", help="git revision to compare with (default main)")
    ap.add_argument("--repeat", type=int, default=5, help="runs of each, interleaved (default 5)")
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated time of the fixed-step run")
    ap.add_argument("--steps", type=int, default=5000, help="steps of the mixed-step host")
    ap.add_argument("--kinds", default="fixed,mixed,steady",
                    help="which measurements (fixed, mixed, steady, hold, sample)")
    ap.add_argument("--baseline", default="5802d9e",
                    help="the sample kind's reference revision (default 5802d9e: issue 16's figure)")
    ap.add_argument("--impl", default="python",
                    help="which controllers: python (MaglevController), native (the C law through "
                         "ctypes), or both: python,native")
    args = ap.parse_args(argv)
    kinds, impls = args.kinds.split(","), args.impl.split(",")
    for k in kinds:
        if k not in WHAT:
            ap.error(f"unknown kind {k!r}: allowed {', '.join(WHAT)}")
    for k in impls:
        if k not in ("python", "native"):
            ap.error(f"unknown impl {k!r}: allowed python, native")
    best = {}
    with tempfile.TemporaryDirectory(prefix="bench-controller-") as tmp:
        trees = {f"{args.against}": extract(args.against, Path(tmp) / "against"),
                 "this checkout": ROOT}
        if "sample" in kinds:
            others = {args.baseline: extract(args.baseline, Path(tmp) / "baseline")}
            if args.against != args.baseline:
                others[args.against] = trees[args.against]
            (Path(tmp) / "packages").mkdir()
            us = interleaved(others, Path(tmp) / "packages", args.seconds, args.repeat)
            print(f"python sample: {WHAT['sample']}, fastest of {args.repeat} replays a chunk: "
                  f"MaglevController.step per sample")
            for name, v in us.items():
                print(f"  {name:>14}: {v:9.1f} us CPU ({v / us[args.baseline]:.3f} of "
                      f"{args.baseline}'s)")
            kinds = [k for k in kinds if k != "sample"]
        for impl in impls:
            # each repeat runs every kind of every tree in turn, so that the repeat's ratios
            # compare runs taken side by side (this machine's speed changes within minutes)
            runs = {(kind, name): [] for kind in kinds for name in trees}
            for _ in range(args.repeat):
                for kind in kinds:
                    for name, tree in trees.items():
                        runs[kind, name].append(measure(tree, kind, args.seconds, args.steps, impl))
            for kind in kinds:
                print(f"{impl} {kind}: {WHAT[kind].format(steps=args.steps)}: "
                      f"{'MaglevController' if impl == 'python' else 'CController'}.step per sample")
                for name in trees:
                    rs = runs[kind, name]
                    b = best[impl, kind, name] = min(rs, key=lambda r: r["cpu_us"])
                    every = ", ".join(f"{r['cpu_us']:.1f}" for r in rs)
                    print(f"  {name:>14}: {b['cpu_us']:9.1f} us CPU (fastest of {len(rs)}; all: "
                          f"{every}), wall {b['wall_us']:.1f} us, {b['samples']} samples")
            for other in ("mixed", "steady"):
                if "fixed" not in kinds or other not in kinds:
                    continue
                for name in trees:
                    f, m = best[impl, "fixed", name]["cpu_us"], best[impl, other, name]["cpu_us"]
                    paired = sorted(o["cpu_us"] / x["cpu_us"]
                                    for o, x in zip(runs[other, name], runs["fixed", name]))
                    line = (f"{impl} {other} / fixed, {name}: {m / f:.2f} (fastest over fastest); "
                            f"repeat by repeat {statistics.median(paired):.2f} median, "
                            f"{paired[0]:.2f} .. {paired[-1]:.2f}")
                    if (impl, "hold", name) in best:
                        o = best[impl, "hold", name]["cpu_us"]
                        line += f" ({(m - o) / (f - o):.2f} without the call's own {o:.1f} us)"
                    print(line)
                    r = best[impl, other, name].get("retime_us")
                    if impl == "python" and r:
                        # the step's design and its switch (Supervisor._retime, stage 5), designs
                        # included, on top of a fixed step's sample
                        print(f"{impl} design/switch (Supervisor._retime) {name}: {r:.1f} us a "
                              f"{other} step; (fixed + it) / fixed = {(f + r) / f:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
