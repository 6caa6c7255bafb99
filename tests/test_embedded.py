"""The controller's firmware under QEMU (native/embedded, docs/embedded.md; issue 24 items 2, 3).

One build of both images (Cortex-M7 mps2-an500, Cortex-M4F mps2-an386) and of the host harness,
the five traces recorded afresh from the closed loop with the C law (native.embedded.traces),
every trace replayed on each target under qemu-system-arm -icount; then:

- the replay harness on the host with the host's libm gives the recorded outputs bit for bit (it
  runs the law as the FMUs' C build does);
- the M7 image gives the host harness's outputs bit for bit (both with portable_math.c's sin, cos,
  hypot); the M4F within a tolerance, its largest difference printed;
- QEMU's count is exact: 1000 nops and their call are 1002 instructions, and every window's count
  is the instructions -singlestep -d exec,nochain logs one by one;
- the budgets that hold today are gated (below); those that do not are strict xfails, each with
  what keeps it over: when the lead's change (the designs out of the sample, no text in it)
  makes one hold, its xfail turns into a failure, and the marker must go.

Skips, saying what to install, without arm-none-eabi-gcc/newlib-nano or qemu-system-arm. About
About 40 s to 2 minutes on this project's 2-core machines (the traces' recording and the
single-step log are most of it).
"""
from __future__ import annotations

import numpy as np
import pytest

from native.embedded import budgets as BG
from native.embedded import build as B
from native.embedded import qemu as Q
from native.embedded import traces as T

TARGETS = tuple(B.TARGETS)


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    why = B.missing_toolchain()
    if why:
        pytest.skip(f"{why}: install {B.INSTALL_HINT}")
    if not Q.qemu():
        pytest.skip(f"qemu-system-arm not found: install {Q.INSTALL_HINT}")
    if B.host_compiler() is None:
        pytest.skip("no host C compiler")
    out = tmp_path_factory.mktemp("embedded")
    traces = T.make(out=out / "traces")          # raises when a trace lacks its event
    raw: dict = {}
    res = BG.measure(out=out, raw=raw)
    host = {n: Q.run_host(out / "host" / "harness", p) for n, p in traces.items()}
    libm_exe = B.build_host(out, portable_math=False)
    host_libm = {n: Q.run_host(libm_exe, p) for n, p in traces.items()}
    print("\n" + BG.table(res))
    return {"res": res, "raw": raw, "host": host, "host_libm": host_libm, "traces": traces,
            "elf": {t: out / t / "harness.elf" for t in TARGETS}}


def test_without_the_cross_compiler_the_build_says_what_it_skipped(tmp_path, monkeypatch, capsys):
    if B.host_compiler() is None:
        pytest.skip("no host C compiler")
    monkeypatch.setattr(B, "cross_compiler", lambda: None)
    built = B.build_all(tmp_path, quiet=True)
    assert set(built) == {"host"} and built["host"].exists()
    err = capsys.readouterr().err
    assert "skipped the m7 and m4f images: arm-none-eabi-gcc not found" in err
    assert "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi" in err


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("trace", list(T.TRACES))
def test_the_harness_on_the_host_gives_the_recorded_outputs_bit_for_bit(measured, trace):
    _, rows = T.read(measured["traces"][trace])
    got = measured["host_libm"][trace]
    assert not got.records[:, 12].any(), "a step was refused"
    assert np.array_equal(_bits(got.outputs), _bits(rows[:, T.TRACE_IN:]))
    # portable_math.c's sin, cos and hypot against the host's: the designs differ in the last bits
    diff = np.abs(measured["host"][trace].outputs - rows[:, T.TRACE_IN:]).max(axis=0)
    print(f"{trace}: portable sin/cos/hypot against the host libm, largest difference per output:",
          dict(zip(T.OUTPUT_NAMES, (f"{d:.2g}" for d in diff))))
    assert diff[:4].max() < 1e-6 and diff[4] < 1e-6 and diff[5:8].max() < 1e-9


@pytest.mark.parametrize("trace", list(T.TRACES))
def test_the_m7_image_equals_the_host_bit_for_bit(measured, trace):
    got, want = measured["raw"][("m7", trace)], measured["host"][trace]
    assert got.init_status == 0 and not got.records[:, 12].any()
    assert np.array_equal(_bits(got.outputs), _bits(want.outputs))
    assert np.array_equal(got.records[:, 14:16], want.records[:, 14:16])   # events, designs


@pytest.mark.parametrize("trace", list(T.TRACES))
def test_the_m4f_image_with_doubles_in_software_is_within_a_tolerance(measured, trace):
    """newlib builds fdlibm's exp, log and pow for a part without a double FPU, glibc and
    newlib's FPv5 build the Arm optimized routines: both within 1 ulp, not the same bits."""
    got, want = measured["raw"][("m4f", trace)], measured["host"][trace]
    assert got.init_status == 0 and not got.records[:, 12].any()
    diff = np.abs(got.outputs - want.outputs).max(axis=0)
    print(f"{trace}: m4f against the host, largest difference per output:",
          dict(zip(T.OUTPUT_NAMES, (f"{d:.2g}" for d in diff))))
    assert diff[:4].max() < 1e-6, "voltages [V]"
    assert diff[4] < 1e-6 and diff[8:10].max() < 1e-6, "force [N] and torque [N m] estimates"
    assert diff[5:8].max() < 1e-9 and diff[10] < 1e-9, "gaps [m]"
    assert np.array_equal(got.outputs[:, 11], want.outputs[:, 11]), "the sensor fault codes"


@pytest.mark.parametrize("target", TARGETS)
def test_qemus_instruction_count_is_exact(measured, target):
    for r in (v for (t, _), v in measured["raw"].items() if t == target):
        n = (r.ticks_nop1000 - r.ticks_empty) / (2 ** Q.ICOUNT_SHIFT / 40.0)
        assert abs(n - 1002) < 0.05, "1000 nops, their bl and bx lr"


def test_the_instruction_count_is_the_single_step_logs(measured, tmp_path):
    """-icount's count of every window (the nops, init, the designs, each sample) equals the
    instructions QEMU logs one by one with -singlestep -d exec,nochain: on the M7, the first 12
    samples of fig19 (the first one designs)."""
    short = T.cut(measured["traces"]["fig19"], 12, tmp_path / "short.bin")
    elf = measured["elf"]["m7"]
    logged = Q.count_singlestep(elf, "m7", short)
    r = Q.run_qemu(elf, "m7", short)
    counted = [int(r.instructions(r.ticks_nop1000)), r.init_instructions, r.design_instructions,
               r.design3_instructions, *r.per_sample]
    assert logged.tolist() == counted


# -- the budgets that hold today ----------------------------------------------------------------
def _fig(measured, target):
    return measured["res"]["targets"][target]


def test_m7_samples_without_a_design_stay_within_20000_instructions(measured):
    """Today's every sample that makes no design, on every trace; the samples over budget are
    those that design inside the sample (a new cell of the schedule, the adopted coil)."""
    for (t, name), r in measured["raw"].items():
        if t != "m7":
            continue
        n, designs = r.per_sample, r.records[:, 15]
        assert n[designs == 0].max() <= BG.INSTRUCTION_BUDGET, name
        assert np.all(designs[n > BG.INSTRUCTION_BUDGET] > 0), name


def test_m7_flash_without_stdio_is_within_48_kib(measured):
    assert _fig(measured, "m7")["flash"]["controller without stdio"] <= BG.FLASH_BUDGET


@pytest.mark.parametrize("target", TARGETS)
def test_no_heap_and_no_printf_reachable_from_the_sample_only_the_texts_formatting(measured, target):
    """Today the sample reaches snprintf, vsnprintf (the sensor monitor's and the refusals'
    messages) and strtod (mgl_repr_double's shortest round trip); nothing else of the list."""
    reach = set(_fig(measured, target)["reachable from the sample"])
    assert reach <= {"snprintf", "vsnprintf", "strtod"}


@pytest.mark.parametrize("target", TARGETS)
def test_the_sample_path_has_no_recursion_and_static_frames_only(measured, target):
    st = _fig(measured, target)["stack"]       # worst() raises on recursion
    assert st["its deepest path"][0] in BG.SAMPLE_ENTRIES
    assert not st["dynamic frames"]


# -- the budgets that do not hold today: strict xfails, each with its reason --------------------
DESIGNS = "designs inside the sample (issue 24 item 1: the background step)"
TEXT = "the sample formats text (sensors.c, mgl_repr_double: snprintf, strtod)"


@pytest.mark.xfail(strict=True, reason=f"{DESIGNS}; on the M4F doubles in software: 50k-155k at rest")
@pytest.mark.parametrize("target", TARGETS)
def test_every_sample_within_20000_instructions(measured, target):
    for (t, name), r in measured["raw"].items():
        if t == target:
            assert r.per_sample.max() <= BG.INSTRUCTION_BUDGET, name


@pytest.mark.xfail(strict=True, reason=f"{TEXT}: stdio 19 KB; the M4F's law and soft-float 51 KB without")
@pytest.mark.parametrize("target", TARGETS)
def test_flash_within_48_kib(measured, target):
    assert _fig(measured, target)["flash"]["controller"] <= BG.FLASH_BUDGET


@pytest.mark.xfail(strict=True, reason="the coil estimator's 10 KB of means, the sensor texts, the caches")
@pytest.mark.parametrize("target", TARGETS)
def test_controller_state_within_16_kib(measured, target):
    assert _fig(measured, target)["ram"]["MglController"] <= BG.RAM_BUDGET


@pytest.mark.xfail(strict=True, reason=f"{DESIGNS}; switch_key's copy of a MglLawDesign on the stack")
@pytest.mark.parametrize("target", TARGETS)
def test_sample_stack_within_2_kib(measured, target):
    assert _fig(measured, target)["stack"]["sample path with the designs it runs today"] <= BG.STACK_BUDGET


@pytest.mark.xfail(strict=True, reason=TEXT)
@pytest.mark.parametrize("target", TARGETS)
def test_nothing_of_stdio_reachable_from_the_sample(measured, target):
    assert not _fig(measured, target)["reachable from the sample"]
