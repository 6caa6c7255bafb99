"""The discrete controller: observers, gap-length, zero-power and semi-zero-power control.

One instance controls all three degrees of freedom. ``MaglevController`` is the
facade the FMU (``fmu_src/maglev_controller_slave.py``), the plain closed loop
(``maglev.closed_loop``) and the master use; it is made of three parts, each a
module of its own:

- the law (``maglev.law``): one sample of the paper's controller for a given
  design: observer correction and prediction, the three modes' commands
  (gap-length eq. 18, zero-power eq. 21, semi-zero-power eq. 25 / Fig. 10),
  state feedback, current limiter and anti-wind-up (back-calculation);
- the supervisor (``maglev.supervisor``): which design the law runs with
  (gain-schedule cell, sample period, delay assumed, coil), chosen from what
  the estimators report; the stages of one sample are listed in its
  docstring; the law owns its state, and carries itself over every change of
  design (``maglev.law.switch``);
- the estimators, which report to the supervisor and read nothing of each
  other: the gap sensor monitor (``maglev.sensors``), the timing estimator
  (``maglev.timing.DelayEstimator``: which voltage the coils respond to, and
  whether the host samples late) and the coil estimator (``maglev.coil``: the
  coils' L and R).

Sample period. One sample per communication step h, with the design for h
(``MaglevController.step``, ``maglev.timing``: h from Ts / 10 to tau / 10
is served). Ts defaults to 1 ms: the paper's controller is a PC with A/D
and D/A boards, the Kessler poles (|s| = 57 rad/s at tau = 0.05 s) and the
observer's (4 to 6 times faster, ``ControllerConfig.observer_speeds``: at most
340 rad/s, 54 Hz) lie far below the Nyquist frequency of 500 Hz, so the
discrete design behaves like the paper's continuous one while a sample stays
cheap enough for a software controller.

Gain scheduling. A design made only at z0 = 5.49 mm is unstable at 7 mm and
beyond in gap-length mode (``docs/modelling.md``, gain scheduling); the linear
model depends on the gap and on the current. The controller therefore
designs at the operating point it is at: the measured centre gap and common
current, low-passed (``schedule_coefficient``), select a cell of a grid
(0.25 mm by 0.5 A, ``schedule_cell``, ``cell_centre``) with hysteresis
(``within_cell``), and each cell's design is computed from the nominal
parameters when it is first used (``cell_designs``). A change of cell keeps
the voltage continuous (``maglev.law.switch``: the integral states move so
that the new law gives the voltage just applied; the cells' operating points
all are equilibria of the nominal model), and so does a change of mode.

Settings. ``ControllerConfig`` (``maglev.config``) holds every setting, the
design's tunables included (one frozen value, also the key of the design
cache); ``ControllerConfig.from_parameters`` maps the controller FMU's
parameter values onto it. ``ControllerState`` (``maglev.supervisor``) holds
what one sample leaves for the next; ``get_state`` / ``set_state`` copy it exactly.

Coordinates are the paper's: lift = g_op - gap (positive when the magnet
rises), current deviation di = i - i_op, and F_d positive downward.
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

    The facade of the law, the supervisor and the estimators (module docstring):
    construction from settings or FMU parameters, the host's step, the outputs,
    the state and the events.

    Parameters
    ----------
    config : ControllerConfig or MagnetParameters, optional
        The settings; or the nominal plant, with the other settings given as
        keywords (``MaglevController(params, Ts=..., tau=...)``, the fields of
        ``ControllerConfig``).
    **settings
        Fields of ``ControllerConfig`` (only when ``config`` is not one).

    Attributes
    ----------
    config : ControllerConfig
        The settings.
    state : ControllerState
        What the last sample left (``get_state`` / ``set_state`` copy it).
    sensors : GapSensorMonitor
        Plausibility of the gap readings (``maglev.sensors``); its ``fault``
        and ``events`` say what it did.
    g_op, i_op : float
        Operating point of the present cell [m], [A].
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

    # -- settings, for reading ------------------------------------------------------------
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

    # -- state ------------------------------------------------------------------------------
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
        """One communication step of ``h`` seconds: one sample, designed for h; the voltages [V].

        The controller outputs one voltage per step, so its sample period is
        the host's step: it samples once and uses the designs for h
        (``maglev.timing.design_period``; made, or between the nodes of the design
        grid interpolated from theirs (``timing.design_nodes``), when h is first seen, memoised),
        every per-sample coefficient at h. Served: h in ``config.served_steps``
        (Ts / 10 to tau / 10 at most; ``maglev.timing`` says why). A step
        shorter than ``timing.HOLD_FRACTION`` Ts is a hold: no sample, the
        voltages unchanged.

        Raises
        ------
        ValueError
            For a mode other than 0, 1, 2, or a step outside the served range
            (the message names Ts and the steps served); the state is unchanged.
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

    # -- outputs ----------------------------------------------------------------------------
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
