"""What one run of the closed loop is: its settings and its scheduled inputs.

A ``Scenario`` names the parameters to set before initialisation, the inputs
that no connection drives (a constant, or piecewise constant as a list of
(time, value) steps), the stop time, the communication step and the master's
order. ``schedule`` and ``value_at`` are the one rule of a piecewise-constant
input, for the master and for the SSP file's own runs alike.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from maglev.timing import GAUSS_SEIDEL


@dataclass
class Scenario:
    """What to simulate.

    Attributes
    ----------
    name : str
    stop_time : float
        End of the run [s].
    parameters : dict
        "instance.variable" -> value, set before initialisation.
    inputs : dict
        "instance.variable" -> a constant, or a list of (time, value) steps,
        for inputs that no connection drives (controller.z_ref, controller.mode).
    step : float or None
        Communication step [s]; default: the controller's Ts.
    order : str
        "gauss-seidel" or "jacobi".
    start_time : float
    clocked : bool
        Drive the FMUs' input clocks (FMI 3.0 with Event Mode: the native FMI 3.0 controller's
        sample clock, whose interval is its Ts): at each tick the master enters Event Mode,
        activates the clock and updates the discrete states, and between ticks the FMUs step at
        ``step``, which must divide the interval (multi-rate: a plant at 0.25 ms, the controller
        at 1 ms). False: no Event Mode, a clocked FMU samples at every step, as in FMI 2.0.
    gap_noise : float
        White noise [m rms] the master adds to each gap the plant sends the controller (the
        gap sensors' noise; 0: none). The plant's own outputs are recorded as they are.
    noise_seed : int
        Seed of that noise (numpy's default generator, one draw of 4 per exchange).
    """

    name: str
    stop_time: float
    parameters: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)
    step: float | None = None
    order: str = GAUSS_SEIDEL
    start_time: float = 0.0
    clocked: bool = False
    gap_noise: float = 0.0
    noise_seed: int = 0

    def parameters_of(self, instance: str) -> dict:
        """The parameters the scenario sets on ``instance``, by variable name (what that FMU's
        ``from_parameters`` mapping takes: ``maglev.plant.MaglevPlant``,
        ``maglev.controller.ControllerConfig``, ``maglev.disturbance.DisturbanceParameters``)."""
        prefix = instance + "."
        return {name[len(prefix):]: value for name, value in self.parameters.items()
                if name.startswith(prefix)}


def schedule(value):
    """(times, values) of a piecewise-constant input: a constant, or a list of (time, value) steps."""
    if isinstance(value, (list, tuple)):
        pts = sorted((float(t), v) for t, v in value)
        return [t for t, _ in pts], [v for _, v in pts]
    return [-math.inf], [value]


def value_at(sched, t):
    """The value of a piecewise-constant input at t: the last step at or before t (1e-12 s slack)."""
    times, values = sched
    v = values[0]
    for tt, vv in zip(times, values):
        if tt <= t + 1e-12:
            v = vv
        else:
            break
    return v
