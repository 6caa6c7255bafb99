"""FMU slave of ``LinearMotorDisturbance``: a thin adapter around maglev.disturbance.

Its outputs after doStep(t, h) are the disturbance's values at t + h.
"""
from linear_motor_disturbance_slave_lib.fmi_slave import ModelSlave as Fmi2Slave, Var, parameter_vars
from linear_motor_disturbance_slave_lib.maglev.disturbance import (
    DISTURBANCE_PARAMETERS, LinearMotorDisturbance as DisturbanceModel)

VARIABLES = (
    Var("F_z", "output", 0.0, "N", "vertical force on the magnet, positive downward"),
    Var("T_alpha", "output", 0.0, "N.m", "torque, positive in the sense of theta"),
    Var("T_beta", "output", 0.0, "N.m", "torque, positive in the sense of phi"),
    Var("m_load", "output", 0.0, "kg", "payload mass"),
    Var("x_load", "output", 0.0, "m", "payload position along the alpha axis"),
    Var("y_load", "output", 0.0, "m", "payload position along the beta axis"),
    *parameter_vars(DISTURBANCE_PARAMETERS),
)


class LinearMotorDisturbance(Fmi2Slave):
    """Loads and the periodic forces of a linear motor stator on the mover."""

    VARIABLES = VARIABLES
    DESCRIPTION = ("Disturbances of the maglev mover: step and sinusoidal forces, a payload put on "
                   "and taken off, and the slot ripple and armature interference of a linear motor "
                   "stator. Every part defaults to off.")
    MODEL = DisturbanceModel

    def compute(self, current_time, step_size):
        t = self.start_time if current_time is None else current_time + step_size
        out = self.model.at(t)
        self.F_z, self.T_alpha, self.T_beta = out.F_z, out.T_alpha, out.T_beta
        self.m_load, self.x_load, self.y_load = out.m_load, out.x_load, out.y_load
