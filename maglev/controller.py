"""The discrete controller: ``MaglevController``, the facade of the law (``maglev.law``), the
supervisor (``maglev.supervisor``) and the estimators (``maglev.sensors``, ``maglev.delay``,
``maglev.coil``), for the FMU, ``maglev.closed_loop`` and the master.

One sample per communication step h, designed for h (``maglev.timing``), at the gain schedule's
operating point (``maglev.schedule``); settings: ``maglev.config``. Why: ``docs/controller.md``,
``docs/modelling.md``. Coordinates: lift = g_op - gap, di = i - i_op, F_d positive downward.
"""
from __future__ import annotations

from collections.abc import Mapping

from . import timing
from .config import (CELL_CURRENT, CELL_GAP, CURRENT_LIMIT_TAU, HYSTERESIS, SCHEDULE_GAPS,  # noqa: F401
                     SCHEDULE_TAU, ControllerConfig, cell_centre, lpf_coefficient,
                     schedule_cell, schedule_coefficient, within_cell)
from . import law
from .law import Design, LawState  # noqa: F401
from .modes import MODES
from .observer_states import FORCE, LIFT, RATE
from .parameters import MagnetParameters, default_i_min  # noqa: F401
from .supervisor import (ControllerState, Supervisor, awaiting_measurement,  # noqa: F401
                         cell_designs, design_law, law_design)


class MaglevController(Supervisor):
    """Discrete 3-degree-of-freedom controller of the 4-pole hybrid magnet.

    ``config``: a ``ControllerConfig``, or the nominal plant (``MagnetParameters``, default Table 1)
    with the other settings as keywords (``**settings``, fields of ``ControllerConfig``; TypeError
    beside a ``ControllerConfig``).
    """

    def __init__(self, config: ControllerConfig | MagnetParameters | None = None, **settings):
        if isinstance(config, ControllerConfig):
            if settings:
                raise TypeError(f"settings {', '.join(settings)} given beside a ControllerConfig")
        else:
            config = ControllerConfig(params=config or MagnetParameters(), **settings)
        super().__init__(config)

    @classmethod
    def from_parameters(cls, values: Mapping[str, float]) -> "MaglevController":
        """The controller of the FMU's parameter values (``ControllerConfig.from_parameters``)."""
        return cls(ControllerConfig.from_parameters(values))

    @property
    def p(self) -> MagnetParameters:
        """Nominal plant of the design."""
        return self.config.params

    @property
    def Ts(self) -> float:
        """Sample period of the configuration [s] (``period``: the one of the last step)."""
        return self.config.Ts

    @property
    def period(self) -> float:
        """Sample period the present designs are made for [s]."""
        return self.state.period

    @property
    def model(self) -> ControllerConfig:
        """The configuration the designs are made for: ``config.design_config`` with the coil
        adopted."""
        return self._model

    @property
    def assumed_delay(self) -> int:
        """Delay the present designs assume: 0 or 1 (delay_steps, or auto's present decision)."""
        return self.state.delay

    def get_state(self):
        """The whole internal state (an exact, independent copy), for a rollback."""
        return (self.state.copy(), self.sensors.get_state(), self.timing.get_state(),
                self.coil.get_state())

    def set_state(self, state) -> None:
        """Restore what ``get_state`` returned (copying it: it may be restored again)."""
        own, sensors, timing_state, coil_state = state
        self.state = own.copy()
        self.sensors.set_state(sensors)
        self.timing.set_state(timing_state)
        self.coil.set_state(coil_state)
        self._set_model()

    def drain_events(self) -> list[str]:
        """The sensor monitor's, the timing check's and the coil adoption's messages since the
        last call."""
        ev = self.sensors.drain_events() + self.events
        self.events = []
        return ev

    def step(self, h: float, gaps, currents, z_ref: float, mode: int):
        """One communication step of ``h`` seconds: one sample designed for h; the voltages [V].

        A step shorter than ``timing.HOLD_FRACTION`` Ts is a hold (no sample, the voltages
        unchanged). ValueError for a mode other than 0, 1, 2, or h outside ``config.served_steps``
        (the message names Ts and the steps served); the state is then unchanged.
        """
        if mode not in MODES:
            raise ValueError(f"input mode = {mode!r} is out of range: allowed 0, 1, 2")
        Ts = self.config.Ts
        if 0.0 <= h < timing.HOLD_FRACTION * Ts:
            return self.state.law.out
        h_min, h_max = self._served
        if not (h_min * (1.0 - timing.STEP_SLACK) <= h <= h_max * (1.0 + timing.STEP_SLACK)):
            raise ValueError(timing.step_refusal(h, Ts, h_min, h_max))
        return self.sample(gaps, currents, z_ref, mode, timing.design_period(h, Ts, h_min, h_max), h)

    @property
    def voltages(self):
        """Coil voltage commands e1..e4 [V] of the last sample."""
        return self.state.law.out

    @property
    def Fd_hat(self) -> float:
        """Estimated vertical disturbance force, downward positive [N]."""
        return self.state.law.Fd

    @property
    def z_star(self) -> float:
        """Gap command the gap-length loop follows [m] (the gap, in zero-power mode)."""
        return self.state.law.z_star

    @property
    def torque_hat(self):
        """Estimated disturbance torques (T_alpha, T_beta) [N m]: F_d of a tilt is -T / d."""
        if not self.config.disturbance_observer:
            return (0.0, 0.0)
        d, st = self.config.params.d, self.state.law
        return (-d * law.estimate(st, 1, FORCE), -d * law.estimate(st, 2, FORCE))

    @property
    def gap_rate_hat(self) -> float:
        """Estimated rate of the centre gap [m/s] (minus the lift rate)."""
        return -law.estimate(self.state.law, 0, RATE)

    @property
    def gap_hat(self) -> float:
        """Estimated centre gap [m]."""
        return self.g_op - law.estimate(self.state.law, 0, LIFT)
