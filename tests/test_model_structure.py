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
