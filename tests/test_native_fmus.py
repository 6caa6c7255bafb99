"""The native C FMUs (build_fmu.native): the contract of their pythonfmu twins, fmpy validate,
the state tables, argument checks, FMU state and serialisation, reset, many instances, a
non-ASCII path, fmpy compile, and the build without a compiler."""
from __future__ import annotations

import ctypes
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from build_fmu.native import FMI3_SUFFIX, MODELS, find_compiler

ROOT = Path(__file__).resolve().parent.parent
NATIVE = {name: twin for name, (_, twin, _) in MODELS.items()}
ALL = [*NATIVE, *(n + FMI3_SUFFIX for n in NATIVE)]

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler: no native FMUs")


class Raw:
    """A native FMI 2.0 FMU through fmpy's FMU2Slave with every log message kept (``log``)."""

    def __init__(self, path, name="inst", guid=None, logging_on=False, unzip=None):
        self.md = read_model_description(str(path))
        self.unzip = unzip or extract(str(path))
        self.log = []

        def logger(env, instance, status, category, message):
            self.log.append((status, message.decode("utf-8", "replace")))

        self.cb = fmi2CallbackFunctions()
        self.cb.logger = fmi2CallbackLoggerTYPE(logger)
        # canNotUseMemoryManagementFunctions = true: allocateMemory and freeMemory stay NULL
        self.fmu = FMU2Slave(guid=guid or self.md.guid, unzipDirectory=self.unzip,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.cb, loggingOn=logging_on)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}

    def init(self, **params):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for n, v in params.items():
            (self.fmu.setInteger if isinstance(v, int) else self.fmu.setReal)([self.vr[n]], [v])
        self.fmu.exitInitializationMode()
        return self

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def errors(self):
        return [m for s, m in self.log if s >= 3]


def _raw_call(fmu: Raw, name: str, *argtypes_and_args):
    """Call fmi2<name> directly with ctypes and return its status."""
    f = getattr(fmu.fmu.dll, "fmi2" + name)
    types, args = zip(*argtypes_and_args) if argtypes_and_args else ((), ())
    f.argtypes = [ctypes.c_void_p, *types]
    f.restype = ctypes.c_int
    return f(fmu.fmu.component, *args)


# -- the contract -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(NATIVE))
def test_same_variables_as_the_pythonfmu_twin(fmu_dir, name):
    twin = read_model_description(str(fmu_dir / f"{NATIVE[name]}.fmu"))
    for native_name, version in ((name, "2.0"), (name + FMI3_SUFFIX, "3.0")):
        md = read_model_description(str(fmu_dir / f"{native_name}.fmu"))
        assert md.fmiVersion == version
        assert md.coSimulation.modelIdentifier == native_name != twin.coSimulation.modelIdentifier
        assert (md.guid or md.instantiationToken) not in (twin.guid, None)
        # FMI 3.0: time and the controller's clock are not variables of the twin
        mine = [v for v in md.modelVariables if v.causality != "independent" and v.type != "Clock"]
        assert [v.name for v in mine] == [v.name for v in twin.modelVariables]
        for a, b in zip(mine, twin.modelVariables):
            where = f"{native_name}.{a.name}"
            assert a.valueReference == b.valueReference, where
            # a clocked output is discrete in FMI 3.0 (it changes at the clock's ticks only)
            assert a.causality == b.causality, where
            assert a.variability == ("discrete" if a.clocks else b.variability), where
            assert {"Float64": "Real", "Int32": "Integer"}.get(a.type, a.type) == b.type, where
            assert (a.unit or None) == (b.unit or None), where
            assert a.description == b.description, where
            if b.start is None:
                assert a.start is None, where
            else:    # pythonfmu writes 16 significant digits (i_min: -11.904000000000002 as -11.904)
                assert math.isclose(float(a.start), float(b.start), rel_tol=1e-15, abs_tol=0), where
            if a.min is not None and b.start is not None and a.causality != "output":
                assert float(a.min) <= float(b.start), where
            if a.max is not None and b.start is not None and a.causality != "output":
                assert float(b.start) <= float(a.max), where


@pytest.mark.parametrize("name", ALL)
def test_fmpy_validate(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", list(NATIVE))
def test_source_fmu_layout(fmu_dir, name):
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
        files = z.namelist()
        md = z.read("modelDescription.xml").decode()
    assert f"binaries/linux64/{name}.so" in files
    listed = [f.split('"')[1] for f in md.split("<File ")[1:]]
    assert listed and all(f"sources/{f}" in files for f in listed)
    with zipfile.ZipFile(fmu_dir / f"{name}{FMI3_SUFFIX}.fmu") as z:
        files = z.namelist()
        bd = z.read("sources/buildDescription.xml").decode()
    assert f"binaries/x86_64-linux/{name}{FMI3_SUFFIX}.so" in files
    assert f'modelIdentifier="{name}{FMI3_SUFFIX}"' in bd
    assert all(f"sources/{s.split(chr(34))[1]}" in files for s in bd.split("<SourceFile ")[1:])


@pytest.mark.parametrize("name", list(NATIVE))
def test_binary_defaults_are_the_declared_starts(fmu_dir, name):
    f = Raw(fmu_dir / f"{name}.fmu")
    f.fmu.enterInitializationMode()
    for v in f.md.modelVariables:
        if v.causality == "output":
            continue
        got = (f.fmu.getReal if v.type == "Real" else f.fmu.getInteger)([v.valueReference])[0]
        assert got == float(v.start), v.name
    f.fmu.freeInstance()


# -- the state table, argument checks, messages ---------------------------------------------------

def test_refusals_are_errors_with_messages_even_with_logging_off(fmu_dir):
    f = Raw(fmu_dir / "MaglevPlantC.fmu", logging_on=False)
    with pytest.raises(FMICallException):
        f.fmu.doStep(0.0, 1e-3)
    assert "fmi2DoStep refused: not allowed in state instantiated (allowed in: stepComplete)" in f.errors()[-1]
    with pytest.raises(FMICallException):
        f.fmu.getReal([f.vr["z"]])
    assert "fmi2GetReal refused: not allowed in state instantiated" in f.errors()[-1]
    f.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        f.fmu.setReal([f.vr["m"]], [0.0])
    assert f.errors()[-1] == ("fmi2SetReal refused: parameter m = 0.0 is out of range: allowed (0, 1000]; "
                              "the last valid value 6.7 is kept")
    with pytest.raises(FMICallException):
        f.fmu.setReal([f.vr["e1"]], [float("nan")])
    assert "input e1 = nan is not a finite number" in f.errors()[-1]
    with pytest.raises(FMICallException):
        f.fmu.setReal([f.vr["gap1"]], [1.0])
    assert "gap1 is an output: it cannot be set" in f.errors()[-1]
    with pytest.raises(FMICallException):
        f.fmu.setReal([999], [1.0])
    assert "value reference 999 (at index 0) is not a variable of MaglevPlantC" in f.errors()[-1]
    with pytest.raises(FMICallException):
        f.fmu.setInteger([f.vr["z_start"]], [1])
    assert "z_start (value reference" in f.errors()[-1] and "is of type Real, not Integer" in f.errors()[-1]
    f.fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        f.fmu.setReal([f.vr["m"]], [7.0])
    assert "parameter m is fixed: it can be set only before the end of initialisation" in f.errors()[-1]
    # refused calls changed nothing
    assert f.fmu.getReal([f.vr["m"], f.vr["e1"]]) == [6.7, 0.0]
    with pytest.raises(FMICallException):
        f.fmu.doStep(0.0, -1e-3)
    assert "the communication step size -0.001 s (at t = 0 s) is not a finite positive number" in f.errors()[-1]
    f.fmu.doStep(0.0, 1e-3)     # still usable
    # strings and booleans: a status, not a crash
    vr = (ctypes.c_uint * 1)(f.vr["z"])
    out = (ctypes.c_char_p * 1)()
    assert _raw_call(f, "GetString", (ctypes.POINTER(ctypes.c_uint), vr), (ctypes.c_size_t, 1),
                     (ctypes.c_void_p, ctypes.cast(out, ctypes.c_void_p))) == 3
    assert "z (value reference 18) is of type Real, not String" in f.errors()[-1]
    assert _raw_call(f, "GetString", (ctypes.c_void_p, None), (ctypes.c_size_t, 0), (ctypes.c_void_p, None)) == 0
    assert _raw_call(f, "SetString", (ctypes.c_void_p, None), (ctypes.c_size_t, 1), (ctypes.c_void_p, None)) == 3
    assert _raw_call(f, "CancelStep") == 3
    assert "fmi2CancelStep refused: not allowed in state stepComplete (allowed in: no state: not supported)" \
        in f.errors()[-1]
    f.fmu.terminate()
    with pytest.raises(FMICallException):
        f.fmu.doStep(1e-3, 1e-3)
    assert "not allowed in state terminated" in f.errors()[-1]
    f.fmu.freeInstance()
    # nothing informational was logged with logging off, only the errors
    assert all(s >= 3 for s, _ in f.log)


def test_wrong_guid_is_refused_at_instantiation(fmu_dir):
    with pytest.raises(Exception):
        Raw(fmu_dir / "MaglevControllerC.fmu", guid="{00000000-0000-0000-0000-000000000000}")
    log = []
    md = read_model_description(str(fmu_dir / "MaglevControllerC3.fmu"))
    fmu = FMU3Slave(guid="{wrong}", unzipDirectory=extract(str(fmu_dir / "MaglevControllerC3.fmu")),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c3")
    with pytest.raises(Exception):
        fmu.instantiate(logMessage=lambda env, status, cat, msg: log.append(msg.decode()))
    assert any("instantiationToken \"{wrong}\" is not this FMU's" in m for m in log)


def test_bad_parameter_combination_fails_initialisation_then_reset_mends(fmu_dir):
    f = Raw(fmu_dir / "MaglevControllerC.fmu")
    f.fmu.enterInitializationMode()
    f.fmu.setReal([f.vr["tau"]], [0.005])         # tau must be > 10 Ts = 0.01
    with pytest.raises(FMICallException):
        f.fmu.exitInitializationMode()
    assert "parameter tau = 0.005 is out of range" in f.errors()[-1]
    with pytest.raises(FMICallException):
        f.fmu.doStep(0.0, 1e-3)
    assert "not allowed in state error" in f.errors()[-1]
    f.fmu.reset()
    f.init()
    f.fmu.doStep(0.0, 1e-3)
    f.fmu.freeInstance()


def _controller3(fmu_dir, log):
    path = fmu_dir / "MaglevControllerC3.fmu"
    md = read_model_description(str(path))
    f = FMU3Slave(guid=md.instantiationToken, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c3")
    f.instantiate(loggingOn=True, logMessage=lambda env, status, cat, msg: log.append(
        (status, msg.decode("utf-8", "replace"))))
    return f, {v.name: v.valueReference for v in md.modelVariables}


@pytest.mark.parametrize("name, value, allowed", [
    ("observer_speed2", 0.0, "(0, 50]"), ("observer_speed5", 51.0, "(0, 50]"),
    ("schedule_tau", 1.5, "(0, 1]"), ("current_limit_tau", 0.0, "(0, 1]"),
    ("timing_margin", 0.95, "[0, 0.9]"), ("timing_persistence", 0, "[1, 100]"),
    ("sensor_parity_tol", 0.003, "(0, 0.002]"), ("coil_tolerance", 0.0, "(0, 1]"),
    ("coil_evidence", 800.0, "[0, 768]")])
def test_a_tunable_out_of_range_is_an_fmi_error_with_the_python_message(fmu_dir, name, value,
                                                                       allowed):
    """The tunables (maglev.config.TUNING_PARAMETERS): a value out of range is refused by the FMI
    2.0 and 3.0 controllers with an error naming it and its range, in the Python's words, and
    the last valid value is kept; initialisation then succeeds with it."""
    words = f"parameter {name} = {value!r} is out of range: allowed {allowed}"
    integer = isinstance(value, int)
    f = Raw(fmu_dir / "MaglevControllerC.fmu")
    f.fmu.setupExperiment(startTime=0.0)
    f.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        (f.fmu.setInteger if integer else f.fmu.setReal)([f.vr[name]], [value])
    assert words in f.errors()[-1] and "the last valid value" in f.errors()[-1]
    f.fmu.exitInitializationMode()
    f.fmu.doStep(0.0, 1e-3)
    f.fmu.freeInstance()
    log = []
    f3, vr = _controller3(fmu_dir, log)
    f3.enterInitializationMode(startTime=0.0)
    with pytest.raises(FMICallException):
        (f3.setInt32 if integer else f3.setFloat64)([vr[name]], [value])
    assert words in [m for s, m in log if s >= 3][-1]
    f3.exitInitializationMode()
    f3.freeInstance()


def test_tunables_a_design_cannot_take_fail_initialisation_with_the_python_message(fmu_dir):
    """Observer speeds in range but equal: exitInitializationMode is an error naming them, in
    both FMI versions, as ControllerConfig words it."""
    from maglev.config import ControllerConfig
    with pytest.raises(ValueError) as py:
        ControllerConfig.from_parameters({"observer_speed3": 4.5})
    f = Raw(fmu_dir / "MaglevControllerC.fmu")
    f.fmu.setupExperiment(startTime=0.0)
    f.fmu.enterInitializationMode()
    f.fmu.setReal([f.vr["observer_speed3"]], [4.5])
    with pytest.raises(FMICallException):
        f.fmu.exitInitializationMode()
    assert str(py.value) in f.errors()[-1]
    f.fmu.freeInstance()
    log = []
    f3, vr = _controller3(fmu_dir, log)
    f3.enterInitializationMode(startTime=0.0)
    f3.setFloat64([vr["observer_speed3"]], [4.5])
    with pytest.raises(FMICallException):
        f3.exitInitializationMode()
    assert str(py.value) in [m for s, m in log if s >= 3][-1]
    f3.freeInstance()


def test_controller_refuses_a_step_it_cannot_serve(fmu_dir):
    f = Raw(fmu_dir / "MaglevControllerC.fmu").init()
    with pytest.raises(FMICallException):
        f.fmu.doStep(0.0, 6e-3)
    assert ("step size 0.006 s is not served: the controller (Ts = 0.001 s) serves steps from "
            "0.0001 s to 0.005 s") in f.errors()[-1]
    f.fmu.freeInstance()


def test_disturbance_refuses_a_payload_taken_off_before_it_is_put_on_with_the_python_message(fmu_dir):
    """t_unload no later than t_load: exitInitializationMode refused with DisturbanceParameters'
    own message (the Python model is the reference), in FMI 2.0 and 3.0; t_unload < 0 or after
    t_load initialises."""
    from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
    for t_load, t_unload in ((3.0, 2.0), (3.0, 3.0), (0.25, 0.0)):
        with pytest.raises(ValueError) as python:
            LinearMotorDisturbance(DisturbanceParameters(load_mass=1.0, t_load=t_load, t_unload=t_unload))
        f = Raw(fmu_dir / "LinearMotorDisturbanceC.fmu")
        with pytest.raises(FMICallException):
            f.init(load_mass=1.0, t_load=t_load, t_unload=t_unload)
        assert str(python.value) in f.errors()[-1], (f.errors()[-1], str(python.value))
        f.fmu.freeInstance()
    for t_unload in (-1.0, 3.5):
        f = Raw(fmu_dir / "LinearMotorDisturbanceC.fmu").init(load_mass=1.0, t_load=3.0, t_unload=t_unload)
        assert f.errors() == []
        f.fmu.freeInstance()
    log = []
    path = fmu_dir / f"LinearMotorDisturbanceC{FMI3_SUFFIX}.fmu"
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f3 = FMU3Slave(guid=md.instantiationToken, unzipDirectory=extract(str(path)),
                   modelIdentifier=md.coSimulation.modelIdentifier, instanceName="d3")
    f3.instantiate(logMessage=lambda env, status, cat, msg: log.append(msg.decode()))
    f3.enterInitializationMode()
    f3.setFloat64([vr["t_load"], vr["t_unload"]], [3.0, 2.0])
    with pytest.raises(Exception):
        f3.exitInitializationMode()
    assert "parameters t_unload = 2.0 s and t_load = 3.0 s contradict each other" in log[-1]
    f3.freeInstance()


@pytest.mark.parametrize("pitch", [0.02, 0.025, 0.06])
def test_disturbance_ripple_is_the_python_models_whole_magnet_force_and_torque(fmu_dir, pitch):
    """F_slot, T_slot, F_armature, T_armature as maglev/disturbance.py gives them, sample by
    sample (the force at the default pitch 0.02 m is F_slot, not the zero of the old per-pole
    sum in antiphase)."""
    from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
    params = dict(speed=0.1, slot_pitch=pitch, pole_pitch=3 * pitch, F_slot=4.0, T_slot=0.3,
                  F_armature=10.0, T_armature=-0.2, t_motor=0.05)
    ref = LinearMotorDisturbance(DisturbanceParameters(**params))
    f = Raw(fmu_dir / "LinearMotorDisturbanceC.fmu").init(**params)
    fz = []
    for k in range(400):
        f.fmu.doStep(k * 1e-3, 1e-3)
        out = ref.at((k + 1) * 1e-3)
        fz.append(f.get("F_z")[0])
        assert f.get("F_z", "T_alpha") == pytest.approx([out.F_z, out.T_alpha], rel=1e-13, abs=1e-12)
    f.fmu.freeInstance()
    assert max(map(abs, fz)) > 4.0     # the slot ripple alone reaches F_slot


def test_plant_refuses_a_negative_total_mass_at_the_first_step_with_the_python_message(fmu_dir):
    """A payload of -10 kg on the 6.7 kg magnet: the first doStep refused (fmi2Error), with
    MaglevPlant's own message, and nothing simulated; the state before the step is kept."""
    from maglev.disturbance import DisturbanceOutputs
    from maglev.plant import MaglevPlant, PlantInputs
    with pytest.raises(ValueError) as python:
        MaglevPlant().step(1e-3, PlantInputs(disturbance=DisturbanceOutputs(m_load=-10.0, x_load=0.01)))
    f = Raw(fmu_dir / "MaglevPlantC.fmu").init()
    z0 = f.get("z")
    f.fmu.setReal([f.vr["m_load"], f.vr["x_load"]], [-10.0, 0.01])
    with pytest.raises(FMICallException):
        f.fmu.doStep(0.0, 1e-3)
    assert str(python.value) in f.errors()[-1], (f.errors()[-1], str(python.value))
    assert "m + m_load = -3.3 kg" in f.errors()[-1]
    assert f.get("z") == z0
    f.fmu.freeInstance()
    # a payload that keeps the total mass positive steps
    f = Raw(fmu_dir / "MaglevPlantC.fmu").init()
    f.fmu.setReal([f.vr["m_load"]], [-6.0])
    f.fmu.doStep(0.0, 1e-3)
    assert f.errors() == []
    f.fmu.freeInstance()


# -- FMU state ------------------------------------------------------------------------------------

def _plant_run(f: Raw, n: int, t0: float = 0.0):
    out = []
    for k in range(n):
        f.fmu.setReal([f.vr["e1"], f.vr["e3"], f.vr["F_z"]], [0.3 * math.sin(k / 7.0), -0.2, 5.0])
        f.fmu.doStep(t0 + k * 1e-3, 1e-3)
        out.append(f.get("gap1", "gap3", "i1", "i2", "theta"))
    return np.array(out)


def test_fmu_state_serialised_into_another_instance_replays_bit_for_bit(fmu_dir):
    a = Raw(fmu_dir / "MaglevPlantC.fmu", "a").init(z_start=6e-3, m=7.0, pm_scale2=0.9)
    _plant_run(a, 50)
    state = a.fmu.getFMUstate()
    data = a.fmu.serializeFMUstate(state)
    ref = _plant_run(a, 100, 0.05)
    b = Raw(fmu_dir / "MaglevPlantC.fmu", "b").init()      # other parameters: the state brings its own
    s2 = b.fmu.deSerializeFMUstate(data)
    b.fmu.setFMUstate(s2)
    assert b.get("m")[0] == 7.0 and b.get("pm_scale2")[0] == 0.9
    got = _plant_run(b, 100, 0.05)
    assert np.array_equal(got, ref)
    a.fmu.setFMUstate(state)                                   # and a replay in the first one
    assert np.array_equal(_plant_run(a, 100, 0.05), ref)
    # bytes that are not a state of this FMU are refused
    with pytest.raises(FMICallException):
        b.fmu.deSerializeFMUstate(data[:-1])
    corrupt = bytearray(data)
    corrupt[len(corrupt) // 2] ^= 0xFF
    with pytest.raises(FMICallException):
        b.fmu.deSerializeFMUstate(bytes(corrupt))
    assert "corrupt" in b.errors()[-1]
    for f, s in ((a, state), (b, s2)):
        f.fmu.freeFMUstate(s)
        f.fmu.freeInstance()
    c = Raw(fmu_dir / "LinearMotorDisturbanceC.fmu", "c").init()
    with pytest.raises(FMICallException):
        c.fmu.deSerializeFMUstate(data)
    c.fmu.freeInstance()


def test_fmi3_state_round_trip_and_simulate(fmu_dir):
    path = fmu_dir / "MaglevControllerC3.fmu"
    md = read_model_description(str(path))
    unzip = extract(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmus = []
    for name in ("a", "b"):
        f = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzip,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        f.instantiate(logMessage=lambda *a: None)
        f.enterInitializationMode(startTime=0.0)
        f.exitInitializationMode()
        fmus.append(f)
    a, b = fmus
    ins = [vr[f"gap{k}"] for k in range(1, 5)] + [vr[f"i{k}"] for k in range(1, 5)]

    def run(f, n, t0):
        out = []
        for k in range(n):
            f.setFloat64(ins, [5.49e-3 + 1e-5 * math.sin(k / 5.0)] * 4 + [0.01 * k] * 4)
            f.doStep(t0 + k * 1e-3, 1e-3)
            out.append(f.getFloat64([vr["e1"], vr["e2"], vr["Fd_hat"], vr["z_hat"], vr["time"]]))
        return np.array(out)

    run(a, 30, 0.0)
    data = a.serializeFMUState(a.getFMUState())
    ref = run(a, 40, 0.03)
    b.setFMUState(b.deserializeFMUState(data))
    assert np.array_equal(run(b, 40, 0.03), ref)
    assert ref[-1, -1] == pytest.approx(0.07)                # time, the independent variable
    for f in fmus:
        f.terminate()
        f.freeInstance()
    res = simulate_fmu(str(fmu_dir / "LinearMotorDisturbanceC3.fmu"), stop_time=0.2, output_interval=1e-3,
                       start_values={"F_step": 20.0, "t_step": 0.1})
    assert res["F_z"][res["time"] < 0.099].max() == 0.0 and res["F_z"][-1] == 20.0


def test_reset_gives_a_fresh_instance(fmu_dir):
    f = Raw(fmu_dir / "MaglevPlantC.fmu").init(z_start=7e-3)
    first = _plant_run(f, 40)
    f.fmu.reset()
    f.init(z_start=7e-3)
    assert np.array_equal(_plant_run(f, 40), first)
    f.fmu.freeInstance()


def test_many_instances_in_one_process(fmu_dir):
    unzip = extract(str(fmu_dir / "MaglevPlantC.fmu"))
    fmus = [Raw(fmu_dir / "MaglevPlantC.fmu", f"p{k}", unzip=unzip).init(z_start=5e-3 + 1e-4 * k)
            for k in range(25)]
    for f in fmus:
        f.fmu.doStep(0.0, 1e-2)
    z = [f.get("z")[0] for f in fmus]
    for k, f in enumerate(fmus):     # each one's own state: the same as a lone instance
        lone = Raw(fmu_dir / "MaglevPlantC.fmu", "lone", unzip=unzip).init(z_start=5e-3 + 1e-4 * k)
        lone.fmu.doStep(0.0, 1e-2)
        assert lone.get("z")[0] == z[k]
        lone.fmu.freeInstance()
        f.fmu.freeInstance()
    assert len(set(z)) == len(z)


def test_non_ascii_install_path(fmu_dir, tmp_path):
    where = tmp_path / "Modèle" / "Régulateur"
    unzip = extract(str(fmu_dir / "MaglevControllerC.fmu"), unzipdir=str(where))
    res = simulate_fmu(unzip, stop_time=0.05, output_interval=1e-3,
                       start_values={"gap1": 5.6e-3, "gap2": 5.6e-3, "gap3": 5.6e-3, "gap4": 5.6e-3})
    assert np.isfinite(res["e1"]).all() and res["e1"][-1] != 0.0


# -- building -------------------------------------------------------------------------------------

def test_sources_compile_warning_free(fmu_dir, tmp_path):
    """-Wall -Wextra -Wpedantic -Werror, for every platform the build compiles for (fmpy's own
    source build of each FMU: tests/test_source_fmus.py)."""
    from build_fmu.native import build_native
    (tmp_path / "strict").mkdir()
    built = build_native(tmp_path / "strict", strict=True)
    assert set(built) == set(ALL)


def test_without_a_compiler_the_pythonfmu_fmus_are_still_built(tmp_path):
    env = {"PATH": str(Path(sys.executable).parent), "HOME": str(tmp_path), "CC": ""}
    r = subprocess.run([sys.executable, "-m", "build_fmu", "--out", str(tmp_path), "--no-system"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "native FMUs not built: no C compiler found" in r.stderr
    assert {p.name for p in tmp_path.glob("*.fmu")} == {"MaglevPlant.fmu", "MaglevController.fmu",
                                                        "LinearMotorDisturbance.fmu"}
