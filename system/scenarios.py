"""The settings of the paper's experiments, as data.

Each entry is the Scenario a figure of the paper is co-simulated with (the
experiments in ``cosim.paper.experiments`` run and analyse them; ``build_fmu`` takes
the semi-zero-power one as the default of the SSP file and the container FMU).
Times in s, forces in N, gaps in m.
"""
from __future__ import annotations

from maglev.modes import GAP_LENGTH, SEMI_ZERO_POWER, ZERO_POWER
from maglev.parameters import D_POLE, Z0

from .scenario import Scenario


def fig6(integral: bool) -> Scenario:
    """Gap-length control without / with the integral term: a command step, then a 1 kg payload."""
    return Scenario(f"fig6{'b' if integral else 'a'}", 3.0,
                    parameters={"controller.integral": int(integral),
                                "disturbance.load_mass": 1.0, "disturbance.t_load": 1.5},
                    inputs={"controller.mode": GAP_LENGTH,
                            "controller.z_ref": [(0.0, Z0), (0.5, 6.0e-3)]})


def fig7() -> Scenario:
    """Zero-power control, F_d = 20 N from t = 1 s."""
    return Scenario("fig7", 3.0, parameters={"disturbance.F_step": 20.0, "disturbance.t_step": 1.0},
                    inputs={"controller.mode": ZERO_POWER})


def fig9(disturbance_observer: bool) -> Scenario:
    """Gap commands at 0.5 s and 2.5 s, a 20 N load from 1.5 s to 3.5 s, Luenberger (observer = 0)
    or disturbance observer (observer = 1).

    The paper's force is put on and taken off; the disturbance FMU's step force cannot be taken
    off, so the load is a payload of 20 N / g = 2.04 kg at the centre. Its weight is the 20 N;
    its mass also adds inertia, which matters only while the magnet moves.
    """
    return Scenario(f"fig9{'b' if disturbance_observer else 'a'}", 4.5,
                    parameters={"controller.observer": int(disturbance_observer),
                                "disturbance.load_mass": 20.0 / 9.81, "disturbance.t_load": 1.5,
                                "disturbance.t_unload": 3.5},
                    inputs={"controller.mode": GAP_LENGTH,
                            "controller.z_ref": [(0.0, Z0), (0.5, 6.0e-3), (2.5, Z0)]})


def fig11() -> Scenario:
    """Semi-zero-power control (fc = 0.5 Hz), a 20 N step force from t = 1 s."""
    return Scenario("fig11", 6.0, parameters={"controller.fc": 0.5, "disturbance.F_step": 20.0,
                                              "disturbance.t_step": 1.0},
                    inputs={"controller.mode": SEMI_ZERO_POWER})


def fig15() -> Scenario:
    """Semi-zero-power control (fc = 0.5 Hz), a 20 N step force from t = 0.5 s: the disturbance
    observer's estimate against the applied force once the magnet has moved to its new
    operating point (4.5 s: the current has decayed to well below 1 % of its peak)."""
    return Scenario("fig15", 4.5, parameters={"controller.fc": 0.5, "disturbance.F_step": 20.0,
                                              "disturbance.t_step": 0.5},
                    inputs={"controller.mode": SEMI_ZERO_POWER})


def fig12(mode: int = SEMI_ZERO_POWER) -> Scenario:
    """A 2 Hz periodic force of 10 N amplitude from t = 1 s, semi-zero-power (or another mode)."""
    return Scenario(f"fig12_mode{mode}", 6.0,
                    parameters={"controller.fc": 0.5, "disturbance.F_amp": 10.0,
                                "disturbance.f_dist": 2.0, "disturbance.t_periodic": 1.0},
                    inputs={"controller.mode": mode})


def fig19a() -> Scenario:
    """Gap-length control, a step of the command from 5 mm to 7 mm (levitating at 5 mm from the start)."""
    return Scenario("fig19a", 2.0, parameters={"plant.z_start": 5.0e-3},
                    inputs={"controller.mode": GAP_LENGTH,
                                           "controller.z_ref": [(0.0, 5.0e-3), (1.0, 7.0e-3)]})


def fig19b() -> Scenario:
    """Gap-length control, a 1 kg payload put on at t = 1 s."""
    return Scenario("fig19b", 3.0, parameters={"disturbance.load_mass": 1.0, "disturbance.t_load": 1.0},
                    inputs={"controller.mode": GAP_LENGTH, "controller.z_ref": Z0})


def fig20() -> Scenario:
    """Semi-zero-power control, a 1 kg payload put on at t = 1 s."""
    return Scenario("fig20", 6.0, parameters={"disturbance.load_mass": 1.0, "disturbance.t_load": 1.0},
                    inputs={"controller.mode": SEMI_ZERO_POWER})


def fig21() -> Scenario:
    """Semi-zero-power control, 0.4 kg at the midpoint of poles 1 and 4 from 1 s to 5 s.

    4 s on and 4 s off: with fc = 0.5 Hz the currents decay with a time constant of about
    1 / (2 pi fc) = 0.32 s, so both halves end in steady state."""
    return Scenario("fig21", 9.0, parameters={"disturbance.load_mass": 0.4, "disturbance.load_x": -D_POLE,
                                               "disturbance.load_y": 0.0, "disturbance.t_load": 1.0,
                                               "disturbance.t_unload": 5.0},
                    inputs={"controller.mode": SEMI_ZERO_POWER})


#: The semi-zero-power experiment whose settings are the SSP's and container's defaults.
DEMO = fig11
