"""Which FMUs make up the closed loop, how they are wired, in which order they step.

This is the one place the wiring of ``../shared/interface.md`` is written; the
master, the SSP file and the container FMU are all made from it.
"""
from __future__ import annotations

from pathlib import Path

#: Where ``python -m build_fmu`` writes the FMUs and the tools look for them by default.
DEFAULT_FMU_DIR = Path(__file__).resolve().parent.parent / "build" / "fmus"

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


def fmu_paths(fmu_dir) -> dict[str, Path]:
    """Instance name -> path of its FMU in ``fmu_dir``."""
    return {inst: Path(fmu_dir) / f"{model}.fmu" for inst, model in COMPONENTS.items()}


def blocks():
    """Connections grouped by (source, destination): [(src, dst, [(src_var, dst_var), ...])]."""
    groups: dict = {}
    for s, sv, d, dv in CONNECTIONS:
        groups.setdefault((s, d), []).append((sv, dv))
    return [(s, d, pairs) for (s, d), pairs in groups.items()]
