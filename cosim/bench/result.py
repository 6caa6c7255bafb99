"""A benchmark's printout kept as a Markdown result file, with the date, the machine and its load.

Every benchmark command (``python -m cosim.bench``, ``python -m cosim.bench.native``,
``python -m cosim.sweep.bench``) runs inside ``recorded``: what it prints goes to the terminal
as before and, at the end, into a Markdown file that says when, where and under what load it
was measured. ``docs/benchmark.md`` points to these files (``docs/results/``); they are
written by the benchmark, never by hand.
"""
from __future__ import annotations

import contextlib
import io
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

#: The checkout; the result files live in its ``docs/results/``.
ROOT = Path(__file__).resolve().parents[2]
#: Where the result files go by default: the checkout's ``docs/results/``; for an installed
#: package (no checkout around it), ``results/`` in the current folder.
RESULTS = ROOT / "docs" / "results" if (ROOT / "docs").is_dir() and (ROOT / "pyproject.toml").is_file() \
    else Path("results").resolve()


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, as the kernel prints them."""
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def commit() -> str:
    """The checkout's commit (short), with "+changes" when the tree differs from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (head or "unknown") + (" +changes" if dirty else "")


class _Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, s):
        for stream in self.streams:
            stream.write(s)
        return len(s)

    def flush(self):
        for stream in self.streams:
            stream.flush()


def markdown(title: str, command: str, text: str, started: float, load_start: str, load_end: str) -> str:
    """The result file: a header (date, command, machine, load) and the printout as it was."""
    date = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(started))
    return "\n".join([
        f"# {title}", "",
        f"Written by `{command}`; do not edit (run it again instead).", "",
        f"- date: {date}, {time.time() - started:.0f} s of wall time",
        f"- machine: {cpu_model()}, {os.cpu_count()} cores, {platform.platform()}",
        f"- load average (1, 5, 15 min): {load_start} at the start, {load_end} at the end",
        f"- Python {platform.python_version()}; checkout {commit()}", "",
        "```text", text.rstrip("\n"), "```", ""])


@contextlib.contextmanager
def recorded(path, title: str, argv=None):
    """Tee ``sys.stdout`` while the block runs; then write ``path`` (None: write nothing).

    The file is written only when the block finishes without an exception.
    """
    if path is None:
        yield
        return
    command = "python -m " + " ".join([_module_of(sys.argv[0]), *(sys.argv[1:] if argv is None else argv)])
    buffer, started, load_start = io.StringIO(), time.time(), load_average()
    with contextlib.redirect_stdout(_Tee(sys.stdout, buffer)):
        yield
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(markdown(title, command.strip(), buffer.getvalue(), started, load_start, load_average()))
    print(f"result: {path}")


def _module_of(argv0: str) -> str:
    """``cosim.bench`` for ``.../cosim/bench/__main__.py``, ``cosim.bench.native`` for ``.../native.py``."""
    p = Path(argv0).resolve()
    try:
        rel = p.relative_to(ROOT).with_suffix("")
    except ValueError:
        return p.stem
    parts = list(rel.parts)
    if parts and parts[-1] == "__main__":
        parts.pop()
    return ".".join(parts)
