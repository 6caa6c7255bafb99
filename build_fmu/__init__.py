"""Build the project's FMUs from ``fmu_src`` and the ``maglev`` package.

Each FMU gets its slave script and, beside it, a package named after the
script (``<script>_lib``) holding a copy of ``maglev`` and of the generic
plumbing ``fmu_src/fmi_slave.py``. pythonfmu slaves share the host's Python
interpreter, where module names are global: with a name unique to each FMU,
two FMUs never clash, and a copy of ``maglev`` that the host has imported
never shadows the one inside an FMU.

After pythonfmu's build, ``build_fmu.model_description`` completes the
FMU's modelDescription.xml from the slave's variable table (units, min/max,
the model structure), and the documentation page is written from the
completed description and the table.
"""
from __future__ import annotations

import html
import shutil
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree

from system.wiring import DEFAULT_FMU_DIR as DEFAULT_OUT

from . import guard, model_description

ROOT = Path(__file__).resolve().parent.parent
FMU_SRC = ROOT / "fmu_src"
MODEL_PACKAGE = ROOT / "maglev"

#: FMU name -> slave script in fmu_src.
FMUS = {
    "MaglevPlant": "maglev_plant_slave.py",
    "MaglevController": "maglev_controller_slave.py",
    "LinearMotorDisturbance": "linear_motor_disturbance_slave.py",
}


#: FMU name -> extra HTML for its documentation/index.html.
NOTES = {
    "MaglevPlant": """<h2>Conventions</h2>
<p>SI units throughout. The track is above the magnet: a gap is the distance from a pole face up to
the track and shrinks when the magnet rises. F_z is positive downward (away from the track),
T_alpha and T_beta are positive in the sense of theta and phi. The outputs after doStep(t, h) are
the plant's values at t + h; none depends on an input within the step.</p>""",
    "MaglevController": """<h2>Timing</h2>
<p>doStep(t, h) samples the inputs once, at t, and outputs voltages that hold over [t, t + h]: one
controller sample per communication step, with the design discretised at h (made when the
controller first sees h, then kept). It serves steps from Ts / 10 to tau / 10 (also at most 0.01 s
and 0.5 / fc; 0.1 ms to 5 ms with the defaults); a step outside is refused with fmi2Error naming
Ts and the steps served, and a step shorter than 1e-6 Ts is a hold (no sample, the voltages
unchanged). With delay_steps = -1 (auto, the default) the controller finds from the measured coil
currents whether the host applies its voltages without delay (a Gauss-Seidel master: disturbance,
controller, plant at each communication point) or one step late (a Jacobi master: all values
exchanged, then all FMUs stepped: fmpy.ssp, fmpy's container FMU, libcosim), and switches its
design to match, bumplessly. delay_steps = 0 or 1 fixes that assumption; a setting the
measurements contradict is logged as a warning. The first sample with a measurement starts the observers at the measured gaps.
A sample with every gap at or below 0 and no current (unconnected inputs, e.g. a host that starts
its connections at 0) counts as no measurement yet: the controller holds zero voltage and waits
for the first real one.</p>""",
    "LinearMotorDisturbance": """<h2>Timing</h2>
<p>The outputs after doStep(t, h) are the disturbance's values at t + h. Every part defaults to
off: set F_step/t_step, F_amp/f_dist/t_periodic, load_mass/t_load/t_unload or the motor's speed and
ripple amplitudes to switch it on.</p>""",
}


#: The slave script pythonfmu loads: the real slave (the script from fmu_src, bundled as
#: ``<script>_lib/slave.py``) imported inside ``try``, so that a package the host lacks
#: (numpy, scipy) fails as FMI errors naming it (``fmi_slave.missing_package_slave``)
#: instead of an import error inside pythonfmu's loader, which crashes some hosts.
WRAPPER = '''"""FMU slave {name} (the model: {lib}.slave, from the project's fmu_src/{script}).

pythonfmu loads this module; a package missing in the host's Python makes
every FMI call fail with an error naming it, rather than the import.
"""
if locals() is not globals():
    # pythonfmu 0.7.0's loader runs this file once more at every fmi2Instantiate, with
    # locals of its own, and then releases this module's dict, a reference it never
    # took: one reference given back here, or the dict is freed after a few instances
    import ctypes

    ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))
    del ctypes

try:
    from {lib}.slave import {name} as Fmi2Slave
except ImportError as _error:
    from {lib}.fmi_slave import missing_package_slave

    Fmi2Slave = missing_package_slave("{name}", _error)


class {name}(Fmi2Slave):
    """{name}: see {lib}.slave."""
'''


def _stage(script: Path, stage: Path, name: str) -> tuple[Path, Path]:
    """Assemble the slave's unique library package in ``stage`` (the generic plumbing,
    the model package and the real slave) and the script pythonfmu loads beside it."""
    lib = stage / f"{script.stem}_lib"
    lib.mkdir()
    (lib / "__init__.py").write_text(f'"""Libraries of the FMU slave {script.stem}, bundled by build_fmu."""\n')
    shutil.copy2(FMU_SRC / "fmi_slave.py", lib / "fmi_slave.py")
    shutil.copytree(MODEL_PACKAGE, lib / "maglev", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(script, lib / "slave.py")
    (stage / script.name).write_text(WRAPPER.format(name=name, lib=lib.name, script=script.name))
    return stage / script.name, lib


#: What a host needs for an FMU that runs Python (pythonfmu), and for one that does not.
PYTHON_REQUIREMENTS = """<p>This FMU runs Python code through pythonfmu. It carries pythonfmu and its model, but not
Python, numpy or scipy: the host must be a Python 3 process whose environment has numpy and
scipy (fmpy, OMSimulator's Python API), or a C host started with the Python library preloaded
(LD_PRELOAD=libpython3.x.so) and PYTHONPATH pointing at such an environment.</p>"""
NO_PYTHON_REQUIREMENTS = """<p>This FMU runs no Python: every FMU inside is native C code. Any FMI 2.0
co-simulation host loads it on a platform the binaries were built for.</p>"""


def documentation_html(model_description: bytes, notes: str = "", allowed: dict | None = None,
                       python: bool = True) -> str:
    """An HTML page describing an FMU from its modelDescription.xml.

    ``notes``: extra HTML; ``allowed``: variable name -> its allowed values as
    the model's checks write them (``Var.allowed``), shown in a column
    "allowed" (none without it); ``python``: the FMU runs Python (pythonfmu) and
    the page says what the host needs for it (False: it needs no Python).
    """
    root = ElementTree.fromstring(model_description)
    name = root.get("modelName")
    rows = []
    for sv in root.find("ModelVariables"):
        typ = sv[0]
        cells = [sv.get("name"), sv.get("causality", "local"), typ.tag, typ.get("unit", ""),
                 typ.get("start", "")]
        if allowed is not None:
            cells.append(allowed.get(sv.get("name"), ""))
        cells.append(sv.get("description", ""))
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in cells) + "</tr>")
    header = ["name", "causality", "type", "unit", "start", *(["allowed"] if allowed is not None else []),
              "description"]
    de = root.find("DefaultExperiment")
    de_text = "" if de is None else ", ".join(f"{k} = {v}" for k, v in de.attrib.items())
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{html.escape(name)}</title></head>
<body>
<h1>{html.escape(name)}</h1>
<p>{html.escape(root.get("description", ""))}</p>
<p>FMI 2.0 co-simulation, generated by {html.escape(root.get("generationTool", ""))}.
Default experiment: {html.escape(de_text)}.</p>
<h2>Requirements of the host</h2>
{PYTHON_REQUIREMENTS if python else NO_PYTHON_REQUIREMENTS}
{notes}
<h2>Variables</h2>
<table border="1" cellspacing="0" cellpadding="3">
<tr>{"".join(f"<th>{h}</th>" for h in header)}</tr>
{chr(10).join(rows)}
</table>
</body></html>
"""


def build(out: Path = DEFAULT_OUT, names=None, system: bool | None = None,
          native: bool | None = None) -> dict[str, Path]:
    """Build the FMUs into ``out``; returns {name: path}.

    With ``native`` (default: when all three FMUs are built) it also writes the native C
    FMUs, FMI 2.0 and 3.0 (``build_fmu.native``: MaglevPlantC.fmu, MaglevPlantC3.fmu, ...);
    without a C compiler it says so on stderr and builds the rest.

    With ``system`` (default: when all three FMUs are built) it also writes,
    from them and ``system.wiring``, the SSP file ``MaglevSystem.ssp``
    (``build_fmu.ssp``) and the container FMU ``MaglevClosedLoop.fmu``
    (``build_fmu.container``), both with the demo experiment's settings as
    their defaults; with the native FMUs built, the same two made from them
    (``MaglevSystemC.ssp``, ``MaglevClosedLoopC.fmu``) and the SSP of the native FMI 3.0 FMUs
    (``MaglevSystemC3.ssp``).
    """
    from pythonfmu.builder import FmuBuilder

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    built = {}
    for name in names or FMUS:
        with tempfile.TemporaryDirectory(prefix=f"stage_{name}_") as tmp:
            script, lib = _stage(FMU_SRC / FMUS[name], Path(tmp), name)
            path = Path(FmuBuilder.build_FMU(script, dest=out / f"{name}.fmu", project_files=[lib],
                                             needsExecutionTool=True, canHandleVariableCommunicationStepSize=True,
                                             canGetAndSetFMUstate=True, canSerializeFMUstate=True))
            slave = model_description.slave_class(script, name)
        with zipfile.ZipFile(path) as z:
            xml = model_description.complete(z.read("modelDescription.xml"), slave.VARIABLES,
                                             slave.OUTPUT_DEPENDENCIES)
        model_description.replace_member(path, "modelDescription.xml", xml)
        with zipfile.ZipFile(path, "a") as z:
            z.writestr("documentation/index.html", documentation_html(
                xml, NOTES.get(name, ""), {v.name: v.allowed for v in slave.VARIABLES}))
        guard.install(path)
        built[name] = path
    if system is None:
        system = set(names or FMUS) == set(FMUS)
    if native is None:
        native = set(names or FMUS) == set(FMUS)
    if native:
        import sys

        from .native import NoCompiler, build_native
        try:
            built.update(build_native(out))
            from .native import write_sets
            built.update({f"FMU set {k}": v for k, v in write_sets(out).items()})
        except NoCompiler as err:
            print(f"native FMUs not built: {err}", file=sys.stderr)
    if system:
        from system.wiring import FmuSet, fmu_paths

        from .container import CONTAINER_NAME, MODEL_NAME, model_name, write_container
        from .ssp import SSP_NAME, SYSTEM_NAME, system_name, write_ssp

        built[SYSTEM_NAME] = write_ssp(out, out / SSP_NAME)
        built[MODEL_NAME] = write_container(out, out / CONTAINER_NAME)
        if native and all(f.exists() for f in fmu_paths(out, "native").values()):
            # the same made from the native FMUs: MaglevSystemC.ssp, MaglevClosedLoopC.fmu
            native_set = FmuSet(out, "native")
            built[system_name("native")] = write_ssp(native_set)
            built[model_name("native")] = write_container(native_set)
        from .ssp import SYSTEM_FMI3_NAME, native_fmi3_fmus
        if native and all(f.exists() for f in native_fmi3_fmus(out).values()):
            # the FMI 3.0 native FMUs as an SSP: MaglevSystemC3.ssp
            built[SYSTEM_FMI3_NAME] = write_ssp(out, out / f"{SYSTEM_FMI3_NAME}.ssp",
                                                fmus=native_fmi3_fmus(out))
    return built
