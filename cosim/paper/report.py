"""The report: every experiment run on the FMUs, its figures, and the paper's claims beside the results.

``build_report(out_dir)`` runs the experiments of ``cosim.paper.experiments`` (all,
or the ones named), each into ``out_dir/<name>/``, and writes
``out_dir/report.md``: a summary table, then one section per experiment with
its figure(s) embedded and a table putting each statement of the paper
beside what the co-simulation measured, with a pass/fail mark. An
experiment that fails to run (an FMU error, a missing module) gets a section
saying why; the others still run.
"""
from __future__ import annotations

import inspect
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .experiment import Outcome
from .experiments import EXPERIMENTS, show_progress
from cosim.engine.fmu import CosimError

PASS, FAIL = "✅ pass", "❌ **fail**"


@dataclass
class ReportRun:
    """What ``build_report`` did.

    Attributes
    ----------
    path : Path
        The report.md written.
    outcomes : dict
        Experiment name -> Outcome, for the experiments that ran.
    errors : dict
        Experiment name -> (kind, message) for those that did not; kind is
        "fmu" for a CosimError, else the exception's type name.
    wall_times : dict
        Experiment name -> wall time [s].
    """

    path: Path
    outcomes: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)
    wall_times: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Every experiment ran and every finding holds."""
        return not self.errors and all(o.ok for o in self.outcomes.values())


def build_report(out_dir, names=None, *, fmu_dir=None, overrides=None, progress: bool = False) -> ReportRun:
    """Run the experiments ``names`` (default: all) into ``out_dir`` and write ``out_dir/report.md``.

    Parameters
    ----------
    out_dir : path
        Folder of the report; experiment ``name`` writes into ``out_dir/name``.
    names : list of str or None
        Experiments to run, in this order; None: all of ``EXPERIMENTS``.
    fmu_dir : path or None
        Folder of the FMUs; default ``build_fmu.DEFAULT_OUT``.
    overrides : dict or None
        "instance.variable" -> value, applied to every experiment.
    progress : bool
        Print which experiment runs, and the runs' progress, to stderr.

    Raises
    ------
    KeyError
        For a name that is not an experiment.
    """
    from system.wiring import DEFAULT_FMU_DIR as DEFAULT_OUT
    out_dir = Path(out_dir)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else DEFAULT_OUT
    names = list(EXPERIMENTS) if names is None else list(names)
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        raise KeyError(f"no experiment {', '.join(unknown)}; there are {', '.join(EXPERIMENTS)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    rep = ReportRun(out_dir / "report.md")
    for name in names:
        if progress:
            print(f"{name}: {EXPERIMENTS[name].title}", file=sys.stderr)
        t0 = time.perf_counter()
        try:
            with show_progress(progress):
                rep.outcomes[name] = EXPERIMENTS[name].run(fmu_dir, out_dir / name, dict(overrides or {}))
        except CosimError as err:
            rep.errors[name] = ("fmu", str(err))
        except Exception as err:  # noqa: BLE001 - the report says what stopped the experiment
            rep.errors[name] = (type(err).__name__, str(err))
        rep.wall_times[name] = time.perf_counter() - t0
        if progress and name in rep.errors:
            print(f"{name}: did not run: {rep.errors[name][1].splitlines()[0]}", file=sys.stderr)
    rep.path.write_text(render(rep, names, fmu_dir, overrides), encoding="utf-8")
    return rep


def render(rep: ReportRun, names, fmu_dir, overrides=None) -> str:
    """The Markdown text of the report."""
    out_dir = rep.path.parent
    lines = [
        "# The paper's experiments, co-simulated on the FMUs",
        "",
        "J. Liu, K. Yakushi, T. Koseki: *Robust Control of a 4-Pole Electromagnet in Semi-Zero-Power "
        "Levitation Scheme with a Disturbance Observer*. Each experiment below co-simulates the three "
        "FMUs (MaglevPlant, MaglevController, LinearMotorDisturbance) with the fmpy master of "
        "`cosim.engine.master`, writes the results as CSV, draws the figure laid out like the paper's, and "
        "checks the paper's statements on the co-simulated data. Each tolerance is stated beside its "
        "claim and derived from the physics of the experiment (see `cosim/paper/experiments.py`).",
        "",
        f"FMUs: `{fmu_dir}`. Written by `python -m cosim report`.",
    ]
    if overrides:
        lines += ["", "Overrides: " + ", ".join(f"`{k} = {v}`" for k, v in overrides.items())]
    n_ok = sum(1 for n in names if n in rep.outcomes and rep.outcomes[n].ok)
    lines += ["", "## Summary", "",
              f"{n_ok} of {len(names)} experiments ran with every finding borne out.", "",
              "| Experiment | Title | Result | Findings | Wall time |", "|---|---|---|---|---|"]
    for n in names:
        title = _cell(EXPERIMENTS[n].title)
        wall = f"{rep.wall_times.get(n, 0.0):.0f} s"
        if n in rep.errors:
            lines.append(f"| [{n}](#{n}) | {title} | ❌ **did not run** | - | {wall} |")
        else:
            o = rep.outcomes[n]
            good = sum(f.ok for f in o.findings)
            lines.append(f"| [{n}](#{n}) | {title} | {PASS if o.ok else FAIL} | {good}/{len(o.findings)} | {wall} |")
    for n in names:
        lines += ["", f'<a id="{n}"></a>', "", f"## {n}: {EXPERIMENTS[n].title}", ""]
        doc = inspect.getdoc(EXPERIMENTS[n].run) or ""
        if doc:
            lines += [" ".join(doc.split("\n\n")[0].split()), ""]
        if n in rep.errors:
            kind, msg = rep.errors[n]
            what = "An FMU stopped the run" if kind == "fmu" else f"The experiment did not run ({kind})"
            lines += [f"**{what}:**", "", "```", msg, "```"]
            continue
        lines += _section(rep.outcomes[n], out_dir)
    return "\n".join(lines) + "\n"


def _section(o: Outcome, out_dir: Path) -> list[str]:
    lines = []
    for fig in o.figures:
        rel = _rel(fig, out_dir)
        lines += [f"![{o.name}]({rel})", ""]
    lines += ["| The paper | The co-simulation | |", "|---|---|---|"]
    for f in o.findings:
        lines.append(f"| {_cell(f.claim)} | {_cell(f.measured)} | {PASS if f.ok else FAIL} |")
    if o.csvs:
        lines += ["", "Data: " + ", ".join(f"[{Path(c).name}]({_rel(c, out_dir)})" for c in o.csvs)]
    return lines


def _rel(path, start: Path) -> str:
    return Path(os.path.relpath(Path(path), start)).as_posix()


def _cell(text: str) -> str:
    """Text fit for a Markdown table cell."""
    return " ".join(str(text).split()).replace("|", "\\|")
