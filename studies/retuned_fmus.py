"""Build an FMU set whose controller has other observer speeds, to check a re-tuning in the sweep.

    python studies/retuned_fmus.py --out build/retuned_fmus [--speeds 0.3,2.35,2.51,4.01,5.55]
    python -m cosim sweep studies/robustness_retuned.toml --fmus build/retuned_fmus \\
        --out studies/results/robustness_retuned

The observer speeds are a module constant of the controller's design
(``maglev.design.OBSERVER_SPEEDS``), not an FMU parameter, and the controller is not this
study's to change. So this copies the project's packages into a temporary folder, sets the
constant there, and builds the three FMUs from the copy (``python -m build_fmu --no-system``)
into ``--out``; the checkout is left alone. tau and the design's L and R are FMU parameters:
the spec sets them (``studies/robustness_retuned.toml``).
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("maglev", "system", "fmu_src", "build_fmu", "cosim")
#: The line of maglev/design.py this replaces.
LINE = re.compile(r"^OBSERVER_SPEEDS = \([^)]*\)$", re.M)


def build(out: Path, speeds) -> Path:
    """Build the re-tuned FMU set into ``out``; returns ``out``."""
    speeds = tuple(float(s) for s in speeds)
    if len(speeds) != 5 or not all(s > 0 for s in speeds):
        raise ValueError(f"--speeds needs five positive numbers, got {speeds}")
    with tempfile.TemporaryDirectory(prefix="retuned-") as tmp:
        for pkg in PACKAGES:
            shutil.copytree(ROOT / pkg, Path(tmp) / pkg, ignore=shutil.ignore_patterns("__pycache__"))
        design = Path(tmp) / "maglev" / "design.py"
        text = design.read_text()
        if len(LINE.findall(text)) != 1:
            raise RuntimeError(f"{design.relative_to(tmp)}: no single line 'OBSERVER_SPEEDS = (...)' "
                               f"to replace; this script must follow the design module")
        design.write_text(LINE.sub(f"OBSERVER_SPEEDS = {speeds!r}  # re-tuned copy (studies/retuned_fmus.py)",
                                   text))
        subprocess.run([sys.executable, "-m", "build_fmu", "--out", str(Path(out).resolve()), "--no-system"],
                       cwd=tmp, check=True)
    return Path(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for the three FMUs")
    ap.add_argument("--speeds", default="0.3,2.35,2.51,4.01,5.55",
                    help="the five observer speeds, comma-separated (default: the re-tuned design "
                         "of studies/linear_envelope.py)")
    args = ap.parse_args(argv)
    print(f"built {build(args.out, args.speeds.split(','))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
