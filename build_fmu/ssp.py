"""The closed loop as an SSP 1.0 file, ``MaglevSystem.ssp``, made from ``system.wiring``.

The archive holds

- ``SystemStructure.ssd``: one system ``MaglevSystem`` with the three
  components of ``system.wiring.COMPONENTS`` (in the Gauss-Seidel order
  ``system.wiring.ORDER``), the connections of ``system.wiring.CONNECTIONS``,
  a connector for every connected input and for every output (fmpy.ssp
  records connectors only), OMSimulator's annotation on the system (its
  fixed-step master and the step: ``oms_annotation``), the units in SI base
  units, and a ``DefaultExperiment`` (start, stop) with an annotation giving
  the communication step and the stepping order of fmpy.ssp (the settings
  serve any order: the controller's delay_steps stays auto);
- ``resources/<FMU>.fmu``: the three FMUs of the set, unchanged, under their own names
  (``MaglevPlant.fmu`` ..., or ``MaglevPlantC.fmu`` ... for the native set: ``write_ssp`` of an
  ``FmuSet`` writes ``MaglevSystemC.ssp``, system ``MaglevSystemC``; the FMI 3.0 ones,
  ``MaglevPlantC3.fmu`` ..., in ``MaglevSystemC3.ssp``: ``native_fmi3_fmus``);
- ``resources/<instance>.ssv``: the experiment's settings of each component
  as an SSP parameter set (``fc``, ``mode``, ...), bound to that component by
  a ``ParameterBinding`` whose ``source`` references it. Bindings sit on the
  components, not on the system: libcosim's SSP loader reads only those (a
  binding on the system is ignored there without a word), and OMSimulator
  and fmpy read them too.

What fmpy 0.3.32 does with such a file (read in ``fmpy/ssp/``):

- ``fmpy.ssp.ssd.read_ssd`` validates the SSD against the SSP 1.0 schema and
  parses parameter bindings, inline (``ParameterValues``) and referenced
  (``source`` = an .ssv in the archive) alike, into
  ``Element.parameterBindings[i].parameterValues``. It does not read the
  ``DefaultExperiment``, annotations or ``LinearTransformation``s into the
  simulation.
- ``fmpy.ssp.simulation.simulate_ssp`` ignores every binding in the file. It
  applies only its own ``parameter_set`` argument (to every component, by the
  prefix ``<component>.``, after setupExperiment and before
  enterInitializationMode, to any variable, inputs included). Its defaults
  are stop_time = 1 s and step_size = stop_time / 100, not the file's.
  Workaround: pass the file's own parameter set, ``parameter_set(path)`` here
  or ``read_ssd(path).system.parameterBindings[0].parameterValues[0]``, and
  the step and stop time (``simulate`` below does all three).
- Every connector starts at 0.0 and every input connector is set from its
  connector before each doStep: an input that has a connector but no
  connection is held at 0 for the whole run. The unconnected inputs
  ``controller.mode`` and ``controller.z_ref`` therefore get no connector;
  their values come from the parameter set (SSP allows bindings of any
  variable with initial exact/approx, inputs included).
- The stepping is Jacobi, whatever the order of the components: all
  components step with the inputs of the previous exchange, then all
  connections are applied. The controller's voltages therefore act one
  sample late; its delay_steps stays at the default, -1 (auto), which finds
  that from the measurements, so the same file serves a Gauss-Seidel host.
- The first doStep of every component sees 0 on its connected inputs: the
  controller's first sample is gaps = 0 and currents = 0, not the plant's
  start values. The controller takes that for "no measurement yet" (every
  gap at or below 0 and no current), holds zero voltage and starts its
  observers at the first real sample, so the magnet levitates (tested in
  tests/test_ssp.py), but its first sample differs from
  cosim.engine.master's. ``simulate`` below therefore primes the connectors
  from the FMUs (``connectors_from_fmus``), as a master's initial exchange
  does, after which the run equals cosim.engine.master's Jacobi run to the
  bit.
- A result row has the time at the start of a step and the values at its
  end; there is no row at the start time.
- Inputs that change over time (a list of (time, value) steps in a
  Scenario) cannot be a parameter: they become system input connectors
  ``<instance>_<variable>`` connected to the component, to be driven with
  ``simulate_ssp(..., input={name: f(t)})``; fmpy applies such a value one
  step late and starts it at 0.

What the other hosts do with it (tests/test_hosts.py and tests/test_omsimulator.py run them):

- OMSimulator (OpenModelica's master, ``oms_importFile``) builds its
  model from the SSD only when the ``ssd:System`` carries an
  ``org.openmodelica`` annotation with ``oms:SimulationInformation``
  naming its master and step (without it: "[NewSystem] internal error").
  The file carries one (``oms:FixedStepMaster``, the step of the
  experiment), which the SSP 1.0 schema allows (an ``ssc:Annotation``
  holds any content) and which fmpy, libcosim and fmucontainer skip. It
  reads the per-component parameter bindings and the ``DefaultExperiment``
  (start and stop time) and steps its weakly coupled master, Jacobi-like.

- libcosim (libcosimpy 0.0.6, ``src/cosim/ssp/ssp_parser.cpp``) reads the
  components, their connectors and their parameter bindings, and takes
  every ``Connection`` as one between two components: ``startElement`` and
  ``endElement`` must both be there and name components. A connection from
  a system connector stops the load ("No such node
  (<xmlattr>.startElement)"; with ``startElement`` = the system's name: "No
  component named: 'MaglevSystem'!"), and by its source so would a nested
  system (every element needs a ``source``). Its runs of this file equal
  the master's Jacobi run to the bit.
- fmu-manipulation-toolbox 2.0's ``fmucontainer`` (``assembly.py``,
  ``SSDParser``) reads only ``System``, ``Component`` and ``Connection``:
  no parameter binding, no start value, no unit; its automatic exposure of
  unconnected inputs is switched off for an SSP (``auto_input=False``). An
  input of an embedded FMU counts as connected only if a link or a
  container input feeds it (``container/builder.py``; a start value does
  not count), and a container input is what a connection from a system
  connector makes. No component has an output to link to
  ``controller.z_ref`` or ``controller.mode``, so the only way to feed them
  is the very connection libcosim refuses: the toolbox reports those two
  inputs as not connected (errors). The container it makes passes
  ``fmutool -check`` and runs; the two inputs keep the controller's start
  values (z_ref = 5.49 mm, mode 0 = gap-length, not the demo's
  semi-zero-power) and, run with fmpy, the magnet holds its gaps at
  5.49 mm. Two of its warnings come whatever the file holds: the SSP reader
  is "ALPHA stage" (logged on every SSP) and the plant-controller loop is
  initialised without the loop's values (logged for any loop of links). It
  also warns of every output no connection reads.
"""
from __future__ import annotations

import contextlib
import dataclasses
import functools
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

SSP_NAME = "MaglevSystem.ssp"
SYSTEM_NAME = "MaglevSystem"
#: The system (and file stem) of the SSP of the native FMI 3.0 FMUs.
SYSTEM_FMI3_NAME = "MaglevSystemC3"


def system_name(native=()) -> str:
    """The system's name for the FMU set whose native instances are ``native``: ``MaglevSystem``
    (none: pythonfmu), ``MaglevSystemC`` (all), ... (``system.wiring.set_suffix``)."""
    from system.wiring import set_suffix

    return SYSTEM_NAME + set_suffix(native)


def ssv_resource(instance: str) -> str:
    """The archive member holding the parameter set bound to component ``instance``."""
    return f"resources/{instance}.ssv"

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
#: OMSimulator's namespace and annotation type: the ``ssd:System`` must carry its
#: ``oms:SimulationInformation`` (a master and its step) for ``oms_importFile`` to take the file.
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OMS_ANNOTATION_TYPE = "org.openmodelica"
#: Namespace of this project's annotations.
ANNOTATION_NS = "urn:maglev-fmu:ssp"
ANNOTATION_TYPE = "org.maglev-fmu.experiment"
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)
ET.register_namespace("mfmu", ANNOTATION_NS)
ET.register_namespace("oms", OMS_NS)     # OMSimulator matches the prefix "oms:" literally

#: Units of the FMUs' variables in SI base units (kg, m, s, A, rad exponents).
SI_UNITS = {
    "1": {}, "m": {"m": 1}, "m2": {"m": 2}, "s": {"s": 1}, "Hz": {"s": -1}, "A": {"A": 1},
    "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2}, "rad": {"rad": 1}, "m/s": {"m": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1}, "V2": {"kg": 2, "m": 4, "s": -6, "A": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2}, "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
}


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _fmt(value) -> str:
    return str(int(value)) if isinstance(value, (bool, int)) else repr(float(value))


def experiment(scenario=None, order: str | None = None):
    """The Scenario the SSP's and container's defaults are made of.

    The demo experiment (``system.scenarios.DEMO()``), in ``order`` (default:
    Jacobi, what fmpy.ssp and fmpy's container do; the order only labels the
    file's annotation). The controller's ``delay_steps`` is left at its
    default, -1 (auto: it finds from its measurements whether its voltages act
    at once or one sample late), so the defaults levitate the magnet under any
    master order: Jacobi (fmpy.ssp, the containers, libcosim, OMSimulator's
    weakly coupled master) and Gauss-Seidel alike. An explicit 1 (what these
    files shipped before) loses the magnet within 0.1 s under Gauss-Seidel.
    A scenario that sets ``delay_steps`` itself keeps its value.
    """
    from system import scenarios
    from maglev.timing import JACOBI

    scenario = scenario if scenario is not None else scenarios.DEMO()
    return dataclasses.replace(scenario, order=order or JACOBI)


def split_settings(scenario):
    """(constants, schedules) of a Scenario: {"inst.var": value} and {"inst.var": [(t, v), ...]}.

    Parameters and constant inputs are constants; an input given as a list of
    (time, value) steps is a schedule (a list of one step at t <= start time
    is a constant).
    """
    constants = dict(scenario.parameters)
    schedules = {}
    for name, value in scenario.inputs.items():
        if isinstance(value, (list, tuple)):
            pts = sorted((float(t), v) for t, v in value)
            if len(pts) == 1 and pts[0][0] <= scenario.start_time:
                constants[name] = pts[0][1]
            else:
                schedules[name] = pts
        else:
            constants[name] = value
    return constants, schedules


def _variables(fmus: dict) -> dict:
    """Instance -> {name: fmpy ModelVariable} of its FMU (``fmus``: instance -> path)."""
    from fmpy import read_model_description

    return {inst: {v.name: v for v in read_model_description(str(path)).modelVariables}
            for inst, path in fmus.items()}


def native_fmi3_fmus(fmu_dir) -> dict:
    """Instance -> path of the native FMI 3.0 FMUs in ``fmu_dir`` (``MaglevPlantC3.fmu`` ...),
    the FMUs of ``MaglevSystemC3.ssp``."""
    from system.wiring import fmu_paths

    from .native import FMI3_SUFFIX

    return {inst: p.with_name(f"{p.stem}{FMI3_SUFFIX}.fmu")
            for inst, p in fmu_paths(fmu_dir, "native").items()}


def _units_element(parent, tag_prefix: str, units) -> None:
    node = ET.SubElement(parent, _q(tag_prefix, "Units"))
    for u in sorted(units):
        unit = ET.SubElement(node, _q("ssc", "Unit"), name=u)
        ET.SubElement(unit, _q("ssc", "BaseUnit"), {k: str(v) for k, v in SI_UNITS[u].items()})


#: SSP 1.0 type of each FMI 2.0 and FMI 3.0 variable type the FMUs use.
SSP_TYPES = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer",
             "Int32": "Integer", "Boolean": "Boolean", "String": "String"}


def _ssp_type(var) -> str:
    try:
        return SSP_TYPES[var.type]
    except KeyError:
        raise ValueError(f"{var.name}: type {var.type} is not supported") from None


def _type_element(parent, var, prefix="ssc", value=None) -> None:
    attrs = {} if value is None else {"value": value}
    typ = _ssp_type(var)
    if typ == "Real" and var.unit:
        attrs["unit"] = var.unit
    ET.SubElement(parent, _q(prefix, typ), attrs)


def parameter_set_xml(constants: dict, variables: dict, name: str, instance: str | None = None) -> bytes:
    """An .ssv ParameterSet of the settings ``constants`` ("instance.variable" -> value): with
    ``instance``, only that component's, named by the variable alone."""
    root = ET.Element(_q("ssv", "ParameterSet"), version="1.0", name=name)
    params = ET.SubElement(root, _q("ssv", "Parameters"))
    units = set()
    for full, value in constants.items():
        inst, _, vname = full.partition(".")
        try:
            var = variables[inst][vname]
        except KeyError:
            raise KeyError(f"{full!r}: no such variable in the FMU of {inst!r}") from None
        if instance is not None and inst != instance:
            continue
        p = ET.SubElement(params, _q("ssv", "Parameter"), name=full if instance is None else vname)
        if _ssp_type(var) == "Real":
            _type_element(p, var, "ssv", repr(float(value)))
            if var.unit:
                units.add(var.unit)
        else:
            _type_element(p, var, "ssv", str(int(value)))
    if units:
        _units_element(root, "ssv", units)
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")


def ssd_xml(variables: dict, constants: dict, schedules: dict, scenario, native=(), fmus=None,
            name=None) -> bytes:
    """SystemStructure.ssd of the closed loop made of the FMU set whose native instances are
    ``native`` (``system.wiring.native_instances``; default none: the pythonfmu FMUs), or of the
    FMUs ``fmus`` (instance -> path) if given; ``name``: the system's (default
    ``system_name(native)``)."""
    from system.wiring import CONNECTIONS, ORDER, fmu_paths

    name = name or system_name(native)
    sources = {inst: f"resources/{Path(path).name}"
               for inst, path in (fmus or fmu_paths(".", native)).items()}
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name,
                      generationTool="maglev-fmu build_fmu.ssp")
    system = ET.SubElement(root, _q("ssd", "System"), name=name,
                           description="4-pole hybrid maglev electromagnet, its discrete controller and "
                                       "its disturbances: the closed loop of system/wiring.py")
    units = set()
    sched_connectors = {name: name.replace(".", "_") for name in schedules}
    if schedules:
        conns = ET.SubElement(system, _q("ssd", "Connectors"))
        for full, cname in sched_connectors.items():
            inst, _, vname = full.partition(".")
            var = variables[inst][vname]
            c = ET.SubElement(conns, _q("ssd", "Connector"), name=cname, kind="input",
                              description=f"drives {full} (a time-varying input of the experiment)")
            _type_element(c, var)
            if var.unit:
                units.add(var.unit)
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    connected_inputs = {(d, dv) for _, _, d, dv in CONNECTIONS}
    connected_inputs |= {tuple(full.split(".", 1)) for full in schedules}
    for inst in ORDER:
        comp = ET.SubElement(elements, _q("ssd", "Component"), name=inst,
                             type="application/x-fmu-sharedlibrary", source=sources[inst])
        conns = ET.SubElement(comp, _q("ssd", "Connectors"))
        for var in variables[inst].values():
            if var.causality == "output" or (var.causality == "input" and (inst, var.name) in connected_inputs):
                c = ET.SubElement(conns, _q("ssd", "Connector"), name=var.name, kind=var.causality)
                _type_element(c, var)
                if var.unit:
                    units.add(var.unit)
        if any(full.partition(".")[0] == inst for full in constants):
            bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            ET.SubElement(bindings, _q("ssd", "ParameterBinding"), source=ssv_resource(inst),
                          description=f"{inst}'s settings of the experiment {scenario.name} (fmpy.ssp."
                                      "simulate_ssp ignores bindings: pass build_fmu.ssp.parameter_set(path) "
                                      "as its parameter_set argument)")
    connections = ET.SubElement(system, _q("ssd", "Connections"))
    for s, sv, d, dv in CONNECTIONS:
        for inst, vname in ((s, sv), (d, dv)):
            if vname not in variables[inst]:
                raise KeyError(f"connection {s}.{sv} -> {d}.{dv}: {inst} has no variable {vname!r}")
        ET.SubElement(connections, _q("ssd", "Connection"), startElement=s, startConnector=sv,
                      endElement=d, endConnector=dv)
    for full, cname in sched_connectors.items():
        inst, _, vname = full.partition(".")
        ET.SubElement(connections, _q("ssd", "Connection"), startConnector=cname,
                      endElement=inst, endConnector=vname)
    step = scenario.step if scenario.step is not None else float(
        constants.get("controller.Ts", variables["controller"]["Ts"].start))
    oms_annotation(system, step)
    _units_element(root, "ssd", units)
    de = ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(float(scenario.start_time)),
                       stopTime=repr(float(scenario.stop_time)))
    ann = ET.SubElement(ET.SubElement(de, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                        type=ANNOTATION_TYPE)
    ET.SubElement(ann, f"{{{ANNOTATION_NS}}}Experiment", name=scenario.name, stepSize=repr(float(step)),
                  order=scenario.order,
                  note="fixed-step master; the order fmpy.ssp steps in (the parameter set serves any "
                       "order: controller.delay_steps is the controller's default, -1 = auto)")
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")


def oms_annotation(system, step: float) -> None:
    """Append to the ``ssd:System`` element ``system`` OMSimulator's annotation: its fixed-step
    (weakly coupled) master with the communication step ``step`` [s].

    The SSP 1.0 schema puts ``ssd:Annotations`` last in a System; ``oms_importFile`` refuses a
    system without ``oms:SimulationInformation`` ("[NewSystem] internal error").
    """
    anns = ET.SubElement(system, _q("ssd", "Annotations"))
    ann = ET.SubElement(anns, _q("ssc", "Annotation"), type=OMS_ANNOTATION_TYPE)
    info = ET.SubElement(ET.SubElement(ann, f"{{{OMS_NS}}}Annotations"), f"{{{OMS_NS}}}SimulationInformation")
    ET.SubElement(info, f"{{{OMS_NS}}}FixedStepMaster", description="oms-ma", stepSize=repr(float(step)))


def write_ssp(fmu_dir, out=None, scenario=None, fmus=None) -> Path:
    """Write ``MaglevSystem.ssp`` from the FMUs in ``fmu_dir``; returns its path.

    ``fmu_dir`` is a folder (the pythonfmu FMUs) or a ``system.wiring.FmuSet`` (e.g.
    ``FmuSet(out, "native")``: the native FMUs, ``MaglevSystemC.ssp``, made from them);
    ``fmus`` (instance -> path), if given, are the FMUs instead (``native_fmi3_fmus``: the
    FMI 3.0 ones, ``MaglevSystemC3.ssp``). ``out`` is the file (default:
    ``fmu_dir/<system_name>.ssp``; the system is named after the file), ``scenario`` the
    experiment whose settings are the defaults (default: ``experiment()``, the demo
    experiment).
    """
    from system.wiring import fmu_paths

    scenario = scenario if scenario is not None else experiment()
    native = getattr(fmu_dir, "native", ())      # an FmuSet's selection; a folder: none
    out = Path(out) if out is not None else Path(fmu_dir) / f"{system_name(native)}.ssp"
    fmus = {inst: Path(p) for inst, p in (fmus or fmu_paths(fmu_dir)).items()}
    variables = _variables(fmus)
    constants, schedules = split_settings(scenario)
    ssd = ssd_xml(variables, constants, schedules, scenario, native, fmus=fmus, name=out.stem)
    tmp = out.with_suffix(".ssp.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for inst in sorted({full.partition(".")[0] for full in constants}):
            z.writestr(ssv_resource(inst), parameter_set_xml(constants, variables,
                                                             f"{scenario.name}.{inst}", inst))
        for path in fmus.values():
            z.write(path, f"resources/{path.name}")
    tmp.replace(out)
    return out


# -- using it with fmpy -----------------------------------------------------------
def parameter_set(path):
    """The parameter set the SSP's bindings give, as an fmpy ParameterSet of names
    "instance.variable" (what fmpy.ssp.simulate_ssp's parameter_set argument takes).

    System bindings name "instance.variable", component bindings the variable
    alone; later bindings take priority over earlier ones, as SSP 1.0 says.
    """
    import copy

    from fmpy.ssp.ssd import ParameterSet, read_ssd

    ssd = read_ssd(str(path), validate=True)
    merged = {}
    for element, prefix in ((ssd.system, ""), *((e, f"{e.name}.") for e in ssd.system.elements)):
        for binding in element.parameterBindings:
            if binding.prefix:
                raise ValueError("parameter bindings with a prefix are not supported")
            for ps in binding.parameterValues:
                for p in ps.parameters:
                    named = copy.copy(p)
                    named.name = prefix + p.name
                    merged[named.name] = named
    return ParameterSet(name=ssd.system.name, parameters=list(merged.values()))


def default_experiment(path) -> dict:
    """startTime, stopTime, stepSize and order from the SSD (fmpy.ssp reads none of them)."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    de = root.find("ssd:DefaultExperiment", NS)
    out = {"startTime": 0.0, "stopTime": None, "stepSize": None, "order": None}
    if de is not None:
        for k in ("startTime", "stopTime"):
            if de.get(k) is not None:
                out[k] = float(de.get(k))
        exp = de.find(f"ssd:Annotations/ssc:Annotation/{{{ANNOTATION_NS}}}Experiment", NS)
        if exp is not None:
            out["stepSize"] = float(exp.get("stepSize"))
            out["order"] = exp.get("order")
    return out


@contextlib.contextmanager
def connectors_from_fmus():
    """Within this context, fmpy.ssp starts its connectors as a master's initial exchange would.

    fmpy.ssp.simulate_ssp (0.3.32) sets every connector to 0.0 before it
    instantiates the FMUs, so the first doStep of every component gets 0 on
    its connected inputs. Here ``fmpy.ssp.simulation.instantiate_fmu`` is
    wrapped: after each FMU is initialised its connectors take its present
    values, and once all are, every connection copies its source's value to
    its destination (what ``cosim.engine.master`` does before its first step). A
    monkeypatch of an fmpy internal, undone on exit; checked against 0.3.32.
    """
    from fmpy.ssp import simulation as sim

    original = sim.instantiate_fmu

    def instantiate(component, *args, **kwargs):
        original(component, *args, **kwargs)
        for connector in component.connectors:
            connector.value = sim.get_value(component, connector.name)
        top = component.parent
        while top.parent is not None:
            top = top.parent
        if all(getattr(c, "fmu", None) is not None for c in sim.find_components(top)):
            for start, end in sim.get_connections(top):
                end.value = start.value

    sim.instantiate_fmu = instantiate
    try:
        yield
    finally:
        sim.instantiate_fmu = original


def simulate(path, stop_time=None, step_size=None, input=None, prime_connectors=True):
    """Run the SSP with ``fmpy.ssp.simulate_ssp`` as its own defaults say.

    Passes the file's parameter set, its stop time and its step (fmpy.ssp
    takes none of them from the file) and, with ``prime_connectors`` (the
    default), starts the connectors from the FMUs (``connectors_from_fmus``);
    without it, fmpy's zeros reach the controller's first sample. Returns
    fmpy's structured array: one row per step, ``time`` = the start of the
    step, the values at its end.
    """
    from fmpy.ssp.simulation import simulate_ssp

    de = default_experiment(path)
    stop_time = de["stopTime"] if stop_time is None else stop_time
    step_size = de["stepSize"] if step_size is None else step_size
    # fmpy accumulates time += step_size and runs while time < stop_time:
    # stop half a step early so that rounding never adds a step
    n = round((stop_time - de["startTime"]) / step_size)
    stop = de["startTime"] + (n - 0.5) * step_size
    with connectors_from_fmus() if prime_connectors else contextlib.nullcontext():
        return simulate_ssp(str(path), start_time=de["startTime"], stop_time=stop, step_size=step_size,
                            parameter_set=parameter_set(path), input=input or {})


def scheduled_inputs(scenario) -> dict:
    """``simulate_ssp``'s ``input`` argument for a Scenario's time-varying inputs: {connector: f(t)}.

    Each f is the master's rule of a piecewise-constant input (``system.scenario.value_at``).
    """
    from system.scenario import schedule, value_at

    _, schedules = split_settings(scenario)
    return {full.replace(".", "_"): functools.partial(value_at, schedule(pts))
            for full, pts in schedules.items()}
