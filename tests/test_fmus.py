"""The three FMUs: complete model descriptions, the contract of interface.md, rollback, bad parameters."""
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from build_fmu import FMUS
from cosim.engine.fmu import CheckedFMU, CosimError
from range_probes import probes

# The contract of ../shared/interface.md: name -> (causality, unit, type). Outside tools rely
# on these names, units and signs; this test fails if one of them changes.
R, I = "Real", "Integer"
CONTRACT = {
    "MaglevPlant": {
        **{f"e{k}": ("input", "V", R) for k in range(1, 5)},
        "F_z": ("input", "N", R), "T_alpha": ("input", "N.m", R), "T_beta": ("input", "N.m", R),
        "m_load": ("input", "kg", R), "x_load": ("input", "m", R), "y_load": ("input", "m", R),
        **{f"gap{k}": ("output", "m", R) for k in range(1, 5)},
        **{f"i{k}": ("output", "A", R) for k in range(1, 5)},
        "z": ("output", "m", R), "theta": ("output", "rad", R), "phi": ("output", "rad", R),
        "F_mag": ("output", "N", R), "P_coil": ("output", "W", R), "contact": ("output", None, I),
        **{n: ("parameter", None, R) for n in ("m", "J_alpha", "J_beta", "N", "R", "L", "S", "E_PM",
                                                "l_PM", "z0", "d", "z_start")},
        **{f"pm_scale{k}": ("parameter", None, R) for k in range(1, 5)},
    },
    "MaglevController": {
        **{f"gap{k}": ("input", "m", R) for k in range(1, 5)},
        **{f"i{k}": ("input", "A", R) for k in range(1, 5)},
        "z_ref": ("input", "m", R), "mode": ("input", None, I),
        **{f"e{k}": ("output", "V", R) for k in range(1, 5)},
        "Fd_hat": ("output", "N", R), "z_star": ("output", "m", R),
        "Ts": ("parameter", "s", R), "tau": ("parameter", "s", R), "fc": ("parameter", "Hz", R),
        "e_max": ("parameter", "V", R), "delay_steps": ("parameter", None, I),
        **{n: ("parameter", None, R) for n in ("m", "J_alpha", "J_beta", "N", "R", "L", "S", "E_PM",
                                                "l_PM", "z0", "d")},
    },
    "LinearMotorDisturbance": {
        "F_z": ("output", "N", R), "T_alpha": ("output", "N.m", R), "T_beta": ("output", "N.m", R),
        "m_load": ("output", "kg", R), "x_load": ("output", "m", R), "y_load": ("output", "m", R),
        **{n: ("parameter", None, R) for n in ("F_step", "t_step", "F_amp", "f_dist", "t_periodic",
                                                "load_mass", "t_load", "load_x", "load_y", "t_unload",
                                                "speed", "slot_pitch")},
    },
}
# Table 1 defaults the parameters must carry
TABLE1 = {"m": 6.7, "J_alpha": 0.0195, "J_beta": 0.0195, "N": 100, "R": 0.55, "L": 0.00605,
          "S": 12.3e-4, "E_PM": 1488, "l_PM": 2.2e-3, "z0": 5.49e-3}


@pytest.mark.parametrize("name", FMUS)
def test_fmpy_validate_finds_no_problem(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", FMUS)
def test_model_description_is_complete(fmu_dir, name):
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    assert md.defaultExperiment is not None and float(md.defaultExperiment.stepSize) == pytest.approx(1e-3)
    assert md.coSimulation.canGetAndSetFMUstate
    for v in md.modelVariables:
        assert v.description, f"{name}.{v.name} has no description"
        if v.type == "Real":
            assert v.unit, f"{name}.{v.name} has no unit"
        if v.type == "Integer":
            assert v.variability in ("discrete", "fixed", "tunable")
    units = {u.name for u in md.unitDefinitions}
    assert {v.unit for v in md.modelVariables if v.type == "Real"} <= units


@pytest.mark.parametrize("name", FMUS)
def test_the_contract_of_interface_md_holds(fmu_dir, name):
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    have = {v.name: v for v in md.modelVariables}
    for var, (causality, unit, typ) in CONTRACT[name].items():
        assert var in have, f"{name} lost {var}"
        v = have[var]
        assert v.causality == causality, f"{name}.{var}: {v.causality} != {causality}"
        assert v.type == typ, f"{name}.{var}: {v.type} != {typ}"
        if unit:
            assert v.unit == unit, f"{name}.{var}: unit {v.unit} != {unit}"
    for var, value in TABLE1.items():
        if var in have and name != "LinearMotorDisturbance":
            assert float(have[var].start) == pytest.approx(value, rel=1e-12)


def _instance(fmu_dir, name, params=None):
    f = CheckedFMU(fmu_dir / f"{name}.fmu", name)
    f.call("setupExperiment", startTime=0.0)
    f.call("enterInitializationMode")
    f.set(params or {})
    f.call("exitInitializationMode")
    return f


def _outputs(f):
    names = [v.name for v in f.md.modelVariables if v.causality == "output"]
    return np.array([float(x) for x in f.get(names).values()])


ROLLBACK_INPUTS = {
    "MaglevPlant": {"e1": 0.4, "e2": -0.3, "e3": 0.2, "e4": 0.1, "F_z": 3.0},
    "MaglevController": {"gap1": 5.3e-3, "gap2": 5.5e-3, "gap3": 5.6e-3, "gap4": 5.4e-3,
                         "i1": 0.2, "i2": -0.1, "i3": 0.05, "i4": 0.0, "mode": 2},
    "LinearMotorDisturbance": {},
}
ROLLBACK_PARAMS = {"LinearMotorDisturbance": {"F_amp": 3.0, "f_dist": 2.0, "speed": 0.1, "F_slot": 2.0}}


@pytest.mark.parametrize("name", FMUS)
def test_rollback_restores_the_whole_state_to_the_last_bit(fmu_dir, name):
    f = _instance(fmu_dir, name, ROLLBACK_PARAMS.get(name))
    try:
        f.set(ROLLBACK_INPUTS[name])
        t, h = 0.0, 1e-3
        for _ in range(50):
            f.do_step(t, h)
            t += h
        state = f.call("getFMUstate")
        first = []
        for k in range(30):
            f.do_step(t + k * h, h)
            first.append(_outputs(f))
        f.call("setFMUstate", state)
        again = []
        for k in range(30):
            f.do_step(t + k * h, h)
            again.append(_outputs(f))
        assert np.array_equal(np.array(first), np.array(again))
        assert np.ptp(np.array(first), axis=0).max() > 0     # the outputs did move
        f.call("freeFMUstate", state)
    finally:
        f.free()


@pytest.mark.parametrize("name, param, value", [
    ("MaglevPlant", "m", 0.0), ("MaglevPlant", "z_start", 0.02), ("MaglevController", "Ts", -1e-3),
    ("MaglevController", "fc", -1.0), ("MaglevController", "delay_steps", 3),
    ("MaglevController", "observer_speed2", 0.0), ("MaglevController", "schedule_tau", 2.0),
    ("MaglevController", "timing_persistence", 0), ("MaglevController", "coil_evidence", -1.0),
    ("LinearMotorDisturbance", "f_dist", -2.0)])
def test_a_bad_parameter_fails_initialisation_with_its_name_and_range(fmu_dir, name, param, value):
    f = CheckedFMU(fmu_dir / f"{name}.fmu", name)
    try:
        f.call("setupExperiment", startTime=0.0)
        f.call("enterInitializationMode")
        f.set({param: value})
        with pytest.raises(CosimError) as err:
            f.call("exitInitializationMode")
        message = str(err.value)
        assert f"parameter {param}" in message and "allowed" in message
        assert name in message and "exitInitializationMode" in message
    finally:
        f.free()


def test_each_fmu_bundles_its_model_under_a_unique_name(fmu_dir):
    tops = {}
    for name in FMUS:
        with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
            tops[name] = {n.split("/")[1] for n in z.namelist()
                          if n.startswith("resources/") and n.count("/") >= 2} - {"pythonfmu"}
            assert "documentation/index.html" in z.namelist()
    for a in FMUS:
        for b in FMUS:
            if a < b:
                assert not tops[a] & tops[b], f"{a} and {b} share {tops[a] & tops[b]}"


# ---------------------------------------------------------------------------------------------
# the FMUs' min/max and the models' range checks say the same
# ---------------------------------------------------------------------------------------------
def _tables():
    from maglev.config import TUNING_PARAMETERS
    from maglev.disturbance import DISTURBANCE_PARAMETERS
    from maglev.parameters import CONTROLLER_PARAMETERS, MAGNET_PARAMETERS, PLANT_PARAMETERS
    return {"MaglevPlant": MAGNET_PARAMETERS + PLANT_PARAMETERS,
            "MaglevController": CONTROLLER_PARAMETERS + MAGNET_PARAMETERS + TUNING_PARAMETERS,
            "LinearMotorDisturbance": DISTURBANCE_PARAMETERS}


def _declared(v, attr):
    value = getattr(v, attr)
    return None if value is None else (int(value) if v.type == "Integer" else float(value))


@pytest.mark.parametrize("name", FMUS)
def test_the_model_description_declares_the_metadatas_bounds(fmu_dir, name):
    """Every parameter of the FMU is one of its model's declared parameters, with its default as
    start and min/max exactly where the model checks a constant bound."""
    table = _tables()[name]
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    assert {v.name for v in params} == set(table.names())
    for v in params:
        p = table[v.name]
        # pythonfmu writes start values with 16 significant digits: i_min's default,
        # -11.904000000000002, reads back as -11.904 (1 ulp)
        assert float(v.start) == pytest.approx(p.default, rel=2e-16, abs=0.0), v.name
        assert (_declared(v, "min"), _declared(v, "max")) == (p.fmi_min, p.fmi_max), v.name
    assert sum(_declared(v, "min") is not None for v in params) >= len(params) // 2
    for v in md.modelVariables:
        if v.causality != "parameter":
            assert v.min is None and v.max is None, f"{name}.{v.name}: min/max on a {v.causality}"


def _initialise(path, unzipped, name, param, value):
    """The error exitInitializationMode logs with param = value ("" if none)."""
    f = CheckedFMU(path, f"{name}.{param}", unzip_dir=unzipped)
    try:
        f.call("setupExperiment", startTime=0.0)
        f.call("enterInitializationMode")
        f.set({param: value})
        try:
            f.call("exitInitializationMode")
        except CosimError as err:
            return str(err)
        return ""
    finally:
        f.free()


@pytest.mark.parametrize("name", FMUS)
def test_the_fmu_refuses_just_outside_and_accepts_just_inside_each_bound(fmu_dir, name):
    """For every parameter with a range: the FMU's model refuses the value next to each end on
    the outside, naming it and its range, and does not refuse the next one inside for its
    range; where the end is a constant, the model description's min or max is that inside
    value. Ends that depend on other parameters (tau > 10 Ts, i_min > -E_PM/N, ...) are probed
    at the others' defaults."""
    from fmpy import extract

    table = _tables()[name]
    path = fmu_dir / f"{name}.fmu"
    md = {v.name: v for v in read_model_description(str(path)).modelVariables}
    unzipped = extract(str(path))
    defaults = {**_tables()["MaglevController"].defaults(), **table.defaults()}
    probed = 0
    for p in table:
        if p.range is None and p.choices is None:
            continue
        for value, inside in probes(p, defaults):
            message = _initialise(path, unzipped, name, p.name, value)
            refused = "out of range" in message and f"{p.name} = {value!r}" in message
            if inside:
                assert not refused, f"{name}.{p.name} = {value!r} is inside its range: {message}"
                if value == p.fmi_min:
                    assert _declared(md[p.name], "min") == value
                elif value == p.fmi_max:
                    assert _declared(md[p.name], "max") == value
            else:
                assert refused, f"{name}.{p.name} = {value!r} is outside its range, not refused: " \
                                f"{message or 'accepted'}"
                if "parameters " not in message:      # the gap sensors' pair has its own wording
                    assert f"allowed {p.allowed(defaults)}" in message, message
            probed += 1
    assert probed >= 2 * len(table)
