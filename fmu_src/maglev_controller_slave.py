"""FMU slave of the discrete controller, ``MaglevController``: a thin adapter around maglev.controller.

Timing (``docs/timing.md``): doStep(t, h) samples the inputs once, at
t, with the design for h (``MaglevController.step``: h from Ts / 10 to tau / 10
is served, a step shorter than 1e-6 Ts is a hold, any other is refused with a
message naming Ts and the steps served); the voltages it then outputs hold over
[t, t + h]. Its outputs do not depend on its inputs within a step, so a master
sees no algebraic loop through it. The sensor monitor's events and the timing
check's (an explicit delay_steps the measurements contradict) are logged as
warnings. The tunables (observer speeds, the schedule's and the current limiter's time
constants, the timing and coil estimators' thresholds: ``maglev.config.TUNING_PARAMETERS``)
are parameters after the nominal plant's.
"""
from maglev_controller_slave_lib.fmi_slave import ModelSlave as Fmi2Slave, Var, parameter_vars
from maglev_controller_slave_lib.maglev.config import TUNING_PARAMETERS
from maglev_controller_slave_lib.maglev.controller import MaglevController as ControllerModel
from maglev_controller_slave_lib.maglev.parameters import (CONTROLLER_PARAMETERS, MAGNET_PARAMETERS,
                                                           MagnetParameters)

_P = MagnetParameters()

VARIABLES = (
    *(Var(f"gap{k}", "input", _P.z0, "m", f"measured air gap at pole {k}") for k in range(1, 5)),
    *(Var(f"i{k}", "input", 0.0, "A", f"measured coil current of pole {k}") for k in range(1, 5)),
    Var("z_ref", "input", _P.z0, "m", "gap command for gap-length mode"),
    Var("mode", "input", 0, "", "0 gap-length, 1 zero-power, 2 semi-zero-power", integer=True),
    *(Var(f"e{k}", "output", 0.0, "V", f"coil voltage command of pole {k}") for k in range(1, 5)),
    Var("Fd_hat", "output", 0.0, "N", "estimated vertical disturbance force, positive downward"),
    Var("z_star", "output", _P.z0, "m", "gap command the gap-length loop is following "
                                        "(the estimated gap in zero-power mode)"),
    Var("z_hat", "output", _P.z0, "m", "estimated centre gap"),
    Var("dz_hat", "output", 0.0, "m/s", "estimated rate of the centre gap (positive: gap grows)"),
    Var("T_alpha_hat", "output", 0.0, "N.m", "estimated disturbance torque about the alpha axis"),
    Var("T_beta_hat", "output", 0.0, "N.m", "estimated disturbance torque about the beta axis"),
    Var("sensor_fault", "output", 0, "", "gap sensors: 0 all four used; k = 1..4 gap sensor k "
        "excluded (out of range, stuck or jumped) and its gap reconstructed from the other three "
        "(gap1 - gap2 + gap3 - gap4 = 0); 5 two or more invalid or not isolable, all used as read",
        integer=True),
    Var("gap_residual", "output", 0.0, "m", "parity of the measured gaps, gap1 - gap2 + gap3 - gap4 "
        "(0 for a rigid magnet and sound sensors)"),
    *parameter_vars(CONTROLLER_PARAMETERS),
    *parameter_vars(MAGNET_PARAMETERS, prefix="nominal plant for the design: "),
    *parameter_vars(TUNING_PARAMETERS),
)


class MaglevController(Fmi2Slave):
    """Discrete controller of the 4-pole hybrid magnet, for all three degrees of freedom."""

    VARIABLES = VARIABLES
    DESCRIPTION = ("Discrete 3-degree-of-freedom controller of the 4-pole hybrid electromagnet: "
                   "Luenberger or disturbance observer, gap-length, zero-power and semi-zero-power "
                   "control, Kessler poles, gain-scheduled over the operating point.")
    MODEL = ControllerModel

    def compute(self, current_time, step_size):
        c = self.model
        if step_size > 0.0:
            c.step(step_size, (self.gap1, self.gap2, self.gap3, self.gap4),
                   (self.i1, self.i2, self.i3, self.i4), self.z_ref, self.mode)
            self.e1, self.e2, self.e3, self.e4 = c.voltages
            self.Fd_hat = c.Fd_hat
            self.z_star = c.z_star
            self.z_hat = c.gap_hat
            self.dz_hat = c.gap_rate_hat
            self.T_alpha_hat, self.T_beta_hat = c.torque_hat
            self.sensor_fault = c.sensors.fault
            self.gap_residual = c.sensors.residual
            for message in c.drain_events():
                self.warn(f"t = {current_time:g} s: {message}")
