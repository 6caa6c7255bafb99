"""The native FMUs: the three models in C, as FMI 2.0 and FMI 3.0 co-simulation source FMUs.

``python -m build_fmu`` writes, beside the pythonfmu FMUs,

=========================  ============================  ====================================
model (pythonfmu twin)     FMI 2.0 (binaries/linux64)    FMI 3.0 (binaries/x86_64-linux)
=========================  ============================  ====================================
MaglevPlant                MaglevPlantC.fmu              MaglevPlantC3.fmu
MaglevController           MaglevControllerC.fmu         MaglevControllerC3.fmu
LinearMotorDisturbance     LinearMotorDisturbanceC.fmu   LinearMotorDisturbanceC3.fmu
=========================  ============================  ====================================

The model identifier is the file's name, so the FMI 2.0 and the FMI 3.0 version of a model
and its pythonfmu twin all load in one process.

Each FMU is a source FMU: ``sources/`` holds everything its binary is compiled from, flat (the
generic FMI layer ``native/fmi`` and the standard's headers ``native/fmi/vendor``, the model's ``config.h`` and ``model.c`` from
``native/models/<model>``, the shared physics ``native/common`` and, for the controller, the
law ``native/controller``), listed in modelDescription.xml's ``SourceFiles`` (FMI 2.0) and in
``sources/buildDescription.xml`` (FMI 3.0), so ``fmpy compile X.fmu`` rebuilds its binary for
the machine it runs on. Here the binary is compiled by the system's C compiler (``$CC``, else
``cc``, else ``gcc``); with none, ``build`` says so and writes no native FMU.

Platforms (``PLATFORMS``): every FMU carries binaries for x86_64 Linux, aarch64 Linux and x86_64
Windows (FMI 3.0: ``binaries/x86_64-linux``, ``aarch64-linux``, ``x86_64-windows``; FMI 2.0:
``linux64``, ``aarch64-linux`` as FMI 2.0.4 says for other platforms, ``win64``), the other
platforms cross-compiled from the same sources with the same flags by Debian's
``aarch64-linux-gnu-gcc`` and ``x86_64-w64-mingw32-gcc`` where they are installed
(``CROSS_TARGETS``); where one is not, the build says so once, with the package to install.

Source FMUs for any program (``stage_sources``): ``sources/`` holds no program (a file defining
``main``, the benchmark), and every external symbol of the sources but the FMI functions is
renamed to ``<model identifier>_<name>`` by a generated ``sources/<id>_symbols.h`` (read with
``nm`` from the compiled objects), which each .c file in ``sources/`` includes first; the FMI
functions take the importer's FMI2_FUNCTION_PREFIX / FMI3_FUNCTION_PREFIX.

The variables come from the model's ``config.h`` (its ``MODEL_VARIABLES`` table: the C code
and the modelDescription.xml are made from the same rows); the controller's own parameters'
rows and their range checks are generated from ``maglev.parameters`` at build time
(``build_fmu.controller_table``).
"""
from __future__ import annotations

import datetime
import functools
import html
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

ROOT = Path(__file__).resolve().parent.parent
NATIVE = ROOT / "native"
#: The FMI standard's headers (fmi2Functions.h, fmi3FunctionTypes.h, ...), kept apart from the
#: project's FMI layer: the FMUs, the FMI guard and the C hosts are compiled against these
#: (build_fmu.guard, build_fmu.c_host).
FMI_HEADERS = NATIVE / "fmi" / "vendor"

#: FMU name (the model identifier) -> (model folder, pythonfmu twin, extra source folders).
MODELS = {
    "MaglevPlantC": ("plant", "MaglevPlant", ("common",)),
    "MaglevControllerC": ("controller", "MaglevController", ("common", "controller")),
    "LinearMotorDisturbanceC": ("disturbance", "LinearMotorDisturbance", ("common",)),
}
#: Suffix of the FMI 3.0 versions' names.
FMI3_SUFFIX = "3"

#: Compiler flags of the build (C99, warnings on; -Werror with ``strict``).
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off",
          "-Wall", "-Wextra", "-Wpedantic"]

_LOG_CATEGORIES = (
    ("logEvents", "Informational messages: instantiation, initialisation, termination (only with "
                  "logging on)."),
    ("logStatusWarning", "Warnings (always logged)."),
    ("logStatusDiscard", "Discarded steps (always logged)."),
    ("logStatusError", "Errors: every refused call, naming the call and why (always logged)."),
    ("logStatusFatal", "Fatal errors (always logged)."),
    ("logAll", "All of the above."),
)


class NoCompiler(RuntimeError):
    """No C compiler on this machine: the native FMUs cannot be built here."""


@dataclass(frozen=True)
class Variable:
    """One row of a model's MODEL_VARIABLES table (native/models/<model>/config.h)."""

    name: str
    type: str            # "Real" or "Integer"
    causality: str       # "parameter", "input", "output"
    variability: str     # "fixed", "tunable", "discrete", "continuous"
    unit: str
    start: float
    min: float | None
    max: float | None
    min_exclusive: bool
    max_exclusive: bool
    description: str
    value_reference: int


@dataclass(frozen=True)
class Clock:
    """A model's periodic input clock (MODEL_CLOCK in config.h; FMI 3.0 only): its name, the Real
    parameter that is its interval, its description."""

    name: str
    interval: str
    description: str


@dataclass(frozen=True)
class ModelConfig:
    """What config.h says about a model."""

    name: str
    description: str
    guid: str
    token: str
    variables: tuple
    clock: Clock | None = None


def _c_args(text: str) -> list[str]:
    """Split the arguments of one X(...) row at top-level commas (strings may hold commas)."""
    args, cur, in_str, esc = [], "", False, False
    for ch in text:
        if in_str:
            cur += ch
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str, cur = True, cur + ch
        elif ch == ",":
            args.append(cur.strip())
            cur = ""
        else:
            cur += ch
    args.append(cur.strip())
    return args


def _c_string(token: str) -> str:
    if not (token.startswith('"') and token.endswith('"')):
        raise ValueError(f"not a C string literal: {token}")
    return bytes(token[1:-1], "utf-8").decode("unicode_escape")


def _c_number(token: str) -> float | None:
    token = token.strip()
    if token in ("INFINITY", "-INFINITY"):
        return None
    return float(token)


def _expand_tables(text: str, model: str) -> str:
    """config.h's text with each line ``NAME(X) \\`` replaced by the rows of ``#define NAME(X)``
    in a header beside it (a generated table: ``build_fmu.controller_table``)."""
    folder = NATIVE / "models" / model

    def rows(m):
        name = m.group(1)
        for header in sorted(folder.glob("*.h")):
            d = re.search(rf"^#define {name}\(X\) \\\n((?:.*\\\n)*.*)$", header.read_text(encoding="utf-8"),
                          re.M)
            if d:
                return d.group(1).rstrip("\n") + (" \\" if m.group(2) else "")
        raise ValueError(f"native/models/{model}: no header defines the table {name}(X)")
    return re.sub(r"^\s*(MGL_\w+)\(X\)\s*(\\?)\s*$", rows, text, flags=re.M)


def read_config(model: str) -> ModelConfig:
    """Parse ``native/models/<model>/config.h``: identity and the variable table."""
    text = (NATIVE / "models" / model / "config.h").read_text(encoding="utf-8")

    def define(name):
        m = re.search(rf'#define {name} (".*")\s*$', text, re.M)
        if not m:
            raise ValueError(f"native/models/{model}/config.h defines no {name}")
        return _c_string(m.group(1))

    rows = re.findall(r"^\s*X\((.*)\)\s*\\?\s*$", _expand_tables(text, model), re.M)
    variables = []
    for vr, row in enumerate(rows):
        a = _c_args(row)
        if len(a) != 10:
            raise ValueError(f"config.h of {model}: row {row!r} has {len(a)} fields, not 10")
        variables.append(Variable(
            name=a[0], type={"REAL": "Real", "INTEGER": "Integer"}[a[1]], causality=a[2].lower(),
            variability=a[3].lower(), unit=_c_string(a[4]), start=float(a[5]), min=_c_number(a[6]),
            max=_c_number(a[7]), min_exclusive="FMU_MIN_EXCLUSIVE" in a[8],
            max_exclusive="FMU_MAX_EXCLUSIVE" in a[8], description=_c_string(a[9]),
            value_reference=vr))
    clock = None
    m = re.search(r"^#define MODEL_CLOCK\(X\) X\((.*)\)\s*$", text, re.M)
    if m:
        name, interval, desc = _c_args(m.group(1))
        if not any(v.name == interval and v.type == "Real" and v.causality == "parameter" for v in variables):
            raise ValueError(f"config.h of {model}: the interval {interval} of clock {name} is not a Real parameter")
        clock = Clock(name, interval, _c_string(desc))
    return ModelConfig(define("MODEL_NAME"), define("MODEL_DESCRIPTION"), define("MODEL_GUID"),
                       define("MODEL_TOKEN"), tuple(variables), clock)


def is_program(path: Path) -> bool:
    """Whether a C file defines ``main``: a program (a benchmark), not part of any FMU's library."""
    return path.suffix == ".c" and re.search(r"^\s*int\s+main\s*\(", path.read_text(encoding="utf-8"), re.M) is not None


def source_files(model: str, fmi_version: int) -> list[Path]:
    """The files a model's FMU is compiled from (sources/ holds them flat): the generic FMI layer,
    the model's folder and its extra folders; a file there that defines ``main`` (a benchmark,
    e.g. ``native/controller/bench_controller.c``) is a program of its own and is left out."""
    folder, _, extra = next(v for v in MODELS.values() if v[0] == model)
    fmi = NATIVE / "fmi"
    files = [fmi / "fmu_core.h", fmi / "fmu_core.c", fmi / f"fmi{fmi_version}Functions.c",
             *(FMI_HEADERS / f"fmi{fmi_version}{h}.h" for h in ("Functions", "FunctionTypes"))]
    files.append(FMI_HEADERS / ("fmi2TypesPlatform.h" if fmi_version == 2 else "fmi3PlatformTypes.h"))
    files += sorted((NATIVE / "models" / folder).glob("*.[ch]"))
    for d in extra:
        files += sorted((NATIVE / d).glob("*.[ch]"))
    files = [f for f in files if not is_program(f)]
    names = [f.name for f in files]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"source files of {model} share names (sources/ is flat): {sorted(dup)}")
    return files


def fmi_function_names(fmi_version: int) -> set[str]:
    """The FMI functions of a version, as its header names them (``#define fmi2DoStep
    fmi2FullName(fmi2DoStep)``): these carry the importer's FMI2_FUNCTION_PREFIX or
    FMI3_FUNCTION_PREFIX, not the FMU's own symbol prefix."""
    header = next(f for f in source_files("plant", fmi_version) if f.name == f"fmi{fmi_version}Functions.h")
    return set(re.findall(rf"^\s*#\s*define\s+(fmi{fmi_version}\w+)\s+fmi{fmi_version}FullName\(",
                          header.read_text(encoding="utf-8"), re.M))


def symbols_header_name(identifier: str) -> str:
    """The generated header, in sources/, that gives every external symbol of the FMU's sources
    but the FMI functions the FMU's prefix (``build_fmu.native.stage_sources``)."""
    return f"{identifier}_symbols.h"


def _nm(cc: str) -> str:
    for cand in (os.environ.get("NM"), "nm"):
        if cand and shutil.which(cand):
            return cand
    r = subprocess.run([*cc.split(), "-print-prog-name=nm"], capture_output=True, text=True)
    name = r.stdout.strip()
    if r.returncode == 0 and name and shutil.which(name):
        return name
    raise NoCompiler(f"no nm (binutils) beside {cc}: the native FMUs' symbol prefixes are read from their "
                     f"objects with it (apt-get install binutils)")


def external_symbols(objects, cc: str = "cc") -> dict[str, set[str]]:
    """{object file name: the external symbols it defines} (``nm -A -g --defined-only -P``)."""
    objects = [str(o) for o in objects]
    r = subprocess.run([_nm(cc), "-A", "-g", "--defined-only", "-P", *objects], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"nm failed:\n{r.stderr}")
    out = {Path(o).name: set() for o in objects}
    for line in r.stdout.splitlines():
        where, _, rest = line.rpartition(": ")
        parts = rest.split()
        if where and len(parts) >= 2 and parts[1] not in "Uuvw":
            out.setdefault(Path(where).name, set()).add(parts[0])
    return out


def symbols_header(identifier: str, symbols) -> str:
    """The text of ``<identifier>_symbols.h``: each symbol renamed to ``<identifier>_<symbol>``."""
    guard = re.sub(r"\W", "_", symbols_header_name(identifier))
    lines = [f"/* {symbols_header_name(identifier)}: generated by build_fmu.native; do not edit.",
             " *",
             f" * Every external symbol of this FMU's sources but the FMI functions carries the prefix {identifier}_,",
             " * so the sources of several FMUs link into one program (each FMU's FMI functions then with its",
             " * own FMI2_FUNCTION_PREFIX or FMI3_FUNCTION_PREFIX). Each .c file of sources/ includes this header",
             " * first. The list is read with nm from the objects the sources compile to (build_fmu.native). */",
             f"#ifndef {guard}", f"#define {guard}"]
    lines += [f"#define {s} {identifier}_{s}" for s in sorted(symbols)]
    lines += [f"#endif", ""]
    return "\n".join(lines)


#: The line each .c file of sources/ starts with.
_INCLUDE_SYMBOLS = '#include "{header}" /* added by build_fmu.native: the FMU\'s symbol prefix */\n'


def stage_sources(model: str, fmi_version: int, identifier: str, dest: Path, cc: str | None = None,
                  extra_defines=()) -> list[Path]:
    """Write the FMU's ``sources/`` to ``dest`` and return its files (as ``sources/`` lists them).

    The files of ``source_files(model, fmi_version)``, each .c file with one line added in front,
    which includes ``<identifier>_symbols.h``; that header, generated here, renames every external
    symbol the sources define (read by ``nm`` from their objects, compiled once by ``cc``) but the
    FMI functions to ``<identifier>_<symbol>``. So a function added to ``native/`` later is
    prefixed too, and no file of ``native/`` names a prefix.
    """
    cc = _need_compiler(cc)
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    files = source_files(model, fmi_version)
    for f in files:
        shutil.copy2(f, dest / f.name)
    with tempfile.TemporaryDirectory(prefix=f"symbols_{identifier}_") as tmp:
        cs = [f.name for f in files if f.suffix == ".c"]
        _run([*cc.split(), "-std=c99", "-O0", "-c", *(f"-D{d}" for d in extra_defines),
              *(str(dest / n) for n in cs)], f"{identifier} (its symbols)", cwd=tmp)
        found = external_symbols([Path(tmp) / (n[:-2] + ".o") for n in cs], cc)
    symbols = set().union(*found.values()) - fmi_function_names(fmi_version)
    header = symbols_header_name(identifier)
    (dest / header).write_text(symbols_header(identifier, symbols), encoding="utf-8")
    for n in cs:
        text = (dest / n).read_text(encoding="utf-8")
        (dest / n).write_text(_INCLUDE_SYMBOLS.format(header=header) + text, encoding="utf-8")
    return [dest / f.name for f in files] + [dest / header]


def _num(x: float, integer: bool = False) -> str:
    return str(int(x)) if integer else repr(float(x))


def _attrs(**kw) -> str:
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in kw.items() if v is not None)


def _range_attrs(v: Variable) -> dict:
    """min and max as FMI declares them, inclusive: an exclusive lower end (FMU_MIN_EXCLUSIVE) is
    declared as the next double above it, an exclusive upper one (FMU_MAX_EXCLUSIVE) as the next
    below it, as the pythonfmu twins declare them (maglev.metadata's Param.fmi_min, fmi_max)."""
    integer = v.type == "Integer"
    out = {}
    if v.min is not None:
        low = math.nextafter(v.min, math.inf) if v.min_exclusive and not integer else v.min
        out["min"] = _num(low, integer)
    if v.max is not None:
        high = math.nextafter(v.max, -math.inf) if v.max_exclusive and not integer else v.max
        out["max"] = _num(high, integer)
    return out


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def model_description_fmi2(cfg: ModelConfig, identifier: str, sources: list[str]) -> str:
    """modelDescription.xml of the FMI 2.0 co-simulation FMU."""
    units = sorted({v.unit for v in cfg.variables if v.type == "Real" and v.unit})
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0"{_attrs(modelName=identifier, guid=cfg.guid, description=cfg.description, author="maglev-fmu project", license="MIT", generationTool="maglev-fmu build_fmu.native", generationDateAndTime=_now(), variableNamingConvention="structured", numberOfEventIndicators="0")}>',
             f'  <CoSimulation{_attrs(modelIdentifier=identifier, needsExecutionTool="false", canHandleVariableCommunicationStepSize="true", canInterpolateInputs="false", maxOutputDerivativeOrder="0", canRunAsynchronuously="false", canBeInstantiatedOnlyOncePerProcess="false", canNotUseMemoryManagementFunctions="true", canGetAndSetFMUstate="true", canSerializeFMUstate="true", providesDirectionalDerivative="false")}>',
             "    <SourceFiles>", *(f"      <File{_attrs(name=s)}/>" for s in sources if s.endswith(".c")),
             "    </SourceFiles>", "  </CoSimulation>", "  <UnitDefinitions>",
             *(f"    <Unit{_attrs(name=u)}/>" for u in units), "  </UnitDefinitions>", "  <LogCategories>",
             *(f"    <Category{_attrs(name=n, description=d)}/>" for n, d in _LOG_CATEGORIES),
             "  </LogCategories>",
             '  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.001"/>', "  <ModelVariables>"]
    for v in cfg.variables:
        initial = "calculated" if v.causality == "output" else None
        lines.append(f"    <ScalarVariable{_attrs(name=v.name, valueReference=v.value_reference, description=v.description, causality=v.causality, variability=v.variability, initial=initial)}>")
        typ = {"start": None if v.causality == "output" else _num(v.start, v.type == "Integer")}
        if v.type == "Real" and v.unit:
            typ["unit"] = v.unit
        typ.update(_range_attrs(v))
        lines.append(f"      <{v.type}{_attrs(**typ)}/>")
        lines.append("    </ScalarVariable>")
    outputs = [i + 1 for i, v in enumerate(cfg.variables) if v.causality == "output"]
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>",
              *(f'      <Unknown index="{i}" dependencies=""/>' for i in outputs), "    </Outputs>",
              "    <InitialUnknowns>", *(f'      <Unknown index="{i}"/>' for i in outputs),
              "    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def model_description_fmi3(cfg: ModelConfig, identifier: str, countdown: bool = False) -> str:
    """modelDescription.xml of the FMI 3.0 co-simulation FMU (``time`` is value reference N).

    A model with a clock (``cfg.clock``) has Event Mode and declares it as a periodic input
    clock (value reference N + 1, ``intervalVariability="fixed"``, its interval the start value
    of its interval parameter, which a host may set as it sets that parameter), and every
    output as discrete and clocked by it.
    """
    units = sorted({v.unit for v in cfg.variables if v.type == "Real" and v.unit} | {"s"})
    clock = cfg.clock
    clock_vr = len(cfg.variables) + 1
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="3.0"{_attrs(modelName=identifier, instantiationToken=cfg.token, description=cfg.description, author="maglev-fmu project", license="MIT", generationTool="maglev-fmu build_fmu.native", generationDateAndTime=_now(), variableNamingConvention="structured")}>',
             f'  <CoSimulation{_attrs(modelIdentifier=identifier, needsExecutionTool="false", canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUState="true", canSerializeFMUState="true", providesDirectionalDerivatives="false", providesAdjointDerivatives="false", providesPerElementDependencies="false", canHandleVariableCommunicationStepSize="true", maxOutputDerivativeOrder="0", providesIntermediateUpdate="false", mightReturnEarlyFromDoStep="false", canReturnEarlyAfterIntermediateUpdate="false", hasEventMode="true" if clock else "false", providesEvaluateDiscreteStates="false")}/>',
             "  <UnitDefinitions>", *(f"    <Unit{_attrs(name=u)}/>" for u in units), "  </UnitDefinitions>",
             "  <LogCategories>",
             *(f"    <Category{_attrs(name=n, description=d)}/>" for n, d in _LOG_CATEGORIES),
             "  </LogCategories>",
             '  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.001"/>', "  <ModelVariables>",
             f'    <Float64{_attrs(name="time", valueReference=len(cfg.variables), causality="independent", variability="continuous", unit="s", description="simulation time")}/>']
    if clock:
        interval = next(v for v in cfg.variables if v.name == clock.interval)
        # countdown (the FMU announces each tick, Ts ahead; compiled with FMU_CLOCK_COUNTDOWN): the
        # clock kind fmu-manipulation-toolbox 2.0's container schedules (docs/fmi3.md)
        timing = dict(intervalVariability="countdown") if countdown else \
            dict(intervalVariability="fixed", intervalDecimal=_num(interval.start))
        description = clock.description if not countdown else (
            f"{clock.description}; this build (FMU_CLOCK_COUNTDOWN) declares it a countdown clock: the FMU "
            f"announces each tick, {clock.interval} ahead, the first one {clock.interval} after the start time")
        lines.append(f'    <Clock{_attrs(name=clock.name, valueReference=clock_vr, description=description, causality="input", variability="discrete", **timing)}/>')
    for v in cfg.variables:
        tag = "Float64" if v.type == "Real" else "Int32"
        clocked = clock is not None and v.causality == "output"
        a = dict(name=v.name, valueReference=v.value_reference, description=v.description,
                 causality=v.causality, variability="discrete" if clocked else v.variability,
                 clocks=clock_vr if clocked else None,
                 initial="calculated" if v.causality == "output" else None,
                 start=None if v.causality == "output" else _num(v.start, v.type == "Integer"),
                 unit=v.unit if v.type == "Real" and v.unit else None, **_range_attrs(v))
        lines.append(f"    <{tag}{_attrs(**a)}/>")
    outputs = [v.value_reference for v in cfg.variables if v.causality == "output"]
    lines += ["  </ModelVariables>", "  <ModelStructure>",
              *(f'    <Output valueReference="{r}" dependencies=""/>' for r in outputs),
              # clocked outputs are set at the first tick, not initial unknowns (optional in FMI 3.0)
              *(f'    <InitialUnknown valueReference="{r}"/>' for r in (outputs if clock is None else ())),
              "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def build_description(identifier: str, sources: list[str], defines=()) -> str:
    """sources/buildDescription.xml of an FMI 3.0 source FMU (``defines``: preprocessor names)."""
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>', '<fmiBuildDescription fmiVersion="3.0">',
        f"  <BuildConfiguration{_attrs(modelIdentifier=identifier, description='the FMU as a shared library; all sources are in sources/ (flat, no include directories needed)')}>",
        '    <SourceFileSet language="C99">',
        *(f"      <SourceFile{_attrs(name=s)}/>" for s in sources if s.endswith(".c")),
        *(f"      <PreprocessorDefinition{_attrs(name=d)}/>" for d in defines),
        "    </SourceFileSet>", "  </BuildConfiguration>", "</fmiBuildDescription>", ""])


def clock_section(cfg: ModelConfig, countdown: bool = False) -> str:
    """documentation/index.html's section on the clock of an FMI 3.0 FMU ("" without one)."""
    if cfg.clock is None:
        return ""
    c = cfg.clock
    if countdown:
        return f"""<h2>Clock</h2>
<p>{html.escape(c.name)} (value reference {len(cfg.variables) + 1}) is a countdown input clock (this build defines
FMU_CLOCK_COUNTDOWN); every output is clocked by it. The FMU announces each tick with fmi3GetIntervalDecimal
(the time to it, fmi3IntervalChanged once, then fmi3IntervalUnchanged): after the initialisation the first, one
{html.escape(c.interval)} after the start time, and after each tick the next, {html.escape(c.interval)} on. A host
that instantiates the FMU with eventModeUsed = true ticks it there: Event Mode, fmi3SetClock,
fmi3UpdateDiscreteStates (the model samples), fmi3EnterStepMode; fmi3DoStep may not pass an announced tick that
was not activated. Without eventModeUsed the model samples at every fmi3DoStep, as the FMI 2.0 version does.</p>
"""
    return f"""<h2>Clock</h2>
<p>{html.escape(c.name)} (value reference {len(cfg.variables) + 1}) is a periodic input clock whose interval is the
parameter {html.escape(c.interval)} (intervalVariability fixed, first tick at the start time); every output is
clocked by it. A host that instantiates the FMU with eventModeUsed = true ticks it at each multiple of
{html.escape(c.interval)}: Event Mode, fmi3SetClock, fmi3UpdateDiscreteStates (the model samples), fmi3EnterStepMode;
fmi3DoStep then only advances the time and may not pass a tick that was not activated. Set the interval as
{html.escape(c.interval)} is set (fmi3SetFloat64, or fmi3SetIntervalDecimal, which must then agree with it). Without
eventModeUsed the model samples at every fmi3DoStep, as the FMI 2.0 version does.</p>
"""


def documentation(cfg: ModelConfig, identifier: str, twin: str, fmi_version: int, countdown: bool = False) -> str:
    """documentation/index.html: what the FMU is and its variables."""
    rows = "\n".join(
        "<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in (
            v.name, v.causality, v.type, v.unit, "" if v.causality == "output" else _num(v.start, v.type == "Integer"),
            "" if v.min is None else f"{'>' if v.min_exclusive else '>='} {v.min:g}",
            "" if v.max is None else f"{'<' if v.max_exclusive else '<='} {v.max:g}", v.description))
        + "</tr>" for v in cfg.variables)
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{html.escape(identifier)}</title></head>
<body>
<h1>{html.escape(identifier)}</h1>
<p>{html.escape(cfg.description)}</p>
<p>FMI {fmi_version}.0 co-simulation, native C (no Python at run time): the same variables, units,
start values and behaviour as the pythonfmu FMU {html.escape(twin)}, with its own model identifier and
instantiation token, so both load in one process. It supports getting, setting and serialising its
FMU state (the whole state, parameters included), reset and any number of instances.</p>
<h2>Binaries</h2>
<p>Binaries for x86_64 Linux, aarch64 Linux and x86_64 Windows ({"linux64, aarch64-linux, win64" if fmi_version == 2 else "x86_64-linux, aarch64-linux, x86_64-windows"}),
where the build had their compilers. The FMU carries its C sources (sources/, listed in {"modelDescription.xml" if fmi_version == 2 else "sources/buildDescription.xml"}):
for another platform, build its binary with <code>fmpy compile {html.escape(identifier)}.fmu</code> (CMake and a C compiler).
The sources also compile into one program with other FMUs: the FMI functions take {"FMI2_FUNCTION_PREFIX" if fmi_version == 2 else "FMI3_FUNCTION_PREFIX"},
every other external symbol carries the prefix {html.escape(identifier)}_ (sources/{html.escape(identifier)}_symbols.h).</p>
{clock_section(cfg, countdown) if fmi_version == 3 else ""}<h2>Errors</h2>
<p>Every refused call returns an error status and logs, whatever the logging setting, which call was
refused and why (the state it was called in, the variable and its allowed range). Ranges (min/max) are
checked when a value is set.</p>
<h2>Variables</h2>
<table border="1" cellspacing="0" cellpadding="3">
<tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>
{rows}
</table>
</body></html>
"""


def find_compiler() -> str | None:
    """The C compiler: $CC, else cc, else gcc (None if there is none)."""
    for cand in (os.environ.get("CC"), "cc", "gcc"):
        if cand and shutil.which(cand.split()[0]):
            return cand
    return None


def _platform(fmi_version: int) -> tuple[str, str]:
    """(binaries/ folder, shared library suffix) of this machine, as fmpy names them."""
    import fmpy
    folder = fmpy.platform if fmi_version == 2 else fmpy.platform_tuple
    suffix = {"Linux": ".so", "Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")
    return folder, suffix


def _run(cmd, what: str, cwd=None) -> str:
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if r.returncode != 0:
        raise RuntimeError(f"compiling {what} failed:\n{' '.join(cmd)}\n{r.stdout}{r.stderr}")
    return r.stderr.strip()


def _need_compiler(cc: str | None) -> str:
    cc = cc or find_compiler()
    if cc is None:
        raise NoCompiler("no C compiler found ($CC, cc, gcc): the native FMUs (MaglevPlantC.fmu, ...) "
                         "need one to compile their binaries; install one (e.g. apt install gcc) and "
                         "run python -m build_fmu again. The pythonfmu FMUs are built all the same.")
    return cc


def compile_binary(sources: list[Path], out: Path, cc: str | None = None, strict: bool = False,
                   extra_flags=()) -> str:
    """Compile ``sources`` into the shared library ``out``; returns the compiler's warnings.

    The sources are compiled from a flat copy, as ``fmpy compile`` compiles them from sources/.
    Raises ``NoCompiler`` without a compiler, ``RuntimeError`` (with the compiler's output) if
    the compilation fails (with ``strict``: on any warning too).
    """
    cc = _need_compiler(cc)
    with tempfile.TemporaryDirectory(prefix="native_src_") as tmp:
        for f in sources:
            shutil.copy2(f, Path(tmp) / f.name)
        cmd = [*cc.split(), *CFLAGS, *(["-Werror"] if strict else []), *extra_flags, "-o", str(out),
               *sorted(str(Path(tmp) / f.name) for f in sources if f.suffix == ".c"), "-lm"]
        return _run(cmd, out.name)


@dataclass(frozen=True)
class Platform:
    """A platform the native FMUs carry a binary for."""

    tuple: str          # FMI 3.0 platform tuple: binaries/<tuple>/ of the FMI 3.0 FMUs
    fmi2: str           # binaries/<fmi2>/ of the FMI 2.0 FMUs
    suffix: str         # of the shared library
    flags: tuple = ()   # compiler flags besides CFLAGS


#: The platforms of the native FMUs, by FMI 3.0 platform tuple. FMI 2.0 names x86_64 Linux
#: ``linux64`` and x86_64 Windows ``win64``; for any other platform FMI 2.0.4 (section 2.3, "FMU
#: Distribution") says to use the FMI 3.0 platform tuple: ``binaries/aarch64-linux/`` in the FMI 2.0
#: FMUs too. Windows: mingw-w64's C99 printf family (``__USE_MINGW_ANSI_STDIO``: msvcrt's knows no
#: ``%zu``) and libgcc linked in, so the DLL imports only KERNEL32.dll and msvcrt.dll; stripped (its
#: exports are the FMI functions; the COFF symbol table serves no loader); no format
#: warnings there: mingw's gcc checks ``format(printf, ...)`` against msvcrt's printf, not the C99
#: one the DLL calls, and the Linux builds of the same sources check the formats.
PLATFORMS = {
    "x86_64-linux": Platform("x86_64-linux", "linux64", ".so"),
    "aarch64-linux": Platform("aarch64-linux", "aarch64-linux", ".so"),
    "x86_64-windows": Platform("x86_64-windows", "win64", ".dll",
                               ("-static-libgcc", "-s", "-D__USE_MINGW_ANSI_STDIO=1", "-Wno-format")),
}

#: The cross compilers of the platforms other than the machine's own: {tuple: (compiler, the
#: Debian packages that bring it)}. ``$CC_<tuple>`` (e.g. ``CC_x86_64_windows``) names another
#: compiler for a tuple.
CROSS_TARGETS = {
    "x86_64-linux": ("x86_64-linux-gnu-gcc", "gcc-x86-64-linux-gnu libc6-dev-amd64-cross"),
    "aarch64-linux": ("aarch64-linux-gnu-gcc", "gcc-aarch64-linux-gnu libc6-dev-arm64-cross"),
    "x86_64-windows": ("x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64"),
}


def own_platform() -> Platform:
    """This machine's platform (as fmpy names it), which the system's C compiler builds for."""
    folder, suffix = _platform(3)
    return PLATFORMS.get(folder) or Platform(folder, _platform(2)[0], suffix)


def _folders(tup: str) -> str:
    p = PLATFORMS[tup]
    return f"binaries/{p.tuple}" + (f" (FMI 3.0) and binaries/{p.fmi2} (FMI 2.0)" if p.fmi2 != p.tuple else "")


@functools.lru_cache(maxsize=None)
def cross_compilers() -> dict[str, str]:
    """{platform tuple: cross compiler} of the ``CROSS_TARGETS`` that can be built here.

    A target whose compiler is missing is skipped, and the first call says so on stderr, with the
    packages that bring it; the machine's own platform needs no cross compiler and is skipped too.
    """
    own = own_platform().tuple
    found = {}
    for target, (default, packages) in CROSS_TARGETS.items():
        cc = os.environ.get("CC_" + target.replace("-", "_"), default)
        if target == own:
            continue
        if shutil.which(cc.split()[0]):
            found[target] = cc
        else:
            print(f"no {cc}: the native FMUs carry no {_folders(target)} (on Debian: apt-get install "
                  f"{packages}; elsewhere set CC_{target.replace('-', '_')} to a compiler for {target}, or "
                  f"compile the FMU's sources/ on that platform: docs/native-platforms.md)", file=sys.stderr)
    return found


def compile_staged(files: list[Path], out: Path, cc: str, platform_: Platform, strict: bool = False,
                   extra_flags=()) -> str:
    """Compile the staged sources ``files`` (``stage_sources``: all in one folder, as in sources/)
    for ``platform_`` with ``cc`` into the shared library ``out``; returns the compiler's warnings."""
    folder = Path(files[0]).parent
    cmd = [*cc.split(), *CFLAGS, *platform_.flags, *(["-Werror"] if strict else []), *extra_flags,
           "-o", str(out), *(f.name for f in files if f.suffix == ".c"), "-lm"]
    return _run(cmd, f"{out.name} for {platform_.tuple}", cwd=folder)


def build_binaries(files: list[Path], identifier: str, where: Path, cc: str, strict: bool = False,
                   extra_flags=()) -> tuple[dict[str, Path], str]:
    """The FMU's binaries for this machine (``cc``) and each platform of ``cross_compilers()``,
    from its staged sources: ({platform tuple: library}, warnings). A cross compilation that fails
    is said on stderr and skipped (with ``strict``: raised, as any warning is)."""
    own = own_platform()
    libs, warnings = {}, []
    for tup, tcc in [(own.tuple, cc), *cross_compilers().items()]:
        plat = PLATFORMS.get(tup, own)
        (where / tup).mkdir(parents=True, exist_ok=True)
        lib = where / tup / f"{identifier}{plat.suffix}"
        try:
            w = compile_staged(files, lib, tcc, plat, strict, extra_flags)
        except RuntimeError as err:     # e.g. a cross compiler without its C library
            if strict or tup == own.tuple:
                raise
            print(f"{identifier}.fmu carries no {_folders(tup)}: {err}", file=sys.stderr)
            continue
        if w:
            warnings.append(f"{tup}:\n{w}")
        libs[tup] = lib
    return libs, "\n".join(warnings)


def _write_fmu(path: Path, cfg: ModelConfig, identifier: str, twin: str, fmi_version: int,
               files: list[Path], lib, countdown: bool = False) -> None:
    """Write the FMU; ``lib`` is this machine's library, or {platform tuple: library}."""
    libs = lib if isinstance(lib, dict) else {own_platform().tuple: lib}
    names = [f.name for f in files]
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        if fmi_version == 2:
            z.writestr("modelDescription.xml", model_description_fmi2(cfg, identifier, names))
        else:
            z.writestr("modelDescription.xml", model_description_fmi3(cfg, identifier, countdown))
            z.writestr("sources/buildDescription.xml",
                       build_description(identifier, names, ("FMU_CLOCK_COUNTDOWN",) if countdown else ()))
        for tup, f in sorted(libs.items()):
            plat = PLATFORMS.get(tup) or own_platform()
            z.write(f, f"binaries/{plat.tuple if fmi_version == 3 else plat.fmi2}/{identifier}{plat.suffix}")
        for f in files:
            z.write(f, f"sources/{f.name}")
        z.writestr("documentation/index.html", documentation(cfg, identifier, twin, fmi_version, countdown))


def _build_models(items, out_dir: Path, cc: str, strict: bool = False) -> list[Path]:
    """Build the FMUs ``items`` ([(FMU name, FMI version)]) into ``out_dir``: each version's sources
    staged (``stage_sources``: its own symbol prefix, the model identifier), then compiled for this
    machine and every platform of ``cross_compilers()``, all compilations in parallel."""
    own = own_platform()
    targets = [(own.tuple, cc), *cross_compilers().items()]
    workers = max(1, os.cpu_count() or 1)
    with tempfile.TemporaryDirectory(prefix="native_") as tmp, ThreadPoolExecutor(max_workers=workers) as pool:
        tmp = Path(tmp)
        ids = {(n, v): n if v == 2 else n + FMI3_SUFFIX for n, v in items}
        staged = dict(zip(items, pool.map(
            lambda it: stage_sources(MODELS[it[0]][0], it[1], ids[it], tmp / ids[it] / "sources", cc), items)))

        def compile_one(job):
            item, (tup, tcc) = job
            plat = PLATFORMS.get(tup, own)
            lib = tmp / ids[item] / tup / f"{ids[item]}{plat.suffix}"
            lib.parent.mkdir(parents=True, exist_ok=True)
            try:
                return job, lib, compile_staged(staged[item], lib, tcc, plat, strict), None
            except RuntimeError as err:     # e.g. a cross compiler without its C library
                if strict or tup == own.tuple:
                    raise
                return job, None, "", err
        jobs = [(it, t) for it in items for t in targets]
        libs, warnings = {it: {} for it in items}, []
        for (item, (tup, _)), lib, w, err in pool.map(compile_one, jobs):
            if err is not None:
                print(f"{ids[item]}.fmu carries no {_folders(tup)}: {err}", file=sys.stderr)
                continue
            libs[item][tup] = lib
            if w:
                warnings.append(f"{ids[item]} for {tup}:\n{w}")
        out = []
        for item in items:
            name, v = item
            model, twin, _ = MODELS[name]
            path = Path(out_dir) / f"{ids[item]}.fmu"
            _write_fmu(path, read_config(model), ids[item], twin, v, staged[item], libs[item])
            out.append(path)
    if warnings:
        print("warnings compiling the native FMUs:\n" + "\n".join(warnings), file=sys.stderr)
    return out


def build_native_model(name: str, out_dir: Path, versions=(2, 3), cc: str | None = None,
                       strict: bool = False) -> list[Path]:
    """Build the FMI 2.0 and/or 3.0 FMU of one native model (``name`` a key of MODELS), for this
    machine and every platform of ``cross_compilers()``. Returns the FMUs' paths."""
    return _build_models([(name, v) for v in versions], out_dir, _need_compiler(cc), strict)


def build_countdown_controller(out_dir: Path, cc: str | None = None, strict: bool = False) -> Path:
    """The FMI 3.0 controller whose sample clock is a countdown input clock: ``MaglevControllerC3.fmu``
    in ``out_dir`` (a folder of its own: same identifier), compiled with ``FMU_CLOCK_COUNTDOWN``.

    Its ticks are those of the default build but the first (start time + k * Ts, k >= 1), each
    announced by the FMU with fmi3GetIntervalDecimal (Ts, fmi3IntervalChanged) after the
    initialisation and after each tick: the clock kind fmu-manipulation-toolbox 2.0's container
    schedules (docs/fmi3.md). Not built by default; the project's master drives the fixed clock.
    """
    cc = _need_compiler(cc)
    model, twin, _ = MODELS["MaglevControllerC"]
    identifier = "MaglevControllerC" + FMI3_SUFFIX
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    define = ("FMU_CLOCK_COUNTDOWN",)
    with tempfile.TemporaryDirectory(prefix="native_countdown_") as tmp:
        files = stage_sources(model, 3, identifier, Path(tmp) / "sources", cc, define)
        libs, warnings = build_binaries(files, identifier, Path(tmp) / "binaries", cc, strict,
                                        tuple(f"-D{d}" for d in define))
        path = out_dir / f"{identifier}.fmu"
        _write_fmu(path, read_config(model), identifier, twin, 3, files, libs, countdown=True)
    if warnings:
        print(f"warnings compiling {identifier} (countdown):\n{warnings}", file=sys.stderr)
    return path


def available_models() -> list[str]:
    """The native models whose sources are present (the controller needs native/controller)."""
    out = []
    for name, (model, _, extra) in MODELS.items():
        if (NATIVE / "models" / model / "model.c").is_file() and all((NATIVE / d).is_dir() and any((NATIVE / d).glob("*.c")) for d in extra):
            out.append(name)
    return out


def build_native(out_dir: Path, names=None, versions=(2, 3), cc: str | None = None,
                 strict: bool = False) -> dict[str, Path]:
    """Build the native FMUs into ``out_dir``; {FMU name: path}. Raises ``NoCompiler``."""
    cc = _need_compiler(cc)
    names = list(names or available_models())
    if not names:
        return {}       # no native sources here (an installed wheel carries none): nothing to build
    # the controller's parameter table and range checks, from maglev.parameters
    from .controller_table import write as write_controller_table
    write_controller_table()
    paths = _build_models([(n, v) for n in names for v in versions], out_dir, cc, strict)
    return {p.stem: p for p in paths}


def write_sets(out_dir: Path) -> dict[str, Path]:
    """Folders of FMU sets: ``<out_dir>/<set>/`` for each native set of ``system.wiring.FMU_SETS``.

    Each holds the three FMUs under the pythonfmu names the tools look for (``MaglevPlant.fmu``,
    ...), as links to (where links cannot be made: copies of) the FMUs in ``out_dir``: the
    native ones for the set's instances, the pythonfmu ones for the others. So every tool that
    takes a folder of FMUs (``--fmus``: the master, the experiments, the report, the long run,
    the benchmark, the SSP and container builders) runs a set with no option of its own:
    ``python -m cosim report --fmus build/fmus/native``.
    """
    from system.wiring import COMPONENTS, FMU_SETS, fmu_paths
    out_dir = Path(out_dir)
    made = {}
    for name, native in FMU_SETS.items():
        if not native:
            continue
        folder = out_dir / name
        folder.mkdir(exist_ok=True)
        for inst, src in fmu_paths(out_dir, native=name).items():
            link = folder / f"{COMPONENTS[inst]}.fmu"
            if link.is_symlink() or link.exists():
                link.unlink()
            try:
                link.symlink_to(Path("..") / src.name)
            except OSError:
                shutil.copy2(src, link)
        made[name] = folder
    return made

