"""The back-to-back twin tests under other numeric configurations (issue 16, item 5).

The Python law's designs go through numpy and scipy (``maglev.design``: matrix products and
solves on OpenBLAS, numpy's SIMD loops), whose rounding depends on the kernel OpenBLAS picks for
the CPU (``OPENBLAS_CORETYPE``) and on the SIMD numpy dispatches to (``NPY_DISABLE_CPU_FEATURES``);
the C law's on the compiler's optimisation level. The two laws agree to 1e-15 sample by sample
until a discrete decision is taken on a different sample, so each configuration below runs the
scenarios of ``tests/test_native_controller.py`` that take decisions (the delay switch, late
sampling, the sensor exclusion, coil adoption, cells of the schedule) in a subprocess of its own
(the variables must be set before numpy is imported). A failure names the decision that parted
and how far its statistic stood from its threshold in each law (``first_decision_difference``).

The numpy feature names are numpy 2's dispatch targets (``numpy.show_runtime()``: X86_V3 is AVX2
with FMA3, X86_V4 the AVX512 family). numpy 2.4 ignores names it does not know without a word
(``AVX2 FMA3 AVX512F`` switch nothing of its dispatch off), so the test first checks in the
subprocess that every target named is off.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: The scenarios that exercise decisions (a few minutes in all on two cores per configuration).
SCENARIOS = ("Jacobi master, delay_steps auto (switches to 1)",
             "Jacobi master, auto, h = 3 ms, gap step",
             "mixed steps under Jacobi, auto, stuck sensor",
             "reverse Gauss-Seidel, mixed steps, semi-zero-power, 1 kg, stuck sensor",
             "gap sensor 3 out of range (0 mm)",
             "adapt_coil, L x0.6 R x0.7, zero-power, 20 N",
             # the decisions at other settings than the defaults
             "timing margin 0.4, persistence 8, Jacobi, auto, 20 N",
             "coil evidence 2, tolerance 0.06, fit 1e-3, 30 % leakage, L x1.5 R x1.3, zero-power, 20 N")

#: name: environment variables of the subprocess.
CONFIGURATIONS = {
    "OpenBLAS Prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "OpenBLAS Haswell": {"OPENBLAS_CORETYPE": "Haswell"},
    "numpy without AVX2, FMA3, AVX512": {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"},
    "C law at -O0, OpenBLAS Sandybridge": {"MAGLEV_C_OPT": "-O0", "OPENBLAS_CORETYPE": "Sandybridge"},
    "C law at -O2, OpenBLAS Zen": {"MAGLEV_C_OPT": "-O2", "OPENBLAS_CORETYPE": "Zen"},
    "OpenBLAS SkylakeX": {"OPENBLAS_CORETYPE": "SkylakeX"},
}

#: What each OpenBLAS kernel needs of the CPU (the flags of /proc/cpuinfo): OpenBLAS runs the
#: kernel it is told to without asking, and one the CPU lacks the instructions of stops the
#: process with SIGILL (seen on an AMD EPYC without AVX-512 under SkylakeX: return code -4).
#: And the kernel's name as OpenBLAS reports it (threadpoolctl's "architecture"): Zen runs
#: the Haswell kernels, Prescott the Katmai ones (OpenBLAS 0.3 in scipy's wheel).
KERNELS = {
    "Prescott": ({"sse3"}, {"Prescott", "Katmai"}),
    "Sandybridge": ({"avx"}, {"Sandybridge"}),
    "Haswell": ({"avx2", "fma"}, {"Haswell"}),
    "Zen": ({"avx2", "fma"}, {"Zen", "Haswell"}),
    "SkylakeX": ({"avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"}, {"SkylakeX"}),
}


def cpu_flags() -> set:
    """The CPU's feature flags (/proc/cpuinfo; "pni" is SSE3), or an empty set where there is
    no such file."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            flags = set(line.split(":", 1)[1].split())
            return flags | ({"sse3"} if "pni" in flags else set())
    return set()


def missing(config: str, flags: set) -> set:
    """The CPU flags ``config``'s OpenBLAS kernel needs that ``flags`` lack."""
    kernel = CONFIGURATIONS[config].get("OPENBLAS_CORETYPE")
    return KERNELS[kernel][0] - flags if kernel else set()


def test_at_least_three_configurations_run_on_this_cpu():
    runnable = [c for c in CONFIGURATIONS if not missing(c, cpu_flags())]
    assert len(runnable) >= 3, f"only {runnable} of {list(CONFIGURATIONS)} can run on this CPU"
    # every kernel named has its requirements (a new one must say what it needs)
    assert {c.get("OPENBLAS_CORETYPE") for c in CONFIGURATIONS.values()} - {None} <= KERNELS.keys()


def _node(name: str) -> str:
    return f"tests/test_native_controller.py::test_closed_loop_sample_by_sample[{name}]"


_FEATURES = """
import os, sys
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
off = os.environ["NPY_DISABLE_CPU_FEATURES"].split()
on = [n for n in off if n not in __cpu_features__ or __cpu_features__[n]]
print("still on or unknown:", on, "dispatch targets:", __cpu_dispatch__)
sys.exit(1 if on else 0)
"""


_KERNEL = """
import numpy, scipy.linalg
from threadpoolctl import threadpool_info
print(*{i["architecture"] for i in threadpool_info() if i.get("internal_api") == "openblas"})
"""


@pytest.mark.slow
@pytest.mark.parametrize("config", list(CONFIGURATIONS))
def test_the_twins_take_every_decision_on_the_same_sample_under(config):
    lacking = missing(config, cpu_flags())
    if lacking:
        pytest.skip(f"this CPU lacks {', '.join(sorted(lacking))}: OpenBLAS's "
                    f"{CONFIGURATIONS[config]['OPENBLAS_CORETYPE']} kernels would stop the process "
                    f"with an illegal instruction")
    env = dict(os.environ, **CONFIGURATIONS[config])
    env.pop("PYTEST_ADDOPTS", None)
    kernel = env.get("OPENBLAS_CORETYPE")
    if kernel:
        res = subprocess.run([sys.executable, "-c", _KERNEL], env=env, capture_output=True,
                             text=True, timeout=120)
        taken = set(res.stdout.split())
        assert res.returncode == 0 and taken and taken <= KERNELS[kernel][1], (
            f"OpenBLAS did not take the {kernel} kernels: {res.stdout}{res.stderr[-2000:]}")
    if "NPY_DISABLE_CPU_FEATURES" in CONFIGURATIONS[config]:
        res = subprocess.run([sys.executable, "-c", _FEATURES], env=env, capture_output=True,
                             text=True, timeout=120)
        assert res.returncode == 0, f"numpy did not switch its SIMD off: {res.stdout}{res.stderr}"
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "--no-header", "-rf", *map(_node, SCENARIOS)],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    tail = "\n".join(line for line in res.stdout.splitlines()
                     if line.startswith(("E ", "FAILED", "ERROR")) or " passed" in line
                     or " failed" in line)
    assert res.returncode == 0, f"under {config} ({CONFIGURATIONS[config]}):\n{tail}\n{res.stderr[-2000:]}"
    assert f"{len(SCENARIOS)} passed" in res.stdout, res.stdout[-2000:]
