"""cppcheck's MISRA C:2012 addon over the controller's C (native/controller, native/common), the
findings counted per rule against a recorded baseline (misra-baseline.txt; docs/embedded.md
justifies each rule's deviations).

    python -m native.embedded.misra [--write-baseline]

bench_controller.c is a host benchmark, not built into any image, and is left out. cppcheck's own
checks (uninitvar, arrayIndexOutOfBounds: false positives on loops whose count the code bounds)
are counted with the rules, so that a new one shows too.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
NATIVE = HERE.parent
BASELINE = HERE / "misra-baseline.txt"
INSTALL_HINT = "sudo apt-get install cppcheck (Debian/Ubuntu: 2.10 has the MISRA C:2012 addon)"


def sources() -> list[Path]:
    return sorted((NATIVE / "common").glob("*.c")) + [
        p for p in sorted((NATIVE / "controller").glob("*.c")) if p.name != "bench_controller.c"]


def cppcheck() -> str | None:
    return shutil.which("cppcheck")


def findings() -> list[tuple[str, int, str]]:
    """(file relative to native/, line, rule id) of every finding."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [cppcheck(), "--addon=misra", "--std=c99", "--platform=arm32-wchar_t4", "-q",
               f"--cppcheck-build-dir={tmp}", f"-I{NATIVE / 'controller'}", f"-I{NATIVE / 'common'}",
               "--template={file}:{line}:{id}", *map(str, sources())]
        r = subprocess.run(cmd, capture_output=True, text=True)
    out = []
    for line in r.stderr.splitlines():
        m = re.fullmatch(r"(.+):(\d+):([\w.-]+)", line.strip())
        if m:
            out.append((str(Path(m.group(1)).resolve().relative_to(NATIVE)), int(m.group(2)),
                        m.group(3).replace("misra-c2012-", "")))
    if not out and r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr}")
    return out


def counts(found=None) -> Counter:
    return Counter(rule for _, _, rule in (found if found is not None else findings()))


def read_baseline(path: Path = BASELINE) -> dict:
    base = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            rule, n = line.split()
            base[rule] = int(n)
    return base


def _key(rule):
    """MISRA's rules in their order (2.4 before 12.1), cppcheck's own checks after them."""
    if re.fullmatch(r"\d+\.\d+", rule):
        return (0, *map(int, rule.split(".")), "")
    return (1, 0, 0, rule)


def write_baseline(c: Counter, path: Path = BASELINE) -> None:
    lines = ["# cppcheck 2.10 MISRA C:2012 addon findings per rule over native/controller and",
             "# native/common (python -m native.embedded.misra --write-baseline); each rule's",
             "# deviations are justified in docs/embedded.md. A count may fall, never grow."]
    lines += [f"{rule} {c[rule]}" for rule in sorted(c, key=_key)]
    path.write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write-baseline", action="store_true")
    a = ap.parse_args(argv)
    if not cppcheck():
        print(f"cppcheck not found: {INSTALL_HINT}", file=sys.stderr)
        return 1
    c = counts()
    if a.write_baseline:
        write_baseline(c)
    base = read_baseline() if BASELINE.exists() else {}
    print("| rule | findings | baseline |\n|---|---|---|")
    for rule in sorted(set(c) | set(base), key=_key):
        print(f"| {rule} | {c.get(rule, 0)} | {base.get(rule, 0)} |")
    print(f"| all | {sum(c.values())} | {sum(base.values())} |")
    return 0 if all(c[r] <= base.get(r, 0) for r in c) else 2


if __name__ == "__main__":
    sys.exit(main())
