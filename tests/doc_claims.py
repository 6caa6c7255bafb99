"""The numbers in ``docs/`` that come from the code, each with its source: the list the docs'
claims test reads (``tests/test_doc_claims.py``).

A claim is a page, a regular expression whose groups are the numbers (or names) the page
writes, and a function of the code that gives them. A number matches when it is the code's
value written to the digits the page gives (0.28 for 0.2828, 4 for 4.0). A page that no longer
says it, or says another number, fails the test with the claim's source: change the page, or
the code, or the claim, never only one copy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Claim:
    """A number (or several) a page of ``docs/`` writes, and where it comes from.

    Attributes
    ----------
    page : str
        The page, relative to the repository's root.
    pattern : str
        A regular expression (searched in the page with its whitespace folded to single spaces)
        whose groups are the claimed values.
    source : str
        Where the values come from, for the reader of a failure.
    values : callable
        The code's values, one per group (numbers or strings).
    """

    page: str
    pattern: str
    source: str
    values: Callable[[], tuple]


def _kessler_sh():
    from maglev.config import ControllerConfig
    from maglev.design import OBSERVER_SPEEDS, kessler_poles
    c = ControllerConfig()
    h = c.served_steps[1]
    p3, p4 = (abs(kessler_poles(n, c.tau)[0]) for n in (3, 4))
    return (p3 * h, p4 * h, min(OBSERVER_SPEEDS) * p3 * h, max(OBSERVER_SPEEDS) * p4 * h)


def _coil_runs():
    """The evidence L x0.6 adds a sample, the cap, and the shortest runs of adoptions 1 to 4 by
    the slow regression (``CoilEstimator.decision``, ``required``)."""
    from maglev.coil import CoilSettings, quantise  # noqa: F401
    s = CoilSettings()
    band = math.log(1.0 + s.tolerance[1])
    step = lambda f: ((abs(math.log(f)) - band) / band) ** 2   # noqa: E731
    runs = []
    for k in range(4):
        need = s.evidence[1] * 2.0 ** k if k else s.evidence[1]
        need = min(need, s.evidence_max)
        cap = s.step_evidence / 2.0 ** k
        runs.append(math.ceil(need / cap))
    return (step(0.6), s.step_evidence, step(quantise(0.88)), *runs[1:])


def _first_run():
    from maglev.coil import CoilSettings
    s = CoilSettings()
    return (s.evidence[1], s.evidence_max)


def _timing_decisions():
    from maglev.delay import TimingSettings
    s = TimingSettings()
    return (s.margin + s.dead_band, s.persistence)


def _sensor_decisions():
    from maglev.sensors import SensorSettings
    s = SensorSettings()
    return (1e6 * s.range_tol, 1e3 * s.parity_tol, s.frozen_eps, s.move_eps, 1e3 * s.jump_tol)


def _schedule():
    from maglev.schedule import HYSTERESIS
    return (HYSTERESIS, 1.0 - HYSTERESIS)


def _coil_gates():
    from maglev.coil import FACTOR_STEP, CoilSettings
    s = CoilSettings()
    return (1e3 * s.excitation, 100 * s.agreement, 100 * s.noisy_agreement, *s.factor_range,
            s.confidence, s.exact, s.fit, 100 * s.consistency, s.samples, FACTOR_STEP,
            100 * s.stability, s.evidence[1], s.evidence_max)


def _tunable(name, scale=1.0):
    def value():
        from maglev.config import TUNING_PARAMETERS
        return (scale * TUNING_PARAMETERS[name].default,)
    return value


def _observer_speeds():
    from maglev.design import OBSERVER_SPEEDS
    return OBSERVER_SPEEDS


def _hold():
    from maglev.timing import HOLD_FRACTION
    return (HOLD_FRACTION,)


CLAIMS = [
    Claim("docs/timing.md",
          r"Kessler poles lie at \|s\| h = ([\d.]+) \(the design without integral\) to ([\d.]+) "
          r"and the observer's at ([\d.]+) to ([\d.]+)",
          "|s| h at the longest step served (tau / 10) of maglev.design.kessler_poles (orders 3 "
          "and 4) and of OBSERVER_SPEEDS times the slowest Kessler pole", _kessler_sh),
    Claim("docs/timing.md", r"A step shorter than ([\de.+-]+) Ts is a hold",
          "maglev.timing.HOLD_FRACTION", _hold),
    Claim("docs/coil-adaptation.md",
          r"L x0\.6: (\d+) a sample, capped at ([\d.]+)\) is adopted by the slow regression on "
          r"the third sample of its run; one near the band's edge \(L x0\.88: ([\d.]+) a sample\)"
          r".*a second adoption needs a run of at least (\d+) samples, a third (\d+), a fourth (\d+)",
          "CoilEstimator.decision's step ((|ln f| - b) / b)^2 with b = ln(1 + tolerance), capped "
          "by CoilSettings.step_evidence halved per adoption; required(): evidence doubled",
          _coil_runs),
    Claim("docs/coil-adaptation.md",
          r"The first adoption needs (\d+) \(`evidence`.*doubles the need for the next \(up to (\d+)\)",
          "CoilSettings.evidence[1], evidence_max", _first_run),
    Claim("docs/decisions.md",
          r"favours delay 1 above MARGIN \+ DEAD_BAND = ([\d.]+).*informative samples in a row "
          r"that favour the other \| PERSISTENCE = (\d+)",
          "TimingSettings.margin + dead_band, persistence", _timing_decisions),
    Claim("docs/decisions.md",
          r"RANGE_TOL = (\d+) um.*PARITY_TOL = ([\d.]+) mm.*FROZEN_EPS = ([\de.+-]+) m.*"
          r"MOVE_EPS = ([\de.+-]+) m.*JUMP_TOL = ([\d.]+) mm",
          "SensorSettings.range_tol, parity_tol, frozen_eps, move_eps, jump_tol", _sensor_decisions),
    Claim("docs/decisions.md",
          r"a cell is left ([\d.]+) cell widths from its centre; the new cell is the nearest one, "
          r"whose centre is then ([\d.]+) widths away",
          "maglev.schedule.HYSTERESIS", _schedule),
    Claim("docs/decisions.md",
          r"above `excitation` = ([\d.]+) mV.*within 1 \+ `agreement` \((\d+) %\), or "
          r"`noisy_agreement` \((\d+) %\).*inside `factor_range` \(([\d.]+) \.\. ([\d.]+)\).*"
          r"`confidence` = (\d+) standard errors.*exact fit below `exact` = ([\de.+-]+), a good one "
          r"below `fit` = ([\de.+-]+), agreement within `consistency` = (\d+) %.*at least "
          r"`samples` = (\d+);.*whole power of ([\d.]+);.*within `stability` = (\d+) %.*"
          r"at least `evidence` \((\d+) first, doubled per adoption, up to (\d+)\)",
          "CoilSettings' fields and coil.FACTOR_STEP", _coil_gates),
    Claim("docs/controller.md",
          r"\| `observer_speed1` \.\. `5` \| ([\d.]+), ([\d.]+), ([\d.]+), ([\d.]+), ([\d.]+) \|",
          "maglev.design.OBSERVER_SPEEDS", _observer_speeds),
]

#: The rows of controller.md's table of tunables: name, how the page writes the number (a regular
#: expression's group and the unit after it), the scale from the code's unit to the page's.
_NUM, _INT = r"([\d.]+)", r"(\d+)"
_TABLE = (("schedule_tau", _NUM + " ms", 1e3), ("current_limit_tau", _NUM + " ms", 1e3),
          ("timing_margin", _NUM, 1.0), ("timing_persistence", _INT, 1.0),
          ("sensor_parity_tol", _NUM + " mm", 1e3), ("sensor_jump_tol", _NUM + " mm", 1e3),
          ("coil_tolerance", _NUM, 1.0), ("coil_evidence", _INT, 1.0))
CLAIMS += [Claim("docs/controller.md", rf"\| `{name}` \| {number} \|", f"TUNING_PARAMETERS['{name}']",
                 _tunable(name, scale)) for name, number, scale in _TABLE]
