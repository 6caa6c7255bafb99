"""The discrete controller: observers, gap-length, zero-power and semi-zero-power control.

One instance controls all three degrees of freedom. Each sample
(``MaglevController.sample``) runs these stages, in this order, each a method
of its own name:

1. ``awaiting_measurement``: before the first measurement the controller
   waits, with zero voltage (unconnected inputs read 0);
2. ``sensors.check`` (``maglev.sensors``): a stuck, jumped or out-of-range
   gap sensor is replaced by its reconstruction from the other three; then
   the measured gaps and currents are decomposed into virtual
   (z, alpha, beta) quantities with eq. (1) (``maglev.geometry``);
2b. ``_check_timing`` (``maglev.timing.DelayEstimator``): which voltage the
   coils responded to over the last step, the last sample's or the one
   before; with delay_steps auto a persistent answer switches the delay the
   design assumes (``_repredict``, ``_retime``: bumpless), with an explicit
   0 or 1 it is reported (``drain_events``); ``_retime`` also changes to the
   designs of the host's step when it changes;
2c. ``_identify_coil`` (``maglev.coil.CoilEstimator``, with ``adapt_coil``):
   each coil's L and R from its flux balance; when the identified coil
   differs from the one the designs are made for by more than 10 %, the
   controller's model takes it (``_adopt_coil``: designs, operating-point
   voltage, current limiter; bumpless);
3. ``_start``: on the first measurement, the observers start at it;
4. ``_correct``: each degree of freedom's observer (Luenberger, or the
   disturbance observer of eq. 22) is corrected with the measured lift and
   current (a current estimator);
5. ``_lift_references``: the command the gap-length loop follows: the gap
   command (gap-length control, eq. 18) or, in semi-zero-power control
   (Fig. 10, eq. 25), the lift at which the low-passed disturbance estimate
   would be carried with zero current;
6. ``_control_law``: each virtual voltage by state feedback (``_feedback``)
   with the integral of the gap deviation (gap-length control, eq. 18), of
   the current (zero-power control, eq. 21), or with the preliminary gain of
   eq. (17) only; on a change of mode the integral starts where it gives the
   voltage just applied (bumpless transfer);
7. ``_limit``: the coil voltages composed with eq. (1) and limited to the
   amplifier's +/- e_max and so that no coil current is driven past i_min
   (the flux of a pole reverses at -E_PM / N) or i_max;
8. ``_integrate``: the integrators advanced with the limited voltages fed
   back (back-calculation: no wind-up);
9. ``_predict``: the observers predict the next sample with the limited
   voltages;
10. ``_record``: the outputs of the sample (estimates, command, voltages);
11. ``_reschedule``: the gain schedule follows the operating point (below).

Sample period. One sample per communication step h, with the design for h
(``MaglevController.step``, ``maglev.timing``: h from Ts / 10 to tau / 10
is served). Ts defaults to 1 ms: the paper's controller is a PC with A/D
and D/A boards, the Kessler poles (|s| = 57 rad/s at tau = 0.05 s) and the
observer's (4 to 6 times faster, ``maglev.design.OBSERVER_SPEEDS``: at most
340 rad/s, 54 Hz) lie far below the Nyquist frequency of 500 Hz, so the
discrete design behaves like the paper's continuous one while a sample stays
cheap enough for a software controller.

Gain scheduling. A design made only at z0 = 5.49 mm is unstable at 7 mm and
beyond in gap-length mode (see ``../shared/design-notes.md``); the linear
model depends on the gap and on the current. The controller therefore
designs at the operating point it is at: the measured centre gap and common
current, low-passed (``schedule_coefficient``), select a cell of a grid
(0.25 mm by 0.5 A, ``schedule_cell``, ``cell_centre``) with hysteresis
(``within_cell``), and each cell's design is computed from the nominal
parameters when it is first used (``cell_designs``). A change of cell or of
mode keeps the voltage continuous: the integral states carry over a change of
cell, whose operating points all are equilibria of the nominal model (the
voltage moves only by the small change of the gains times the small deviation
from the operating point), and a change of mode resets them so that the new
law gives the voltage just applied (bumpless transfer).

Settings. ``ControllerConfig`` holds every setting (one frozen value, also the
key of the design cache); ``ControllerConfig.from_parameters`` maps the
controller FMU's parameter values onto it. ``ControllerState`` holds what one
sample leaves for the next; ``get_state`` / ``set_state`` copy it exactly.

Coordinates are the paper's: lift = g_op - gap (positive when the magnet
rises), current deviation di = i - i_op, and F_d positive downward.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
import dataclasses
from dataclasses import dataclass, field
from functools import lru_cache
from operator import mul

from . import coil as coil_id
from . import geometry, timing
from .design import VOLTAGE_DISTURBANCE, DofDesign, design_dof, dof_model
from .modes import GAP_LENGTH, MODES, SEMI_ZERO_POWER, ZERO_POWER
from .metadata import refuse_unknown
from .parameters import (CONTROLLER_PARAMETERS, GAP_TRACK, MAGNET_PARAMETERS,
                         MagnetParameters, default_i_min)
from .sensors import NONE, GapSensorMonitor

#: Grid of the gain schedule: gap [m] and current [A] per cell.
CELL_GAP, CELL_CURRENT = 0.25e-3, 0.5
#: A cell is left when the operating point is this many cell widths from its centre.
HYSTERESIS = 0.75
#: Gaps the schedule has cells for [m]: a gap beyond them uses the nearest cell.
SCHEDULE_GAPS = (3e-3, 11e-3)
#: Time constant of the low-pass filter on the scheduling variables [s]. The
#: schedule must follow the magnet closely: with 2 ms a 5 mm -> 7 mm step
#: overshoots by 6.7 % (Kessler's linear response: 6.2 %), with 20 ms by 9 %.
SCHEDULE_TAU = 2e-3
#: Time constant with which the current limiter lets a current approach its limit [s].
CURRENT_LIMIT_TAU = 2e-3
# The default lowest coil current, default_i_min, is defined with the controller's parameters
# (maglev.parameters); it is imported here for the configuration and its readers.


# -- the gain schedule's rule ---------------------------------------------------------------
def schedule_coefficient(Ts: float) -> float:
    """Gain a of the scheduling low-pass, x += a (measured - x), for sample period Ts [s] [-]."""
    return 1.0 - math.exp(-Ts / SCHEDULE_TAU)


def schedule_cell(gap: float, current: float, i_min: float, i_max: float) -> tuple[int, int]:
    """The cell (gap index, current index) of an operating point (gap [m], current [A]).

    The gap is held to ``SCHEDULE_GAPS`` and the current to [i_min, i_max] first.
    """
    g = min(max(gap, SCHEDULE_GAPS[0]), SCHEDULE_GAPS[1])
    i = min(max(current, i_min), i_max)
    return (round(g / CELL_GAP), round(i / CELL_CURRENT))


def cell_centre(cell: tuple[int, int]) -> tuple[float, float]:
    """Operating point (g_op [m], i_op [A]) a cell's design is made at."""
    return cell[0] * CELL_GAP, cell[1] * CELL_CURRENT


def within_cell(cell: tuple[int, int], gap: float, current: float) -> bool:
    """Whether the schedule stays in ``cell`` at the (low-passed) point (gap [m], current [A]).

    It stays while both are within HYSTERESIS cell widths of the centre (a NaN
    leaves the cell).
    """
    g_c, i_c = cell_centre(cell)
    return abs(gap - g_c) <= HYSTERESIS * CELL_GAP and abs(current - i_c) <= HYSTERESIS * CELL_CURRENT


# -- settings -------------------------------------------------------------------------------
#: The defaults of the settings: the controller FMU's (``maglev.parameters.CONTROLLER_PARAMETERS``).
_DEFAULT = CONTROLLER_PARAMETERS.defaults()
#: The settings checked one by one against their declared ranges, in this order (the gap
#: sensors' range, a pair, is checked after them).
_CHECKED = ("Ts", "tau", "fc", "e_max", "delay_steps", "i_min", "i_max", "z_min", "z_max")
#: FMU parameters whose ``ControllerConfig`` field has another name (and is a bool).
_FLAGS = {"observer": "disturbance_observer", "integral": "integral", "adapt_coil": "adapt_coil"}


@dataclass(frozen=True)
class ControllerConfig:
    """Every setting of the controller, checked; also the key of its design cache.

    Parameters
    ----------
    params : MagnetParameters
        Nominal plant the design uses (Table 1 by default).
    Ts : float
        Sample period of the design at initialisation and for a host that
        steps by Ts [s]; a host step h in ``served_steps`` is served with a
        design for h (``MaglevController.step``).
    tau : float
        Kessler equivalent time constant [s].
    fc : float
        Cut-off of the semi-zero-power low-pass filter [Hz].
    e_max : float
        Amplifier voltage limit per coil [V].
    delay_steps : int
        Computational delay the design assumes: 0 (the voltage computed from
        the samples at t acts from t, as under a Gauss-Seidel master), 1 (it
        acts one sample later, as under a Jacobi master) or ``timing.AUTO``
        = -1 (the default: start at 0 and follow what the measurements say,
        ``maglev.timing.DelayEstimator``). With 0 or 1 the estimator still
        runs and a contradiction is reported (``MaglevController.drain_events``).
    disturbance_observer : bool
        Use the disturbance observer of eq. (22) (default) or the plain
        Luenberger observer of eq. (12).
    integral : bool
        Gap-length control with the integral of the gap deviation (default)
        or with the preliminary gain of eq. (17) only (Fig. 6 (a)).
    adapt_coil : bool
        Identify the coils' L and R while running and design for them when
        they differ from ``params``' by more than 10 % (the default;
        ``maglev.coil``), or keep ``params``' throughout.
    z_min, z_max : float
        Range of the gap command [m]; the semi-zero-power command is kept in it.
    i_min, i_max : float
        Coil current limits [A]; i_min must stay above -E_PM / N. i_min None
        (the default) is ``default_i_min(params)``, resolved at construction:
        ``dataclasses.replace`` of ``params`` alone keeps the old value.
    gap_sensor_min, gap_sensor_max : float
        Range of the gap sensors [m] (``maglev.sensors``); a reading outside is invalid.

    Raises
    ------
    ValueError
        Naming the first setting out of its range.
    """

    params: MagnetParameters = field(default_factory=MagnetParameters)
    Ts: float = _DEFAULT["Ts"]
    tau: float = _DEFAULT["tau"]
    fc: float = _DEFAULT["fc"]
    e_max: float = _DEFAULT["e_max"]
    delay_steps: int = _DEFAULT["delay_steps"]
    disturbance_observer: bool = bool(_DEFAULT["observer"])
    integral: bool = bool(_DEFAULT["integral"])
    adapt_coil: bool = bool(_DEFAULT["adapt_coil"])
    z_min: float = _DEFAULT["z_min"]
    z_max: float = _DEFAULT["z_max"]
    i_min: float | None = None
    i_max: float = _DEFAULT["i_max"]
    gap_sensor_min: float = _DEFAULT["gap_sensor_min"]
    gap_sensor_max: float = _DEFAULT["gap_sensor_max"]

    def __post_init__(self):
        p = self.params
        if not isinstance(p, MagnetParameters):
            raise TypeError(f"ControllerConfig.params must be MagnetParameters, not {type(p).__name__}")
        p.validate()
        # every range is the declared one (CONTROLLER_PARAMETERS); i_min's lower end is the
        # nominal plant's flux reversal, so its E_PM and N go with the values
        i_min = default_i_min(p) if self.i_min is None else self.i_min
        values = {name: getattr(self, name) for name in CONTROLLER_PARAMETERS.names()
                  if name not in _FLAGS}
        values.update(i_min=i_min, E_PM=p.E_PM, N=p.N)
        for name in _CHECKED:
            CONTROLLER_PARAMETERS.check(name, values[name], values)
        lo, hi = self.gap_sensor_min, self.gap_sensor_max
        if not (CONTROLLER_PARAMETERS["gap_sensor_min"].ok(lo, values)
                and CONTROLLER_PARAMETERS["gap_sensor_max"].ok(hi, values)):
            raise ValueError(f"parameters gap_sensor_min = {lo!r}, gap_sensor_max = {hi!r} are out "
                             f"of range: allowed 0 <= gap_sensor_min < gap_sensor_max")
        object.__setattr__(self, "i_min", i_min)
        object.__setattr__(self, "delay_steps", int(self.delay_steps))
        object.__setattr__(self, "disturbance_observer", bool(self.disturbance_observer))
        object.__setattr__(self, "integral", bool(self.integral))
        object.__setattr__(self, "adapt_coil", bool(self.adapt_coil))

    @classmethod
    def from_parameters(cls, values: Mapping[str, float]) -> "ControllerConfig":
        """The configuration of the controller FMU's parameter values.

        The one mapping from the FMU's parameters to the model, used by the
        controller FMU (``fmu_src/maglev_controller_slave.py``, through
        ``MaglevController.from_parameters``) and by every plain-Python or
        linear model of a scenario (``cosim.bench``, ``cosim.paper``).

        Parameters
        ----------
        values : mapping
            FMU parameter name -> value: the names of
            ``maglev.parameters.CONTROLLER_PARAMETERS`` (``observer`` and
            ``integral`` 0 or 1) and the nominal plant's ``MAGNET_PARAMETERS``.
            A name left out takes its default.

        Raises
        ------
        ValueError
            For a name the controller FMU does not have, or a value out of range.
        """
        refuse_unknown(values, (CONTROLLER_PARAMETERS, MAGNET_PARAMETERS), "controller")
        settings = CONTROLLER_PARAMETERS.pick(values)
        for name, flag in _FLAGS.items():
            if name in settings:
                CONTROLLER_PARAMETERS.check(name, settings[name])
                settings[flag] = bool(settings.pop(name))
        params = MagnetParameters(**{name: float(value) for name, value
                                     in MAGNET_PARAMETERS.pick(values).items()})
        return cls(params=params, **settings)

    @property
    def observer_states(self) -> int:
        """Number of states of each degree of freedom's observer."""
        return (5 if VOLTAGE_DISTURBANCE else 4) if self.disturbance_observer else 3

    @property
    def lpf_coefficient(self) -> float:
        """Gain a of the semi-zero-power low-pass, F += a (F_d_hat - F): 1 - exp(-2 pi fc Ts) [-]."""
        return lpf_coefficient(self.fc, self.Ts)

    @property
    def served_steps(self) -> tuple[float, float]:
        """Shortest and longest communication step served [s] (``maglev.timing.served_steps``)."""
        return timing.served_steps(self.Ts, self.tau, self.fc)

    @property
    def initial_delay(self) -> int:
        """The delay the design assumes at the start: delay_steps, or 0 for auto."""
        return 0 if self.delay_steps == timing.AUTO else self.delay_steps

    def with_coil(self, coil: tuple[float, float]) -> "ControllerConfig":
        """This configuration with its nominal plant's L and R times ``coil`` = (L, R) factors [-]."""
        if coil == (1.0, 1.0):
            return self
        p = self.params
        return dataclasses.replace(self, params=p.with_(L=p.L * coil[0], R=p.R * coil[1]))


def lpf_coefficient(fc: float, Ts: float) -> float:
    """Gain of the semi-zero-power low-pass at cut-off fc [Hz] and sample period Ts [s] [-]."""
    return 1.0 - math.exp(-2.0 * math.pi * fc * Ts)


def design_law(mode: int) -> int:
    """The design a mode uses: ZERO_POWER, or GAP_LENGTH (also for semi-zero-power)."""
    return ZERO_POWER if mode == ZERO_POWER else GAP_LENGTH


@lru_cache(maxsize=4096)
def cell_designs(config: ControllerConfig, cell: tuple[int, int], law: int,
                 Ts: float | None = None,
                 delay: int | None = None) -> tuple[DofDesign, DofDesign, DofDesign]:
    """The three degrees of freedom's designs at a cell's centre, memoised.

    ``law`` is ``design_law(mode)``; ``Ts`` the sample period [s] and ``delay``
    the delay assumed (0 or 1), by default the configuration's. The two tilts
    share one design when their models are equal (J_alpha = J_beta).
    """
    Ts = config.Ts if Ts is None else Ts
    delay = config.initial_delay if delay is None else delay
    g_op, i_op = cell_centre(cell)
    integral = config.integral or law == ZERO_POWER
    made: dict = {}
    designs = []
    for dof in range(3):
        model = dof_model(config.params, dof, g_op, i_op)
        if model not in made:
            made[model] = design_dof(model, Ts, config.tau, law, delay,
                                     config.disturbance_observer, integral)
        designs.append(made[model])
    return tuple(designs)


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


# -- state ------------------------------------------------------------------------------------
@dataclass(slots=True)
class ControllerState:
    """What one sample leaves for the next.

    Every value is immutable (numbers, None, tuples of numbers or of tuples of
    numbers): the samples replace values, never change them in place, so a
    copy of the fields (``copy``) is an exact copy of the state.
    Per-degree-of-freedom values are tuples (z, alpha, beta).

    Attributes
    ----------
    started : bool
        A measurement has come and the observers started at it.
    mode : int or None
        Mode of the last sample (None before the first).
    cell : tuple of 2 int
        The gain schedule's cell (``schedule_cell``).
    sched : tuple of 2 float
        Low-passed scheduling gap [m] and current [A].
    xbar : tuple
        Observer predictions for the coming sample, (lift, lift rate, di[, F_d, voltage]).
    xhat : tuple
        Observer estimates of the last sample.
    uI : tuple
        Integral part of each virtual voltage [V].
    e_prev : tuple
        Virtual voltage applied last [V].
    Flpf : tuple
        Low-passed disturbance estimates of semi-zero-power control [N].
    z_star : float
        Gap command the gap-length loop followed [m] (the gap, in zero-power mode).
    Fd : float
        Estimated vertical disturbance force, downward positive [N].
    out : tuple of 4 float
        Coil voltages of the last sample [V].
    period : float
        Sample period the present designs are made for [s] (``timing.design_period``).
    delay : int
        Delay the present designs assume (0 or 1).
    h_last : float
        The communication step of the last sample [s]: the time to this one.
    coil : tuple of 2 float
        The coils' (L, R) the designs are made for, as factors of the
        configuration's nominal plant (``maglev.coil``; (1, 1) until adopted).
    late : bool
        The host samples late (``maglev.timing``, reverse Gauss-Seidel): the
        time since the last sample is the present step, not ``h_last``.
    """

    started: bool
    mode: int | None
    cell: tuple
    sched: tuple
    xbar: tuple
    xhat: tuple
    uI: tuple
    e_prev: tuple
    Flpf: tuple
    z_star: float
    Fd: float
    out: tuple
    period: float
    delay: int
    h_last: float
    coil: tuple = (1.0, 1.0)
    late: bool = False

    def copy(self) -> "ControllerState":
        """An exact, independent copy (the values are immutable)."""
        return ControllerState(self.started, self.mode, self.cell, self.sched, self.xbar,
                               self.xhat, self.uI, self.e_prev, self.Flpf, self.z_star, self.Fd,
                               self.out, self.period, self.delay, self.h_last, self.coil,
                               self.late)


def awaiting_measurement(gaps, currents) -> bool:
    """Whether the inputs are what unconnected inputs read: every gap at or below 0, no current."""
    return max(gaps) <= GAP_TRACK and not any(currents)


class MaglevController:
    """Discrete 3-degree-of-freedom controller of the 4-pole hybrid magnet.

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
        self.config = c = config
        p = c.params
        self._served = c.served_steps
        self._rates = {}
        self.sensors = GapSensorMonitor(c.Ts, c.gap_sensor_min, c.gap_sensor_max,
                                        i_min=c.i_min, i_max=c.i_max)
        #: Which voltage the coils respond to (``maglev.timing.DelayEstimator``).
        self.timing = timing.DelayEstimator(p)
        #: The coils' L and R from the data (``maglev.coil.CoilEstimator``).
        self.coil = coil_id.CoilEstimator(p)
        #: Messages of the timing check since the last ``drain_events``.
        self.events: list[str] = []
        self._models = {}
        self.reset()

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
        """The configuration the designs are made for: ``config`` with the coil adopted."""
        return self._model

    @property
    def assumed_delay(self) -> int:
        """Delay the present designs assume: 0 or 1 (delay_steps, or auto's present decision)."""
        return self.state.delay

    # -- state ------------------------------------------------------------------------------
    def reset(self, gap: float | None = None, current: float = 0.0) -> None:
        """Start afresh, at rest at ``gap`` (default z0) with ``current``, waiting for a measurement."""
        c = self.config
        R = c.params.R
        gap = c.params.z0 if gap is None else gap
        n = c.observer_states
        cell = schedule_cell(gap, current, c.i_min, c.i_max)
        g_op, i_op = cell_centre(cell)
        zeros = (0.0,) * n
        xbar_z = (g_op - gap, 0.0, current - i_op) + (0.0,) * (n - 3)
        self.state = ControllerState(
            started=False, mode=None, cell=cell, sched=(gap, current),
            xbar=(xbar_z, zeros, zeros), xhat=(xbar_z, zeros, zeros),
            uI=(0.0, 0.0, 0.0), e_prev=(R * current, 0.0, 0.0), Flpf=(0.0, 0.0, 0.0),
            z_star=gap, Fd=0.0, out=(R * current,) * 4, period=c.Ts, delay=c.initial_delay,
            h_last=c.Ts, coil=(1.0, 1.0), late=False)
        self.timing.reset()
        self.coil.reset()
        self._set_model()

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
        """The sensor monitor's and the timing check's messages since the last call."""
        ev = self.sensors.drain_events() + self.events
        self.events = []
        return ev

    # -- scheduling -------------------------------------------------------------------------
    def _set_model(self) -> None:
        """The configuration of the coil adopted (``state.coil``): designs, limiter, operating point."""
        self._model = m = self._model_of(self.state.coil)
        p = m.params
        a = p.L / CURRENT_LIMIT_TAU
        self._limit_line = (p.R - a, a * m.i_min, a * m.i_max)
        self._sync_designs()

    def _model_of(self, coil: tuple[float, float]) -> ControllerConfig:
        """``config.with_coil(coil)``, memoised; ValueError for a coil beyond the parameters' ranges."""
        m = self._models.get(coil)
        if m is None:
            m = self._models[coil] = self.config.with_coil(coil)
        return m

    def _sync_designs(self):
        """The operating point of the present cell; its designs are made on first use."""
        self.g_op, self.i_op = cell_centre(self.state.cell)
        self.e_op = (self._model.params.R * self.i_op, 0.0, 0.0)
        self._gop3, self._iop3 = (self.g_op, 0.0, 0.0), (self.i_op, 0.0, 0.0)
        self._designs = {}
        self._set_rates(self.state.period)

    def _set_rates(self, period: float) -> None:
        """The per-sample coefficients of the sample period [s]: low-passes and sensor counts."""
        r = self._rates.get(period)
        if r is None:
            r = self._rates[period] = (lpf_coefficient(self.config.fc, period),
                                       schedule_coefficient(period))
        self._lpf, self._sched = r
        self.sensors.set_period(period)

    def designs(self, mode):
        """The three degrees of freedom's designs for ``mode`` in the present cell, period, delay."""
        d = self._designs.get(mode)
        if d is None:
            st = self.state
            d = self._designs[mode] = cell_designs(self._model, st.cell, design_law(mode),
                                                   st.period, st.delay)
        return d

    def _retime(self, period: float, delay: int) -> None:
        """Designs for another sample period [s] or delay (0/1); the law carried over.

        As on a change of cell (``_reschedule``, velocity form): uI moves so
        that the new law, with the last estimates, gives the voltage just
        applied; the next voltage differs from it only by the new law's
        increment. (A mode change's reset instead, which holds the voltage for
        a sample, would hold it on every step of a host with mixed steps.)
        """
        st = self.state
        if period == st.period and delay == st.delay:
            return
        old_fb = None
        if st.mode is not None:
            old = self.designs(st.mode)
            old_fb = [self._feedback(old[j], j, st.xhat[j]) for j in range(3)]
        st.period, st.delay = period, delay
        self._designs = {}
        self._set_rates(period)
        if old_fb is not None:
            new = self.designs(st.mode)
            st.uI = tuple(st.uI[j] + self._feedback(new[j], j, st.xhat[j]) - old_fb[j]
                          for j in range(3))

    def _repredict(self, delay: int) -> None:
        """The observers' last prediction made again with the voltage that acted under ``delay``.

        On a switch of the delay assumed the prediction for this sample was made
        with the other voltage (the last sample's, or the one before); it is made
        again, with the designs it was made with, from the last estimates.
        """
        st = self.state
        if st.mode is None or self.timing.e2 is None:
            return
        acting = geometry.to_virtual(self.timing.e2 if delay else self.timing.e1)
        e_op = self.e_op
        xbar = []
        for j, D in enumerate(self.designs(st.mode)):
            de = acting[j] - e_op[j]
            xh = st.xhat[j]
            xbar.append(tuple([sum(map(mul, row, xh)) + g * de + o
                               for row, g, o in zip(D.Phi, D.Gam, D.off)]))
        st.xbar = tuple(xbar)

    def _check_timing(self, gaps, currents, h) -> int:
        """Stage 2b: what the measurements say of the delay and of the sampling; the delay to
        design for (0/1). ``state.late`` follows the sampling found (and ``_interval``)."""
        st = self.state
        est = self.timing
        contradicted = est.observe(gaps, currents, st.h_last, st.delay, h, st.late)
        if est.late_found:
            st.late = not st.late
            est.resampled()
            self.coil.reset()       # its data were regressed over the other interval
            return st.delay
        if not contradicted:
            return st.delay
        other = 1 - st.delay
        if self.config.delay_steps == timing.AUTO:
            est.switched()
            self._repredict(other)
            self.coil.restart()     # its regression paired the currents with the other voltage
            return other
        if est.count == timing.PERSISTENCE:     # once, when the contradiction is found
            said = ("the sample before the last (one sample of delay: a Jacobi master)" if other
                    else "the last sample (no delay: a Gauss-Seidel master)")
            self.events.append(
                f"timing: the coil currents follow the voltage of {said} on {timing.PERSISTENCE} "
                f"informative samples in a row, but delay_steps = {st.delay}; the magnet may be "
                f"lost: set delay_steps = {other}, or -1 (auto) to follow the host")
        return st.delay

    def _identify_coil(self, gaps, currents) -> None:
        """Stage 2c: the coils' L and R from the data; the designs follow a coil 10 % away."""
        st, est, t = self.state, self.coil, self.timing
        if self.sensors.fault != NONE:
            # a reconstructed gap carries its sensor's fault into the flux balance
            est.interrupt()
            return
        est.observe(gaps, currents, self._interval, st.delay, t.e1, t.e2)
        if st.mode is None or t.favour != st.delay:
            # only once the data say the voltage paired with the currents is the one that acted
            return
        found = est.decision(st.coil)
        if found is None:
            return
        coil = (coil_id.quantise(found[0]), coil_id.quantise(found[1]))
        try:
            self._model_of(coil)
        except ValueError:
            return      # a coil beyond the parameters' ranges (a nominal near its end): kept
        if coil != st.coil:
            est.adopted()
            self._adopt_coil(coil, found)

    def _adopt_coil(self, coil, found) -> None:
        """Designs for the coil ``coil`` = (L, R) factors [-]; the law carried over (velocity form).

        As on a change of cell (``_reschedule``): uI moves so that the new law,
        with the last estimates, gives the voltage just applied.
        """
        st = self.state
        if coil == st.coil:
            return
        old = self.designs(st.mode)
        old_fb = [self._feedback(old[j], j, st.xhat[j]) for j in range(3)]
        old_eop = self.e_op
        st.coil = coil
        self._set_model()
        new = self.designs(st.mode)
        st.uI = tuple(st.uI[j] + self._feedback(new[j], j, st.xhat[j]) - old_fb[j]
                      + old_eop[j] - self.e_op[j] for j in range(3))
        p = self.config.params
        self.events.append(
            f"coil: the measurements give L = {1e3 * p.L * found[0]:.4g} mH and R = "
            f"{p.R * found[1]:.4g} ohm ({found[0]:.3g} and {found[1]:.3g} of the nominal "
            f"{1e3 * p.L:.4g} mH, {p.R:.4g} ohm): the designs are now made for "
            f"{coil[0]:.4g} and {coil[1]:.4g} of them")

    def _feedback(self, D, j, xh):
        """Proportional part F x of degree of freedom j with design D [V]."""
        de_prev = self.state.e_prev[j] - self.e_op[j]
        return D.Fx[0] * xh[0] + D.Fx[1] * xh[1] + D.Fx[2] * xh[2] + D.Fu * de_prev

    def _reschedule(self, gz, iz, mode):
        """Follow the operating point; on a change of cell, carry the control law over.

        The voltage is e = e_op + uI - F x_hat. On a change of cell the
        estimates are re-expressed about the new operating point and uI is
        moved so that the new law would have given the voltage just applied
        (the velocity form of the scheduled controller): the next voltage then
        differs from it only by the new law's increment.
        """
        st, c = self.state, self.config
        a = self._sched
        sg, si = st.sched
        sg += a * (gz - sg)
        si += a * (iz - si)
        st.sched = (sg, si)
        if not c.integral and mode != ZERO_POWER:
            # The law without integral (eq. 17) is positional, e = e_op + Kr lift_ref - F x,
            # with no integral state to absorb a change of cell: a schedule that follows the
            # magnet would cancel its own feedback (a 1 kg payload sets off a growing
            # oscillation). It keeps the design of the cell it started in.
            return False
        if within_cell(st.cell, sg, si):
            return False
        new = schedule_cell(sg, si, c.i_min, c.i_max)
        if new == st.cell:
            return False
        old = self.designs(mode)
        old_fb = [self._feedback(old[j], j, st.xhat[j]) for j in range(3)]
        old_eop, g_c, i_c = self.e_op, self.g_op, self.i_op
        st.cell = new
        self._sync_designs()
        # re-express the vertical estimates about the new point
        dg, di = self.g_op - g_c, i_c - self.i_op
        st.xbar = ((st.xbar[0][0] + dg, st.xbar[0][1], st.xbar[0][2] + di, *st.xbar[0][3:]),
                   *st.xbar[1:])
        st.xhat = ((st.xhat[0][0] + dg, st.xhat[0][1], st.xhat[0][2] + di, *st.xhat[0][3:]),
                   *st.xhat[1:])
        designs = self.designs(mode)
        st.uI = tuple(st.uI[j] + (self._feedback(designs[j], j, st.xhat[j]) - old_fb[j]
                                  + old_eop[j] - self.e_op[j]) for j in range(3))
        return True

    # -- one sample -------------------------------------------------------------------------
    def sample(self, gaps, currents, z_ref: float, mode: int, period: float | None = None,
               h: float | None = None):
        """One controller sample: measurements in, four coil voltages [V] out.

        After the mode is checked, the stages run in the order of the module
        docstring (numbered beside each call); stage 2b (``_check_timing``)
        and the change to the designs of ``period`` and of the delay found
        (``_retime``) come between stages 2 and 3.

        Parameters
        ----------
        gaps : sequence of 4 float
            Measured gaps of poles 1..4 [m].
        currents : sequence of 4 float
            Measured coil currents [A].
        z_ref : float
            Gap command of gap-length mode [m].
        mode : int
            0 gap-length, 1 zero-power, 2 semi-zero-power.
        period : float, optional
            Sample period to design for [s] (default: the present one).
        h : float, optional
            Time to the next sample [s] (default: ``period``).
        """
        if mode not in MODES:
            raise ValueError(f"input mode = {mode!r} is out of range: allowed 0, 1, 2")
        if not self.state.started and awaiting_measurement(gaps, currents):     # stage 1
            # Unconnected inputs (fmpy.ssp starts every connector at 0): starting the observers
            # there and seeing the magnet 5 mm away a sample later would read as a fall at
            # 5 m/s; the controller waits, with zero voltage, for a measurement.
            return self.state.out
        period = self.state.period if period is None else period
        if period != self.sensors.Ts:
            self.sensors.set_period(period)
        gaps = self.sensors.check(gaps, currents)                              # stage 2
        currents = tuple(currents)
        gv = geometry.to_virtual(gaps)
        iv = geometry.to_virtual(currents)
        if not self.state.started:
            self._start(gv, iv)                                                # stage 3
        st = self.state
        h = period if h is None else h
        delay = self._check_timing(gaps, currents, h)                          # stage 2b
        # the time since the last sample: the last step, or this one when the host samples late
        self._interval = h if st.late else st.h_last
        last = st.period
        self._retime(period, delay)
        if st.late and st.period != last:
            # sampled late: the prediction for this sample was made over the last step, but the
            # coils saw this one
            self._repredict(st.delay)
        if self.config.adapt_coil:
            self._identify_coil(gaps, currents)                                # stage 2c
        bumpless = self.state.mode != mode     # includes the first sample: start bumpless
        designs = self.designs(mode)
        xhat = self._correct(designs, gv, iv)                                  # stage 4
        lift_ref = self._lift_references(designs, xhat, z_ref, mode, bumpless)  # stage 5
        e_cmd = self._control_law(designs, xhat, lift_ref, bumpless)           # stage 6
        coil = self._limit(e_cmd, currents)                                    # stage 7
        ev = geometry.to_virtual(coil)
        self._integrate(designs, ev, e_cmd, gv, iv, lift_ref, mode)            # stage 8
        self._predict(designs, xhat, ev)                                       # stage 9
        self._record(xhat, ev, coil, gv, lift_ref, mode)                       # stage 10
        self._reschedule(gv[0], iv[0], mode)                                   # stage 11
        self.state.h_last = h
        self.timing.output(coil)
        return coil

    def _start(self, gv, iv) -> None:
        """First measurement: start the observers, the schedule and the command at it."""
        self.reset(gv[0], iv[0])
        st = self.state
        pad = (0.0,) * (self.config.observer_states - 3)
        st.xbar = (st.xbar[0], (-gv[1], 0.0, iv[1]) + pad, (-gv[2], 0.0, iv[2]) + pad)
        st.z_star = gv[0]
        st.started = True

    def _correct(self, designs, gv, iv) -> tuple:
        """Observer correction (current estimator): x_hat = x_bar + M (y - C x_bar)."""
        xbar, g_op, i_op = self.state.xbar, self._gop3, self._iop3
        xhat = []
        for j, D in enumerate(designs):
            xb = xbar[j]
            r0 = g_op[j] - gv[j] - xb[0]        # measured lift minus predicted
            r1 = iv[j] - i_op[j] - xb[2]        # measured current deviation minus predicted
            xhat.append(tuple([x + m0 * r0 + m1 * r1 for x, (m0, m1) in zip(xb, D.M)]))
        return tuple(xhat)

    def _lift_references(self, designs, xhat, z_ref, mode, bumpless) -> list:
        """The lift each degree of freedom's gap-length loop follows [m]."""
        st, c = self.state, self.config
        g_op, i_op = self._gop3, self._iop3
        if mode == SEMI_ZERO_POWER and c.disturbance_observer:
            flpf = list(st.Flpf)
            lift_ref = [0.0, 0.0, 0.0]
            for j, D in enumerate(designs):
                if bumpless:
                    # the command starts where the last one was
                    last = st.z_star if j == 0 else -(st.xhat[j][0])
                    flpf[j] = D.f_off - D.K_B * i_op[j] + D.K_A * (g_op[j] - last)
                flpf[j] += self._lpf * (xhat[j][3] - flpf[j])
                # eq. (25): the lift at which the current would be i* = 0
                zs = g_op[j] - (flpf[j] - D.f_off + D.K_B * i_op[j]) / D.K_A
                if j == 0:
                    zs = _clamp(zs, c.z_min, c.z_max)
                lift_ref[j] = g_op[j] - zs
            st.Flpf = tuple(flpf)
            return lift_ref
        zs = _clamp(z_ref, c.z_min, c.z_max) if math.isfinite(z_ref) else st.z_star
        return [g_op[0] - zs, 0.0, 0.0]

    def _control_law(self, designs, xhat, lift_ref, bumpless) -> list:
        """Virtual voltage deviations e - e_op before the limits [V]."""
        st, e_op = self.state, self.e_op
        uI = list(st.uI)
        e_cmd = [0.0, 0.0, 0.0]
        for j, D in enumerate(designs):
            fb = self._feedback(D, j, xhat[j])
            if D.Fw == 0.0:        # eq. (17): preliminary gain, no integral
                e_cmd[j] = D.Kr * lift_ref[j] - fb
            else:
                if bumpless:
                    # the integral part that gives the voltage just applied
                    uI[j] = (st.e_prev[j] - e_op[j]) + fb
                e_cmd[j] = uI[j] - fb
        st.uI = tuple(uI)
        return e_cmd

    def _limit(self, e_cmd, currents) -> tuple:
        """Coil voltages of eq. (1), within +/- e_max and the current limits [V]."""
        e_op = self.e_op
        coil = geometry.to_poles(e_cmd[0] + e_op[0], e_cmd[1] + e_op[1], e_cmd[2] + e_op[2])
        emax = self.config.e_max
        slope, lo0, hi0 = self._limit_line
        lim = []
        for ek, i in zip(coil, currents):
            # the voltage that would take the current to its limit in CURRENT_LIMIT_TAU
            lo_raw = slope * i + lo0
            hi_raw = slope * i + hi0
            lo = lo_raw if lo_raw > -emax else -emax
            hi = hi_raw if hi_raw < emax else emax
            if lo > hi:
                # a current so far beyond a limit that even the full voltage cannot bring it
                # back in CURRENT_LIMIT_TAU: the full voltage against it
                lo = hi = -emax if hi_raw < -emax else emax
            lim.append(lo if ek < lo else (hi if ek > hi else ek))
        return tuple(lim)

    def _integrate(self, designs, ev, e_cmd, gv, iv, lift_ref, mode) -> None:
        """Back-calculation: the integral part that gives the limited voltage ``ev``, then
        the integral of the current (zero-power, command 0) or of the lift error."""
        st, e_op, g_op = self.state, self.e_op, self._gop3
        Ts = st.period
        zero_power = mode == ZERO_POWER
        uI = list(st.uI)
        for j, D in enumerate(designs):
            if D.Fw != 0.0:
                err = iv[j] if zero_power else (g_op[j] - gv[j]) - lift_ref[j]
                uI[j] += (ev[j] - e_op[j]) - e_cmd[j] - D.Fw * Ts * err
        st.uI = tuple(uI)

    def _predict(self, designs, xhat, ev) -> None:
        """Observer prediction over the coming sample, x_bar+ = Phi x_hat + Gam de + off."""
        st, e_op = self.state, self.e_op
        acting = st.e_prev if st.delay else ev   # the voltage over the sample
        xbar = []
        for j, D in enumerate(designs):
            de = acting[j] - e_op[j]
            xh = xhat[j]
            xbar.append(tuple([sum(map(mul, row, xh)) + g * de + o
                               for row, g, o in zip(D.Phi, D.Gam, D.off)]))
        st.xbar = tuple(xbar)

    def _record(self, xhat, ev, coil, gv, lift_ref, mode) -> None:
        """What the sample leaves: estimates, applied voltages, command, outputs."""
        st = self.state
        st.xhat = xhat
        st.e_prev = ev
        st.z_star = gv[0] if mode == ZERO_POWER else self.g_op - lift_ref[0]
        st.Fd = xhat[0][3] if self.config.disturbance_observer else 0.0
        st.mode = mode
        st.out = coil

    def step(self, h: float, gaps, currents, z_ref: float, mode: int):
        """One communication step of ``h`` seconds: one sample, designed for h; the voltages [V].

        The controller outputs one voltage per step, so its sample period is
        the host's step: it samples once and uses the designs for h
        (``maglev.timing.design_period``; made when h is first seen, memoised),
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
            return self.state.out
        h_min, h_max = self._served
        if not (h_min * (1.0 - timing.STEP_SLACK) <= h <= h_max * (1.0 + timing.STEP_SLACK)):
            raise ValueError(timing.step_refusal(h, Ts, h_min, h_max))
        return self.sample(gaps, currents, z_ref, mode, timing.design_period(h, Ts, h_min, h_max), h)

    # -- outputs ----------------------------------------------------------------------------
    @property
    def voltages(self):
        """Coil voltage commands e1..e4 [V] of the last sample."""
        return self.state.out

    @property
    def Fd_hat(self) -> float:
        """Estimated vertical disturbance force, downward positive [N]."""
        return self.state.Fd

    @property
    def z_star(self) -> float:
        """Gap command the gap-length loop follows [m] (the gap, in zero-power mode)."""
        return self.state.z_star

    @property
    def torque_hat(self):
        """Estimated disturbance torques (T_alpha, T_beta) [N m]: F_d of a tilt is -T / d."""
        if not self.config.disturbance_observer:
            return (0.0, 0.0)
        d, xhat = self.config.params.d, self.state.xhat
        return (-d * xhat[1][3], -d * xhat[2][3])

    @property
    def gap_rate_hat(self) -> float:
        """Estimated rate of the centre gap [m/s] (minus the lift rate)."""
        return -self.state.xhat[0][1]

    @property
    def gap_hat(self) -> float:
        """Estimated centre gap [m]."""
        return self.g_op - self.state.xhat[0][0]
