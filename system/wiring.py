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
#: Names of the FMU sets a tool can be asked for (``--fmus-kind``): pythonfmu, all native, or
#: one native FMU in place of its pythonfmu twin.
FMU_SETS = {"pythonfmu": (), "native": tuple(COMPONENTS),
            **{f"native-{inst}": (inst,) for inst in COMPONENTS}}


class FmuSet(os.PathLike):
    """A folder of FMUs and which instances take the native FMU there: a path that says which set.

    ``FmuSet(fmu_dir, native=("controller",))`` stands wherever a tool takes ``fmu_dir`` (it is
    an ``os.PathLike`` of the folder); ``fmu_paths`` reads the selection from it, so a tool that
    passes its ``fmu_dir`` on to ``fmu_paths`` runs the chosen set with no change of its own.
    ``native`` is a collection of instance names, or a name of ``FMU_SETS``.
    """

    def __init__(self, fmu_dir, native=()):
        self.dir = Path(fmu_dir)
        self.native = native_instances(native)

    def __fspath__(self) -> str:
        return str(self.dir)

    def __truediv__(self, other):
        return self.dir / other

    def __repr__(self) -> str:
        return f"FmuSet({str(self.dir)!r}, native={self.native!r})"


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


def set_suffix(native) -> str:
    """The suffix that names what is made of an FMU set (``MaglevSystem<suffix>.ssp``,
    ``MaglevClosedLoop<suffix>.fmu``): "" for the pythonfmu set, ``NATIVE_SUFFIX`` for the all-native
    one, ``_native-<instance>[-<instance>]`` for a mixed set; ``native`` as ``native_instances``
    takes it."""
    insts = native_instances(native)
    if not insts:
        return ""
    if set(insts) == set(COMPONENTS):
        return NATIVE_SUFFIX
    return "_native-" + "-".join(i for i in COMPONENTS if i in insts)


def fmu_paths(fmu_dir, native=None) -> dict[str, Path]:
    """Instance name -> path of its FMU in ``fmu_dir``.

    ``native``: the instances that take the native FMU (``<model>C.fmu``) instead of the
    pythonfmu one - instance names, a name of ``FMU_SETS`` or True for all; by default the
    selection of an ``FmuSet`` passed as ``fmu_dir``, else none.
    """
    if native is None:
        native = getattr(fmu_dir, "native", ())
    native = native_instances(native)
    return {inst: Path(fmu_dir) / f"{model}{NATIVE_SUFFIX if inst in native else ''}.fmu"
            for inst, model in COMPONENTS.items()}


def blocks():
    """Connections grouped by (source, destination): [(src, dst, [(src_var, dst_var), ...])]."""
    groups: dict = {}
    for s, sv, d, dv in CONNECTIONS:
        groups.setdefault((s, d), []).append((sv, dv))
    return [(s, d, pairs) for (s, d), pairs in groups.items()]
