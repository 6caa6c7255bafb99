"""FMU slave of ``LinearMotorDisturbance``: a thin adapter around maglev.disturbance.

Its outputs after doStep(t, h) are the disturbance's values at t + h.
"""
from linear_motor_disturbance_slave_lib.fmi_slave import ModelSlave as Fmi2Slave, Var
from linear_motor_disturbance_slave_lib.maglev.disturbance import (
    DisturbanceParameters, LinearMotorDisturbance as DisturbanceModel)

_D = DisturbanceParameters()

_PARAMETERS = {
    "F_step": ("N", "step force on the magnet, positive downward"),
    "t_step": ("s", "time the step force starts"),
    "F_amp": ("N", "amplitude of the sinusoidal force"),
    "f_dist": ("Hz", "frequency of the sinusoidal force"),
    "t_periodic": ("s", "time the sinusoidal force starts"),
    "load_mass": ("kg", "payload mass"),
    "load_x": ("m", "payload position along the alpha axis (-d: midpoint of poles 1 and 4)"),
    "load_y": ("m", "payload position along the beta axis"),
    "t_load": ("s", "time the payload is put on"),
    "t_unload": ("s", "time the payload is taken off (negative: never)"),
    "speed": ("m/s", "speed of the mover over the linear motor stator"),
    "slot_pitch": ("m", "slot pitch of the stator; ripple frequency = speed / slot_pitch"),
    "F_slot": ("N", "amplitude of the slot ripple force on the whole magnet"),
    "pole_pitch": ("m", "pole pitch of the armature winding"),
    "F_armature": ("N", "amplitude of the armature-flux interference force on the whole magnet"),
    "t_motor": ("s", "time the mover starts passing the stator"),
    "d": ("m", "distance of the magnet's poles from its tilt axes"),
}

VARIABLES = (
    Var("F_z", "output", 0.0, "N", "vertical force on the magnet, positive downward"),
    Var("T_alpha", "output", 0.0, "N.m", "torque, positive in the sense of theta"),
    Var("T_beta", "output", 0.0, "N.m", "torque, positive in the sense of phi"),
    Var("m_load", "output", 0.0, "kg", "payload mass"),
    Var("x_load", "output", 0.0, "m", "payload position along the alpha axis"),
    Var("y_load", "output", 0.0, "m", "payload position along the beta axis"),
    *(Var(name, "parameter", getattr(_D, name), unit, desc) for name, (unit, desc) in _PARAMETERS.items()),
)


class LinearMotorDisturbance(Fmi2Slave):
    """Loads and the periodic forces of a linear motor stator on the mover."""

    VARIABLES = VARIABLES
    DESCRIPTION = ("Disturbances of the maglev mover: step and sinusoidal forces, a payload put on "
                   "and taken off, and the slot ripple and armature interference of a linear motor "
                   "stator. Every part defaults to off.")
    DEFAULT_EXPERIMENT = (0.0, 1.0, 1e-3)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start = start_time

    def create_model(self):
        v = self.values("parameter")
        return DisturbanceModel(DisturbanceParameters(**v))

    def compute(self, current_time, step_size):
        t = getattr(self, "_start", 0.0) if current_time is None else current_time + step_size
        out = self.model.at(t)
        self.F_z, self.T_alpha, self.T_beta = out.F_z, out.T_alpha, out.T_beta
        self.m_load, self.x_load, self.y_load = out.m_load, out.x_load, out.y_load
