"""The controller's settings: ``ControllerConfig``, one frozen value, also the design cache's key.

It holds the FMU's parameters (``CONTROLLER_PARAMETERS``), the design's tunables and the
estimators' settings; only the design's part keys the design cache (``design_config``). The
tunables that are FMU parameters are declared once in ``TUNING_PARAMETERS`` and placed by
``TUNING_PATHS`` (``docs/controller.md``).
"""
from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from . import observer_states
from . import timing as _timing
from .coil import COIL_TUNING, CoilSettings
from .delay import TIMING_TUNING, TimingSettings
from .design import OBSERVER_SPEEDS
from .metadata import Param, ParameterTable, Range, refuse_unknown
from .parameters import CONTROLLER_PARAMETERS, MAGNET_PARAMETERS, MagnetParameters, default_i_min
from .schedule import (CELL_CURRENT, CELL_GAP, HYSTERESIS, SCHEDULE_GAPS, SCHEDULE_TAU,  # noqa: F401
                       cell_centre, cell_test, schedule_cell, schedule_coefficient, within_cell)
from .sensors import SENSOR_TUNING, SensorSettings

#: Time constant with which the current limiter lets a current approach its limit [s].
CURRENT_LIMIT_TAU = 2e-3


# -- the tunables the FMUs have as parameters ----------------------------------------------
#: The design's tunables that are FMU parameters (the estimators' are ``TIMING_TUNING``,
#: ``SENSOR_TUNING`` and ``COIL_TUNING``, declared beside their settings).
DESIGN_TUNING = ParameterTable([
    *(Param(f"observer_speed{k}", OBSERVER_SPEEDS[k - 1], "1", f"observer pole {k} as a multiple "
            f"of the magnitude of the controller's Kessler poles (an observer of n states uses "
            f"the first n: 5 with the disturbance observer, 3 with the Luenberger observer)",
            Range(0.0, 50.0)) for k in range(1, len(OBSERVER_SPEEDS) + 1)),
    Param("schedule_tau", SCHEDULE_TAU, "s", "time constant of the low-pass filter on the gain "
          "schedule's scheduling variables (gap and current)", Range(0.0, 1.0)),
    Param("current_limit_tau", CURRENT_LIMIT_TAU, "s", "time constant with which the current "
          "limiter lets a coil current approach i_min or i_max", Range(0.0, 1.0)),
])
#: Every tunable the controller FMUs have as a parameter, in the order they are declared and
#: checked (after ``CONTROLLER_PARAMETERS``; the native FMUs' checks are generated from it).
TUNING_PARAMETERS = DESIGN_TUNING + TIMING_TUNING + SENSOR_TUNING + COIL_TUNING
#: The estimators' settings a tunable's name prefix stands for (``timing_margin``: ``timing.margin``).
_SETTINGS_PREFIX = {"timing": "timing", "sensor": "sensors", "coil": "coil"}
#: The tunables whose paths are not their names: the observer speeds and the per-regression
#: settings of the coil (both regressions' dead band, the slow one's evidence).
_EXPLICIT_PATHS = {
    **{f"observer_speed{k}": (f"observer_speeds[{k - 1}]",)
       for k in range(1, len(OBSERVER_SPEEDS) + 1)},
    "coil_tolerance": ("coil.tolerance[0]", "coil.tolerance[1]"),
    "coil_evidence": ("coil.evidence[1]",),
    "coil_evidence_fast": ("coil.evidence[0]",),
    "coil_least_fast": ("coil.least[0]",),
    "coil_least_slow": ("coil.least[1]",),
}


def _path_of(name: str) -> tuple:
    """The paths tunable ``name`` sets: its explicit ones, else ``<settings>.<field>`` for an
    estimator's (``coil_fit``: ``coil.fit``), else the field of its name (``schedule_tau``)."""
    if name in _EXPLICIT_PATHS:
        return _EXPLICIT_PATHS[name]
    prefix, _, field = name.partition("_")
    return (f"{_SETTINGS_PREFIX[prefix]}.{field}",) if prefix in _SETTINGS_PREFIX else (name,)


#: Where each tunable sits in a ``ControllerConfig``: the paths it sets, field names and indices
#: (the same paths name the fields of the C ``MglControllerParams``, ``build_fmu.controller_table``).
#: Adding an estimator's scalar threshold as an FMU parameter is one ``Param`` row in its
#: ``*_TUNING`` table (named ``<timing|sensor|coil>_<field>``) and a rebuild.
TUNING_PATHS = {p.name: _path_of(p.name) for p in TUNING_PARAMETERS}


def _parts(path: str) -> list:
    """``"coil.tolerance[0]"`` -> ``["coil", "tolerance", 0]``."""
    return [int(index) if index else name for name, index in re.findall(r"(\w+)|\[(\d+)\]", path)]


def _get(obj, parts):
    for part in parts:
        obj = obj[part] if isinstance(part, int) else getattr(obj, part)
    return obj


def _set(obj, parts, value):
    """A copy of ``obj`` (frozen dataclasses and tuples) with the value at ``parts`` replaced."""
    if not parts:
        return value
    head, rest = parts[0], parts[1:]
    if isinstance(head, int):
        items = list(obj)
        items[head] = _set(items[head], rest, value)
        return tuple(items)
    return dataclasses.replace(obj, **{head: _set(getattr(obj, head), rest, value)})


def lpf_coefficient(fc: float, Ts: float) -> float:
    """Gain of the semi-zero-power low-pass at cut-off fc [Hz] and sample period Ts [s] [-]."""
    return 1.0 - math.exp(-2.0 * math.pi * fc * Ts)


# -- settings -------------------------------------------------------------------------------
#: The defaults of the settings: the controller FMU's (``maglev.parameters.CONTROLLER_PARAMETERS``).
_DEFAULT = CONTROLLER_PARAMETERS.defaults()
#: The settings checked one by one against their declared ranges, in this order (the gap
#: sensors' range, a pair, is checked after them).
_CHECKED = ("Ts", "tau", "fc", "e_max", "delay_steps", "i_min", "i_max", "z_min", "z_max")
#: FMU parameters whose ``ControllerConfig`` field has another name (and is a bool).
_FLAGS = {"observer": "disturbance_observer", "integral": "integral", "adapt_coil": "adapt_coil"}


#: The estimators' default settings (``ControllerConfig.design_config``).
_DEFAULT_SETTINGS = (TimingSettings(), SensorSettings(), CoilSettings())


def _check_distinct(speeds) -> None:
    """Raise ``ValueError`` if two observer speeds are equal: the observer's poles are placed
    distinct (the C's KNV0 refuses any repeated pole, scipy's one repeated more than twice)."""
    for j in range(1, len(speeds)):
        for i in range(j):
            if speeds[i] == speeds[j]:
                raise ValueError(f"parameters observer_speed{i + 1} = observer_speed{j + 1} = "
                                 f"{speeds[j]!r}: the observer's poles must be distinct")


def _positive(name: str, value) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"setting {name} = {value!r} is out of range: allowed > 0")
    return value


@dataclass(frozen=True)
class ControllerConfig:
    """Every setting of the controller, checked; also the key of its design cache.

    Parameters
    ----------
    params : MagnetParameters
        Nominal plant the design uses (Table 1 by default).
    Ts, tau : float
        Sample period of the design at initialisation [s] (a host step in ``served_steps`` gets a
        design for it), and Kessler equivalent time constant [s].
    fc : float
        Cut-off of the semi-zero-power low-pass filter [Hz].
    e_max : float
        Amplifier voltage limit per coil [V].
    delay_steps : int
        Delay the design assumes: 0 (Gauss-Seidel), 1 (Jacobi) or ``_timing.AUTO`` = -1 (the
        default: follow ``maglev.delay.DelayEstimator``; with 0 or 1 a contradiction is reported).
    disturbance_observer, integral, adapt_coil : bool
        The observer of eq. (22) (else eq. 12); gap-length control with the integral (else eq. 17's
        gain); design for the identified coil (``maglev.coil``). All True by default.
    z_min, z_max : float
        Range of the gap command [m].
    i_min, i_max : float
        Coil current limits [A]; i_min above -E_PM / N, None: ``default_i_min(params)``.
    gap_sensor_min, gap_sensor_max : float
        Range of the gap sensors [m].
    observer_speeds : tuple of 5 float
        Observer poles as multiples of |Kessler pole| [-], distinct; n states take the first n.
    cell_gap, cell_current, hysteresis, schedule_gaps, schedule_tau : float
        The gain schedule (``maglev.schedule``): cell [m], [A]; hysteresis >= 0.5 [cell widths];
        gaps with cells (lo, hi) [m]; low-pass time constant [s].
    current_limit_tau : float
        Time constant with which the current limiter lets a current approach its limit [s].
    timing, sensors, coil : TimingSettings, SensorSettings, CoilSettings
        The estimators' thresholds (no part of a design).

    Raises
    ------
    ValueError
        Naming the first setting out of its range. TypeError for a wrong type of ``params`` or of
        the settings.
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
    observer_speeds: tuple = OBSERVER_SPEEDS
    cell_gap: float = CELL_GAP
    cell_current: float = CELL_CURRENT
    hysteresis: float = HYSTERESIS
    schedule_gaps: tuple = SCHEDULE_GAPS
    schedule_tau: float = SCHEDULE_TAU
    current_limit_tau: float = CURRENT_LIMIT_TAU
    timing: TimingSettings = field(default_factory=TimingSettings)
    sensors: SensorSettings = field(default_factory=SensorSettings)
    coil: CoilSettings = field(default_factory=CoilSettings)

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
        for name, kind in (("timing", TimingSettings), ("sensors", SensorSettings),
                           ("coil", CoilSettings)):
            if not isinstance(getattr(self, name), kind):
                raise TypeError(f"ControllerConfig.{name} must be {kind.__module__}.{kind.__name__}, "
                                f"not {type(getattr(self, name)).__name__}")
        speeds = tuple(float(s) for s in self.observer_speeds)
        if len(speeds) != len(OBSERVER_SPEEDS):
            raise ValueError(f"setting observer_speeds = {self.observer_speeds!r} is out of range: "
                             f"allowed {len(OBSERVER_SPEEDS)} numbers > 0")
        object.__setattr__(self, "observer_speeds", speeds)
        for name in ("schedule_tau", "current_limit_tau"):
            object.__setattr__(self, name, float(getattr(self, name)))
        # the FMUs' tunables against their declared ranges (the settings' own checks hold them too)
        for name, paths in TUNING_PATHS.items():
            for path in paths:
                TUNING_PARAMETERS.check(name, _get(self, _parts(path)))
        _check_distinct(speeds)
        for name in ("cell_gap", "cell_current"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        if not (float(self.hysteresis) >= 0.5 and math.isfinite(self.hysteresis)):
            raise ValueError(f"setting hysteresis = {self.hysteresis!r} is out of range: allowed "
                             f">= 0.5 (a cell keeps the points nearest to its centre)")
        gaps = tuple(float(g) for g in self.schedule_gaps)
        if not (len(gaps) == 2 and 0.0 < gaps[0] < gaps[1] and math.isfinite(gaps[1])):
            raise ValueError(f"setting schedule_gaps = {self.schedule_gaps!r} is out of range: "
                             f"allowed (lo, hi) with 0 < lo < hi [m]")
        object.__setattr__(self, "schedule_gaps", gaps)
        object.__setattr__(self, "hysteresis", float(self.hysteresis))
        object.__setattr__(self, "i_min", i_min)
        object.__setattr__(self, "delay_steps", int(self.delay_steps))
        object.__setattr__(self, "disturbance_observer", bool(self.disturbance_observer))
        object.__setattr__(self, "integral", bool(self.integral))
        object.__setattr__(self, "adapt_coil", bool(self.adapt_coil))

    @classmethod
    def from_parameters(cls, values: Mapping[str, float]) -> "ControllerConfig":
        """The configuration of the controller FMU's parameter values (the one mapping, used by the
        FMU and by every plain-Python or linear model of a scenario).

        ``values`` maps names of ``CONTROLLER_PARAMETERS``, ``TUNING_PARAMETERS`` and
        ``MAGNET_PARAMETERS`` to values; a name left out takes its default.

        Raises
        ------
        ValueError
            For a name the controller FMU does not have, or a value out of range.
        """
        refuse_unknown(values, (CONTROLLER_PARAMETERS, TUNING_PARAMETERS, MAGNET_PARAMETERS),
                       "controller")
        settings = CONTROLLER_PARAMETERS.pick(values)
        for name, flag in _FLAGS.items():
            if name in settings:
                CONTROLLER_PARAMETERS.check(name, settings[name])
                settings[flag] = bool(settings.pop(name))
        params = MagnetParameters(**{name: float(value) for name, value
                                     in MAGNET_PARAMETERS.pick(values).items()})
        config = cls(params=params, **settings)
        tuning = TUNING_PARAMETERS.pick(values)
        for name, value in tuning.items():      # in their declared order, as the native FMUs
            TUNING_PARAMETERS.check(name, value)
        return config.tuned(tuning) if tuning else config

    def tuned(self, values: Mapping) -> "ControllerConfig":
        """This configuration with tunables set: ``values`` maps names of
        ``TUNING_PARAMETERS`` to values (each written to the fields ``TUNING_PATHS`` names)."""
        refuse_unknown(values, (TUNING_PARAMETERS,), "tunable")
        changes = {}
        for name, value in values.items():
            value = int(value) if TUNING_PARAMETERS[name].integer else float(value)
            for path in TUNING_PATHS[name]:
                head, *rest = _parts(path)
                changes[head] = _set(changes.get(head, getattr(self, head)), rest, value)
        return dataclasses.replace(self, **changes)

    def tuning(self) -> dict:
        """The tunables of ``TUNING_PARAMETERS`` as this configuration has them (name -> value)."""
        return {name: _get(self, _parts(paths[0])) for name, paths in TUNING_PATHS.items()}

    def __hash__(self) -> int:
        # computed once: the design caches hash the configuration at every lookup (a changing-step
        # host at every step); equal configurations have equal fields, so equal hashes
        h = self.__dict__.get("_hash")
        if h is None:
            h = hash(tuple(getattr(self, f.name) for f in dataclasses.fields(self)))
            object.__setattr__(self, "_hash", h)
        return h

    def __getstate__(self) -> dict:
        # the cached hash stays in its process (a string's hash differs in another)
        state = dict(self.__dict__)
        state.pop("_hash", None)
        return state

    @property
    def design_config(self) -> "ControllerConfig":
        """This configuration with the estimators' default settings: what the designs depend on,
        and so the design cache's key."""
        defaults = _DEFAULT_SETTINGS
        if (self.timing, self.sensors, self.coil) == defaults:
            return self
        return dataclasses.replace(self, timing=defaults[0], sensors=defaults[1], coil=defaults[2])

    @property
    def observer_states(self) -> int:
        """Number of states of each degree of freedom's observer."""
        return observer_states.order(self.disturbance_observer)

    @property
    def lpf_coefficient(self) -> float:
        """Gain a of the semi-zero-power low-pass, F += a (F_d_hat - F): 1 - exp(-2 pi fc Ts) [-]."""
        return lpf_coefficient(self.fc, self.Ts)

    @functools.cached_property
    def served_steps(self) -> tuple[float, float]:
        """Shortest and longest communication step served [s] (``maglev.timing.served_steps``);
        computed once (a host with changing steps asks at every new step's design)."""
        return _timing.served_steps(self.Ts, self.tau, self.fc)

    @property
    def initial_delay(self) -> int:
        """The delay the design assumes at the start: delay_steps, or 0 for auto."""
        return 0 if self.delay_steps == _timing.AUTO else self.delay_steps

    # the gain schedule of this configuration's grid
    def schedule_cell(self, gap: float, current: float) -> tuple[int, int]:
        """The cell of an operating point (gap [m], current [A]) (``schedule_cell``)."""
        return schedule_cell(gap, current, self.i_min, self.i_max, self.cell_gap,
                             self.cell_current, self.schedule_gaps)

    def cell_centre(self, cell: tuple[int, int]) -> tuple[float, float]:
        """Operating point (g_op [m], i_op [A]) of a cell (``cell_centre``)."""
        return cell_centre(cell, self.cell_gap, self.cell_current)

    def cell_test(self, cell: tuple[int, int]) -> tuple[float, float, float, float]:
        """What ``maglev.schedule.within`` tests a point against for ``cell`` (``cell_test``)."""
        return cell_test(cell, self.cell_gap, self.cell_current, self.hysteresis)

    def within_cell(self, cell: tuple[int, int], gap: float, current: float) -> bool:
        """Whether the schedule stays in ``cell`` at (gap [m], current [A]) (``within_cell``)."""
        return within_cell(cell, gap, current, self.cell_gap, self.cell_current, self.hysteresis)

    def schedule_coefficient(self, Ts: float) -> float:
        """Gain of the scheduling low-pass at sample period Ts [s] (``schedule_coefficient``)."""
        return schedule_coefficient(Ts, self.schedule_tau)

    def with_coil(self, coil: tuple[float, float]) -> "ControllerConfig":
        """This configuration with its nominal plant's L and R times ``coil`` = (L, R) factors [-]."""
        if coil == (1.0, 1.0):
            return self
        p = self.params
        return dataclasses.replace(self, params=p.with_(L=p.L * coil[0], R=p.R * coil[1]))
