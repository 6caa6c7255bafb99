"""The firmware's budgets, measured per target: flash, RAM, stack, the library calls the sample
reaches, instructions per sample and per design (issue 24, item 3; docs/embedded.md).

    python -m native.embedded.budgets [--json FILE]

Builds the images and the traces if needed (native.embedded.build, native.embedded.traces),
replays every trace under qemu-system-arm and prints a table per target. Every figure is
measured here, from the map file, the objects' -fstack-usage/-fcallgraph-info=su files, nm and
QEMU's instruction count; tests/test_embedded.py holds them to the budgets.
"""
from __future__ import annotations

import argparse
import json
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from native.embedded import build as B
from native.embedded import qemu as Q
from native.embedded import traces as T

KIB = 1024
#: issue 24's budgets
FLASH_BUDGET = 48 * KIB
RAM_BUDGET = 16 * KIB
STACK_BUDGET = 2 * KIB
INSTRUCTION_BUDGET = 20_000
#: what the sample path must not reach (and the C library's functions behind them)
FORBIDDEN = ("malloc", "free", "calloc", "realloc", "printf", "sprintf", "snprintf", "vsnprintf",
             "vprintf", "fprintf", "strtod")
#: the entry points a board's timer interrupt runs every sample
SAMPLE_ENTRIES = ("mgl_controller_step", "mgl_controller_outputs")
#: where the background's designs start (today called inside the sample)
DESIGN_ENTRIES = ("mgl_supervisor_design",)
#: newlib's members the law needs for itself (memory and string functions); the rest of libc in
#: the image is there for snprintf and strtod (stdio, dtoa, locale, malloc, signal, reentrancy)
STRING_MEMBERS = ("memcpy", "memmove", "memset", "memcmp", "memchr", "strlen", "strchr",
                  "strncmp", "errno")
#: the harness's own objects: not the controller's flash
HARNESS_OBJECTS = ("harness.o", "board_qemu.o", "startup.o")


# -- flash: the map file ------------------------------------------------------------------------
_SECTION = re.compile(r"^ (\.(?:text|rodata|data|ARM\.exidx)[^\s]*|COMMON)\s*\n?\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+)",
                      re.M)


def _category(path: str) -> str:
    name = Path(path.split("(")[0]).name
    member = path[path.find("(") + 1:-1] if "(" in path else ""
    if name in HARNESS_OBJECTS:
        return "harness"
    if name == "portable_math.o":
        return "portable_math"
    if name.endswith(".o"):
        return "law"
    if name.startswith("libm"):
        return "libm"
    if name.startswith("libgcc"):
        return "libgcc"
    if name.startswith("libc"):
        m = re.fullmatch(r"lib_a-(\w+)\.o", member)
        return "libc" if m and m.group(1) in STRING_MEMBERS else "libc (stdio)"
    return "other"


def flash(map_file: Path) -> dict:
    """Bytes of the image's flash (code, constants, initialised data) by origin."""
    text = map_file.read_text()
    text = text[text.index("Linker script and memory map"):]
    out: dict = {}
    members: dict = {}
    for m in _SECTION.finditer(text):
        kind, size, path = m.group(1), int(m.group(3), 16), m.group(4)
        if size == 0 or kind == "COMMON":
            continue
        cat = _category(path)
        out[cat] = out.get(cat, 0) + size
        if cat.startswith("libc") or cat in ("libm", "libgcc"):
            member = path[path.find("(") + 1:-1]
            members[member] = members.get(member, 0) + size
    out["controller"] = sum(v for k, v in out.items() if k != "harness")
    out["controller without stdio"] = out["controller"] - out.get("libc (stdio)", 0)
    out["largest library members"] = dict(sorted(members.items(), key=lambda kv: -kv[1])[:8])
    return out


# -- RAM: sizeof on the target ------------------------------------------------------------------
_SIZES = {
    "MglController": "sizeof(MglController)",
    "node design cache (MGL_NODE_CACHE)": "sizeof(((MglSupervisor *)0)->nodes)",
    "one node design": "sizeof(MglNodeDesign)",
    "the law's designs (2)": "sizeof(((MglSupervisor *)0)->design)",
    "sensor monitor": "sizeof(MglGapSensorMonitor)",
    "  its message texts": "sizeof(((MglGapSensorMonitor *)0)->events) + sizeof(((MglGapSensorMonitor *)0)->reason)",
    "coil estimator": "sizeof(MglCoilEstimator)",
    "timing estimator": "sizeof(MglDelayEstimator)",
    "law state": "sizeof(MglLawState)",
    "settings (MglControllerParams)": "sizeof(MglControllerParams)",
}


def ram(target: B.Target, node_cache: int, out: Path) -> dict:
    """sizeof of the controller's state and its parts, as the target's compiler lays them out."""
    src = out / "sizes.c"
    lines = ['#include "maglev_controller.h"']
    for k, (name, expr) in enumerate(_SIZES.items()):
        lines.append(f"char mgl_size_{k}[{expr}];")
    src.write_text("\n".join(lines) + "\n")
    obj = out / "sizes.o"
    B._run([B.cross_compiler(), "-std=c99", *target.cpu_flags, "-mthumb", "-fcommon",
            f"-DMGL_NODE_CACHE={node_cache}", *B.includes(), "-c", src, "-o", obj])
    nm = subprocess.run(["arm-none-eabi-nm", "-S", str(obj)], capture_output=True, text=True).stdout
    sizes = {}
    for line in nm.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3].startswith("mgl_size_"):
            sizes[list(_SIZES)[int(parts[3][9:])]] = int(parts[1], 16)
    return sizes


# -- stack: -fstack-usage in the call graph -----------------------------------------------------
_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


@dataclass
class CallGraph:
    frame: dict = field(default_factory=dict)      #: function -> bytes of its frame
    kind: dict = field(default_factory=dict)       #: static, dynamic, bounded
    origin: dict = field(default_factory=dict)     #: function -> source file
    calls: dict = field(default_factory=dict)      #: function -> callees

    @classmethod
    def read(cls, obj_dir: Path) -> "CallGraph":
        g = cls()
        for ci in sorted(obj_dir.glob("*.ci")):
            text = ci.read_text()
            for name, label in _NODE.findall(text):
                m = re.search(r"\\n(\S+?):\d+:\d+\\n(\d+) bytes \((\w+)", label)
                if m:
                    g.frame[name] = int(m.group(2))
                    g.kind[name] = m.group(3)
                    g.origin[name] = Path(m.group(1)).name
            for a, b in _EDGE.findall(text):
                g.calls.setdefault(a, set()).add(b)
        return g

    def worst(self, roots, cut=()) -> tuple[int, list, set]:
        """(bytes, the deepest path, the callees without a frame: library functions) from roots,
        not entering ``cut``."""
        memo: dict = {}
        unknown: set = set()

        def depth(f, stack):
            if f in cut:
                return 0, []
            if f in stack:
                raise RuntimeError(f"recursion: {' -> '.join([*stack, f])}")
            if f not in self.frame:
                unknown.add(f)
                return 0, []
            if f not in memo:
                best, path = 0, []
                for c in sorted(self.calls.get(f, ())):
                    d, p = depth(c, stack + (f,))
                    if d > best:
                        best, path = d, p
                memo[f] = (self.frame[f] + best, [f, *path])
            return memo[f]

        results = [depth(r, ()) for r in roots]
        d, p = max(results)
        return d, p, unknown

    def reachable(self, roots, cut=()) -> set:
        seen, todo = set(), list(roots)
        while todo:
            f = todo.pop()
            if f in seen or f in cut:
                continue
            seen.add(f)
            todo.extend(self.calls.get(f, ()))
        return seen

    def design_functions(self) -> set:
        """What the background step will run: design.c's functions and the supervisor's
        mgl_supervisor_design (which makes a key's design, node by node)."""
        return {f for f, o in self.origin.items() if o == "design.c"} | set(DESIGN_ENTRIES)


def forbidden_in_image(elf: Path) -> list:
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True).stdout
    names = {line.split()[-1] for line in nm.splitlines() if line.split()}
    hits = [n for n in names if n.lstrip("_") in FORBIDDEN or re.fullmatch(
        r"_?(_svfprintf_r|_vfprintf_r|_svfiprintf_r|_malloc_r|_free_r|_strtod_r|_printf_float|_dtoa_r)", n)]
    return sorted(hits)


# -- instructions: the replays ------------------------------------------------------------------
def replay_figures(target: str, elf: Path, traces: dict, raw: dict | None = None) -> dict:
    out = {}
    for name, path in traces.items():
        r = Q.run_qemu(elf, target, path)
        if raw is not None:
            raw[(target, name)] = r
        n = r.per_sample
        designs = r.records[:, 15]
        stack = r.records[:, 16]
        rest = n[designs == 0]
        k = int(np.argmax(n))
        over = np.nonzero(n > INSTRUCTION_BUDGET)[0]
        out[name] = {
            "samples": int(len(n)),
            "at rest (median, samples without a design)": int(np.median(rest)),
            "largest without a design": int(rest.max()),
            "largest": int(n[k]), "largest at sample": k,
            "designs in the largest": int(designs[k]),
            "samples with designs": int(np.count_nonzero(designs)),
            "samples over budget": int(len(over)),
            "over budget, all with designs": bool(np.all(designs[over] > 0)),
            "over budget at": [int(i) for i in over[:12]],
            "stack measured (max, without a design)": int(stack[designs == 0].max()),
            "stack measured (max)": int(stack.max()),
            "ticks per instruction": r.ticks_per_instruction,
            "calibration instructions (1000 nops, bl, bx lr)": round(
                (r.ticks_nop1000 - r.ticks_empty) / (2 ** Q.ICOUNT_SHIFT / 40.0), 3),
            "init (checks and the starting cell, 3 designs)": r.init_instructions,
            "one design (one degree of freedom)": r.design_instructions,
            "three designs (the three degrees of freedom)": r.design3_instructions,
            "status": int(np.abs(r.records[:, 12]).max()),
        }
    return out


def measure(out: Path = B.OUT, node_cache: int = B.NODE_CACHE, targets=None,
            raw: dict | None = None) -> dict:
    """Every figure of every target that can be built and run here (``raw`` gets the replays,
    keyed (target, trace))."""
    built = B.build_all(out, node_cache, quiet=True)
    traces = {n: out / "traces" / f"{n}.bin" for n in T.TRACES}
    if not all(p.exists() for p in traces.values()):
        traces = T.make(out=out / "traces")
    res = {"date": time.strftime("%Y-%m-%d", time.gmtime()), "machine": _machine(),
           "qemu": _qemu_version(), "gcc": _gcc_version(), "node_cache": node_cache,
           "targets": {}}
    for name in targets or B.TARGETS:
        if name not in built:
            continue
        t = B.TARGETS[name]
        d = out / name
        g = CallGraph.read(d / "obj")
        cut = g.design_functions()
        sample_now = g.worst(SAMPLE_ENTRIES)
        sample_cut = g.worst(SAMPLE_ENTRIES, cut=cut)
        design = g.worst(DESIGN_ENTRIES)
        reach_now = g.reachable(SAMPLE_ENTRIES)
        reach_cut = g.reachable(SAMPLE_ENTRIES, cut=cut)
        fig = {
            "fpu": t.fpu, "machine": t.machine,
            "flash": flash(d / "harness.map"),
            "ram": ram(t, node_cache, d),
            "stack": {
                "sample path with the designs it runs today": sample_now[0],
                "its deepest path": sample_now[1],
                "sample path without the designs (after the background step)": sample_cut[0],
                "its deepest path without": sample_cut[1],
                "design path (mgl_supervisor_design)": design[0],
                "design's deepest path": design[1],
                "library calls not counted (no stack data)": sorted(sample_now[2]),
                "dynamic frames": sorted(f for f, k in g.kind.items() if k != "static"),
            },
            "reachable from the sample": sorted(reach_now & set(FORBIDDEN)),
            "reachable from the sample without the designs": sorted(reach_cut & set(FORBIDDEN)),
            "which functions reach them": sorted(
                f for f in reach_now if g.calls.get(f, set()) & set(FORBIDDEN)),
            "in the image (nm)": forbidden_in_image(d / "harness.elf"),
        }
        if Q.qemu():
            fig["replays"] = replay_figures(name, d / "harness.elf", traces, raw)
        res["targets"][name] = fig
    return res


def _machine() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def _qemu_version() -> str:
    if not Q.qemu():
        return "none"
    return subprocess.run([Q.qemu(), "--version"], capture_output=True, text=True).stdout.split("\n")[0]


def _gcc_version() -> str:
    cc = B.cross_compiler()
    return subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.split("\n")[0] if cc else "none"


def table(res: dict) -> str:
    lines = [f"measured {res['date']} on {res['machine']}, {res['qemu']}, {res['gcc']}, "
             f"MGL_NODE_CACHE {res['node_cache']}"]
    for name, f in res["targets"].items():
        fl, rm, st = f["flash"], f["ram"], f["stack"]
        ok = lambda v, b: "ok" if v <= b else "OVER"  # noqa: E731
        lines += ["", f"## {name} ({f['machine']}, {f['fpu']})", "",
                  "| figure | measured | budget | |", "|---|---|---|---|",
                  f"| flash, controller (text + data, all but the harness) | {fl['controller']} B "
                  f"({fl['controller'] / KIB:.1f} KiB) | 48 KiB | {ok(fl['controller'], FLASH_BUDGET)} |",
                  f"| flash, controller without stdio (what snprintf, strtod pull in) | "
                  f"{fl['controller without stdio']} B ({fl['controller without stdio'] / KIB:.1f} KiB) | 48 KiB | "
                  f"{ok(fl['controller without stdio'], FLASH_BUDGET)} |",
                  f"| of it: the law's objects / libm / libc / libc stdio / libgcc | {fl.get('law', 0)} / "
                  f"{fl.get('libm', 0) + fl.get('portable_math', 0)} / {fl.get('libc', 0)} / "
                  f"{fl.get('libc (stdio)', 0)} / {fl.get('libgcc', 0)} B | | |",
                  f"| RAM, sizeof(MglController) | {rm['MglController']} B "
                  f"({rm['MglController'] / KIB:.1f} KiB) | 16 KiB | {ok(rm['MglController'], RAM_BUDGET)} |"]
        for k, v in rm.items():
            if k != "MglController":
                lines.append(f"| . {k} | {v} B | | |")
        a = st["sample path with the designs it runs today"]
        lines.append(f"| stack, sample path's deepest path without the designs | "
                     f"{' > '.join(x.split(':')[-1] for x in st['its deepest path without'])} | | |")
        b = st["sample path without the designs (after the background step)"]
        lines += [f"| stack, sample path as today (designs inside) | {a} B | 2 KiB | {ok(a, STACK_BUDGET)} |",
                  f"| stack, sample path without the designs | {b} B | 2 KiB | {ok(b, STACK_BUDGET)} |",
                  f"| stack, design path | {st['design path (mgl_supervisor_design)']} B | (background) | |",
                  f"| library calls on the sample path, frames not in the graph | "
                  f"{', '.join(st['library calls not counted (no stack data)'])} | | |",
                  f"| stdio/heap reachable from the sample | {', '.join(f['reachable from the sample']) or 'none'} "
                  f"| none | {'ok' if not f['reachable from the sample'] else 'OVER'} |",
                  f"| . through | {', '.join(f['which functions reach them'])} | | |",
                  f"| . in the image (nm) | {', '.join(f['in the image (nm)']) or 'none'} | | |"]
        for tr, r in f.get("replays", {}).items():
            lines.append(f"| instructions, {tr}: at rest (median) / largest without a design / largest "
                         f"(sample {r['largest at sample']}, {r['designs in the largest']} designs) | "
                         f"{r['at rest (median, samples without a design)']} / {r['largest without a design']} / "
                         f"{r['largest']} | 20000 | "
                         f"{ok(r['largest without a design'], INSTRUCTION_BUDGET)} at rest; "
                         f"{r['samples over budget']} of {r['samples']} samples over, "
                         f"{'all with designs' if r['over budget, all with designs'] else 'SOME WITHOUT'} |")
        if f.get("replays"):
            r = next(iter(f["replays"].values()))
            lines += [f"| instructions, one design (one degree of freedom) | {r['one design (one degree of freedom)']} | | |",
                      f"| instructions, the three degrees of freedom's designs | {r['three designs (the three degrees of freedom)']} | | |",
                      f"| instructions, init (checks, the 3 degrees of freedom's designs) | "
                      f"{r['init (checks and the starting cell, 3 designs)']} | | |",
                      f"| stack measured under QEMU: max without a design / max | "
                      f"{max(x['stack measured (max, without a design)'] for x in f['replays'].values())} / "
                      f"{max(x['stack measured (max)'] for x in f['replays'].values())} B | | |"]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--node-cache", type=int, default=B.NODE_CACHE)
    a = ap.parse_args(argv)
    if B.missing_toolchain():
        print(f"budgets: {B.missing_toolchain()}; install: {B.INSTALL_HINT}", file=sys.stderr)
        return 1
    res = measure(node_cache=a.node_cache)
    print(table(res))
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
