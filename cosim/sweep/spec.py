"""A sweep's spec file (TOML): what to run, what to vary, and its checks.

A spec names a base scenario and the variables to vary; every case is that
scenario with overrides applied exactly as ``python -m cosim run NAME --set``
applies them (``cosim.paper.overrides.apply_overrides``)::

    [study]
    name = "robustness"          # default: the file's stem
    title = "Robustness envelope"
    base = "fig11"               # a scenario of system.scenarios (fig6a, fig7, fig12_mode1, ...)
                                 # or an experiment that runs one scenario (fig7, fig11, fig20, ...)
    time_limit = 120             # wall-clock limit of one case [s] (default 600)
    steady_window = 0.5          # the end of the run taken as steady state [s] (default 0.5)
    maps = ["i_steady"]          # metrics drawn as maps / scatter plots (default: settled_gap)
    tradeoff = [["gap_dev_peak", "i_peak"], ["settling_time", "energy"]]
                                 # pairs of metrics drawn against each other (default: none)
    trajectories = false         # keep every case's trajectory (default: metrics only)
    description = "..."          # a paragraph for the report

    [set]                        # fixed overrides of every case, as --set
    "disturbance.F_step" = 20.0

    [grid]                       # full factorial: every combination
    "controller.mode" = [0, 1, 2]                                # explicit values
    "plant.L" = { values = [0.6, 1.0, 1.5], relative = true }    # times the nominal value
    "plant.R" = { start = 0.7, stop = 1.3, num = 3, relative = true }  # linspace (log = true: geomspace)

    [monte_carlo]                # random samples (crossed with the grid when both are given)
    samples = 200
    seed = 1
    "plant.m" = { dist = "uniform", low = 6.7, high = 10.0 }
    "plant.R" = { dist = "normal", mean = 1.0, std = 0.1, low = 0.7, high = 1.3, relative = true }
    "plant.L" = { dist = "lognormal", median = 1.0, sigma = 0.3, low = 0.5, high = 2.0, relative = true }

The variables are any ``plant.*``, ``controller.*``, ``disturbance.*`` or
``scenario.*`` (stop_time, step, order) that ``--set`` accepts. ``relative =
true`` multiplies by the nominal value: the base scenario's (after [set]),
else the FMU's start value. Normal and log-normal samples with bounds are
drawn from the distribution truncated to [low, high] (rejection, seeded).

Before anything runs, ``load_spec`` refuses a spec that cannot run, naming the
entry (``[grid] plant.Lx: unknown parameter of plant 'Lx'; did you mean 'L'?``):
unknown keys, bad ranges and distributions, and every case's scenario checked
by ``cosim.engine.validation.validate_scenario`` (the check ``--set`` gets).

A section ``[test_only]`` (``kill_cases = [case numbers]``: the worker running
such a case kills its own process with SIGKILL, as a segfault would;
``kill_mid_run = [case numbers]``: the same 0.05 s into the case's run) is
accepted only when the environment has ``COSIM_SWEEP_TEST_HOOKS=1``; it
exists for the tests of the sweep's crash handling.
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import numbers
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.engine.validation import ScenarioError, unknown_name, validate_scenario
from cosim.paper.overrides import SCENARIO_KEYS, apply_overrides, free_inputs
from system import scenarios as _scenarios
from system.scenario import Scenario
from system.wiring import COMPONENTS, model_variables

#: Default wall-clock limit of one case [s].
DEFAULT_TIME_LIMIT = 600.0
#: Default length of the steady-state window at the end of a run [s].
DEFAULT_STEADY_WINDOW = 0.5
#: Distributions of Monte-Carlo variables and the keys each needs.
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("median", "sigma")}
#: Largest fraction of draws a truncation may reject before the spec is refused.
MAX_REJECTION = 0.999
#: The environment variable that allows a spec's [test_only] section.
TEST_HOOKS_ENV = "COSIM_SWEEP_TEST_HOOKS"

_STUDY_KEYS = {"name", "title", "base", "time_limit", "steady_window", "maps", "trajectories",
               "description", "tradeoff"}


class SpecError(ValueError):
    """A spec that cannot run; the message names the file and the entry."""


@dataclass(frozen=True)
class Variable:
    """One varied variable.

    Attributes
    ----------
    name : str
        "instance.variable" as ``--set`` takes it.
    section : str
        "grid" or "monte_carlo" (for messages).
    relative : bool
        Values are multiples of ``nominal``.
    nominal : float or None
        The value a relative factor multiplies.
    values : tuple
        Grid values as given (factors if relative); empty for Monte-Carlo.
    dist : dict
        Monte-Carlo distribution (dist, its parameters, low, high); empty for a grid.
    """

    name: str
    section: str
    relative: bool = False
    nominal: float | None = None
    values: tuple = ()
    dist: dict = field(default_factory=dict)

    @property
    def entry(self) -> str:
        return f"[{self.section}] {self.name}"

    def absolute(self, x):
        """The value set for the given value (or factor) ``x``."""
        return x * self.nominal if self.relative else x


@dataclass(frozen=True)
class Case:
    """One case of a sweep.

    Attributes
    ----------
    index : int
        Position in the spec's order (0-based).
    key : str
        Digest of the base and every override: the same case has the same key in any spec.
    values : dict
        Varied name -> the value set (absolute).
    factors : dict
        Varied name -> the factor given, for relative variables.
    overrides : dict
        Every override of the case ([set] and the varied values), as ``--set`` takes them.
    """

    index: int
    key: str
    values: dict
    factors: dict
    overrides: dict


@dataclass
class Spec:
    """A loaded and checked spec; ``cases`` and ``scenario(case)`` give what to run."""

    path: Path | None
    name: str
    title: str
    base: str
    time_limit: float
    steady_window: float
    maps: list
    trajectories: bool
    description: str
    fixed: dict
    grid: list
    monte_carlo: list
    samples: int
    seed: int | None
    test_only: dict
    base_scenario: Scenario
    free_inputs: frozenset
    cases: list = field(default_factory=list)
    #: (x metric, y metric) pairs of the trade-off figure, or () for none.
    tradeoff: tuple = ()

    @property
    def varied(self) -> list:
        return self.grid + self.monte_carlo

    def scenario(self, case: Case) -> Scenario:
        """The case's scenario: the base with the case's overrides (``apply_overrides``)."""
        sc = apply_overrides(self.base_scenario, case.overrides, self.free_inputs)
        return dataclasses.replace(sc, name=f"{self.name}-{case.index:05d}")


# -- base ------------------------------------------------------------------------------

def base_scenarios() -> dict:
    """Scenario name -> Scenario of every scenario in ``system.scenarios``."""
    out = {}
    for sc in (_scenarios.fig6(False), _scenarios.fig6(True), _scenarios.fig7(), _scenarios.fig9(False),
               _scenarios.fig9(True), _scenarios.fig11(), _scenarios.fig15(), _scenarios.fig19a(),
               _scenarios.fig19b(), _scenarios.fig20(), _scenarios.fig21(),
               *(_scenarios.fig12(m) for m in (0, 1, 2))):
        out[sc.name] = sc
    return out


def resolve_base(name) -> Scenario:
    """The Scenario a spec's ``base`` names: a scenario's name, or an experiment's that runs one."""
    table = base_scenarios()
    if name in table:
        return table[name]
    prefixed = [n for n in table if n.startswith(f"{name}") and not n[len(name):len(name) + 1].isdigit()]
    if len(prefixed) == 1:
        return table[prefixed[0]]
    if len(prefixed) > 1:
        raise SpecError(f"[study] base = {name!r}: experiment {name} runs several scenarios "
                        f"({', '.join(prefixed)}); name one of them")
    raise SpecError(f"[study] base = {name!r}: " + unknown_name("scenario", name, table))


# -- loading ---------------------------------------------------------------------------

def _finite(entry, what, x, positive=False):
    if not (isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)
            and (x > 0 or not positive)):
        raise SpecError(f"{entry}: {what} = {x!r} must be a finite{' positive' if positive else ''} number")
    return x


def _start_values(fmu_dir) -> dict:
    """"instance.variable" -> start value of every Real and Integer variable of the FMU set."""
    from cosim.engine.fmu import KINDS
    return {name: float(v.start) for name, v in model_variables(fmu_dir).items()
            if v.start is not None and KINDS.get(v.type) in ("Real", "Integer")}


def _nominal(name, base: Scenario, fixed: dict, starts: dict):
    if name in fixed:
        return fixed[name]
    inst, _, var = name.partition(".")
    if inst == "scenario":
        return getattr(base, var, None)
    if name in base.parameters:
        return base.parameters[name]
    value = base.inputs.get(name)
    if value is not None and not isinstance(value, (list, tuple)):
        return value
    if value is not None:
        return None   # a schedule has no one nominal value
    return starts.get(name)


def _check_name(entry, name):
    if not isinstance(name, str):
        raise SpecError(f"{entry}: {name!r} is not 'instance.variable'")
    inst, dot, var = name.partition(".")
    if not dot or not var:
        raise SpecError(f"{entry}: {name!r} is not 'instance.variable' (instances: "
                        f"{', '.join(sorted(COMPONENTS))}, scenario)")
    if inst == "scenario":
        if var not in SCENARIO_KEYS:
            raise SpecError(f"{entry}: " + unknown_name("setting of the scenario", var, SCENARIO_KEYS))
    elif inst not in COMPONENTS:
        raise SpecError(f"{entry}: " + unknown_name("instance", inst, [*COMPONENTS, "scenario"]))


def _grid_variable(name, raw, nominal_of) -> Variable:
    entry = f"[grid] {name}"
    _check_name(entry, name)
    relative = False
    if isinstance(raw, list):
        values = raw
    elif isinstance(raw, dict):
        extra = set(raw) - {"values", "start", "stop", "num", "log", "relative"}
        if extra:
            raise SpecError(f"{entry}: " + unknown_name("key", sorted(extra)[0],
                                                      ["values", "start", "stop", "num", "log", "relative"]))
        relative = bool(raw.get("relative", False))
        if "values" in raw:
            if {"start", "stop", "num"} & set(raw):
                raise SpecError(f"{entry}: give either values or start/stop/num, not both")
            values = raw["values"]
            if not isinstance(values, list):
                raise SpecError(f"{entry}: values must be a list")
        else:
            missing = [k for k in ("start", "stop", "num") if k not in raw]
            if missing:
                raise SpecError(f"{entry}: a range needs start, stop and num (missing {', '.join(missing)})")
            a = _finite(entry, "start", raw["start"])
            b = _finite(entry, "stop", raw["stop"])
            n = raw["num"]
            if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
                raise SpecError(f"{entry}: num = {n!r} must be a whole number >= 1")
            if raw.get("log", False):
                if a <= 0 or b <= 0:
                    raise SpecError(f"{entry}: a log range needs start and stop > 0")
                values = [float(x) for x in np.geomspace(a, b, n)]
            else:
                values = [float(x) for x in np.linspace(a, b, n)]
    else:
        raise SpecError(f"{entry}: expected a list of values or a table (values, or start/stop/num)")
    if not values:
        raise SpecError(f"{entry}: no values")
    if len(set(map(repr, values))) != len(values):
        raise SpecError(f"{entry}: a value is given twice")
    if name == "scenario.order":
        if relative:
            raise SpecError(f"{entry}: scenario.order cannot be relative")
    else:
        for x in values:
            if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(x):
                raise SpecError(f"{entry}: value {x!r} is not a finite number")
    nominal = nominal_of(entry, name) if relative else None
    if relative and any(isinstance(x, int) for x in values):
        values = [float(x) for x in values]
    return Variable(name, "grid", relative, nominal, tuple(values))


def _mc_variable(name, raw, nominal_of) -> Variable:
    entry = f"[monte_carlo] {name}"
    _check_name(entry, name)
    if name == "scenario.order":
        raise SpecError(f"{entry}: scenario.order is a word and cannot be sampled")
    if not isinstance(raw, dict):
        raise SpecError(f"{entry}: expected a table such as {{ dist = \"uniform\", low = 1, high = 2 }}")
    dist = raw.get("dist")
    if dist not in DISTRIBUTIONS:
        raise SpecError(f"{entry}: dist = {dist!r}: " + unknown_name("distribution", dist, DISTRIBUTIONS))
    need = DISTRIBUTIONS[dist]
    allowed = {"dist", "low", "high", "relative", *need}
    extra = set(raw) - allowed
    if extra:
        raise SpecError(f"{entry}: " + unknown_name(f"key of a {dist} distribution", sorted(extra)[0], allowed))
    missing = [k for k in need if k not in raw]
    if missing:
        raise SpecError(f"{entry}: a {dist} distribution needs {', '.join(need)} (missing {', '.join(missing)})")
    d = {"dist": dist}
    for k in (*need, "low", "high"):
        if k in raw:
            d[k] = float(_finite(entry, k, raw[k], positive=k in ("std", "sigma", "median")))
    if dist == "uniform" and not d["low"] < d["high"]:
        raise SpecError(f"{entry}: low = {d['low']!r} must be below high = {d['high']!r}")
    if "low" in d and "high" in d and not d["low"] < d["high"]:
        raise SpecError(f"{entry}: low = {d['low']!r} must be below high = {d['high']!r}")
    relative = bool(raw.get("relative", False))
    nominal = nominal_of(entry, name) if relative else None
    return Variable(name, "monte_carlo", relative, nominal, (), d)


def sample(var: Variable, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` draws of a Monte-Carlo variable (factors if relative), truncated to [low, high]."""
    d = var.dist
    lo, hi = d.get("low", -math.inf), d.get("high", math.inf)

    def draw(k):
        if d["dist"] == "uniform":
            return rng.uniform(d["low"], d["high"], k)
        if d["dist"] == "normal":
            return rng.normal(d["mean"], d["std"], k)
        return rng.lognormal(math.log(d["median"]), d["sigma"], k)

    out = np.empty(0)
    drawn = 0
    while out.size < n:
        k = max(16, 2 * (n - out.size))
        x = draw(k)
        drawn += k
        out = np.concatenate([out, x[(x >= lo) & (x <= hi)]])
        if drawn > 64 * n and out.size < (1.0 - MAX_REJECTION) * drawn:
            raise SpecError(f"{var.entry}: the bounds [{lo:g}, {hi:g}] keep fewer than "
                            f"{100 * (1 - MAX_REJECTION):g} % of the {d['dist']} draws")
    return out[:n]


def case_key(base: str, overrides: dict, steady_window: float) -> str:
    """A digest of a case's base, overrides and steady-state window [s] (what its row depends on).

    The same case gets the same key in any spec; the metrics are taken over the steady-state
    window, so a spec with another window computes its cases anew.
    """
    text = json.dumps([base, sorted((k, repr(v)) for k, v in overrides.items()), repr(float(steady_window))])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _cases(spec: Spec) -> list:
    grid_points = list(itertools.product(*(v.values for v in spec.grid))) if spec.grid else [()]
    if spec.monte_carlo:
        rng = np.random.default_rng(spec.seed)
        draws = [sample(v, spec.samples, rng) for v in spec.monte_carlo]
        mc_points = [tuple(float(col[i]) for col in draws) for i in range(spec.samples)]
    else:
        mc_points = [()]
    cases = []
    for gp in grid_points:
        for mp in mc_points:
            values, factors = {}, {}
            for var, x in zip(spec.varied, (*gp, *mp)):
                values[var.name] = var.absolute(x)
                if var.relative:
                    factors[var.name] = x
            overrides = {**spec.fixed, **values}
            cases.append(Case(len(cases), case_key(spec.base, overrides, spec.steady_window), values, factors, overrides))
    return cases


def _signature(sc: Scenario):
    """What validate_scenario's verdict depends on, but for the Real values' finiteness."""
    def kinds(d):
        return tuple(sorted((k, type(v).__name__ if not isinstance(v, (list, tuple)) else repr(v))
                            for k, v in d.items()))
    return (kinds(sc.parameters), kinds(sc.inputs), sc.step, sc.start_time, sc.stop_time, sc.order,
            sc.parameters.get("controller.Ts"))


def _validate(spec: Spec, fmu_dir) -> None:
    def check(sc, entry):
        try:
            validate_scenario(sc, fmu_dir)
        except ScenarioError as err:
            raise SpecError(f"{entry}: " + "; ".join(err.problems)) from None

    def with_overrides(overrides, entry):
        try:
            return apply_overrides(spec.base_scenario, overrides, spec.free_inputs)
        except (ScenarioError, ValueError, TypeError) as err:
            problems = getattr(err, "problems", [str(err)])
            raise SpecError(f"{entry}: " + "; ".join(problems)) from None

    check(with_overrides(spec.fixed, "[set]"), "[set]")
    for var in spec.grid:
        for x in var.values:
            check(with_overrides({**spec.fixed, var.name: var.absolute(x)}, var.entry), var.entry)
    seen = set()
    for case in spec.cases:
        sc = with_overrides(case.overrides, f"case {case.index}")
        sig = _signature(sc)
        if sig in seen:
            continue
        seen.add(sig)
        entry = ", ".join(v.entry for v in spec.varied) or "[set]"
        check(sc, f"case {case.index} ({entry})")


def load_spec(path, fmu_dir, text: str | None = None) -> Spec:
    """Read, check and expand a spec file (or ``text``) for the FMUs in ``fmu_dir``.

    Raises
    ------
    SpecError
        For anything that would stop a case from running, naming the entry; nothing has run then.
    """
    path = Path(path) if path is not None else None
    where = str(path) if path is not None else "spec"
    try:
        if text is None:
            text = path.read_text()
        raw = tomllib.loads(text)
    except OSError as err:
        raise SpecError(f"{where}: cannot read it: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{where}: not valid TOML: {err}") from None
    try:
        return _load(raw, path, fmu_dir)
    except SpecError as err:
        raise SpecError(f"{where}: {err}") from None


def _load(raw: dict, path, fmu_dir) -> Spec:
    top = {"study", "set", "grid", "monte_carlo", "test_only"}
    for k in raw:
        if k not in top:
            raise SpecError(unknown_name("section", f"[{k}]" if isinstance(raw[k], dict) else k,
                                         [f"[{t}]" for t in top]))
    study = raw.get("study", {})
    for k in study:
        if k not in _STUDY_KEYS:
            raise SpecError("[study] " + unknown_name("key", k, _STUDY_KEYS))
    if "base" not in study:
        raise SpecError("[study] base: missing (a scenario such as fig11, see system/scenarios.py)")
    base_sc = resolve_base(study["base"])
    name = str(study.get("name", path.stem if path is not None else "sweep"))
    time_limit = float(_finite("[study] time_limit", "time_limit",
                               study.get("time_limit", DEFAULT_TIME_LIMIT), positive=True))
    window = float(_finite("[study] steady_window", "steady_window",
                           study.get("steady_window", DEFAULT_STEADY_WINDOW), positive=True))
    from .metrics import METRICS
    maps = study.get("maps", ["settled_gap"])
    if isinstance(maps, str):
        maps = [maps]
    for m in maps:
        if m not in METRICS:
            raise SpecError("[study] maps: " + unknown_name("metric", m, METRICS))
    tradeoff = study.get("tradeoff", [])
    pairs = [tradeoff] if tradeoff and all(isinstance(m, str) for m in tradeoff) else tradeoff
    if not (isinstance(pairs, list) and all(isinstance(p, list) and len(p) == 2 for p in pairs)):
        raise SpecError(f"[study] tradeoff = {tradeoff!r}: must be a list of two metrics, "
                        f"e.g. [\"gap_dev_peak\", \"i_peak\"], or a list of such pairs")
    for m in (m for p in pairs for m in p):
        if m not in METRICS:
            raise SpecError("[study] tradeoff: " + unknown_name("metric", m, METRICS))
    fixed = {}
    for k, v in raw.get("set", {}).items():
        _check_name("[set]", k)
        if k != "scenario.order" and (isinstance(v, bool) or not isinstance(v, numbers.Real)
                                      or not math.isfinite(v)):
            raise SpecError(f"[set] {k} = {v!r}: must be a finite number")
        fixed[k] = v
    free = frozenset(free_inputs(fmu_dir))
    starts = _start_values(fmu_dir)

    def nominal_of(entry, n):
        x = _nominal(n, base_sc, fixed, starts)
        if not isinstance(x, numbers.Real) or isinstance(x, bool) or not math.isfinite(x) or x == 0:
            raise SpecError(f"{entry}: relative = true needs a nonzero nominal value, and {n} has "
                            f"{'none' if x is None else repr(x)}")
        return float(x)

    grid = [_grid_variable(k, v, nominal_of) for k, v in raw.get("grid", {}).items()]
    mc_raw = dict(raw.get("monte_carlo", {}))
    samples = mc_raw.pop("samples", None)
    seed = mc_raw.pop("seed", None)
    mc = [_mc_variable(k, v, nominal_of) for k, v in mc_raw.items()]
    if mc:
        if not (isinstance(samples, int) and not isinstance(samples, bool) and samples >= 1):
            raise SpecError(f"[monte_carlo] samples = {samples!r}: must be a whole number >= 1")
        if seed is not None and not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
            raise SpecError(f"[monte_carlo] seed = {seed!r}: must be a whole number >= 0")
    elif samples is not None:
        raise SpecError("[monte_carlo] samples given but no variable to sample")
    names = [v.name for v in grid + mc]
    twice = sorted({n for n in names if names.count(n) > 1} | (set(names) & set(fixed)))
    if twice:
        raise SpecError(f"{twice[0]} is given in more than one of [set], [grid], [monte_carlo]")
    test_only = raw.get("test_only", {})
    if test_only:
        if os.environ.get(TEST_HOOKS_ENV) != "1":
            raise SpecError(f"[test_only] is for the sweep's own tests and needs {TEST_HOOKS_ENV}=1")
        for k in test_only:
            if k not in ("kill_cases", "kill_mid_run"):
                raise SpecError("[test_only] " + unknown_name("key", k, ["kill_cases", "kill_mid_run"]))
    spec = Spec(path, name, str(study.get("title", name)), study["base"], time_limit, window, list(maps),
                bool(study.get("trajectories", False)), str(study.get("description", "")).strip(),
                fixed, grid, mc, int(samples or 0), seed, dict(test_only), base_sc, free)
    spec.tradeoff = tuple(tuple(p) for p in pairs)
    spec.cases = _cases(spec)
    _validate(spec, fmu_dir)
    return spec
