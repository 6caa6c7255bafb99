"""The knobs of the tuning page: which settings it offers, what a visitor may enter, and what that
becomes (``--set`` overrides and a ``python -m cosim run`` command line).

Every knob is a name that ``cosim run --set`` takes ("instance.variable", or "scenario.step"
and "scenario.order", routed by ``cosim.paper.overrides.apply_overrides``), so the page has no
mapping of its own. A knob of an FMU variable appears only when the FMU's modelDescription.xml
declares that variable, and takes its valid range, unit, start value and description from
there (``plant.leakage`` appears once the plant FMU has it). The slider spans (``Spec.span``) are
the practical part of that range; a typed value may go anywhere in the valid range.

What a visitor types is never evaluated: ``parse_value`` takes at most ``MAX_TEXT`` characters,
reads them with ``float`` (a number or nothing), refuses NaN and infinities, and checks the
result against the knob's range; a choice is looked up among its choices.
"""
from __future__ import annotations

import math
import shlex
from dataclasses import dataclass, field
from pathlib import Path

from maglev.modes import MODES
from maglev.timing import GAUSS_SEIDEL, JACOBI

#: Longest text a field accepts [characters].
MAX_TEXT = 40
#: Pseudo-knob names of the weak magnet: which pole, and its strength (plant.pm_scaleK).
WEAK_POLE, WEAK_STRENGTH = "weak.pole", "weak.strength"
#: Groups of knobs, in the page's order.
GROUPS = ("controller", "load", "plant (mismatch against the controller's model)", "host")


class FormError(ValueError):
    """A value a visitor entered that the page refuses; the message says which and why."""


@dataclass(frozen=True)
class Spec:
    """How the page offers one setting.

    Attributes
    ----------
    name : str
        The ``--set`` name ("instance.variable", "scenario.step", ...) or a pseudo-knob.
    label : str
        Shown beside the widget.
    group : str
        One of ``GROUPS``.
    span : (float, float) or None
        The slider's range [SI]; None: derived from the valid range and the start value.
    scale : float
        Display value = SI value * scale.
    shown_unit : str or None
        Unit of the display value (None: the variable's SI unit).
    choices : tuple of (value, label)
        For a choice knob; empty for a number.
    """

    name: str
    label: str
    group: str
    span: tuple | None = None
    scale: float = 1.0
    shown_unit: str | None = None
    choices: tuple = ()


_C, _L, _P, _H = GROUPS
SPECS = (
    Spec("controller.mode", "mode", _C, choices=tuple((k, v) for k, v in MODES.items())),
    Spec("controller.tau", "tau (closed-loop time constant)", _C, (0.02, 0.2)),
    Spec("controller.fc", "fc (semi-zero-power cut-off)", _C, (0.02, 2.0)),
    Spec("controller.z_ref", "gap command z_ref", _C, (4.0e-3, 10.0e-3), 1e3, "mm"),
    Spec("controller.adapt_coil", "adapt_coil", _C, choices=((0, "off"), (1, "on"))),
    *(Spec(f"controller.observer_speed{k}", f"observer pole {k} (x the Kessler poles' speed)", _C,
           (0.2, 12.0)) for k in range(1, 6)),
    Spec("controller.schedule_tau", "gain schedule's filter schedule_tau", _C, (0.5e-3, 20e-3),
         1e3, "ms"),
    Spec("controller.coil_tolerance", "coil adaptation's dead band coil_tolerance", _C,
         (0.02, 0.5)),
    Spec("controller.coil_evidence", "coil adaptation's evidence coil_evidence", _C, (0.0, 100.0)),
    Spec("disturbance.F_step", "step force F_step", _L, (-40.0, 40.0)),
    Spec("disturbance.t_step", "step at t_step", _L, (0.0, 5.0)),
    Spec("disturbance.F_amp", "sinusoid amplitude F_amp", _L, (0.0, 20.0)),
    Spec("disturbance.f_dist", "sinusoid frequency f_dist", _L, (0.05, 20.0)),
    Spec("disturbance.t_periodic", "sinusoid from t_periodic", _L, (0.0, 5.0)),
    Spec("disturbance.load_mass", "payload load_mass", _L, (0.0, 2.0)),
    Spec("disturbance.load_x", "payload at x (alpha axis)", _L, (-0.1, 0.1), 1e3, "mm"),
    Spec("disturbance.load_y", "payload at y (beta axis)", _L, (-0.1, 0.1), 1e3, "mm"),
    Spec("disturbance.t_load", "payload on at t_load", _L, (0.0, 5.0)),
    Spec("disturbance.t_unload", "payload off at t_unload (< 0: never)", _L, (-1.0, 8.0)),
    Spec("plant.L", "plant's coil inductance L", _P, (3.0e-3, 12.0e-3), 1e3, "mH"),
    Spec("plant.R", "plant's coil resistance R", _P, (0.3, 1.1)),
    Spec("plant.m", "plant's mass m", _P, (5.0, 9.0)),
    Spec(WEAK_POLE, "weak magnet at pole", _P, choices=((0, "none"), (1, "1"), (2, "2"), (3, "3"), (4, "4"))),
    Spec(WEAK_STRENGTH, "weak magnet's strength (pm_scale)", _P, (0.5, 1.0)),
    Spec("plant.leakage", "plant's leakage", _P),
    Spec("scenario.step", "host's communication step", _H, (0.25e-3, 5.0e-3), 1e3, "ms"),
    Spec("scenario.order", "stepping order", _H, choices=((GAUSS_SEIDEL, GAUSS_SEIDEL), (JACOBI, JACOBI))),
)


@dataclass(frozen=True)
class Knob:
    """One setting of the page, with its valid range from the model description.

    Attributes
    ----------
    spec : Spec
    low, high : float
        Valid range [SI], inclusive (``low_open``: low itself excluded).
    start : float or str
        The FMU's start value (the value when nothing sets it).
    unit : str
        SI unit.
    description : str
    span : (float, float)
        Slider range [SI].
    """

    spec: Spec
    low: float
    high: float
    start: object
    unit: str = ""
    description: str = ""
    span: tuple = (0.0, 1.0)
    low_open: bool = False

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def is_choice(self) -> bool:
        return bool(self.spec.choices)

    @property
    def shown_unit(self) -> str:
        return self.spec.shown_unit if self.spec.shown_unit is not None else self.unit

    def shown(self, value: float) -> str:
        """``value`` [SI] as the page writes it (display unit, 6 significant digits)."""
        return f"{value * self.spec.scale:.6g}"

    def check(self, value: float) -> float:
        """``value`` [SI] if it is in the valid range, else ``FormError``."""
        below = value <= self.low if self.low_open else value < self.low
        if below or value > self.high:
            lo = f"> {self.shown(self.low)}" if self.low_open else f">= {self.shown(self.low)}"
            raise FormError(f"{self.spec.label}: {self.shown(value)} {self.shown_unit} is out of its range "
                            f"({lo} and <= {self.shown(self.high)} {self.shown_unit})")
        return value


def parse_number(text, label: str) -> float:
    """``text`` read as a finite number with ``float`` (nothing is evaluated), else ``FormError``."""
    text = str(text).strip()
    if not text:
        raise FormError(f"{label}: a number is needed")
    if len(text) > MAX_TEXT:
        raise FormError(f"{label}: more than {MAX_TEXT} characters is not a number")
    try:
        value = float(text)
    except ValueError:
        raise FormError(f"{label}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise FormError(f"{label}: {text!r} is not a finite number")
    return value


def parse_value(knob: Knob, text) -> object:
    """What a visitor entered for ``knob``, checked: the SI value, or the chosen choice's value.

    ``text`` is the field's text in the display unit (a number) or, for a choice, the
    choice's value as the page sends it back. Raises ``FormError``.
    """
    if knob.is_choice:
        for value, _ in knob.spec.choices:
            if str(value) == str(text).strip():
                return value
        raise FormError(f"{knob.spec.label}: {str(text)[:MAX_TEXT]!r} is not one of "
                        f"{', '.join(str(v) for v, _ in knob.spec.choices)}")
    value = parse_number(text, knob.spec.label) / knob.spec.scale
    if knob.spec.scale != 1.0:         # 7.5 mm is 7.5e-3 m, not 0.0075000000000000006
        value = float(f"{value:.12g}")
    value = knob.check(value)
    if knob.start is not None and isinstance(knob.start, int) and not isinstance(knob.start, bool):
        if value != int(value):
            raise FormError(f"{knob.spec.label}: {text!r} is not a whole number")
        value = int(value)
    return value


# -- the knobs the FMUs in a folder offer ---------------------------------------------------

def model_variables(fmu_dir) -> dict:
    """"instance.variable" -> fmpy ModelVariable of the parameters and inputs of the FMUs in
    ``fmu_dir`` (``system.wiring.model_variables``)."""
    from system.wiring import model_variables as every
    return {name: v for name, v in every(fmu_dir).items() if v.causality in ("parameter", "input")}


def _number(text, default):
    try:
        return float(text) if text is not None else default
    except (TypeError, ValueError):
        return default


def _span(spec: Spec, low: float, high: float, start: float) -> tuple:
    if spec.span is not None:
        lo, hi = spec.span
    elif math.isfinite(high) and high - low <= 1e3 * max(abs(start), 1.0):
        lo, hi = low, high
    elif start:
        lo, hi = 0.5 * start, 2.0 * start
    else:
        lo, hi = 0.0, 1.0
    return max(lo, low), min(hi, high)


def knob_of(spec: Spec, variables: dict) -> Knob | None:
    """The knob of ``spec`` from the FMUs' variables (None: no FMU declares its variable)."""
    if spec.name == "scenario.order":
        return Knob(spec, 0.0, 0.0, GAUSS_SEIDEL, description="Gauss-Seidel or Jacobi")
    if spec.name == "scenario.step":
        ts = variables.get("controller.Ts")
        return Knob(spec, 0.0, 0.1, _number(ts.start if ts else None, 1e-3), "s", "communication step of the master (default: the "
                    "controller's Ts); the controller refuses one it does not serve", spec.span, low_open=True)
    if spec.name in (WEAK_POLE, WEAK_STRENGTH):
        v = variables.get("plant.pm_scale1")
        if v is None:
            return None
        if spec.name == WEAK_POLE:
            return Knob(spec, 0.0, 4.0, 0, description="the pole whose permanent magnet is weaker")
        low, high = _number(v.min, 0.0), _number(v.max, math.inf)
        return Knob(spec, low, high, 1.0, v.unit or "1", v.description or "", _span(spec, low, high, 1.0),
                    low_open=low <= 1e-300)
    v = variables.get(spec.name)
    if v is None:
        return None
    integer = v.type in ("Integer", "Enumeration", "Boolean")
    start = _number(v.start, 0.0)
    start = int(start) if integer else start
    if spec.choices:
        return Knob(spec, 0.0, 0.0, start, v.unit or "", v.description or "")
    low, high = _number(v.min, -math.inf), _number(v.max, math.inf)
    # the FMUs write "greater than zero" as min = the smallest double
    low_open = 0.0 < low <= 1e-300
    if low_open:
        low = 0.0
    return Knob(spec, low, high, start, v.unit or "", v.description or "", _span(spec, low, high, start),
                low_open)


def knobs_for(fmu_dir) -> dict:
    """The page's knobs for the FMUs in ``fmu_dir``, by name, in the order of ``SPECS``."""
    variables = model_variables(fmu_dir)
    out = {}
    for spec in SPECS:
        k = knob_of(spec, variables)
        if k is not None:
            out[spec.name] = k
    return out


# -- a page's settings ----------------------------------------------------------------------

def baseline_of(knobs: dict, scenarios) -> dict:
    """The value of every knob in an experiment's runs, read from their scenarios.

    A knob whose value differs between the runs (fig12's mode, the Bode points' frequency),
    or that a run schedules (a gap command that steps), is None: "as the experiment has it".
    A knob no run sets has the FMU's start value.
    """
    out = {}
    for name, k in knobs.items():
        seen = {repr(_value_in(k, sc)) for sc in scenarios}
        out[name] = _value_in(k, scenarios[0]) if len(seen) == 1 else None
    return out


def _value_in(k: Knob, sc):
    if k.name == "scenario.step":
        return sc.step if sc.step is not None else sc.parameters.get("controller.Ts", k.start)
    if k.name == "scenario.order":
        return sc.order
    if k.name in (WEAK_POLE, WEAK_STRENGTH):
        weak = [(i, sc.parameters.get(f"plant.pm_scale{i}", 1.0)) for i in range(1, 5)]
        weak = [(i, s) for i, s in weak if s != 1.0]
        if len(weak) > 1:
            return None
        if k.name == WEAK_POLE:
            return weak[0][0] if weak else 0
        return weak[0][1] if weak else 1.0
    if k.name in sc.inputs:
        v = sc.inputs[k.name]
        return None if isinstance(v, (list, tuple)) else v
    return sc.parameters.get(k.name, k.start)


@dataclass
class Form:
    """What a page has set: the knobs moved away from the experiment's values.

    Attributes
    ----------
    knobs : dict
        Name -> Knob (``knobs_for``).
    baseline : dict
        Name -> the experiment's value (``baseline_of``; None: it varies from run to run).
    values : dict
        Name -> the value a visitor set (checked).
    """

    knobs: dict
    baseline: dict = field(default_factory=dict)
    values: dict = field(default_factory=dict)

    def value(self, name: str):
        """The knob's value now: the visitor's, else the experiment's (None: as the runs have it)."""
        return self.values.get(name, self.baseline.get(name))

    def set(self, name: str, text) -> object:
        """Parse and check ``text`` for knob ``name`` and keep it; returns the value (``FormError``)."""
        knob = self.knobs.get(name)
        if knob is None:
            raise FormError(f"no knob {str(name)[:MAX_TEXT]!r}")
        value = parse_value(knob, text)
        self.values[name] = value
        return value

    def overrides(self) -> dict:
        """The ``--set`` overrides ("instance.variable" -> value) of the knobs moved away from the
        experiment's values."""
        out = {}
        moved = {n: v for n, v in self.values.items() if v is not None and v != self.baseline.get(n)}
        for name, value in moved.items():
            if name not in (WEAK_POLE, WEAK_STRENGTH):
                out[name] = value
        if WEAK_POLE in moved or WEAK_STRENGTH in moved:
            pole, strength = self.value(WEAK_POLE), self.value(WEAK_STRENGTH)
            for i in range(1, 5):
                out[f"plant.pm_scale{i}"] = float(strength) if i == pole else 1.0
        return out


def command_line(name: str, fmu_dir, overrides: dict, out_dir=None) -> list:
    """The ``python -m cosim run`` arguments that run experiment ``name`` with ``overrides``."""
    argv = ["python", "-m", "cosim", "run", name, "--fmus", str(fmu_dir)]
    if out_dir is not None:
        argv += ["--out", str(out_dir)]
    for key in sorted(overrides):
        value = overrides[key]
        argv += ["--set", f"{key}={value!r}" if isinstance(value, float) else f"{key}={value}"]
    return argv


def shell_line(argv) -> str:
    """``argv`` as one line for a POSIX shell."""
    return " ".join(shlex.quote(str(a)) for a in argv)


def relative(path, to=None) -> Path:
    """``path`` relative to ``to`` (default: the current folder) where it lies inside, else as it is."""
    path = Path(path).resolve()
    try:
        return path.relative_to(Path(to or Path.cwd()).resolve())
    except ValueError:
        return path
