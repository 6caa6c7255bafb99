"""FMI 3.0 in the project's master: the native FMI 3.0 set, mixed sets, the hooks, FMU state,
the controller's sample clock driven in Event Mode (one rate and multi-rate), the names in the
FMUs' messages, and the bad input of the new paths.

The FMI 3.0 native FMUs are the FMI 2.0 ones behind the other FMI layer: the same C of the
models, the same calls with the same values, so the same floating-point operations. Their
trajectories are therefore expected equal to the bit (measured: equal on every experiment), and
are asserted so; a clocked loop at the controller's own period makes the very same calls of the
law (a tick is the sample a doStep of Ts makes), so it too is asserted equal to the bit.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from build_fmu.native import find_compiler, read_config
from cosim.engine.fmu import CheckedFMU, CosimError
from cosim.engine.hooks import MASTER
from cosim.engine.master import simulate
from cosim.engine.validation import ScenarioError
from maglev.timing import JACOBI
from system import scenarios
from system.scenario import Scenario
from system.wiring import COMPONENTS, FmuSet

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler: no native FMUs")

GAP_TOL, CURRENT_TOL, VOLTAGE_TOL = 10e-9, 10e-6, 1e-3      # m, A, V: the twins' tolerances


def assert_equal_runs(a, b):
    assert a.data.dtype.names == b.data.dtype.names
    for name in a.data.dtype.names:
        assert np.array_equal(a[name], b[name]), name


@pytest.mark.parametrize("make", [scenarios.fig7, scenarios.fig11, scenarios.fig19a, scenarios.fig21])
def test_the_fmi3_set_gives_the_fmi2_native_trajectories_to_the_bit(fmu_dir, make):
    sc = make()
    assert_equal_runs(simulate(sc, FmuSet(fmu_dir, "native")), simulate(sc, FmuSet(fmu_dir, "native3")))


def test_a_mixed_set_fmi3_controller_among_fmi2_pythonfmu_fmus(fmu_dir):
    """The FMI 3.0 controller between the pythonfmu (FMI 2.0) plant and disturbance, under Jacobi
    too: the run of its FMI 2.0 twin in the same place."""
    for sc in (scenarios.fig7(), dataclasses.replace(scenarios.fig7(), order=JACOBI, stop_time=1.5)):
        mixed = FmuSet(fmu_dir, "native3-controller")
        assert_equal_runs(simulate(sc, FmuSet(fmu_dir, "native-controller")), simulate(sc, mixed))


def test_the_folder_set_native3_holds_the_fmi3_fmus_under_the_plain_names(fmu_dir):
    from fmpy import read_model_description
    for inst, model in COMPONENTS.items():
        md = read_model_description(str(fmu_dir / "native3" / f"{model}.fmu"))
        assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == f"{model}C3", inst


def _calls(fmu_dir, fmu_set, sc):
    calls = []
    r = simulate(sc, FmuSet(fmu_dir, fmu_set), call_hook=lambda *c: calls.append(c[:2]))
    return r, calls


def test_the_call_hook_sees_the_fmi3_calls_as_it_sees_the_fmi2_ones(fmu_dir):
    """The same calls in the same order, under each version's names (set-up: no setupExperiment
    in FMI 3.0), and the same results with and without the hook."""
    sc = Scenario("hooked", 0.02, inputs={"controller.mode": [(0.0, 0), (0.01, 2)]})
    r2, c2 = _calls(fmu_dir, "native", sc)
    r3, c3 = _calls(fmu_dir, "native3", sc)
    assert_equal_runs(r3, simulate(sc, FmuSet(fmu_dir, "native3")))
    rename = {"fmi2DoStep": "fmi3DoStep", "fmi2GetReal": "fmi3GetFloat64", "fmi2GetInteger": "fmi3GetInt32",
              "fmi2SetReal": "fmi3SetFloat64"}
    assert [(i, rename.get(c, c)) for i, c in c2 if c != "setupExperiment"] == c3
    assert ("controller", "fmi3DoStep") in c3 and ("plant", "fmi3SetFloat64") in c3
    assert c3.count((MASTER, "step")) == r3.steps == 20


def test_the_exchange_hook_works_on_fmi3_destinations(fmu_dir):
    """+1 mm on the gaps the FMI 3.0 controller is sent: the magnet settles 1 mm closer, exactly as
    with the FMI 2.0 native set."""
    def offset(t, src, dst, names, values):
        if (src, dst) == ("plant", "controller"):
            values[:4] += 1e-3

    sc = Scenario("offset", 1.5)
    r3 = simulate(sc, FmuSet(fmu_dir, "native3"), exchange_hook=offset)
    assert r3["plant.z"][-1] == pytest.approx(5.49e-3 - 1e-3, abs=2e-6)
    assert_equal_runs(simulate(sc, FmuSet(fmu_dir, "native"), exchange_hook=offset), r3)


def _stepped(f, n, h=1e-3, t0=0.0):
    for k in range(n):
        f.do_step(t0 + k * h, h)
    return t0 + n * h


@pytest.mark.parametrize("suffix", ["C", "C3"])
@pytest.mark.parametrize("model", ["MaglevPlant", "MaglevController"])
def test_fmu_state_get_set_serialize_rolls_back_to_the_bit(fmu_dir, model, suffix):
    """Get a state, step on, set it back: the steps repeat to the bit; its serialised bytes put
    into a fresh instance give the same steps again (FMI 2.0 and FMI 3.0 the same)."""
    inputs = ({"e1": 1.0, "e2": -0.5} if model == "MaglevPlant" else {"gap1": 5.6e-3, "gap3": 5.4e-3})
    a = CheckedFMU(fmu_dir / f"{model}{suffix}.fmu", "a")
    b = CheckedFMU(fmu_dir / f"{model}{suffix}.fmu", "b")
    outs = [n for n in ("gap1", "z", "i1", "e1", "e2", "Fd_hat") if n in a.variables("output")]
    try:
        for f in (a, b):
            f.initialize(0.0, None)
            f.call("exitInitializationMode")
        a.set(inputs)
        t = _stepped(a, 30)
        state = a.get_state()
        data = a.serialize_state(state)
        first = []
        for k in range(20):
            a.do_step(t + k * 1e-3, 1e-3)
            first.append(a.get(outs))
        a.set_state(state)
        again = []
        for k in range(20):
            a.do_step(t + k * 1e-3, 1e-3)
            again.append(a.get(outs))
        b.set_state(b.deserialize_state(data))
        other = []
        for k in range(20):
            b.do_step(t + k * 1e-3, 1e-3)
            other.append(b.get(outs))
        assert first == again == other
        assert first[0] != first[-1]          # the steps do something
        a.free_state(state)
    finally:
        a.free()
        b.free()


# -- the clock -------------------------------------------------------------------------------
def _clocked(sc, **kw):
    return dataclasses.replace(sc, clocked=True, **kw)


@pytest.mark.parametrize("order", ["gauss-seidel", JACOBI])
def test_the_clocked_loop_equals_the_unclocked_one_at_the_same_period(fmu_dir, order):
    """Plant and controller both at 1 ms: driving the clock (a tick, then a doStep that only holds)
    gives the loop in which the controller samples in its doStep, to the bit."""
    sc = dataclasses.replace(scenarios.fig7(), order=order, stop_time=2.0 if order == JACOBI else 3.0)
    plain = simulate(sc, FmuSet(fmu_dir, "native3"))
    ticked = simulate(_clocked(sc), FmuSet(fmu_dir, "native3"))
    for k in range(1, 5):
        assert np.max(np.abs(plain[f"plant.gap{k}"] - ticked[f"plant.gap{k}"])) <= GAP_TOL
        assert np.max(np.abs(plain[f"plant.i{k}"] - ticked[f"plant.i{k}"])) <= CURRENT_TOL
        assert np.max(np.abs(plain[f"controller.e{k}"] - ticked[f"controller.e{k}"])) <= VOLTAGE_TOL
    assert_equal_runs(plain, ticked)
    assert "in Event Mode (eventModeUsed)" in " ".join(ticked.logs["controller"])


def test_the_master_ticks_the_clock_in_event_mode_every_interval(fmu_dir):
    """Multi-rate, 0.25 ms steps: per tick (every 4th step) Event Mode, the clock, the discrete
    states and Step Mode, in the controller's place in the order, before its doStep."""
    calls = []
    sc = _clocked(Scenario("ticks", 0.004), step=0.25e-3)
    simulate(sc, FmuSet(fmu_dir, "native3"), call_hook=lambda i, c, t, s: calls.append((i, c, t)))
    tick = ["fmi3EnterEventMode", "fmi3SetClock", "fmi3UpdateDiscreteStates", "fmi3EnterStepMode"]
    ticks = [(c, t) for i, c, t in calls if i == "controller" and c in tick]
    sets = [t for c, t in ticks if c == "fmi3SetClock"]
    assert sets == pytest.approx([0.0, 0.001, 0.002, 0.003])
    # the first tick is in the Event Mode that initialisation ends in: no fmi3EnterEventMode then
    assert [c for c, _ in ticks] == tick[1:] + tick * 3
    assert sum(1 for i, c, _ in calls if (i, c) == ("controller", "fmi3DoStep")) == 16
    assert ("controller", "getIntervalDecimal", 0.0) in calls


def test_the_multi_rate_loop_levitates_and_meets_the_zero_power_findings(fmu_dir, tmp_path):
    """The plant at 0.25 ms, the controller ticked at 1 ms: the paper's zero-power experiment
    (Fig. 7, 20 N) with all its findings; the coil currents back to zero and the gap where the
    magnets alone hold m g + 20 N. The trajectory is not the 1 ms loop's: under Gauss-Seidel the
    disturbance's 20 N step reaches the plant one communication step before t_step (the
    disturbance steps first), so 0.75 ms later here (measured: 30 um of gap after the step at 1 ms
    steps, 12 um at 0.5 ms, 4 um at 0.25 ms against 0.125 ms, first order in the step); asserted:
    the multi-rate runs converge as the plant's step shrinks, at least first order."""
    from cosim.paper.experiments import EXPERIMENTS
    out = EXPERIMENTS["fig7"].run(fmu_dir / "native3", tmp_path,
                                  {"scenario.clocked": 1, "scenario.step": 0.25e-3})
    assert out.findings and all(f.ok for f in out.findings), [(f.claim, f.measured) for f in out.findings]
    sc = scenarios.fig7()
    runs = {h: simulate(_clocked(sc, step=h), FmuSet(fmu_dir, "native3")) for h in (1e-3, 0.5e-3, 0.25e-3)}
    fast = runs[0.25e-3]
    assert len(fast.data) == 4 * (len(runs[1e-3].data) - 1) + 1
    assert max(abs(fast[f"plant.i{k}"][-1]) for k in range(1, 5)) < 1e-3
    assert fast["plant.gap1"][-1] == pytest.approx(4.5335e-3, abs=5e-6)

    def gap_difference(h):      # at the common samples, every 1 ms
        a, b = runs[h].data[::round(1e-3 / h)], fast.data[::4]
        assert np.allclose(a["time"], b["time"], rtol=0, atol=1e-12)
        return max(float(np.max(np.abs(a[f"plant.gap{k}"] - b[f"plant.gap{k}"]))) for k in range(1, 5))
    assert gap_difference(0.5e-3) < 0.5 * gap_difference(1e-3)


# -- names -----------------------------------------------------------------------------------
@pytest.mark.parametrize("model", list(COMPONENTS.values()))
@pytest.mark.parametrize("suffix", ["C", "C3"])
def test_each_native_fmu_names_its_own_model(fmu_dir, model, suffix):
    """The instantiation message and a refusal name the FMU's own model identifier
    (MaglevControllerC3 in the FMI 3.0 one), never its twin's."""
    f = CheckedFMU(fmu_dir / f"{model}{suffix}.fmu", "named")
    try:
        ident = f.md.coSimulation.modelIdentifier
        assert ident == f"{model}{suffix}"
        assert f"instantiated {ident} (FMI" in f.log[0]
        f.initialize(0.0, None)
        with pytest.raises(CosimError) as err:
            f.call(f.calls["Real"][0], [10_000])
        assert f"is not a variable of {ident} " in str(err.value)
        twin = f"{model}C" if suffix == "C3" else f"{model}C3"
        assert not any(f"{twin} " in m or m.endswith(twin) for m in f.log), f.log
    finally:
        f.free()


# -- bad input -------------------------------------------------------------------------------
#: The controller's clock: value reference N_VARIABLES + 1 (after the variables and the time;
#: checked below against the FMU's model description).
CLOCK = len(read_config("controller").variables) + 1


def _controller(fmu_dir, event_mode=True, params=None):
    f = CheckedFMU(fmu_dir / "MaglevControllerC3.fmu", "controller", event_mode=event_mode)
    assert [(c.name, c.valueReference) for c in f.clocks] == [("sample", CLOCK)]
    f.initialize(0.0, None)
    if params:
        f.set(params)
    return f


def _snapshot(f) -> bytes:
    s = f.get_state()
    try:
        return f.serialize_state(s)
    finally:
        f.free_state(s)


def _refused(f, fragment, method, *args):
    """``method`` is refused with a message holding ``fragment``, and the FMU state is the same."""
    before = _snapshot(f)
    with pytest.raises(CosimError) as err:
        f.call(method, *args)
    assert fragment in str(err.value), str(err.value)
    assert _snapshot(f) == before, f"{method} changed the state"
    return str(err.value)


def test_a_clock_activated_off_its_ticks_is_refused_and_nothing_lost(fmu_dir):
    f, ref = _controller(fmu_dir), _controller(fmu_dir)
    try:
        for g in (f, ref):
            g.call("exitInitializationMode")
            g.set({"gap1": 5.6e-3})
            g.tick()                                  # t = 0
            g.do_step(0.0, 0.5e-3)
        f.call("enterEventMode")
        msg = _refused(f, "not a multiple of its interval Ts = 0.001 s", "setClock", [CLOCK], [True])
        assert "next tick is at t = 0.001" in msg
        f.call("enterStepMode")                       # the refused call left nothing pending
        for g in (f, ref):
            g.do_step(0.5e-3, 0.5e-3)
            g.tick()                                  # t = 1 ms
            g.do_step(1e-3, 1e-3)
        assert f.get(["e1", "e2", "z_hat"]) == ref.get(["e1", "e2", "z_hat"])
        assert f.get(["e1"]) != {"e1": 0.0}
    finally:
        f.free()
        ref.free()


def _interval_call(f, value):
    import ctypes
    vrs, vals = (ctypes.c_uint * 1)(CLOCK), (ctypes.c_double * 1)(value)
    return "setIntervalDecimal", vrs, vals


def test_a_clock_interval_that_differs_from_ts_is_refused(fmu_dir):
    # Ts set first, then another interval: refused, Ts and the interval stay 2 ms
    f = _controller(fmu_dir, params={"Ts": 0.002})
    try:
        method, *args = _interval_call(f, 0.001)
        msg = _refused(f, "differs from Ts = 0.002 s", method, *args)
        assert "the clock's interval is Ts" in msg
        assert f.clock_intervals() == [0.002] and f.get(["Ts"]) == {"Ts": 0.002}
    finally:
        f.free()
    # the interval set first, then another Ts: refused the same
    f = _controller(fmu_dir)
    try:
        f.call(*_interval_call(f, 0.002))
        assert f.get(["Ts"]) == {"Ts": 0.002}        # the interval is Ts: settable as Ts is
        _refused(f, "Ts = 0.0005 s differs from the interval 0.002 s", "setFloat64", [f.vr("Ts")], [0.0005])
        f.call("exitInitializationMode")
        assert f.clock_intervals() == [0.002]
    finally:
        f.free()


def test_event_mode_calls_out_of_order_are_refused_and_nothing_lost(fmu_dir):
    f = _controller(fmu_dir)
    try:
        _refused(f, "not allowed in state Initialization Mode", "enterEventMode")
        f.call("exitInitializationMode")              # -> Event Mode (eventModeUsed)
        _refused(f, "fmi3DoStep refused: not allowed in state Event Mode", "doStep", 0.0, 1e-3)
        f.call("setClock", [CLOCK], [True])
        _refused(f, "its tick has not run: call fmi3UpdateDiscreteStates first", "enterStepMode")
        f.call("updateDiscreteStates")
        _refused(f, "already ticked at t = 0", "setClock", [CLOCK], [True])
        f.call("enterStepMode")
        _refused(f, "not allowed in state Step Mode (allowed in: Event Mode)", "updateDiscreteStates")
        _refused(f, "not allowed in state Step Mode (allowed in: Event Mode)", "setClock", [CLOCK], [True])
        _refused(f, "passes the tick of clock sample at t = 0.001", "doStep", 0.0, 2e-3)
        _refused(f, "is an input clock", "getClock", [CLOCK])
        f.do_step(0.0, 1e-3)                          # and on it goes
        f.tick()
    finally:
        f.free()
    g = _controller(fmu_dir, event_mode=False)
    try:
        g.call("exitInitializationMode")
        _refused(g, "eventModeUsed = false", "enterEventMode")
        g.do_step(0.0, 1e-3)                          # today's behaviour: it samples in doStep
    finally:
        g.free()


def test_an_fmi3_fmu_given_an_fmi2_only_option_is_refused(fmu_dir, tmp_path):
    f = CheckedFMU(fmu_dir / "MaglevPlantC3.fmu", "plant")
    try:
        with pytest.raises(CosimError) as err:
            f.call("setupExperiment", startTime=0.0)
        assert "setupExperiment is an FMI 2.0 call and MaglevPlantC3.fmu is an FMI 3.0 FMU" in str(err.value)
        assert "call enterInitializationMode(startTime=..., stopTime=...) instead" in str(err.value)
        with pytest.raises(CosimError) as err:
            f.call("getFMUstate")
        assert "call getFMUState instead" in str(err.value)
        f.initialize(0.0, None)                       # nothing was lost: the instance goes on
        f.call("exitInitializationMode")
        f.do_step(0.0, 1e-3)
    finally:
        f.free()
    # and the other way: Event Mode is FMI 3.0 only
    with pytest.raises(CosimError) as err:
        CheckedFMU(fmu_dir / "MaglevControllerC.fmu", "controller", event_mode=True)
    assert "is an FMI 2.0 FMU: Event Mode and clocks are FMI 3.0 only" in str(err.value)
    with pytest.raises(ScenarioError) as err:
        simulate(_clocked(scenarios.fig7()), FmuSet(fmu_dir, "native"), csv=tmp_path / "x.csv")
    assert "no FMU of the set has an input clock" in str(err.value)
    assert not (tmp_path / "x.csv").exists()
    with pytest.raises(ScenarioError) as err:
        simulate(_clocked(scenarios.fig7(), step=0.3e-3), FmuSet(fmu_dir, "native3"))
    assert "does not divide the controller's clock interval Ts = 0.001 s" in str(err.value)
    with pytest.raises(ScenarioError) as err:
        simulate(Scenario("clock as input", 0.01, inputs={"controller.sample": 1}), FmuSet(fmu_dir, "native3"))
    assert "'controller.sample' is a clock: the master ticks it" in str(err.value)


# -- which hosts drive the clock (docs/fmi3.md's table) --------------------------------------
def _fmusim():
    import os
    import shutil
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent
    for exe in (os.environ.get("FMUSIM"), root.parent / "shared" / "tools" / "fmusim" / "fmusim",
                shutil.which("fmusim")):
        if exe and Path(exe).is_file():
            return str(exe)
    pytest.skip("no fmusim: set FMUSIM or put Reference-FMUs' fmusim in ../shared/tools/fmusim/")


NOT_TICKED = "passes the tick of clock sample at t = 0 s, which was not activated"


def test_fmpy_simulate_fmu_does_not_drive_the_clock(fmu_dir):
    """fmpy's simulate_fmu asks for Event Mode when told to but never activates an input clock:
    the controller says so at its first step; without Event Mode it samples at every step."""
    from fmpy import simulate_fmu
    log = []
    path = str(fmu_dir / "MaglevControllerC3.fmu")
    with pytest.raises(Exception):
        simulate_fmu(path, stop_time=0.01, output_interval=1e-3, use_event_mode=True,
                     logger=lambda *a: log.append(a[-1].decode() if isinstance(a[-1], bytes) else str(a[-1])))
    assert any(NOT_TICKED in m for m in log), log
    r = simulate_fmu(path, stop_time=0.01, output_interval=1e-3, logger=lambda *a: None)
    assert len(r) == 11 and np.all(np.isfinite(r["e1"]))


def test_fmusim_does_not_drive_the_clock(fmu_dir, tmp_path):
    import subprocess
    exe = _fmusim()
    base = [exe, "--interface-type", "cs", "--stop-time", "0.01", "--output-interval", "0.001"]
    ticked = subprocess.run([*base, "--event-mode-used", "--log-fmi-calls", "--output-file",
                             str(tmp_path / "a.csv"), str(fmu_dir / "MaglevControllerC3.fmu")],
                            capture_output=True, text=True, timeout=120)
    out = ticked.stdout + ticked.stderr
    if "error while loading shared libraries" in out:
        pytest.skip(f"fmusim cannot start here: {out.strip()} (apt-get install -y libminizip1 libsundials-cvode6)")
    assert ticked.returncode != 0 and NOT_TICKED in out, out
    assert "fmi3SetClock(" not in out                  # it never activates the clock
    plain = subprocess.run([*base, "--output-file", str(tmp_path / "b.csv"),
                            str(fmu_dir / "MaglevControllerC3.fmu")], capture_output=True, text=True, timeout=120)
    assert plain.returncode == 0, plain.stdout + plain.stderr


def _fmucontainer(folder, name, extra_rows=(), links=(), step=0.001):
    """fmu-manipulation-toolbox's FMI 3.0 container ``name.fmu`` of the loop of the FMI 3.0 FMUs in
    ``folder`` (``links``: rows before the loop's links, ``extra_rows`` after them; ``step``: its
    step [s]); returns the builder's output."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    from system.wiring import CONNECTIONS
    names = {inst: f"{model}C3.fmu" for inst, model in COMPONENTS.items()}
    rows = ["rule;from_fmu;from_port;to_fmu;to_port", *(f"FMU;{n};;;" for n in names.values()), *links,
            *(f"LINK;{names[s]};{sv};{names[d]};{dv}" for s, sv, d, dv in CONNECTIONS), *extra_rows]
    (folder / f"{name}.csv").write_text("\n".join(rows) + "\n")
    exe = shutil.which("fmucontainer") or str(Path(sys.executable).parent / "fmucontainer")
    proc = subprocess.run([exe, "-container", f"{name}.csv:{step}", "-fmi", "3", "-fmu-directory", str(folder)],
                          cwd=folder, capture_output=True, text=True, timeout=600)
    return proc.stdout + proc.stderr


SELF_LINK = "LINK;MaglevControllerC3.fmu;sample;MaglevControllerC3.fmu;sample"


def _fig7_starts(sc):
    """The container's START rows of Fig. 7: the 20 N step at t_step, the controller zero-power."""
    return [f"START;LinearMotorDisturbanceC3.fmu;F_step;{sc.parameters['disturbance.F_step']};",
            f"START;LinearMotorDisturbanceC3.fmu;t_step;{sc.parameters['disturbance.t_step']};",
            "START;MaglevControllerC3.fmu;mode;1;"]


def test_fmucontainer_does_not_drive_a_periodic_input_clock(fmu_dir, tmp_path):
    """fmu-manipulation-toolbox's FMI 3.0 container of the FMI 3.0 loop: it schedules only
    countdown (LS-BUS) clocks, cannot route the clocked voltages to the plant, and its embedded
    controller, instantiated with Event Mode, refuses the first step."""
    import shutil
    import subprocess
    pytest.importorskip("fmu_manipulation_toolbox")
    from fmpy import simulate_fmu
    for model in COMPONENTS.values():
        shutil.copy2(fmu_dir / f"{model}C3.fmu", tmp_path / f"{model}C3.fmu")
    out = _fmucontainer(tmp_path, "loop3")
    for k in range(1, 5):
        assert f"Cannot expose clocked output: Port MaglevControllerC3.fmu/e{k}" in out, out
    log = []
    with pytest.raises(Exception):
        simulate_fmu(str(tmp_path / "loop3.fmu"), stop_time=0.01, output_interval=1e-3,
                     logger=lambda *a: log.append(a[-1].decode() if isinstance(a[-1], bytes) else str(a[-1])))
    assert any(NOT_TICKED in m for m in log), log
    try:
        exe = _fmusim()
    except pytest.skip.Exception:
        return                                   # fmpy's part is measured; fmusim is not here
    run = subprocess.run([exe, "--interface-type", "cs", "--stop-time", "0.01", "--output-interval", "0.001",
                          "--output-file", str(tmp_path / "c.csv"), str(tmp_path / "loop3.fmu")],
                         capture_output=True, text=True, timeout=120)
    if "error while loading shared libraries" not in run.stdout + run.stderr:
        assert run.returncode != 0 and NOT_TICKED in run.stdout + run.stderr, run.stdout + run.stderr


def test_fmucontainer_schedules_no_fixed_clock_even_linked(fmu_dir, tmp_path):
    """The default (fixed) clock linked to itself, as the countdown build is: the clocked outputs
    now get the container's local clock (no "Cannot expose"), but the builder schedules only
    countdown clocks, so the importer's clock table is empty and the controller refuses the first
    step (docs/fmi3.md)."""
    import shutil
    import zipfile
    pytest.importorskip("fmu_manipulation_toolbox")
    from fmpy import simulate_fmu
    for model in COMPONENTS.values():
        shutil.copy2(fmu_dir / f"{model}C3.fmu", tmp_path / f"{model}C3.fmu")
    out = _fmucontainer(tmp_path, "fixed", links=[SELF_LINK])
    assert "Cannot expose" not in out and "LS-BUS: importer scheduling" not in out, out
    txt = zipfile.ZipFile(tmp_path / "fixed.fmu").read("resources/container.txt").decode().splitlines()
    table = txt.index("# importer CLOCKS: <FMU_INDEX> <NB> <FMU_VR> <VR> [<FMU_VR> <VR>]")
    assert txt[table + 1] == "0 0"
    log = []
    with pytest.raises(Exception):
        simulate_fmu(str(tmp_path / "fixed.fmu"), stop_time=0.01, output_interval=1e-3,
                     logger=lambda *a: log.append(a[-1].decode() if isinstance(a[-1], bytes) else str(a[-1])))
    assert any(NOT_TICKED in m for m in log), log


# -- the countdown build of the controller: the clock kind fmucontainer schedules --------------
def _countdown_set(fmu_dir, folder):
    """``folder`` holding the countdown build of the FMI 3.0 controller beside the FMI 3.0 plant and
    disturbance, under their FMU names and under the plain names (a folder set of the master)."""
    import shutil
    from build_fmu.native import build_countdown_controller
    build_countdown_controller(folder, strict=True)
    for model in ("MaglevPlant", "LinearMotorDisturbance"):
        shutil.copy2(fmu_dir / f"{model}C3.fmu", folder / f"{model}C3.fmu")
    plain = folder / "set"
    plain.mkdir()
    for model in COMPONENTS.values():
        shutil.copy2(folder / f"{model}C3.fmu", plain / f"{model}.fmu")
    return plain


def test_the_countdown_build_declares_a_countdown_clock_and_validates(fmu_dir, tmp_path):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    _countdown_set(fmu_dir, tmp_path)
    path = str(tmp_path / "MaglevControllerC3.fmu")
    assert validate_fmu(path) == []
    md = read_model_description(path)
    clock = next(v for v in md.modelVariables if v.type == "Clock")
    assert (clock.name, clock.causality, clock.intervalVariability) == ("sample", "input", "countdown")
    assert clock.intervalDecimal is None
    assert all(v.clocks == [clock] for v in md.modelVariables if v.causality == "output")
    # the default build keeps its fixed periodic clock
    default = read_model_description(str(fmu_dir / "MaglevControllerC3.fmu"))
    assert next(v for v in default.modelVariables if v.type == "Clock").intervalVariability == "fixed"


def _interval(f):
    """(interval [s], qualifier) of the controller's clock (fmi3GetIntervalDecimal)."""
    import ctypes
    intervals, qualifiers = (ctypes.c_double * 1)(), (ctypes.c_int * 1)()
    f.call("getIntervalDecimal", (ctypes.c_uint * 1)(CLOCK), intervals, qualifiers)
    return intervals[0], qualifiers[0]


def test_the_countdown_clock_announces_each_tick_ts_ahead(fmu_dir, tmp_path):
    """fmi3GetIntervalDecimal after the initialisation and after each tick: the time to the next
    tick (Ts), fmi3IntervalChanged once, then fmi3IntervalUnchanged; a tick before the announced
    one, a step past it, or an interval set by the host, is refused with the state kept."""
    from fmpy.fmi3 import fmi3IntervalChanged, fmi3IntervalUnchanged
    _countdown_set(fmu_dir, tmp_path)
    f = _controller(tmp_path, params={"Ts": 0.002})
    try:
        msg = _refused(f, "is a countdown clock: the FMU announces its ticks", *_interval_call(f, 0.002))
        assert "set Ts instead" in msg
        f.call("exitInitializationMode")             # Event Mode: no tick at the start time
        assert _interval(f) == (pytest.approx(0.002, abs=1e-15), fmi3IntervalChanged)
        assert _interval(f) == (pytest.approx(0.002, abs=1e-15), fmi3IntervalUnchanged)
        msg = _refused(f, "it is a countdown clock", "setClock", [CLOCK], [True])
        assert "at t = 0.002 s" in msg
        f.call("enterStepMode")
        f.do_step(0.0, 1e-3)
        _refused(f, "passes the tick of clock sample at t = 0.002", "doStep", 1e-3, 2e-3)
        f.do_step(1e-3, 1e-3)
        assert _interval(f) == (pytest.approx(0.0, abs=1e-15), fmi3IntervalUnchanged)
        f.set({"gap1": 5.6e-3})
        before = f.get(["z_hat", "e1"])
        f.tick()                                     # t = 2 ms: the announced tick
        assert f.get(["z_hat"])["z_hat"] != before["z_hat"]   # the controller sampled
        f.do_step(2e-3, 2e-3)
        f.tick()                                     # t = 4 ms
        assert f.get(["e1"])["e1"] != before["e1"]
        assert _interval(f) == (pytest.approx(0.002, abs=1e-15), fmi3IntervalChanged)
        assert _interval(f) == (pytest.approx(0.002, abs=1e-15), fmi3IntervalUnchanged)
    finally:
        f.free()


def test_the_countdown_build_in_the_master_gives_the_default_results(fmu_dir, tmp_path):
    """Without Event Mode (the master's default) the countdown build samples at every step, as
    the default build does: the same trajectory to the bit. The master drives the fixed clock
    only: ``scenario.clocked`` on the countdown build is refused by the FMU, naming why."""
    plain = _countdown_set(fmu_dir, tmp_path)
    sc = scenarios.fig7()
    assert_equal_runs(simulate(sc, FmuSet(fmu_dir, "native3")), simulate(sc, plain))
    # the master's scenario.clocked ticks at the start time: the countdown build refuses it
    with pytest.raises(CosimError) as err:
        simulate(_clocked(Scenario("ticks", 0.004)), plain)
    assert "it is a countdown clock" in str(err.value)


def test_fmpy_and_fmusim_do_not_drive_the_countdown_clock_either(fmu_dir, tmp_path):
    """Alone, the countdown build in fmpy's simulate_fmu(use_event_mode=True) and fmusim
    --event-mode-used: neither asks fmi3GetIntervalDecimal nor activates the clock, so the
    controller refuses the step after its first announced tick (t = Ts)."""
    import subprocess
    from fmpy import simulate_fmu
    _countdown_set(fmu_dir, tmp_path)
    path = str(tmp_path / "MaglevControllerC3.fmu")
    first = "passes the tick of clock sample at t = 0.001 s, which was not activated"
    log = []
    with pytest.raises(Exception):
        simulate_fmu(path, stop_time=0.01, output_interval=1e-3, use_event_mode=True,
                     logger=lambda *a: log.append(a[-1].decode() if isinstance(a[-1], bytes) else str(a[-1])))
    assert any(first in m for m in log), log
    exe = _fmusim()
    run = subprocess.run([exe, "--interface-type", "cs", "--stop-time", "0.01", "--output-interval", "0.001",
                          "--event-mode-used", "--log-fmi-calls", "--output-file", str(tmp_path / "a.csv"), path],
                         capture_output=True, text=True, timeout=120)
    out = run.stdout + run.stderr
    if "error while loading shared libraries" in out:
        pytest.skip(f"fmusim cannot start here: {out.strip()}")
    assert run.returncode != 0 and first in out, out
    assert "fmi3SetClock(" not in out and "fmi3GetIntervalDecimal(" not in out


def test_fmucontainer_drives_the_countdown_clock_and_the_loop_levitates(fmu_dir, tmp_path):
    """fmu-manipulation-toolbox 2.0's FMI 3.0 container of the loop with the countdown build: the
    input clock linked to itself (its LS-BUS rule for an input clock the importer feeds) makes the
    container schedule it (the builder's ClockList takes countdown clocks only) and gives the
    clocked voltages a local clock, so they reach the plant. Run in fmpy and in fmusim, the
    zero-power 20 N experiment (Fig. 7) levitates at the zero-power gap with the coil power back to
    zero, and equals the project's master's Jacobi run of the FMI 3.0 set (the container exchanges
    Jacobi-like: the voltages of the tick before reach the plant) but for the first sample, at Ts
    instead of 0 (measured: 1e-10 m)."""
    import subprocess
    pytest.importorskip("fmu_manipulation_toolbox")
    from fmpy import simulate_fmu
    from maglev.magnet import zero_power_gap
    from maglev.parameters import G, MagnetParameters
    _countdown_set(fmu_dir, tmp_path)
    sc = scenarios.fig7()
    out = _fmucontainer(tmp_path, "loop3", links=[SELF_LINK], extra_rows=_fig7_starts(sc))
    assert (tmp_path / "loop3.fmu").is_file() and "Cannot expose" not in out, out
    assert "LS-BUS: importer scheduling for 'MaglevControllerC3.fmu' 'sample'" in out, out
    P = MagnetParameters()
    z_zero_power = zero_power_gap(P, P.m * G + sc.parameters["disturbance.F_step"])

    def levitates(time, z, p_coil):
        before = time < sc.parameters["disturbance.t_step"]
        assert np.max(np.abs(z[before] - z[0])) < 1e-6            # held at the start gap
        assert abs(z[-1] - z_zero_power) < 0.02e-3, (z[-1], z_zero_power)
        assert abs(p_coil[-1]) < 1e-6 and np.max(p_coil) > 1.0     # the coils worked, then rest

    r = simulate_fmu(str(tmp_path / "loop3.fmu"), stop_time=sc.stop_time, output_interval=1e-3,
                     step_size=1e-3, logger=lambda *a: None)
    levitates(r["time"], r["z"], r["P_coil"])
    master = simulate(dataclasses.replace(sc, order=JACOBI), FmuSet(fmu_dir, "native3"))
    assert np.allclose(master["time"], r["time"], rtol=0, atol=1e-12)
    assert np.max(np.abs(master["plant.z"] - r["z"])) < 1e-9
    try:
        exe = _fmusim()
    except pytest.skip.Exception:
        return                                   # fmpy's part is measured; fmusim is not here
    run = subprocess.run([exe, "--interface-type", "cs", "--stop-time", str(sc.stop_time), "--output-interval",
                          "0.001", "--output-file", str(tmp_path / "c.csv"), str(tmp_path / "loop3.fmu")],
                         capture_output=True, text=True, timeout=300)
    if "error while loading shared libraries" in run.stdout + run.stderr:
        pytest.skip(f"fmusim cannot start here: {run.stdout + run.stderr}")
    assert run.returncode == 0, run.stdout + run.stderr
    data = np.genfromtxt(tmp_path / "c.csv", delimiter=",", names=True)
    levitates(data["time"], data["z"], data["P_coil"])
    assert np.max(np.abs(data["z"] - r["z"])) < 1e-12             # fmusim's run is fmpy's


def test_fmucontainer_multi_rate_the_plant_at_a_quarter_of_the_ticks(fmu_dir, tmp_path):
    """The container stepped at 0.25 ms, the countdown clock at Ts = 1 ms (fmpy): the controller's
    estimate changes at the ticks only, and the zero-power 20 N run levitates at the zero-power gap."""
    pytest.importorskip("fmu_manipulation_toolbox")
    from fmpy import simulate_fmu
    from maglev.magnet import zero_power_gap
    from maglev.parameters import G, MagnetParameters
    _countdown_set(fmu_dir, tmp_path)
    sc = scenarios.fig7()
    out = _fmucontainer(tmp_path, "fast", links=[SELF_LINK], step=0.25e-3, extra_rows=_fig7_starts(sc))
    assert (tmp_path / "fast.fmu").is_file() and "Cannot expose" not in out, out
    r = simulate_fmu(str(tmp_path / "fast.fmu"), stop_time=sc.stop_time, output_interval=0.25e-3,
                     step_size=0.25e-3, logger=lambda *a: None)
    changed = r["time"][1:][np.diff(r["z_hat"]) != 0]
    assert len(changed) > 100
    assert np.allclose(changed / 1e-3, np.round(changed / 1e-3), rtol=0, atol=1e-6)   # at the ticks only
    P = MagnetParameters()
    assert abs(r["z"][-1] - zero_power_gap(P, P.m * G + sc.parameters["disturbance.F_step"])) < 0.02e-3
    assert abs(r["P_coil"][-1]) < 1e-6


def test_a_sweep_pool_serves_clocked_and_unclocked_cases_of_the_fmi3_set(fmu_dir):
    """The sweep's reused instances: Event Mode is chosen at instantiation, so the pool makes the
    controller anew when a case needs the other mode; each case gives simulate's own result."""
    from cosim.sweep.pool import FMUPool
    sc = dataclasses.replace(scenarios.fig7(), stop_time=1.2)
    cases = [sc, _clocked(sc, step=0.5e-3), _clocked(sc, step=0.5e-3), sc]
    pool = FMUPool(fmu_dir / "native3", engine="master")    # the master's instances throughout (by
    # default the unclocked cases would run on the C runner's: tests/test_runner.py)
    try:
        for case in cases:
            assert_equal_runs(simulate(case, fmu_dir / "native3"), pool.simulate(case))
        assert pool.replaced == 2                        # into Event Mode, and out of it
    finally:
        pool.close()


def test_a_clocked_controller_rolls_back_across_ticks_and_modes(fmu_dir):
    """States got in Step Mode and in Event Mode (before a tick), set back after more ticks, or
    serialised into a fresh instance: the ticks that follow repeat to the bit."""
    def run(f, t0, n):
        out = []
        for k in range(n):
            t = t0 + k * 1e-3
            f.set({"gap1": 5.49e-3 + 1e-5 * k, "gap3": 5.5e-3})
            f.tick()
            f.do_step(t, 1e-3)
            out.append(f.get(["e1", "e2", "z_hat", "Fd_hat"]))
        return out

    f, g = _controller(fmu_dir), _controller(fmu_dir)
    try:
        for x in (f, g):
            x.call("exitInitializationMode")
        run(f, 0.0, 5)
        in_step = f.get_state()
        data = f.serialize_state(in_step)
        first = run(f, 5e-3, 5)
        f.call("enterEventMode")
        in_event = f.get_state()
        f.tick()
        f.do_step(10e-3, 1e-3)
        f.set_state(in_step)                       # back to Step Mode at 5 ms
        assert run(f, 5e-3, 5) == first
        f.set_state(in_event)                      # back to Event Mode at 10 ms: the tick is due
        assert not f.tick_calls()[0][0] == "enterEventMode"
        after = run(f, 10e-3, 3)
        g.set_state(g.deserialize_state(data))     # another instance, from the bytes
        assert run(g, 5e-3, 5) == first
        g.call("enterEventMode")
        assert run(g, 10e-3, 3) == after
        assert first[0] != first[-1]
    finally:
        f.free()
        g.free()


@pytest.mark.slow
def test_every_experiment_on_the_fmi3_set_is_the_fmi2_native_sets_to_the_bit(fmu_dir, tmp_path):
    """All 11 experiments of ``python -m cosim report`` on build/fmus/native3 and on
    build/fmus/native: the same findings, and every CSV the same to the bit."""
    from cosim.paper.experiments import EXPERIMENTS
    for name, exp in EXPERIMENTS.items():
        two = exp.run(fmu_dir / "native", tmp_path / "native" / name, {})
        three = exp.run(fmu_dir / "native3", tmp_path / "native3" / name, {})
        assert [(f.claim, f.ok) for f in three.findings] == [(f.claim, f.ok) for f in two.findings], name
        assert all(f.ok for f in three.findings), name
        assert [c.name for c in two.csvs] == [c.name for c in three.csvs]
        for a, b in zip(two.csvs, three.csvs):
            assert _without_wall_time(a) == _without_wall_time(b), (name, a.name)


def _without_wall_time(path) -> list:
    """A CSV's rows as text, without its wall-clock columns (the Bode points' wall_time_s)."""
    import csv
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    keep = [k for k, h in enumerate(rows[0]) if "wall_time" not in h]
    return [[r[k] for k in keep] for r in rows]


def test_a_host_that_reads_the_clock_as_float64_gets_its_state_and_one_warning(fmu_dir):
    """OMSimulator (acb56d9) reads every variable of a type it does not know with fmi3GetFloat64
    for its result file, the input clock included: answered with the clock's state (0: no tick
    pending) and one warning naming the clock, not an error that would stop its run."""
    import ctypes
    f = _controller(fmu_dir)
    try:
        f.call("exitInitializationMode")
        vrs, vals = (ctypes.c_uint * 2)(CLOCK, f.vr("Ts")), (ctypes.c_double * 2)(-1.0, -1.0)
        for _ in range(3):
            f.call("fmi3GetFloat64", f.fmu.component, vrs, 2, vals, 2)
            assert list(vals) == [0.0, 0.001]
        warnings = [m for m in f.log if "is not a Float64" in m]
        assert len(warnings) == 1 and warnings[0].startswith("[WARNING]") and "clock sample" in warnings[0]
        with pytest.raises(CosimError) as err:      # any other misuse of the clock's reference stays an error
            f.call("fmi3SetFloat64", f.fmu.component, (ctypes.c_uint * 1)(CLOCK), 1, (ctypes.c_double * 1)(1.0), 1)
        assert f"value reference {CLOCK}" in str(err.value)
    finally:
        f.free()


class _AskingDoor:
    """A stand-in for a clocked FMU's door whose fmi3UpdateDiscreteStates answers
    discreteStatesNeedUpdate = true ``asks`` times, then false (and terminateSimulation
    ``stop`` at the end): it records the calls ``run_tick`` makes."""

    def __init__(self, asks: int, stop: bool = False):
        self.name, self.time, self.log = "controller", 0.25, ["(fake)"]
        self.asks, self.stop, self.calls = asks, stop, []
        self.flags = (False, False)

    def tick_calls(self):
        return [("fmi3SetClock", ()), ("fmi3UpdateDiscreteStates", ()), ("fmi3EnterStepMode", ())]

    def call(self, method, *args):
        self.calls.append(method)
        if method == "fmi3UpdateDiscreteStates":
            n = self.calls.count(method)
            self.flags = (n <= self.asks, self.stop and n > self.asks)

    def discrete_update_flags(self):
        return self.flags


@pytest.mark.parametrize("asks", [0, 1, 3])
def test_a_tick_repeats_the_discrete_update_while_the_fmu_asks_for_it(asks):
    """FMI 3.0's event iteration: fmi3UpdateDiscreteStates again while discreteStatesNeedUpdate,
    then Step Mode (the native controller never asks: one update a tick)."""
    from cosim.engine.fmu import run_tick
    door = _AskingDoor(asks)
    run_tick(door, door)
    assert door.calls == (["fmi3SetClock"] + ["fmi3UpdateDiscreteStates"] * (asks + 1)
                          + ["fmi3EnterStepMode"])


def test_an_event_iteration_that_does_not_end_or_a_terminate_stops_the_run_with_a_message():
    from cosim.engine.fmu import MAX_DISCRETE_UPDATES, run_tick
    door = _AskingDoor(asks=10 ** 6)
    with pytest.raises(CosimError, match="still says discreteStatesNeedUpdate after 100 calls"):
        run_tick(door, door)
    assert door.calls.count("fmi3UpdateDiscreteStates") == MAX_DISCRETE_UPDATES
    assert "fmi3EnterStepMode" not in door.calls
    door = _AskingDoor(asks=1, stop=True)
    with pytest.raises(CosimError, match=r"ends the simulation \(terminateSimulation = true\)"):
        run_tick(door, door)
    assert "fmi3EnterStepMode" not in door.calls
