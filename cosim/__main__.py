"""Command line of the co-simulation: list, run and report the paper's experiments.

    python -m cosim list
    python -m cosim run NAME [--out DIR] [--set instance.var=VALUE ...] [--fmus DIR] [--quiet]
    python -m cosim report [NAME ...] [--out DIR] [--set ...] [--fmus DIR] [--quiet]
    python -m cosim sweep SPEC [--out DIR] [--scheduler ADDRESS] [--workers N] [--fmus DIR] (cosim.sweep.cli)
    python -m cosim app [--fmus DIR] [--host ADDRESS] [--port N] [--out DIR] (cosim.app.server)

Exit status: 0 every run completed and every finding holds; 1 an FMU error
(or another error) stopped a run; 2 a usage error (unknown experiment, bad
--set, FMUs not built); 3 the runs completed but a finding of the paper was
not borne out.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

OK, ERROR, USAGE, FINDING_FAILED = 0, 1, 2, 3


def parse_set(items) -> dict:
    """Overrides from ``--set instance.var=VALUE`` items; VALUE is parsed as int, else float.

    Raises
    ------
    ValueError
        For an item that is not NAME=NUMBER (scenario.order takes a word).
    """
    out = {}
    for item in items or ():
        name, eq, text = item.partition("=")
        name, text = name.strip(), text.strip()
        if not eq or "." not in name or not text:
            raise ValueError(f"--set {item!r}: expected instance.variable=VALUE")
        if name == "scenario.order":
            out[name] = text
            continue
        try:
            out[name] = int(text)
        except ValueError:
            try:
                out[name] = float(text)
            except ValueError:
                raise ValueError(f"--set {item!r}: VALUE must be a number") from None
    return out


def _parser() -> argparse.ArgumentParser:
    from system.wiring import DEFAULT_FMU_DIR as DEFAULT_OUT, given_path
    ap = argparse.ArgumentParser(prog="cosim", description="Co-simulate the paper's experiments on the "
                                 "maglev FMUs, check its claims, write figures, data and a report.")
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="the experiments, by name, with their titles")

    def common(p):
        p.add_argument("--fmus", type=given_path, default=DEFAULT_OUT,
                       help=f"folder of the FMUs (default: {DEFAULT_OUT}; build with python -m build_fmu)")
        p.add_argument("--set", dest="overrides", action="append", default=[], metavar="INSTANCE.VAR=VALUE",
                       help="replace a parameter or scheduled input of the scenario, e.g. plant.m=7.5, "
                            "controller.fc=0.1, disturbance.F_step=10, scenario.stop_time=3 (repeatable)")
        p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    run = sub.add_parser("run", help="run one experiment")
    run.add_argument("name", help="experiment name (see: python -m cosim list)")
    run.add_argument("--out", type=given_path, default=None, help="output folder (default: results/NAME)")
    common(run)
    rep = sub.add_parser("report", help="run experiments (default: all) and write DIR/report.md")
    rep.add_argument("names", nargs="*", help="experiments to include (default: all)")
    rep.add_argument("--out", type=given_path, default=Path("results"), help="output folder (default: results)")
    common(rep)
    from .sweep.cli import add_parser as add_sweep
    add_sweep(sub)
    from .app.server import add_parser as add_app
    add_app(sub)
    return ap


def main(argv=None) -> int:
    """Entry point of ``python -m cosim`` and of the ``cosim`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    if args.command == "sweep":
        from .sweep.cli import main as sweep
        return sweep(args)
    if args.command == "app":
        from .app.server import main as app
        return app(args)
    from .paper.experiments import EXPERIMENTS
    if args.command == "list":
        width = max(len(n) for n in EXPERIMENTS)
        for name, exp in EXPERIMENTS.items():
            print(f"{name:<{width}}  {exp.title}")
        return OK
    names = [args.name] if args.command == "run" else (args.names or list(EXPERIMENTS))
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        print(f"cosim: no experiment {', '.join(unknown)}; see `python -m cosim list`", file=sys.stderr)
        return USAGE
    try:
        overrides = parse_set(args.overrides)
    except ValueError as err:
        print(f"cosim: {err}", file=sys.stderr)
        return USAGE
    from system.wiring import fmus_not_found
    not_found = fmus_not_found(args.fmus)
    if not_found:
        print(f"cosim: {not_found}", file=sys.stderr)
        return USAGE
    if args.command == "run":
        return _run(args.name, args.fmus, args.out or Path("results") / args.name, overrides, not args.quiet)
    return _report(names, args.fmus, args.out, overrides, not args.quiet)


def _run(name, fmu_dir, out_dir, overrides, progress) -> int:
    from .paper.experiments import EXPERIMENTS, show_progress
    from .engine.fmu import CosimError
    from .engine.validation import ScenarioError
    exp = EXPERIMENTS[name]
    from .paper.experiment import run_hooks
    print(f"{name}: {exp.title}")
    engines = []
    try:
        with show_progress(progress), run_hooks(on_result=lambda res: engines.append(res.engine)):
            outcome = exp.run(Path(fmu_dir), Path(out_dir), overrides)
    except CosimError as err:
        print(f"cosim: an FMU stopped the run of {name}:\n{err}", file=sys.stderr)
        return ERROR
    except ScenarioError as err:  # an override naming no variable of the FMUs, or of a wrong type
        print(f"cosim: {err}", file=sys.stderr)
        return USAGE
    except Exception as err:  # noqa: BLE001 - say what stopped it, without a traceback
        print(f"cosim: {name} did not run: {type(err).__name__}: {err}", file=sys.stderr)
        return ERROR
    for f in outcome.findings:
        print(f"  {'PASS' if f.ok else 'FAIL'}  {f.claim}\n        {f.measured}")
    for p in outcome.figures:
        print(f"  figure: {p}")
    for p in outcome.csvs:
        print(f"  data:   {p}")
    from .runner import describe_engines
    if engines:
        print(f"  engine: {describe_engines(engines)}")
    good = sum(f.ok for f in outcome.findings)
    print(f"{name}: {good} of {len(outcome.findings)} findings borne out")
    return OK if outcome.ok else FINDING_FAILED


def _report(names, fmu_dir, out_dir, overrides, progress) -> int:
    from .paper.report import build_report
    from .runner import engine_of_set
    print(f"engine: {engine_of_set(fmu_dir)}")
    rep = build_report(out_dir, names, fmu_dir=fmu_dir, overrides=overrides, progress=progress)
    for name in names:
        if name in rep.errors:
            kind, msg = rep.errors[name]
            print(f"{name:<6} DID NOT RUN ({'FMU error' if kind == 'fmu' else kind})")
            print(msg, file=sys.stderr)
        else:
            o = rep.outcomes[name]
            print(f"{name:<6} {'pass' if o.ok else 'FAIL'}  {sum(f.ok for f in o.findings)}/{len(o.findings)}"
                  f"  {o.title}")
    print(f"report: {rep.path}")
    if rep.errors:
        return ERROR
    return OK if rep.ok else FINDING_FAILED


if __name__ == "__main__":
    from .engine.fmu import exit_process
    exit_process(main())
