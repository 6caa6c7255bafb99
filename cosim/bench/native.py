"""``python -m cosim.bench.native``: what the native FMUs cost, side by side in one run.

Figures, each the fastest of ``--repeat`` interleaved runs (the machine is shared), of the
zero-power experiment with a 20 N step (``system.scenarios.fig7``, stretched to
``--stop-time``) at a 1 ms communication step:

- the three native FMUs in the project's master (``cosim.engine.master.simulate``, Gauss-Seidel)
  and three do-nothing native FMUs there (``native/models/null``: the same variables and generic
  layer, no model), their ratio (target: at least 40x real time, at most 1.3x the floor), and
  the FMI 3.0 native FMUs there (the set ``native3``: the same models behind the FMI 3.0 layer),
  unclocked, with the controller's clock ticked by the master (``scenario.clocked``) at 1 ms
  steps, and multi-rate (all FMUs at 0.25 ms, the clock at 1 ms; its "us per step" is per 1 ms);
- the same closed loop in C (``examples/c_host/native_loop.c``, no Python in the process;
  target: at least 1000x real time), and in the project's C runner called from Python
  (``cosim.runner``, FMI 2.0 and 3.0, the rows kept as a sweep keeps them);
- with ``--profile``, where the C loop's time goes: ``perf record`` of ``native_loop``, the
  samples summed by binary and by function (plant integrator, controller sample, the FMI
  layer, the C library's copies), when ``perf`` is installed and allowed;
- the pythonfmu set in the master beside them (a shorter run: it is slower).

The real-time factor is simulated time over the wall time of the stepping (the master's
``Result.wall_time`` includes instantiation and initialisation; the stepping alone is timed
here as wall time minus that of a zero-length run).
"""
from __future__ import annotations

import argparse
import dataclasses
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from build_fmu.c_host import compile_host
from build_fmu.native import MODELS, find_compiler, read_config, source_files, NATIVE
from system import scenarios
from system.wiring import COMPONENTS, DEFAULT_FMU_DIR, FmuSet, given_path



def build_null_set(fmu_dir: Path, out: Path) -> Path:
    """Three do-nothing native FMUs (the native FMUs with native/models/null/model.c) in ``out``,
    under the pythonfmu names, so the master drives them as it drives the real ones."""
    from build_fmu import native as nb
    out.mkdir(parents=True, exist_ok=True)
    for inst, model_name in COMPONENTS.items():
        name = model_name + "C"
        model = MODELS[name][0]
        files = [f for f in source_files(model, 2) if f.name != "model.c"] + [NATIVE / "models" / "null" / "model.c"]
        with tempfile.TemporaryDirectory() as tmp:
            lib = Path(tmp) / f"{name}.so"
            nb.compile_binary(files, lib)
            path = out / f"{model_name}.fmu"
            nb._write_fmu(path, read_config(model), name, model_name, 2, files, lib)
    return out


def _master_rtfs(runs: dict, repeat: int) -> dict:
    """{name: real-time factor} of master runs {name: (scenario, fmu_dir)}, interleaved.

    The stepping alone is timed: the fastest wall time of the scenario minus the fastest of a
    run of a tenth of its length (instantiation, initialisation and setup cancel), over
    ``repeat`` runs of each. Each minimum is taken on its own: the minimum of the differences
    picks the repeat whose short run was slowest, and so gave the do-nothing FMUs 157x real time
    once on an AMD EPYC where their other runs gave 73x (2026-12-25).
    """
    from cosim.engine.master import simulate
    best = {name: float("inf") for name in runs}
    best_short = dict(best)
    for sc, fmu_dir in runs.values():     # warm up: imports, first loads
        simulate(dataclasses.replace(sc, stop_time=sc.start_time + 0.05), fmu_dir, keep=False)
    for _ in range(repeat):
        for name, (sc, fmu_dir) in runs.items():
            short = dataclasses.replace(sc, stop_time=sc.start_time + 0.1 * (sc.stop_time - sc.start_time))
            t0 = time.perf_counter()
            simulate(short, fmu_dir, keep=False)
            t1 = time.perf_counter()
            simulate(sc, fmu_dir, keep=False)
            t2 = time.perf_counter()
            best[name] = min(best[name], t2 - t1)
            best_short[name] = min(best_short[name], t1 - t0)
    return {name: 0.9 * (runs[name][0].stop_time - runs[name][0].start_time) / (best[name] - best_short[name])
            for name in runs}


def _c_loop_rtf(fmu_dir: Path, stop: float, repeat: int, work: Path) -> float:
    host = compile_host("native_loop", work / "native_loop")
    dirs = []
    for model in COMPONENTS.values():
        d = work / (model + "C")
        with zipfile.ZipFile(fmu_dir / f"{model}C.fmu") as z:
            z.extractall(d)
    dirs = [str(work / (COMPONENTS[i] + "C")) for i in ("plant", "controller", "disturbance")]
    best = 0.0
    for _ in range(repeat):
        r = subprocess.run([str(host), *dirs, str(stop), "0.001", "--every", "0", "controller.mode=1",
                            "disturbance.F_step=20", "disturbance.t_step=1"], env={}, capture_output=True,
                           text=True, check=True)
        best = max(best, float(re.search(r"real-time factor: ([\d.]+)", r.stderr).group(1)))
    return best


def _runner_rtfs(fmu_dir: Path, sc, repeat: int) -> dict:
    """{set: real-time factor} of the C runner (``cosim.runner.Runner``) on the native FMI 2.0 and
    3.0 sets, the rows kept: the fastest long run less the fastest tenth-length run, as for the
    master."""
    from cosim.runner import Runner, available
    if available():
        return {}
    out = {}
    for name in ("native", "native3"):
        r = Runner(FmuSet(fmu_dir, name))
        try:
            short = dataclasses.replace(sc, stop_time=sc.start_time + 0.1 * (sc.stop_time - sc.start_time))
            r.simulate(short)
            best = best_short = float("inf")
            for _ in range(repeat):
                t0 = time.perf_counter()
                r.simulate(short)
                t1 = time.perf_counter()
                r.simulate(sc)
                t2 = time.perf_counter()
                best, best_short = min(best, t2 - t1), min(best_short, t1 - t0)
            out[name] = 0.9 * (sc.stop_time - sc.start_time) / (best - best_short)
        finally:
            r.close()
    return out


#: Which part of the loop a binary's or a function's samples are (``profile_c_loop``).
_PARTS = (("MaglevPlantC", "plant FMU"), ("MaglevControllerC", "controller FMU"),
          ("LinearMotorDisturbanceC", "disturbance FMU"), ("native_loop", "the host loop"),
          ("libc", "C library (memcpy of the FMUs' rollback copies, ...)"), ("libm", "libm (exp, log, ...)"),
          ("kernel", "kernel"))


def profile_c_loop(fmu_dir: Path, stop: float, work: Path) -> str | None:
    """``perf record`` of ``native_loop`` on the benchmark's case; a table of where the samples
    fall (by binary, then the top functions with their callers' binary); None without perf."""
    if shutil.which("perf") is None:
        return None
    host = work / "native_loop"
    if not host.exists():
        _c_loop_rtf(fmu_dir, 1.0, 1, work)
    dirs = [str(work / (COMPONENTS[i] + "C")) for i in ("plant", "controller", "disturbance")]
    data = work / "perf.data"
    r = subprocess.run(["perf", "record", "-F", "20000", "-o", str(data), str(host), *dirs, str(stop), "0.001",
                        "--every", "0", "controller.mode=1", "disturbance.F_step=20", "disturbance.t_step=1"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        return f"perf record failed: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode}"
    rep = subprocess.run(["perf", "report", "-i", str(data), "--no-children", "--sort", "dso,symbol", "--stdio",
                          "-q", "-g", "none", "--percent-limit", "0.3"], capture_output=True, text=True)
    by_dso: dict = {}
    rows = []
    for line in rep.stdout.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+(\S+)\s+\[.\]\s+(.+)", line)
        if not m:
            continue
        pct, dso, sym = float(m.group(1)), m.group(2), re.sub(r"(\s+-)+\s*$", "", m.group(3)).strip()
        part = next((label for key, label in _PARTS if key in dso), dso)
        by_dso[part] = by_dso.get(part, 0.0) + pct
        rows.append((pct, part, sym))
    lines = ["where the C loop's time goes (perf record of native_loop, "
             f"{stop:g} s zero-power case; % of the samples):"]
    for part, pct in sorted(by_dso.items(), key=lambda x: -x[1]):
        lines.append(f"  {pct:5.1f} %  {part}")
    lines.append("  top functions:")
    for pct, part, sym in rows[:14]:
        lines.append(f"  {pct:5.1f} %  {sym:40s} {part}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.bench.native", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmus", type=given_path, default=DEFAULT_FMU_DIR, help="folder of the built FMUs")
    ap.add_argument("--stop-time", type=float, default=10.0, help="simulated seconds of the master runs")
    ap.add_argument("--repeat", type=int, default=5, help="interleaved runs; the fastest counts")
    ap.add_argument("--no-pythonfmu", action="store_true", help="leave out the pythonfmu set")
    ap.add_argument("--profile", action="store_true", help="also profile the C loop with perf")
    ap.add_argument("--markdown", type=given_path, default=None, metavar="FILE",
                    help="also write the printout, with date, machine and load, to this Markdown file "
                         "(default: docs/results/bench-native.md)")
    ap.add_argument("--no-markdown", action="store_true", help="write no Markdown result file")
    args = ap.parse_args(argv)
    if find_compiler() is None or shutil.which("gcc") is None:
        print("cosim.bench.native: needs a C compiler (gcc)", file=sys.stderr)
        return 2
    from .result import RESULTS, recorded
    md = None if args.no_markdown else (args.markdown or RESULTS / "bench-native.md")
    with recorded(md, "Benchmark: the native FMUs", argv):
        sc = dataclasses.replace(scenarios.fig7(), stop_time=args.stop_time)
        load = open("/proc/loadavg").read().split()[0] if Path("/proc/loadavg").exists() else "?"
        with tempfile.TemporaryDirectory(prefix="bench_native_") as tmp:
            tmp = Path(tmp)
            null = build_null_set(args.fmus, tmp / "null")
            v3 = FmuSet(args.fmus, "native3")
            runs = {"native": (sc, FmuSet(args.fmus, "native")), "native3": (sc, v3),
                    "clocked": (dataclasses.replace(sc, clocked=True), v3),
                    "multi-rate": (dataclasses.replace(sc, clocked=True, step=0.25e-3), v3),
                    "floor": (sc, null)}
            if not args.no_pythonfmu:
                runs["pythonfmu"] = (dataclasses.replace(sc, stop_time=min(args.stop_time, 2.0)), args.fmus)
            rtf = _master_rtfs(runs, args.repeat)
            native, floor, py = rtf["native"], rtf["floor"], rtf.get("pythonfmu")
            c_loop = _c_loop_rtf(args.fmus, max(args.stop_time, 20.0), args.repeat, tmp)
            runner = _runner_rtfs(args.fmus, dataclasses.replace(sc, stop_time=max(args.stop_time, 20.0)),
                                  args.repeat)
            profile = profile_c_loop(args.fmus, 20.0, tmp) if args.profile else None
        h = 1e-3
        rows = [("native FMUs, project's master", native, ">= 40x"),
                ("native FMI 3.0 FMUs, project's master", rtf["native3"], ""),
                ("  the same, clock ticked in Event Mode every 1 ms step", rtf["clocked"], ""),
                ("  clocked, plant at 0.25 ms (4 steps a tick)", rtf["multi-rate"], ""),
                ("do-nothing native FMUs, project's master", floor, ""),
                ("native FMUs, C loop (examples/c_host/native_loop)", c_loop, ">= 1000x")]
        if runner:
            rows += [("native FMUs, C runner from Python (cosim.runner)", runner["native"], ""),
                     ("native FMI 3.0 FMUs, C runner from Python", runner["native3"], "")]
        if py is not None:
            rows.append(("pythonfmu FMUs, project's master", py, ""))
        print(f"native FMUs: zero-power 20 N step, 1 ms steps, {args.stop_time:g} s in the master "
              f"(fastest of {args.repeat}); load average at start {load} on {__import__('os').cpu_count()} cores")
        print(f"{'run':52s} {'real-time factor':>17s} {'us per step':>12s}  target")
        for name, rtf, target in rows:
            print(f"{name:52s} {rtf:16.1f}x {1e6 * h / rtf:12.1f}  {target}")
        print(f"{'native / do-nothing native in the master (cost ratio)':52s} {floor / native:16.2f}x {'':12s}  <= 1.3x")
        if profile:
            print(profile)
    return 0


if __name__ == "__main__":
    sys.exit(main())
