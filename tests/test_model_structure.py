"""Each FMU's ModelStructure declares its outputs' real dependencies: none on an input within a step.

fmu_src/fmi_slave.py writes ``<Outputs>`` with ``dependencies=""`` for every output (the
controller's voltages come from the samples taken at the start of the step and its states, the
plant's outputs from its states, the disturbance's from time) and ``<InitialUnknowns>``. An empty
dependency list says "depends on no input", so a master that sorts the FMUs by their direct
feedthrough sees no algebraic loop in plant -> controller -> plant. A missing ``dependencies``
attribute would mean "may depend on every input" (FMI 2.0, 2.2.8) and make the loop algebraic.
"""
from __future__ import annotations

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from build_fmu import FMUS
from build_fmu.container import CONTAINER_NAME

ALL = [*FMUS, CONTAINER_NAME.removesuffix(".fmu")]


@pytest.mark.parametrize("name", ALL)
def test_no_output_depends_on_an_input(fmu_dir, name):
    path = fmu_dir / f"{name}.fmu"
    md = read_model_description(str(path), validate=True)
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    inputs = {id(v) for v in md.modelVariables if v.causality == "input"}
    declared = {id(u.variable): u for u in md.outputs}
    assert outputs, name
    # every output is listed, with an explicit (here: empty) list of dependencies
    assert set(declared) == {id(v) for v in outputs}
    for v in outputs:
        deps = declared[id(v)].dependencies
        assert deps is not None, f"{name}.{v.name}: no dependencies attribute (= depends on all)"
        assert not [d for d in deps if id(d) in inputs], f"{name}.{v.name} depends on an input"
    # the outputs are initial unknowns (computed at initialisation)
    assert {id(u.variable) for u in md.initialUnknowns} >= {id(v) for v in outputs}


@pytest.mark.parametrize("name", ALL)
def test_initial_unknowns_depend_on_parameters_only(fmu_dir, name):
    """Each InitialUnknown lists its dependencies (the parameters, no input): without the
    attribute it would depend on every input, and OMSimulator reported an algebraic loop of 12 at
    initialisation, fmucontainer a warning."""
    md = read_model_description(str(fmu_dir / f"{name}.fmu"), validate=True)
    params = {id(v) for v in md.modelVariables if v.causality == "parameter"}
    assert md.initialUnknowns
    for u in md.initialUnknowns:
        assert u.dependencies is not None, f"{name}.{u.variable.name}: no dependencies attribute"
        assert u.dependencies and {id(d) for d in u.dependencies} <= params, u.variable.name


@pytest.mark.parametrize("name", ALL)
def test_fmpy_validate_accepts_the_fmu(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


def test_the_xml_says_so(fmu_dir):
    """The literal attribute, as other tools read it."""
    import zipfile
    from xml.etree import ElementTree

    for name in ALL:
        with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
            root = ElementTree.fromstring(z.read("modelDescription.xml"))
        unknowns = root.findall("ModelStructure/Outputs/Unknown")
        assert unknowns and all(u.get("dependencies") == "" for u in unknowns), name


def _new_inputs(md):
    """Values for every input, different from their start values: {value reference: value}."""
    reals, ints = {}, {}
    for v in md.modelVariables:
        if v.causality != "input":
            continue
        if v.type == "Real":
            reals[v.valueReference] = float(v.start) * 0.9 + (1.0 if v.unit in ("V", "N", "A") else 1e-4)
        else:
            ints[v.valueReference] = 1
    return reals, ints


WITH_INPUTS = [name for name in FMUS if name != "LinearMotorDisturbance"]


def test_the_disturbance_has_no_input(fmu_dir):
    """So none of its outputs can follow an input: it is left out of the test below."""
    md = read_model_description(str(fmu_dir / "LinearMotorDisturbance.fmu"))
    assert not [v for v in md.modelVariables if v.causality == "input"]


@pytest.mark.parametrize("name", WITH_INPUTS)
def test_outputs_really_do_not_follow_inputs_within_a_step(fmu_dir, name, tmp_path):
    """The declaration is true: after a doStep, setting new inputs changes no output until the
    next doStep (the FMI 2.0 meaning of 'no direct feedthrough' for co-simulation).

    It would fail for an FMU that computed an output from its inputs when it is read; and it
    checks that it could see a change: the new inputs are taken (read back) and do change the
    outputs at the next doStep, against an instance that did not get them."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    path = fmu_dir / f"{name}.fmu"
    md = read_model_description(str(path))
    unzipped = extract(str(path), str(tmp_path / "x"))
    reals = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    ints = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Integer"]
    new_reals, new_ints = _new_inputs(md)
    assert new_reals, name

    def outputs(fmu):
        return fmu.getReal(reals), fmu.getInteger(ints) if ints else []

    fmus = []
    try:
        for k in range(2):
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"{name}{k}")
            fmu.instantiate()
            fmus.append(fmu)
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
        changed, reference = fmus
        before = outputs(changed)
        assert before == outputs(reference)
        changed.setReal(list(new_reals), list(new_reals.values()))
        if new_ints:
            changed.setInteger(list(new_ints), list(new_ints.values()))
        assert changed.getReal(list(new_reals)) == list(new_reals.values()), "inputs not taken"
        if new_ints:
            assert changed.getInteger(list(new_ints)) == list(new_ints.values()), "inputs not taken"
        assert outputs(changed) == before              # no output follows the new inputs ...
        for fmu in fmus:
            fmu.doStep(currentCommunicationPoint=1e-3, communicationStepSize=1e-3)
        assert outputs(changed) != outputs(reference)  # ... until the next doStep, where they act
        for fmu in fmus:
            fmu.terminate()
    finally:
        for fmu in fmus:
            fmu.freeInstance()
