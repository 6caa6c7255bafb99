"""Complete the modelDescription.xml that pythonfmu writes, from the slave's variable table.

pythonfmu 0.7 writes the variables' names, causalities, variabilities,
descriptions and start values, but no units, no ``min``/``max``, Outputs
without their dependencies and no InitialUnknowns, which ``fmpy validate``
wants. The rest comes from the slave's ``VARIABLES`` (``fmu_src/fmi_slave.Var``,
made from the models' parameter metadata, ``maglev.metadata``) and is written
here, at build time, into the built FMU:

- ``UnitDefinitions`` with every unit of a Real, and the ``unit`` of each Real;
- ``min`` and ``max`` wherever the model checks a constant bound (an open end
  as the next floating-point number inside it: FMI 2.0's min and max are
  inclusive);
- ``Outputs`` with their real dependencies (the slave's
  ``OUTPUT_DEPENDENCIES``; none by default, so no master sees an algebraic
  loop) and ``InitialUnknowns`` (the outputs, computed at initialisation from
  the parameters: those are their dependencies, no input).

The slave's runtime module then carries no XML code.
"""
from __future__ import annotations

import importlib.util
import shutil
import sys
import zipfile
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree import ElementTree
from xml.etree.ElementTree import Element, SubElement


def slave_class(script: Path, class_name: str):
    """The slave class ``class_name`` of a staged slave script (its library beside it),
    imported the way pythonfmu's builder imports it."""
    sys.path.insert(0, str(script.parent))
    try:
        spec = importlib.util.spec_from_file_location(script.stem, script)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(script.parent))
    return getattr(module, class_name)


def _number(value) -> str:
    return str(value) if isinstance(value, int) else repr(float(value))


def complete(xml: bytes, variables, output_dependencies=None) -> bytes:
    """pythonfmu's modelDescription.xml with units, min/max and the model structure.

    Parameters
    ----------
    xml : bytes
        The model description pythonfmu wrote.
    variables : sequence of Var
        The slave's ``VARIABLES``, in the order they were registered.
    output_dependencies : dict, optional
        Output name -> names of the inputs it depends on within a step.
    """
    root = ElementTree.fromstring(xml)
    for element in root.iter():         # pythonfmu's pretty-printing; written again below
        element.text = element.text.strip() or None if element.text else None
        element.tail = None
    by_name = {v.name: v for v in variables}
    units = sorted({v.unit for v in variables if not v.integer and v.unit})
    defs = Element("UnitDefinitions")
    for u in units:
        SubElement(defs, "Unit", name=u)
    # UnitDefinitions goes before LogCategories / DefaultExperiment
    root.insert([c.tag for c in root].index("CoSimulation") + 1, defs)
    index = {}
    for i, sv in enumerate(root.find("ModelVariables").findall("ScalarVariable")):
        v = by_name[sv.get("name")]
        index[v.name] = i + 1
        typ = sv[0]
        if typ.tag == "Real" and v.unit:
            typ.set("unit", v.unit)
        for attr in ("min", "max"):
            if getattr(v, attr) is not None:
                typ.set(attr, _number(getattr(v, attr)))
    ms = root.find("ModelStructure")
    for child in list(ms):
        ms.remove(child)
    outputs = [v for v in variables if v.causality == "output"]
    if outputs:
        node = SubElement(ms, "Outputs")
        for v in outputs:
            deps = " ".join(str(index[d]) for d in (output_dependencies or {}).get(v.name, ()))
            SubElement(node, "Unknown", index=str(index[v.name]), dependencies=deps)
        # at initialisation the outputs are computed from the parameters only (no input
        # reaches them before the first step): their dependencies are the parameters, which
        # is what they are, and no input, so that no host sees an algebraic loop (without the
        # attribute FMI 2.0 reads "depends on every known", inputs included)
        params = " ".join(str(index[v.name]) for v in variables if v.causality == "parameter")
        node = SubElement(ms, "InitialUnknowns")
        for v in outputs:
            SubElement(node, "Unknown", index=str(index[v.name]), dependencies=params)
    # written as pythonfmu writes it
    return parseString(ElementTree.tostring(root, "UTF-8")).toprettyxml(encoding="UTF-8")


def replace_member(fmu: Path, name: str, data: bytes) -> None:
    """Replace the member ``name`` of the zip file ``fmu`` (zipfile cannot overwrite one)."""
    tmp = fmu.with_name(fmu.name + ".tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            dst.writestr(info, data if info.filename == name else src.read(info))
    shutil.move(str(tmp), fmu)
