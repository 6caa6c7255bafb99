"""Loads and the forces of a linear motor stator on the mover.

Every part defaults to off. The forces are functions of time only, so the
model has no state: its value at any t is computed afresh (the FMU's outputs
after doStep(t, h) are these values at t + h).

Parts, each summed in:

- a step force F_step (downward) from t_step on;
- a sinusoidal force F_amp sin(2 pi f_dist (t - t_periodic)) from t_periodic on;
- a payload of load_mass at (load_x, load_y), put on at t_load and taken off at
  t_unload (a negative t_unload: never);
- the linear motor stator below a mover passing at ``speed`` from t_motor on.
  Its slots pull on each pole with a ripple of the slot pitch, and its
  armature field with the period of two pole pitches; pole k, at position x_k
  along the direction of travel, sees s(t) + x_k, with s = speed (t - t_motor).
  The per-pole forces (F_slot / 4 and F_armature / 4 in amplitude, downward
  positive) add up to the vertical force F_z and, through their phase
  differences between front and rear poles, to the pitching torque T_alpha.
  The slot ripple's frequency is speed / slot_pitch: 1 Hz to 10 Hz at the
  paper's low speeds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .geometry import S_A
from .parameters import D_POLE, check_range


@dataclass(frozen=True)
class DisturbanceParameters:
    """Parameters of ``LinearMotorDisturbance``; all default to no disturbance.

    Attributes
    ----------
    F_step : float
        Step force, downward positive [N].
    t_step : float
        Time the step force starts [s].
    F_amp : float
        Amplitude of the sinusoidal force [N].
    f_dist : float
        Frequency of the sinusoidal force [Hz].
    t_periodic : float
        Time the sinusoidal force starts [s].
    load_mass : float
        Payload mass [kg].
    load_x, load_y : float
        Payload position in the magnet's plane [m].
    t_load, t_unload : float
        Times the payload is put on and taken off [s]; t_unload < 0: never.
    speed : float
        Speed of the mover over the stator [m/s].
    slot_pitch : float
        Slot pitch of the stator [m].
    F_slot : float
        Amplitude of the slot ripple on the whole magnet [N].
    pole_pitch : float
        Pole pitch of the stator's armature winding [m].
    F_armature : float
        Amplitude of the armature-flux interference on the whole magnet [N].
    t_motor : float
        Time the mover starts passing the stator [s].
    d : float
        Distance of the magnet's poles from its tilt axes [m].
    """

    F_step: float = 0.0
    t_step: float = 0.0
    F_amp: float = 0.0
    f_dist: float = 0.0
    t_periodic: float = 0.0
    load_mass: float = 0.0
    load_x: float = 0.0
    load_y: float = 0.0
    t_load: float = 0.0
    t_unload: float = -1.0
    speed: float = 0.0
    slot_pitch: float = 0.02
    F_slot: float = 0.0
    pole_pitch: float = 0.06
    F_armature: float = 0.0
    t_motor: float = 0.0
    d: float = D_POLE

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first parameter out of its range."""
        for name in ("F_step", "F_amp", "F_slot", "F_armature"):
            check_range(name, getattr(self, name), -1e4, 1e4, lo_inclusive=True)
        for name in ("t_step", "t_periodic", "t_load", "t_motor"):
            check_range(name, getattr(self, name), 0.0, 1e9, lo_inclusive=True)
        check_range("t_unload", self.t_unload, -1e9, 1e9, lo_inclusive=True)
        check_range("f_dist", self.f_dist, 0.0, 1e3, lo_inclusive=True)
        check_range("load_mass", self.load_mass, 0.0, 100.0, lo_inclusive=True)
        check_range("load_x", self.load_x, -1.0, 1.0, lo_inclusive=True)
        check_range("load_y", self.load_y, -1.0, 1.0, lo_inclusive=True)
        check_range("speed", self.speed, -100.0, 100.0, lo_inclusive=True)
        check_range("slot_pitch", self.slot_pitch, 0.0, 10.0)
        check_range("pole_pitch", self.pole_pitch, 0.0, 10.0)
        check_range("d", self.d, 0.0, 10.0)


@dataclass(frozen=True)
class DisturbanceOutputs:
    """Values of the disturbance at one instant. Units: N, N m, kg, m."""

    F_z: float = 0.0
    T_alpha: float = 0.0
    T_beta: float = 0.0
    m_load: float = 0.0
    x_load: float = 0.0
    y_load: float = 0.0


class LinearMotorDisturbance:
    """Loads and the periodic forces of a linear motor stator, as functions of time."""

    def __init__(self, params: DisturbanceParameters | None = None):
        self.p = params or DisturbanceParameters()
        self.p.validate()
        self._xk = tuple(self.p.d * s for s in S_A)

    def motor_forces(self, t: float) -> tuple[float, float]:
        """(F_z, T_alpha) of the stator at time t [N, N m]."""
        p = self.p
        if t < p.t_motor or p.speed == 0.0 or (p.F_slot == 0.0 and p.F_armature == 0.0):
            return 0.0, 0.0
        s = p.speed * (t - p.t_motor)
        fz = ta = 0.0
        for xk in self._xk:
            f = (0.25 * p.F_slot * math.sin(2.0 * math.pi * (s + xk) / p.slot_pitch)
                 + 0.25 * p.F_armature * math.sin(math.pi * (s + xk) / p.pole_pitch))
            fz += f
            ta -= xk * f    # a downward force at x_k turns the magnet by -x_k f
        return fz, ta

    def at(self, t: float) -> DisturbanceOutputs:
        """The disturbance at time ``t`` [s]."""
        p = self.p
        fz, ta = self.motor_forces(t)
        if t >= p.t_step:
            fz += p.F_step
        if t >= p.t_periodic and p.F_amp != 0.0:
            fz += p.F_amp * math.sin(2.0 * math.pi * p.f_dist * (t - p.t_periodic))
        on = t >= p.t_load and not (p.t_unload >= 0.0 and t >= p.t_unload)
        if on and p.load_mass > 0.0:
            return DisturbanceOutputs(fz, ta, 0.0, p.load_mass, p.load_x, p.load_y)
        return DisturbanceOutputs(fz, ta, 0.0, 0.0, 0.0, 0.0)
