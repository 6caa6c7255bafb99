"""Bad input to every FMU: each gets a defined FMI answer, the host survives, no NaN comes out.

The FMUs are driven in a child process (this file run as a script, below), so
that a crash of the host (a segfault in the FMU, an abort) shows up as the
child's exit status instead of taking the test session down. The child runs
every case, records the status of each FMI call (fmi2OK 0, fmi2Warning 1,
fmi2Discard 2, fmi2Error 3, fmi2Fatal 4), the messages the FMU logged during
it, and, after every call, the values of all Real outputs; it prints the
whole record as JSON. The tests below check it case by case.

What each case gets. pythonfmu 0.7 turns a Python exception into fmi2Fatal
and its handler then frees the slave's objects twice (a crash waiting to
happen), so these FMUs never raise; the FMI guard in front of pythonfmu's
library (``build_fmu.guard``) returns fmi2Error for a call during which the
slave logged an error, fmi2Warning for one with a warning (fmpy raises on
neither a warning nor fmi2OK: both are recorded as fmi2OK here), see
``fmu_src/fmi_slave.py``:

- NaN / inf input: setReal with a warning naming it, the last valid value
  kept; the next doStep fmi2Error; the state is untouched and the step after
  goes on as if the bad value had never come;
- NaN parameter, or a parameter out of its range: exitInitializationMode
  fmi2Error with the parameter's name (and allowed range), and every doStep
  after it fmi2Error with the same message;
- a fixed parameter set after initialisation: a warning, kept, the next
  doStep fmi2Error;
- doStep before initialisation, or with a step size that is not finite and
  positive, or (controller) outside the steps it serves, Ts / 10 .. tau / 10: fmi2Error;
- a call out of sequence (the state table): fmi2Error naming the call and
  the state, and nothing changes;
- controller: a gap outside the sensors' 4..10 mm range, a coil current
  beyond the rating: fmi2OK with a warning naming the variable, and the
  ``sensor_fault`` output says what the controller did;
- plant: voltages far beyond anything an amplifier gives: the physics goes
  on (magnet on the track, ``contact`` = 1, currents of hundreds of A), and
  a voltage so large that the state would overflow: fmi2Error, the state
  kept.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
ROOT = Path(__file__).resolve().parent.parent
H = 1e-3


# ---------------------------------------------------------------------------------------------
# the child: drives the FMUs and prints what happened
# ---------------------------------------------------------------------------------------------
def _child(fmu_dir: str) -> None:  # pragma: no cover - runs in the subprocess
    from fmpy import extract
    from fmpy.fmi1 import FMICallException

    from cosim.engine.fmu import CheckedFMU

    unzipped = {}

    class Probe:
        """One FMU instance; every call records (label, status, log, non-finite outputs)."""

        def __init__(self, model: str, name: str):
            path = Path(fmu_dir) / f"{model}.fmu"
            if model not in unzipped:
                unzipped[model] = extract(str(path))
            self.f = CheckedFMU(path, name, unzip_dir=unzipped[model])
            self.fmu = self.f.fmu
            self.calls = []
            self.outs = [v.name for v in self.f.md.modelVariables
                         if v.causality == "output" and v.type == "Real"]
            self.ints = [v.name for v in self.f.md.modelVariables
                         if v.causality == "output" and v.type == "Integer"]
            self.dead = False

        def outputs(self):
            vals = self.fmu.getReal([self.f.vr(n) for n in self.outs])
            out = dict(zip(self.outs, vals))
            if self.ints:
                out.update(zip(self.ints, self.fmu.getInteger([self.f.vr(n) for n in self.ints])))
            return out

        def do(self, label, method, *args):
            n = len(self.f.log)
            try:
                getattr(self.fmu, method)(*args)
                status = OK
            except FMICallException as err:
                status = err.status
            rec = {"label": label, "status": status, "log": self.f.log[n:]}
            if status == FATAL:
                self.dead = True      # FMI: no further call but freeInstance
            else:
                outs = self.outputs()
                rec["nonfinite"] = [k for k, v in outs.items() if not math.isfinite(v)]
                rec["outputs"] = outs
            self.calls.append(rec)
            return rec

        def set(self, label, **values):
            reals = {k: v for k, v in values.items() if self.f.type_of(k) == "Real"}
            ints = {k: v for k, v in values.items() if self.f.type_of(k) == "Integer"}
            if reals:
                self.do(label, "setReal", [self.f.vr(k) for k in reals], list(reals.values()))
            if ints:
                self.do(label, "setInteger", [self.f.vr(k) for k in ints], list(ints.values()))

        def start(self, **params):
            self.do("setupExperiment", "setupExperiment", None, 0.0)
            self.do("enterInitializationMode", "enterInitializationMode")
            if params:
                self.set("set parameters", **params)

        def init(self, **params):
            self.start(**params)
            self.do("exitInitializationMode", "exitInitializationMode")
            self.t = 0.0

        def fail_initialisation(self, *step_labels):
            """exitInitializationMode (which is to fail), then a doStep from t = 0 per label."""
            self.do("exitInitializationMode", "exitInitializationMode")
            self.t = 0.0
            for label in step_labels:
                self.step(label)

        def step(self, label, h=H):
            rec = self.do(label, "doStep", self.t, h)
            if rec["status"] == OK:
                self.t += h
            return rec

        def free(self):
            self.f.free()

    results = {}

    def case(name):
        def deco(fn):
            print(f"case {name}", file=sys.stderr, flush=True)
            probes = []

            def make(model):
                p = Probe(model, f"{name}.{model}.{len(probes)}")
                probes.append(p)
                return p

            extra = fn(make) or {}
            results[name] = {"calls": [c for p in probes for c in p.calls], **extra}
            for p in probes:
                p.free()
            return fn
        return deco

    models = ("MaglevPlant", "MaglevController", "LinearMotorDisturbance")
    #: a Real parameter of each model, set to NaN before initialisation
    nan_parameter = {"MaglevPlant": "m", "MaglevController": "tau", "LinearMotorDisturbance": "F_step"}

    for model in models:
        @case(f"before_init_{model}")
        def _(make, model=model):
            p = make(model)
            p.do("setupExperiment", "setupExperiment", None, 0.0)
            p.t = 0.0
            p.step("doStep before initialisation")
            p.do("enterInitializationMode", "enterInitializationMode")
            p.do("exitInitializationMode", "exitInitializationMode")
            p.step("doStep after initialisation")

        @case(f"bad_step_size_{model}")
        def _(make, model=model):
            p = make(model)
            p.init()
            p.step("good step")
            for h in (float("nan"), float("inf"), 0.0, -H):
                p.step(f"doStep h = {h!r}", h)
            p.step("good step after")

        @case(f"nan_parameter_{model}")
        def _(make, model=model):
            p = make(model)
            name = nan_parameter[model]
            p.start()
            p.set(f"{name} = nan", **{name: float("nan")})
            p.fail_initialisation("doStep after the failed initialisation", "another doStep")
            return {"parameter": name}

        @case(f"range_parameter_{model}")
        def _(make, model=model):
            p = make(model)
            name, value = {"MaglevPlant": ("R", -0.55), "MaglevController": ("Ts", 0.5),
                           "LinearMotorDisturbance": ("slot_pitch", 0.0)}[model]
            p.start(**{name: value})
            p.fail_initialisation("doStep after the failed initialisation")
            return {"parameter": name}

        @case(f"fixed_parameter_{model}")
        def _(make, model=model):
            p = make(model)
            name = {"MaglevPlant": "m", "MaglevController": "e_max",
                    "LinearMotorDisturbance": "F_step"}[model]
            p.init()
            before = p.fmu.getReal([p.f.vr(name)])[0]
            p.step("good step")
            p.set(f"{name} after initialisation", **{name: 2.0 * before + 1.0})
            p.step("next step")
            p.step("step after")
            return {"parameter": name, "before": before,
                    "after": p.fmu.getReal([p.f.vr(name)])[0]}

        @case(f"set_output_{model}")
        def _(make, model=model):
            p = make(model)
            p.init()
            name = p.outs[0]
            p.set(f"{name} (an output)", **{name: 1.0})
            p.step("next step")
            p.step("step after")
            return {"output": name}

        @case(f"call_sequence_{model}")
        def _(make, model=model):
            p = make(model)
            p.do("terminate before initialisation", "terminate")
            p.do("exitInitializationMode before enterInitializationMode", "exitInitializationMode")
            p.init()
            p.do("setupExperiment after initialisation", "setupExperiment", None, 0.0)
            p.do("enterInitializationMode again", "enterInitializationMode")
            p.do("exitInitializationMode again", "exitInitializationMode")
            p.step("step after the refused calls")
            p.do("terminate", "terminate")
            p.do("terminate again", "terminate")
            p.step("doStep after terminate")
            name = p.outs[0]
            inputs = [v.name for v in p.f.md.modelVariables
                      if v.causality == "input" and v.type == "Real"]
            if inputs:
                p.set("set an input after terminate", **{inputs[0]: 1.0})
            # a new instance whose initialisation fails: terminate is still allowed there
            q = make(model)
            q.start(**{nan_parameter[model]: float("nan")})
            q.do("failed exitInitializationMode", "exitInitializationMode")
            q.do("terminate after the failed initialisation", "terminate")
            return {"output": name, "input": inputs[0] if inputs else None}

    # -- NaN / inf inputs, with a reference instance that never sees them -------------------
    inputs = {"MaglevPlant": ("e2", {"e1": 0.3, "e2": -0.2, "e3": 0.1, "e4": 0.0}),
              "MaglevController": ("gap3", {"gap1": 5.5e-3, "gap2": 5.48e-3, "gap3": 5.47e-3,
                                             "gap4": 5.49e-3, "i1": 0.1})}
    for model, (bad, good) in inputs.items():
        for value in (float("nan"), float("inf"), -float("inf")):
            @case(f"nonfinite_input_{model}_{value}")
            def _(make, model=model, bad=bad, good=good, value=value):
                a, b = make(model), make(model)
                for p in (a, b):
                    p.init()
                    p.set("good inputs", **good)
                    p.step("good step")
                a.set(f"{bad} = {value!r}", **{bad: value})
                a.step("step after the bad input")
                a.step("next step")
                a.step("one more")
                b.step("reference step")
                b.step("reference step")
                return {"input": bad, "same_as_reference": a.outputs() == b.outputs(),
                        "kept": a.fmu.getReal([a.f.vr(bad)])[0], "good": good[bad]}

    # -- controller -------------------------------------------------------------------------
    level = {f"gap{k}": 5.49e-3 for k in range(1, 5)}

    @case("controller_step_not_served")
    def _(make):
        a, b = make("MaglevController"), make("MaglevController")
        for p in (a, b):
            p.init()
            p.set("inputs", **level, i1=0.05)
            p.step("good step")
        a.step("doStep h = 6 Ts", 6e-3)
        a.step("doStep h = 0.05 Ts", 0.05e-3)
        a.step("good step after")
        b.step("reference step")
        return {"same_as_reference": a.outputs() == b.outputs()}

    def levitating_controller(make):
        """A controller FMU initialised, given the level inputs and stepped once ("good step")."""
        p = make("MaglevController")
        p.init()
        p.set("level", **level)
        p.step("good step")
        return p

    @case("controller_mode_out_of_range")
    def _(make):
        p = levitating_controller(make)
        p.set("mode = 7", mode=7)
        p.step("step with mode 7")
        p.set("mode = 2", mode=2)
        p.step("step with mode 2")

    for label, gaps in (("dropout_gap2", dict(level, gap2=0.0)),
                        ("gap1_too_large", dict(level, gap1=10.5e-3)),
                        ("gap4_huge", dict(level, gap4=1e300)),
                        ("all_on_the_stops", {f"gap{k}": 12e-3 for k in range(1, 5)})):
        @case(f"controller_{label}")
        def _(make, gaps=gaps):
            p = levitating_controller(make)
            p.set("gaps out of range", **gaps)
            for k in range(5):
                p.step(f"step {k} with the gaps out of range")
            p.set("level again", **level)
            for k in range(150):
                p.step(f"step {k} back in range")

    @case("controller_current_beyond_rating")
    def _(make):
        p = levitating_controller(make)
        p.set("i1 = 40 A, i3 = -30 A", i1=40.0, i3=-30.0)
        for k in range(5):
            p.step(f"step {k} with the currents beyond the rating")
        p.set("currents back", i1=0.0, i3=0.0)
        p.step("step with the currents back")

    # -- plant ------------------------------------------------------------------------------
    @case("plant_voltages_far_beyond")
    def _(make):
        p = make("MaglevPlant")
        p.init()
        p.set("e = 200 V", **{f"e{k}": 200.0 for k in range(1, 5)})
        for k in range(300):
            p.step(f"step {k} with 200 V")
        p.set("e = -200 V", **{f"e{k}": -200.0 for k in range(1, 5)})
        for k in range(300):
            p.step(f"step {k} with -200 V")

    @case("plant_voltage_overflow")
    def _(make):
        a, b = make("MaglevPlant"), make("MaglevPlant")
        for p in (a, b):
            p.init()
            p.step("good step")
        a.set("e1 = 1e300 V", e1=1e300)
        a.step("step with 1e300 V")
        a.set("e1 = 0", e1=0.0)
        a.step("step after")
        b.step("reference step")
        return {"same_as_reference": a.outputs() == b.outputs()}

    print(json.dumps(results))


if __name__ == "__main__":  # pragma: no cover
    sys.path.insert(0, str(ROOT))
    _child(sys.argv[1])
    # all the work is done and printed: leave without pythonfmu 0.7.0's exit-time destructor,
    # which crashes some processes at exit (cosim.engine.fmu.exit_process); a crash during the
    # cases still shows as a non-zero status and a missing record
    from cosim.engine.fmu import exit_process
    exit_process(0)


# ---------------------------------------------------------------------------------------------
# the tests
# ---------------------------------------------------------------------------------------------
MODELS = ("MaglevPlant", "MaglevController", "LinearMotorDisturbance")


@pytest.fixture(scope="module")
def record(fmu_dir):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, str(Path(__file__)), str(fmu_dir)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    cases = [line for line in proc.stderr.splitlines() if line.startswith("case ")]
    assert proc.returncode == 0, (f"the host process died (exit status {proc.returncode}) "
                                  f"during {cases[-1] if cases else 'start-up'}:\n"
                                  f"{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def calls(record, name):
    return {c["label"]: c for c in record[name]["calls"]}


def assert_no_nan_ever(rec):
    for c in rec["calls"]:
        assert not c.get("nonfinite"), f"{c['label']}: non-finite outputs {c['nonfinite']}"


def test_the_host_survives_every_case_and_no_output_is_ever_nan(record):
    assert len(record) >= 30
    for name, rec in record.items():
        assert_no_nan_ever(rec)
        statuses = {c["status"] for c in rec["calls"]}
        assert statuses <= {OK, ERROR}, name      # never fmi2Fatal: these FMUs never raise
        # every refusal says why
        for c in rec["calls"]:
            if c["status"] != OK:
                assert c["log"], f"{name}: {c['label']} got status {c['status']} with no message"


@pytest.mark.parametrize("model", MODELS)
def test_dostep_before_initialisation_is_an_error(record, model):
    c = calls(record, f"before_init_{model}")
    assert c["doStep before initialisation"]["status"] == ERROR
    assert "doStep called before initialisation" in c["doStep before initialisation"]["log"][0]
    assert "doStep is not allowed in state instantiated" in c["doStep before initialisation"]["log"][0]
    assert c["doStep after initialisation"]["status"] == OK


def _refusal(rec, call, state):
    """The one log line of a call refused by the state machine, naming the call and the state."""
    lines = [line for line in rec["log"] if f"{call} is not allowed in state {state}" in line]
    assert len(lines) == 1, rec
    return lines[0]


@pytest.mark.parametrize("model", MODELS)
def test_calls_out_of_sequence_are_refused_naming_the_call_and_the_state(record, model):
    """The state table of fmu_src/fmi_slave.py: every call out of sequence is refused with a
    message naming the call and the state, the call returns fmi2Error (never fmi2Fatal), and
    the FMU goes on as if it had not come."""
    c = calls(record, f"call_sequence_{model}")
    for label, call, state in (
            ("terminate before initialisation", "terminate", "instantiated"),
            ("exitInitializationMode before enterInitializationMode", "exitInitializationMode",
             "instantiated"),
            ("setupExperiment after initialisation", "setupExperiment", "step complete"),
            ("enterInitializationMode again", "enterInitializationMode", "step complete"),
            ("exitInitializationMode again", "exitInitializationMode", "step complete"),
            ("terminate again", "terminate", "terminated")):
        rec = c[label]
        assert rec["status"] == ERROR, label
        line = _refusal(rec, call, state)
        # logged as an error: the project's master (CheckedFMU) fails the call on it
        assert line.startswith("[ERROR]") and f"fmi2{call[0].upper()}{call[1:]} refused" in line
    # the refused calls changed nothing: the FMU steps on
    assert c["step after the refused calls"]["status"] == OK
    assert c["terminate"]["status"] == OK and c["terminate"]["log"] == []
    step = c["doStep after terminate"]
    assert step["status"] == ERROR
    line = _refusal(step, "doStep", "terminated")
    assert line.startswith("[ERROR]") and "doStep called after terminate" in line
    assert step["outputs"] == c["step after the refused calls"]["outputs"]
    if record[f"call_sequence_{model}"]["input"]:
        rec = c["set an input after terminate"]
        assert rec["status"] == OK
        line = _refusal(rec, "set input", "terminated")
        assert line.startswith("[WARNING]")
        assert f"input {record[f'call_sequence_{model}']['input']} cannot be set" in line
    # a failed initialisation leaves the FMU where the host believes it is stepping
    failed = c["failed exitInitializationMode"]
    assert failed["status"] == ERROR and any(x.startswith("[ERROR]") for x in failed["log"])
    assert c["terminate after the failed initialisation"]["status"] == OK
    assert c["terminate after the failed initialisation"]["log"] == []


@pytest.mark.parametrize("model", MODELS)
def test_bad_step_sizes_are_errors_and_the_fmu_goes_on(record, model):
    c = calls(record, f"bad_step_size_{model}")
    for h in ("nan", "inf", "0.0", "-0.001"):
        rec = c[f"doStep h = {float(h)!r}"]
        assert rec["status"] == ERROR, h
        assert "communication step size" in rec["log"][-1] and "not a finite positive" in rec["log"][-1]
        assert rec["outputs"] == c["good step"]["outputs"], "a refused step must not move the state"
    assert c["good step after"]["status"] == OK


@pytest.mark.parametrize("model", MODELS)
def test_a_nan_parameter_fails_initialisation_naming_it(record, model):
    rec = record[f"nan_parameter_{model}"]
    name = rec["parameter"]
    c = calls(record, f"nan_parameter_{model}")
    assert c[f"{name} = nan"]["status"] == OK
    assert f"parameter {name} = nan is not a finite number" in c[f"{name} = nan"]["log"][0]
    assert c[f"{name} = nan"]["log"][0].startswith("[WARNING]")
    fail = c["exitInitializationMode"]
    # fmi2Error, never fmi2Fatal (test_the_host_survives_... forbids it)
    assert fail["status"] == ERROR
    assert any(line.startswith("[ERROR]") and f"parameter {name} = nan" in line
               and "exitInitializationMode failed" in line for line in fail["log"])
    for label in ("doStep after the failed initialisation", "another doStep"):
        assert c[label]["status"] == ERROR
        assert f"parameter {name} = nan" in c[label]["log"][0]
        assert "doStep is not allowed in state initialisation failed" in c[label]["log"][0]


@pytest.mark.parametrize("model", MODELS)
def test_a_parameter_out_of_range_fails_initialisation_naming_it_and_its_range(record, model):
    name = record[f"range_parameter_{model}"]["parameter"]
    c = calls(record, f"range_parameter_{model}")
    fail = c["exitInitializationMode"]
    assert fail["status"] == ERROR
    assert any(line.startswith("[ERROR]") and f"parameter {name} = " in line
               and "out of range: allowed" in line for line in fail["log"])
    step = c["doStep after the failed initialisation"]
    assert step["status"] == ERROR and f"parameter {name} = " in step["log"][0]


@pytest.mark.parametrize("model", MODELS)
def test_a_fixed_parameter_set_after_initialisation_is_refused_and_kept(record, model):
    rec = record[f"fixed_parameter_{model}"]
    name = rec["parameter"]
    c = calls(record, f"fixed_parameter_{model}")
    refusal = c[f"{name} after initialisation"]
    assert refusal["status"] == OK and refusal["log"][0].startswith("[WARNING]")
    assert f"parameter {name} is fixed and cannot be set after initialisation" in refusal["log"][0]
    assert "set fixed parameter is not allowed in state step complete" in refusal["log"][0]
    assert c["next step"]["status"] == ERROR
    assert f"parameter {name} is fixed" in c["next step"]["log"][0]
    assert c["next step"]["outputs"] == c["good step"]["outputs"]
    assert c["step after"]["status"] == OK
    assert rec["after"] == rec["before"]


@pytest.mark.parametrize("model", MODELS)
def test_setting_an_output_is_refused(record, model):
    name = record[f"set_output_{model}"]["output"]
    c = calls(record, f"set_output_{model}")
    assert f"{name} is an output and cannot be set" in c[f"{name} (an output)"]["log"][0]
    assert c["next step"]["status"] == ERROR and c["step after"]["status"] == OK


@pytest.mark.parametrize("model", ("MaglevPlant", "MaglevController"))
@pytest.mark.parametrize("value", ("nan", "inf", "-inf"))
def test_a_nonfinite_input_is_refused_the_step_an_error_and_the_state_intact(record, model, value):
    name = f"nonfinite_input_{model}_{float(value)}"
    rec = record[name]
    c = calls(record, name)
    bad = rec["input"]
    refusal = c[f"{bad} = {float(value)!r}"]
    assert refusal["status"] == OK
    assert f"input {bad} = {float(value)!r} is not a finite number" in refusal["log"][0]
    assert "last valid value" in refusal["log"][0]
    assert rec["kept"] == rec["good"]
    step = c["step after the bad input"]
    assert step["status"] == ERROR and bad in step["log"][0]
    assert step["outputs"] == c["good step"]["outputs"]
    assert c["next step"]["status"] == OK and c["one more"]["status"] == OK
    # as if the bad value had never come: bit for bit the reference instance
    assert rec["same_as_reference"]


def test_controller_step_not_served_is_an_error_and_the_state_intact(record):
    c = calls(record, "controller_step_not_served")
    for label in ("doStep h = 6 Ts", "doStep h = 0.05 Ts"):
        assert c[label]["status"] == ERROR
        assert "is not served: the controller (Ts = 0.001 s) serves steps from" in c[label]["log"][0]
    assert c["good step after"]["status"] == OK
    assert record["controller_step_not_served"]["same_as_reference"]


def test_controller_mode_out_of_range_is_an_error(record):
    c = calls(record, "controller_mode_out_of_range")
    assert c["step with mode 7"]["status"] == ERROR
    assert "input mode = 7 is out of range: allowed 0, 1, 2" in c["step with mode 7"]["log"][0]
    assert c["step with mode 2"]["status"] == OK


def _warnings(rec):
    return [line for c in rec["calls"] for line in c["log"] if line.startswith("[WARNING]")]


def test_controller_gap_sensor_dropout_is_excluded_and_reconstructed(record):
    rec = record["controller_dropout_gap2"]
    c = calls(record, "controller_dropout_gap2")
    w = _warnings(rec)
    assert any("gap2 = 0 mm is outside the gap sensor range 4 mm .. 10 mm" in line for line in w)
    assert any("sensor_fault = 2" in line and "reconstructed from gap1, gap3, gap4" in line for line in w)
    for k in range(5):
        step = c[f"step {k} with the gaps out of range"]
        assert step["status"] == OK and step["outputs"]["sensor_fault"] == 2
        # gap2 reconstructed: level, so the voltages stay those of a level magnet
        e = [step["outputs"][f"e{j}"] for j in range(1, 5)]
        assert max(e) - min(e) < 1e-9
    # re-admitted once it has agreed for 0.1 s
    assert c["step 149 back in range"]["outputs"]["sensor_fault"] == 0
    assert any("re-admitted" in line for line in w)


@pytest.mark.parametrize("label, gap, fault", [("gap1_too_large", "gap1 = 10.5 mm", 1),
                                               ("gap4_huge", "gap4 = 1e+303 mm", 4)])
def test_controller_one_gap_outside_the_sensor_range_is_named(record, label, gap, fault):
    rec = record[f"controller_{label}"]
    c = calls(record, f"controller_{label}")
    assert any(f"{gap} is outside the gap sensor range" in line for line in _warnings(rec))
    assert c["step 0 with the gaps out of range"]["outputs"]["sensor_fault"] == fault


def test_controller_all_gaps_outside_the_range(record):
    rec = record["controller_all_on_the_stops"]
    c = calls(record, "controller_all_on_the_stops")
    w = _warnings(rec)
    for k in range(1, 5):
        assert any(f"gap{k} = 12 mm is outside the gap sensor range" in line for line in w)
    assert any("sensor_fault = 5" in line and "readings used as they are" in line for line in w)
    assert c["step 4 with the gaps out of range"]["outputs"]["sensor_fault"] == 5
    assert c["step 0 back in range"]["outputs"]["sensor_fault"] == 0


def test_controller_currents_beyond_the_rating_are_named(record):
    rec = record["controller_current_beyond_rating"]
    c = calls(record, "controller_current_beyond_rating")
    w = _warnings(rec)
    assert any("i1 = 40 A is beyond the coil rating" in line for line in w)
    assert any("i3 = -30 A is beyond the coil rating" in line for line in w)
    assert any("i1 = 0 A is back within the coil rating" in line for line in w)
    for k in range(5):
        step = c[f"step {k} with the currents beyond the rating"]
        assert step["status"] == OK
        for j in range(1, 5):
            assert abs(step["outputs"][f"e{j}"]) <= 24.0 + 1e-9


def test_plant_voltages_far_beyond_the_rating_go_on_physically(record):
    rec = record["plant_voltages_far_beyond"]
    c = calls(record, "plant_voltages_far_beyond")
    assert all(x["status"] == OK for x in rec["calls"])
    up = c["step 299 with 200 V"]["outputs"]
    assert up["contact"] == 1 and up["i1"] > 100.0       # pulled onto the track, 200 V / 0.55 Ohm
    down = c["step 299 with -200 V"]["outputs"]
    assert down["i1"] < -100.0


def test_plant_a_step_that_would_overflow_is_an_error_and_the_state_intact(record):
    c = calls(record, "plant_voltage_overflow")
    step = c["step with 1e300 V"]
    assert step["status"] == ERROR
    assert step["log"][0].startswith("[ERROR]")
    assert ("the inputs drive the model out of the numeric range" in step["log"][0]
            or "the step would give output" in step["log"][0])
    assert step["outputs"] == c["good step"]["outputs"]
    assert c["step after"]["status"] == OK
    assert record["plant_voltage_overflow"]["same_as_reference"]


@pytest.mark.parametrize("current", [20.0, -20.0, 29.0, 40.0, -30.0])
def test_controller_drives_a_current_beyond_its_rating_back(current):
    """Plain model: the voltage for a coil current beyond the rating pushes it back."""
    from maglev.controller import MaglevController
    e = MaglevController().sample([5.49e-3] * 4, [current, 0.0, 0.0, 0.0], 5.49e-3, 0)
    back = e[0] - 0.55 * current          # L di/dt = e - R i
    assert back < 0 if current > 0 else back > 0
