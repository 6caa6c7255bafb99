"""The closed loop as one FMU, ``MaglevClosedLoop.fmu``, made with ``fmpy.container_fmu``.

Any FMI 2.0 co-simulation host loads it as one FMU. Inside, fmpy's container
(a compiled library, ``binaries/<platform>/container_fmu``, configured by
``resources/container.json``) instantiates the three FMUs extracted under
``resources/<FMU>/`` and wires them as ``system.wiring.CONNECTIONS`` says.

What the container (fmpy 0.3.32) does, read in its source and checked here:

- At instantiation it sets every container variable that has a start value
  (``setStartValues``): those are the defaults of this FMU, the experiment's
  settings (``build_fmu.ssp.experiment()``: the demo experiment) and the
  components' own defaults for the rest of their parameters, among them
  ``controller.delay_steps`` = -1 (auto).
- exitInitializationMode first copies every connection (the components'
  values in initialisation mode, i.e. their start values), then exits the
  components' initialisation.
- doStep(t, h) needs h to be a whole multiple of the fixed step (the
  controller's Ts) and t equal to its own clock (start + n * step); each
  fixed step calls doStep on every component with the same inputs, then
  copies every connection: Jacobi, so the voltages act one sample late; the
  controller's default delay_steps, -1 (auto), finds that from its
  measurements (an explicit 1 would lose the magnet under a host that
  steps the container's components Gauss-Seidel).
- Its value reference 0 is the time: the model description lists a
  variable ``time`` first. Variable k (k >= 1) of the model description is
  entry k - 1 of the configuration's variables.
- Connections must name the container's type names (``Float64``; the FMI 2
  name ``Real`` is refused with "unknown variant 'Real'"), so the
  connection's variables are copies with that type.
- The container's model description is written by fmpy: it exposes every
  parameter (start = the default) and every unconnected input of the
  components, as ``<instance>.<name>``, and every output. No output depends
  on an input within a step (the components' outputs do not, and the
  container steps them before it passes anything on).
"""
from __future__ import annotations

import shutil
import tempfile
import uuid
import zipfile
from pathlib import Path

from .ssp import SI_UNITS, experiment, split_settings

CONTAINER_NAME = "MaglevClosedLoop.fmu"
MODEL_NAME = "MaglevClosedLoop"


def model_name(native=()) -> str:
    """The container's name for the FMU set whose native instances are ``native``:
    ``MaglevClosedLoop`` (none: pythonfmu), ``MaglevClosedLoopC`` (all), ...
    (``system.wiring.set_suffix``)."""
    from system.wiring import set_suffix

    return MODEL_NAME + set_suffix(native)


def _start_literal(var, value) -> str:
    if var.type == "Real":
        return repr(float(value))
    if var.type in ("Integer", "Enumeration"):
        return str(int(value))
    if var.type == "Boolean":
        return "true" if value else "false"
    return str(value)


def configuration(fmu_dir, scenario=None):
    """The fmpy ``Configuration`` of the container (not yet written) of the FMUs in ``fmu_dir``:
    a folder (the pythonfmu FMUs) or a ``system.wiring.FmuSet`` (e.g. the native set)."""
    import attrs
    from fmpy import read_model_description
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import (BaseUnit, CoSimulation, DefaultExperiment, ModelDescription,
                                        ModelVariable, Unit, Unknown)

    from system.wiring import ORDER, blocks, fmu_paths

    scenario = scenario if scenario is not None else experiment()
    constants, schedules = split_settings(scenario)
    if schedules:
        raise ValueError(f"the container's defaults cannot express time-varying inputs "
                         f"({', '.join(schedules)}): the host drives them through the container's inputs")
    paths = fmu_paths(fmu_dir)
    components, mds = {}, {}
    for inst in ORDER:
        md = read_model_description(str(paths[inst]))
        mds[inst] = md
        components[inst] = Component(name=inst, filename=paths[inst], modelDescription=md)
    variables = {inst: {v.name: v for v in md.modelVariables} for inst, md in mds.items()}
    for name in constants:
        inst, _, var = name.partition(".")
        if var not in variables.get(inst, {}):
            raise KeyError(f"{name!r}: no such variable in the FMU of {inst!r}")

    connected = {(d, dv) for _, d, pairs in blocks() for _, dv in pairs}
    time = ModelVariable(name="time", type="Real", causality="independent", variability="continuous",
                         description="simulation time (value reference 0 of the container)")
    model_vars, mappings, outputs, units = [time], {}, [], set()
    for inst in ORDER:
        for v in mds[inst].modelVariables:
            if v.causality == "input" and (inst, v.name) in connected:
                continue
            if v.causality not in ("parameter", "input", "output"):
                continue
            full = f"{inst}.{v.name}"
            # FMI 2.0 allows no `initial` on an input (fmutool -check refuses it)
            cv = ModelVariable(name=full, type=v.type, causality=v.causality, variability=v.variability,
                               initial=None if v.causality == "input" else v.initial,
                               description=v.description)
            cv.unit = v.unit
            if v.unit:
                units.add(v.unit)
            if v.causality != "output":
                cv.start = _start_literal(v, constants.get(full, v.start))
            model_vars.append(cv)
            mappings[cv] = [(components[inst], v)]
            if v.causality == "output":
                outputs.append(cv)

    connections = []
    for src, dst, pairs in blocks():
        s_vars = [variables[src][sv] for sv, _ in pairs]
        d_vars = [variables[dst][dv] for _, dv in pairs]
        for v in s_vars + d_vars:
            if v.type != "Real":
                raise ValueError(f"connection of {v.name}: only Real connections are configured")
        connections.append(Connection(components[src], [attrs.evolve(v, type="Float64") for v in s_vars],
                                      components[dst], [attrs.evolve(v, type="Float64") for v in d_vars]))

    step = scenario.step if scenario.step is not None else float(
        constants.get("controller.Ts", variables["controller"]["Ts"].start))
    guid = "{" + str(uuid.uuid4()) + "}"
    md = ModelDescription(
        fmiVersion="2.0", modelName=model_name(getattr(fmu_dir, "native", ())), instantiationToken=guid,
        description=("The maglev closed loop (plant, controller, disturbances of system/wiring.py) as one "
                     f"co-simulation FMU, made with fmpy.container_fmu; its defaults are the experiment "
                     f"{scenario.name}, stepped Jacobi-like (controller.delay_steps = "
                     f"{constants.get('controller.delay_steps', variables['controller']['delay_steps'].start)}"
                     ", -1 = auto)."),
        author="maglev-fmu project", license="MIT", generationTool="maglev-fmu build_fmu.container (fmpy.container_fmu)",
        variableNamingConvention="structured",
        defaultExperiment=DefaultExperiment(startTime=repr(float(scenario.start_time)),
                                            stopTime=repr(float(scenario.stop_time)), stepSize=repr(step)),
        coSimulation=CoSimulation(modelIdentifier="container_fmu", needsExecutionTool=True,
                                  canHandleVariableCommunicationStepSize=True, fixedInternalStepSize=step),
        unitDefinitions=[Unit(name=u, baseUnit=BaseUnit(**SI_UNITS[u])) for u in sorted(units)],
        modelVariables=model_vars,
    )
    md.outputs = [Unknown(variable=v, dependencies=[]) for v in outputs]
    # at initialisation the outputs follow from the parameters, never from an input
    params = [v for v in model_vars if v.causality == "parameter"]
    md.initialUnknowns = [Unknown(variable=v, dependencies=params) for v in outputs]
    return Configuration(parallelDoStep=False, modelDescription=md, components=list(components.values()),
                         connections=connections, variableMappings=mappings)


def notes_html(scenario, fmu_dir=None) -> str:
    """The container's own section of documentation/index.html (``fmu_dir``: the FMUs inside,
    a folder or an ``FmuSet``)."""
    import html

    from system.wiring import ORDER, fmu_paths

    constants, _ = split_settings(scenario)
    settings = ", ".join(f"{k} = {v!r}" for k, v in constants.items())
    paths = fmu_paths(fmu_dir if fmu_dir is not None else ".")
    inside = [paths[inst].stem for inst in ORDER]
    native = getattr(fmu_dir, "native", ())
    kinds = ("The nested FMUs are pythonfmu FMUs, so the host requirements above apply to the "
             "container too. In a host that is not a Python process and has no libpython "
             "preloaded, a nested FMU cannot instantiate and fmpy's container runtime then aborts "
             "the process (a panic: not yet implemented), right after the FMU's message naming "
             "the cause on stderr; there, use " + html.escape(model_name("native")) + ".fmu, the "
             "same closed loop of the native FMUs, which needs no Python (docs/hosts.md)."
             if not native else
             "The nested FMUs " + ", ".join(html.escape(paths[i].stem) for i in ORDER if i in native) +
             " are native C FMUs with linux64, aarch64-linux and win64 binaries: they need no "
             "Python (the pythonfmu requirements above apply only to a pythonfmu FMU inside, if any); "
             "on another platform rebuild each from its sources (fmpy compile) before making the "
             "container.")
    return f"""<h2>Inside</h2>
<p>A container FMU made with fmpy.container_fmu: its library (binaries/linux64, win64, darwin64:
fmpy's container_fmu) instantiates the three FMUs {html.escape(", ".join(inside))} from resources/
and wires them (gaps and currents to the controller,
voltages and disturbances to the plant). It steps them Jacobi-like with a fixed step of one
controller sample: doStep sizes must be whole multiples of it. Every parameter and every
unconnected input of the three is a variable of the container, named instance.name, and every
output is an output. The defaults are the experiment {html.escape(scenario.name)}
({html.escape(settings)}); the controller's delay_steps is its default, -1 (auto): it finds
that its voltages act one sample late under this Jacobi stepping. {kinds}</p>"""


def write_container(fmu_dir, out=None, scenario=None) -> Path:
    """Write ``MaglevClosedLoop.fmu`` from the FMUs in ``fmu_dir``; returns its path.

    ``fmu_dir`` is a folder (the pythonfmu FMUs) or a ``system.wiring.FmuSet`` (e.g.
    ``FmuSet(out, "native")``: the native FMUs, ``MaglevClosedLoopC.fmu``, made from them).
    ``out`` is the file (default: ``fmu_dir/<model_name>.fmu``),
    ``scenario`` the experiment whose settings are the defaults (default:
    ``build_fmu.ssp.experiment()``).
    """
    from fmpy.container_fmu.cli import create_container_fmu

    from system.wiring import ORDER

    from . import documentation_html

    name = model_name(getattr(fmu_dir, "native", ()))
    out = Path(out) if out is not None else Path(fmu_dir) / f"{name}.fmu"
    scenario = scenario if scenario is not None else experiment()
    config = configuration(fmu_dir, scenario)
    with tempfile.TemporaryDirectory(prefix="container_") as tmp:
        unzipdir = Path(tmp) / "unzip"
        unzipdir.mkdir()
        target = Path(tmp) / f"{name}.fmu"
        create_container_fmu(config, unzipdir, target)
        with zipfile.ZipFile(target, "a") as z:
            z.writestr("documentation/index.html", documentation_html(
                z.read("modelDescription.xml"), notes_html(scenario, fmu_dir),
                python=set(getattr(fmu_dir, "native", ())) != set(ORDER)))
        shutil.move(str(target), out)
    return out
