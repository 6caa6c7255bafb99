"""Loads and the forces of a linear motor stator on the mover.

Every part defaults to off. The forces are functions of time only, so the
model has no state: its value at any t is computed afresh (the FMU's outputs
after doStep(t, h) are these values at t + h).

Parts, each summed in:

- a step force F_step (downward) from t_step on;
- a sinusoidal force F_amp sin(2 pi f_dist (t - t_periodic)) from t_periodic on;
- a payload of load_mass at (load_x, load_y), put on at t_load and taken off at
  t_unload (a negative t_unload: never);
- the linear motor stator below a mover passing at ``speed`` from t_motor on,
  s = speed (t - t_motor) the distance travelled. Its slots pull on the magnet
  with the period of the slot pitch, its armature field with the period of
  two pole pitches:
  F_z += F_slot sin(2 pi s / slot_pitch) + F_armature sin(pi s / pole_pitch),
  T_alpha += T_slot sin(2 pi s / slot_pitch) + T_armature sin(pi s / pole_pitch).
  F_slot and F_armature are the amplitudes of the force on the whole magnet
  (downward positive) and T_slot and T_armature of the pitching torque: how
  a real stator's ripple splits into force and torque depends on where the
  poles sit against the slots (front and rear poles 2 d apart are in phase
  when 2 d is a whole number of slot pitches, in antiphase - a pure torque -
  when it is an odd number of half pitches), so both are given, not derived.
  The slot ripple's frequency is speed / slot_pitch: 1 Hz to 10 Hz at the
  paper's low speeds.

Contradictory settings are refused when the model is made: a payload taken
off (t_unload >= 0) no later than it is put on.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

from .metadata import Range, documented, parameter, refuse_unknown, table_of


#: Largest force amplitude [N], time [s], payload [kg], payload offset [m], speed [m/s] and
#: pitch [m] the disturbance accepts: generous limits that catch a wrong unit or sign.
_F, _T, _MASS, _OFFSET, _SPEED, _PITCH = 1e4, 1e9, 100.0, 1.0, 100.0, 10.0


def _force(description):
    return parameter(0.0, "N", description, Range(-_F, _F, lo_inclusive=True))


def _time(description, default=0.0, lo=0.0):
    return parameter(default, "s", description, Range(lo, _T, lo_inclusive=True))


@documented
@dataclass(frozen=True)
class DisturbanceParameters:
    """Parameters of ``LinearMotorDisturbance``; all default to no disturbance.

    Each field is declared once with its unit, range and meaning
    (``maglev.metadata.parameter``): the checks of ``validate``, the FMU's
    variables, their min/max and the section below are made from it.
    """

    F_step: float = _force("step force on the magnet, positive downward")
    t_step: float = _time("time the step force starts")
    F_amp: float = _force("amplitude of the sinusoidal force")
    f_dist: float = parameter(0.0, "Hz", "frequency of the sinusoidal force",
                              Range(0.0, 1e3, lo_inclusive=True))
    t_periodic: float = _time("time the sinusoidal force starts")
    load_mass: float = parameter(0.0, "kg", "payload mass", Range(0.0, _MASS, lo_inclusive=True))
    load_x: float = parameter(0.0, "m", "payload position along the alpha axis (-d: midpoint of "
                              "poles 1 and 4)", Range(-_OFFSET, _OFFSET, lo_inclusive=True))
    load_y: float = parameter(0.0, "m", "payload position along the beta axis",
                              Range(-_OFFSET, _OFFSET, lo_inclusive=True))
    t_load: float = _time("time the payload is put on")
    t_unload: float = _time("time the payload is taken off (negative: never)", -1.0, -_T)
    speed: float = parameter(0.0, "m/s", "speed of the mover over the linear motor stator",
                             Range(-_SPEED, _SPEED, lo_inclusive=True))
    slot_pitch: float = parameter(0.02, "m", "slot pitch of the stator; ripple frequency = "
                                  "speed / slot_pitch", Range(0.0, _PITCH))
    F_slot: float = _force("amplitude of the slot ripple force on the whole magnet (vertical, "
                           "positive downward), F_slot sin(2 pi s / slot_pitch)")
    T_slot: float = parameter(0.0, "N.m", "amplitude of the slot ripple's pitching torque (sense "
                              "of theta), T_slot sin(2 pi s / slot_pitch)",
                              Range(-_F, _F, lo_inclusive=True))
    pole_pitch: float = parameter(0.06, "m", "pole pitch of the armature winding", Range(0.0, _PITCH))
    F_armature: float = _force("amplitude of the armature-flux interference force on the whole "
                               "magnet (vertical, positive downward), F_armature sin(pi s / pole_pitch)")
    T_armature: float = parameter(0.0, "N.m", "amplitude of the armature interference's pitching "
                                  "torque (sense of theta), T_armature sin(pi s / pole_pitch)",
                                  Range(-_F, _F, lo_inclusive=True))
    t_motor: float = _time("time the mover starts passing the stator")

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first parameter out of its range, or a contradiction."""
        for p in DISTURBANCE_PARAMETERS:
            p.check(getattr(self, p.name))
        if self.t_unload >= 0.0 and self.t_unload <= self.t_load:
            raise ValueError(f"parameters t_unload = {self.t_unload!r} s and t_load = {self.t_load!r} s "
                             f"contradict each other: the payload would be taken off before (or as) "
                             f"it is put on; allowed t_unload > t_load, or t_unload < 0 (never)")

    @classmethod
    def from_parameters(cls, values: Mapping[str, float]) -> "DisturbanceParameters":
        """The parameters of the disturbance FMU's parameter values (the names of
        ``DISTURBANCE_PARAMETERS``; a name left out takes its default).

        The one mapping from the FMU's parameters to the model, used by the
        disturbance FMU (``fmu_src/linear_motor_disturbance_slave.py``) and by
        every plain-Python model of a scenario (``cosim.bench``, ``cosim.paper``).
        ``ValueError`` for a name the FMU does not have (a value out of range:
        ``validate``, which ``LinearMotorDisturbance`` calls).
        """
        refuse_unknown(values, (DISTURBANCE_PARAMETERS,), "disturbance")
        return cls(**{name: float(value) for name, value in values.items()})


#: The disturbance's parameters (the fields of ``DisturbanceParameters``) with their metadata.
DISTURBANCE_PARAMETERS = table_of(DisturbanceParameters)


class DisturbanceOutputs(NamedTuple):
    """Values of the disturbance at one instant: what it applies to the plant (``PlantInputs``).

    An immutable record, made at every step: a named tuple, which costs a sixth of a frozen
    dataclass to make (measured: 0.4 against 2.4 us).

    Attributes
    ----------
    F_z : float
        Vertical force on the centre, downward positive [N].
    T_alpha, T_beta : float
        Torques, positive in the sense of theta and phi [N m].
    m_load : float
        Payload mass (0: none) [kg].
    x_load, y_load : float
        Payload position along the alpha and beta axes [m].
    """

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

    @classmethod
    def from_parameters(cls, values: Mapping[str, float]) -> "LinearMotorDisturbance":
        """The disturbance of the FMU's parameter values (``DisturbanceParameters.from_parameters``)."""
        return cls(DisturbanceParameters.from_parameters(values))

    def motor_forces(self, t: float) -> tuple[float, float]:
        """(F_z, T_alpha) of the stator at time t [N, N m]."""
        p = self.p
        if t < p.t_motor or p.speed == 0.0 or not (p.F_slot or p.F_armature or p.T_slot or p.T_armature):
            return 0.0, 0.0
        s = p.speed * (t - p.t_motor)
        slot = math.sin(2.0 * math.pi * s / p.slot_pitch)
        armature = math.sin(math.pi * s / p.pole_pitch)
        return p.F_slot * slot + p.F_armature * armature, p.T_slot * slot + p.T_armature * armature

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
