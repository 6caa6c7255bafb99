"""Which FMUs make up the closed loop, how they are wired, in which order they step.

This is the one place the wiring of the FMU interface (``docs/interface.md``) is
written; the master, the SSP file and the container FMU are all made from it.
"""
from __future__ import annotations

import os
from pathlib import Path

#: Where ``python -m build_fmu`` writes the FMUs and the tools look for them by default.
DEFAULT_FMU_DIR = Path(__file__).resolve().parent.parent / "build" / "fmus"



def given_path(text) -> Path:
    """A path given on a command line, made absolute against the folder the command was started in.

    Every path option of the project's commands goes through this (``argparse`` ``type=``), so
    that a tool that later runs a child in another folder (the benchmark's floor build, the
    memory run) still finds ``build/fmus`` given as a relative path.
    """
    return Path(os.path.expanduser(os.fspath(text))).resolve()


#: Instance name -> FMU (model) name.
COMPONENTS = {
    "disturbance": "LinearMotorDisturbance",
    "controller": "MaglevController",
    "plant": "MaglevPlant",
}

#: Connections (source instance, source variable, destination instance, destination variable).
CONNECTIONS = (
    *(("plant", f"gap{k}", "controller", f"gap{k}") for k in range(1, 5)),
    *(("plant", f"i{k}", "controller", f"i{k}") for k in range(1, 5)),
    *(("controller", f"e{k}", "plant", f"e{k}") for k in range(1, 5)),
    *(("disturbance", n, "plant", n) for n in ("F_z", "T_alpha", "T_beta", "m_load", "x_load", "y_load")),
)

#: Gauss-Seidel order of the contract's Timing section: the voltages computed
#: from the samples at t act on the plant over [t, t + h] without delay.
ORDER = ("disturbance", "controller", "plant")


#: Suffix of a native (C) FMU's name: ``MaglevControllerC.fmu`` is ``MaglevController.fmu`` in C.
NATIVE_SUFFIX = "C"
#: Suffix after ``NATIVE_SUFFIX`` of the FMI 3.0 version of a native FMU (``MaglevControllerC3.fmu``).
FMI3_SUFFIX = "3"
#: Names of the FMU sets a tool can be asked for (``--fmus-kind``): pythonfmu, all native, or
#: one native FMU in place of its pythonfmu twin; ``native3*`` the same with the FMI 3.0 native
#: FMUs (``native3-controller``: the FMI 3.0 controller among the FMI 2.0 pythonfmu plant and
#: disturbance). Each maps to the instances that take a native FMU.
FMU_SETS = {"pythonfmu": (), "native": tuple(COMPONENTS),
            **{f"native-{inst}": (inst,) for inst in COMPONENTS},
            "native3": tuple(COMPONENTS),
            **{f"native3-{inst}": (inst,) for inst in COMPONENTS}}


class FmuSet(os.PathLike):
    """A folder of FMUs and which instances take the native FMU there: a path that says which set.

    ``FmuSet(fmu_dir, native=("controller",))`` stands wherever a tool takes ``fmu_dir`` (it is
    an ``os.PathLike`` of the folder); ``fmu_paths`` reads the selection from it, so a tool that
    passes its ``fmu_dir`` on to ``fmu_paths`` runs the chosen set with no change of its own.
    ``native`` is a collection of instance names, or a name of ``FMU_SETS``; ``fmi3``: the
    instances among them that take the FMI 3.0 native FMU (``<model>C3.fmu``), True for all
    of them; a ``native3*`` set name implies all.
    """

    def __init__(self, fmu_dir, native=(), fmi3=()):
        self.dir = Path(fmu_dir)
        self.native = native_instances(native)
        self.fmi3 = fmi3_instances(native, fmi3)

    def __fspath__(self) -> str:
        return str(self.dir)

    def __truediv__(self, other):
        return self.dir / other

    def __repr__(self) -> str:
        return f"FmuSet({str(self.dir)!r}, native={self.native!r}, fmi3={self.fmi3!r})"


def native_instances(native) -> tuple:
    """The instances named by ``native``: instance names, a name of ``FMU_SETS``, or True (all)."""
    if native is True:
        return tuple(COMPONENTS)
    if isinstance(native, str):
        if native not in FMU_SETS:
            raise ValueError(f"unknown FMU set {native!r} (allowed: {', '.join(FMU_SETS)})")
        return FMU_SETS[native]
    out = tuple(native or ())
    bad = [i for i in out if i not in COMPONENTS]
    if bad:
        raise ValueError(f"unknown instance(s) {bad} for native FMUs (allowed: {', '.join(COMPONENTS)})")
    return out


def fmi3_instances(native, fmi3=()) -> tuple:
    """The instances of ``native`` (as ``native_instances`` takes it) that take the FMI 3.0 native
    FMU: all of them for a ``native3*`` set name or ``fmi3=True``, else those named in ``fmi3``
    (each must be native)."""
    insts = native_instances(native)
    if fmi3 is True or (isinstance(native, str) and native.startswith("native3")):
        return insts
    out = tuple(fmi3 or ())
    bad = [i for i in out if i not in insts]
    if bad:
        raise ValueError(f"instance(s) {bad} cannot take an FMI 3.0 FMU: only a native FMU has one "
                         f"(native here: {', '.join(insts) or 'none'})")
    return out


def set_suffix(native, fmi3=()) -> str:
    """The suffix that names what is made of an FMU set (``MaglevSystem<suffix>.ssp``,
    ``MaglevClosedLoop<suffix>.fmu``): "" for the pythonfmu set, ``NATIVE_SUFFIX`` for the all-native
    one, ``_native-<instance>[-<instance>]`` for a mixed set; ``native`` as ``native_instances``
    takes it. With FMI 3.0 FMUs (``fmi3_instances``): ``NATIVE_SUFFIX + FMI3_SUFFIX`` for all
    native FMI 3.0, ``_native3-...`` for a mixed set of them."""
    insts = native_instances(native)
    v3 = fmi3_instances(native, fmi3)
    if not insts:
        return ""
    if v3 and set(v3) != set(insts):
        return ("_native-" + "-".join(i for i in COMPONENTS if i in insts and i not in v3) +
                "_native3-" + "-".join(i for i in COMPONENTS if i in v3))
    if set(insts) == set(COMPONENTS):
        return NATIVE_SUFFIX + (FMI3_SUFFIX if v3 else "")
    return ("_native3-" if v3 else "_native-") + "-".join(i for i in COMPONENTS if i in insts)


def fmu_paths(fmu_dir, native=None, fmi3=None) -> dict[str, Path]:
    """Instance name -> path of its FMU in ``fmu_dir``.

    ``native``: the instances that take the native FMU (``<model>C.fmu``) instead of the
    pythonfmu one - instance names, a name of ``FMU_SETS`` or True for all; ``fmi3``: those of
    them that take its FMI 3.0 version (``<model>C3.fmu``; ``fmi3_instances``). By default the
    selection of an ``FmuSet`` passed as ``fmu_dir``, else none.
    """
    if native is None:
        native = getattr(fmu_dir, "native", ())
        fmi3 = getattr(fmu_dir, "fmi3", ()) if fmi3 is None else fmi3
    v3 = fmi3_instances(native, fmi3)
    native = native_instances(native)

    def suffix(inst):
        return "" if inst not in native else NATIVE_SUFFIX + (FMI3_SUFFIX if inst in v3 else "")
    return {inst: Path(fmu_dir) / f"{model}{suffix(inst)}.fmu" for inst, model in COMPONENTS.items()}


def model_variables(fmu_dir) -> dict:
    """"instance.variable" -> fmpy ``ModelVariable`` of every variable of the FMUs in ``fmu_dir``
    (``fmu_paths``; an FMU not built is left out): the one reader of an FMU set's model
    descriptions (the app's knobs, a sweep spec's start values)."""
    from fmpy import read_model_description
    out = {}
    for inst, path in fmu_paths(fmu_dir).items():
        if path.is_file():
            for v in read_model_description(str(path)).modelVariables:
                out[f"{inst}.{v.name}"] = v
    return out


def blocks():
    """Connections grouped by (source, destination): [(src, dst, [(src_var, dst_var), ...])]."""
    groups: dict = {}
    for s, sv, d, dv in CONNECTIONS:
        groups.setdefault((s, d), []).append((sv, dv))
    return [(s, d, pairs) for (s, d), pairs in groups.items()]


def missing_fmus(fmu_dir) -> list[Path]:
    """The FMUs the master needs that are not in ``fmu_dir`` (a folder or an ``FmuSet``)."""
    return [p for p in fmu_paths(fmu_dir).values() if not p.is_file()]


def fmus_not_found(fmu_dir) -> str | None:
    """What a command line tool says when ``fmu_dir`` lacks FMUs the master needs (None if it
    has them all): which are missing, and how to build them."""
    missing = missing_fmus(fmu_dir)
    if not missing:
        return None
    return (f"FMUs not found in {fmu_dir} (missing {', '.join(p.name for p in missing)}).\n"
            f"Build them with `python -m build_fmu` (or `python -m build_fmu --out DIR` and pass "
            f"--fmus DIR).")
