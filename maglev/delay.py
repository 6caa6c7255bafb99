"""The delay estimator: which voltage the coils responded to, and whether the host samples late.

``DelayEstimator`` regresses each coil's flux balance on the last two voltages output; a decision
is taken on ``TimingSettings.persistence`` informative samples in a row beyond margin and dead band
(``favoured``; ``docs/decisions.md``, ``docs/timing.md``). C twin: ``native/controller/delay.c``.
"""
from __future__ import annotations

from dataclasses import dataclass

from .metadata import Param, ParameterTable, Range
from .numerics import identification, ridged_solver

_solve4, _solve5 = ridged_solver(4), ridged_solver(5)

#: A coil's sample informs the estimate only when its voltage changed by more than this [V].
EXCITATION = 1e-3
#: Forgetting factor per coil update [-].
FORGETTING = 0.995
#: Ridge on the normal equations (the inverse of RLS's initial covariance 1e4) [-].
RIDGE = 1e-4
#: A sample favours a delay when its coefficient exceeds the other's by this part of the larger [-].
MARGIN = 0.5
#: Informative samples in a row that must favour the other delay before it is taken (or reported).
PERSISTENCE = 3
#: The lead must exceed MARGIN by more than this [-] to decide (a tie decides nothing).
DEAD_BAND = 1e-3
#: Above 0: a regression decides only when its smallest pivot ratio (``numerics.identification``)
#: exceeds this [-]. Off (0) by default (``studies/decision_gate.py``).
IDENTIFIED = 0.0


#: The thresholds a control engineer tunes, as the controller FMUs' parameters (their ranges are
#: the ones ``TimingSettings`` checks; ``maglev.config.TUNING_PARAMETERS``).
TIMING_TUNING = ParameterTable([
    Param("timing_margin", MARGIN, "1", "timing estimator: a sample favours a delay (or a "
          "sampling) when its regression coefficient exceeds the other's by this part of the "
          "larger (a dead band of 0.001 beyond it decides nothing); lower decides sooner on "
          "weaker data", Range(0.0, 0.9, lo_inclusive=True)),
    Param("timing_persistence", PERSISTENCE, "", "timing estimator: informative samples in a row "
          "that must favour the other delay (or sampling) before it is taken (or, with an "
          "explicit delay_steps, reported)", choices=tuple(range(1, 101)), integer=True),
    Param("timing_excitation", EXCITATION, "V", "timing estimator: a coil's sample informs its "
          "regressions only when the coil's voltage changed by more than this",
          Range(0.0, 1.0, lo_inclusive=True)),
    Param("timing_forgetting", FORGETTING, "1", "timing estimator: forgetting factor of its "
          "regressions per informative update (1: nothing forgotten)", Range(0.5, 1.0)),
    Param("timing_ridge", RIDGE, "1", "timing estimator: ridge on its regressions' normal "
          "equations, relative to their diagonal", Range(0.0, 1e-1)),
    Param("timing_dead_band", DEAD_BAND, "1", "timing estimator: the lead must exceed "
          "timing_margin by more than this to favour a delay or a sampling (a tie decides nothing)",
          Range(0.0, 0.1, lo_inclusive=True)),
    Param("timing_identified", IDENTIFIED, "1", "timing estimator: smallest pivot ratio of the "
          "normal equations for the data to decide anything (0: no such gate)",
          Range(0.0, 0.5, lo_inclusive=True)),
])


@dataclass(frozen=True)
class TimingSettings:
    """The thresholds of ``DelayEstimator`` (defaults: the module's constants).

    Parameters
    ----------
    excitation : float
        A coil's sample informs the regressions only when its voltage changed by more than this [V].
    forgetting, ridge : float
        Forgetting factor per coil update, and ridge on the normal equations [-].
    margin, dead_band : float
        A sample favours a delay when its coefficient leads the other's by more than margin +
        dead_band of the larger [-].
    identified : float
        Smallest pivot ratio of the normal equations for the data to decide [-] (0: no gate).
    persistence : int
        Informative samples in a row that must favour the other delay (or sampling).
    """

    excitation: float = EXCITATION
    forgetting: float = FORGETTING
    ridge: float = RIDGE
    margin: float = MARGIN
    dead_band: float = DEAD_BAND
    identified: float = IDENTIFIED
    persistence: int = PERSISTENCE

    def __post_init__(self):
        margin, persistence = TIMING_TUNING["timing_margin"], TIMING_TUNING["timing_persistence"]
        checks = (("excitation", self.excitation >= 0.0), ("forgetting", 0.0 < self.forgetting <= 1.0),
                  ("ridge", self.ridge > 0.0), ("margin", margin.ok(self.margin)),
                  ("dead_band", 0.0 <= self.dead_band < 1.0), ("identified", 0.0 <= self.identified < 1.0),
                  ("persistence", isinstance(self.persistence, int) and persistence.ok(self.persistence)))
        tuned = {"margin": margin, "persistence": persistence}
        for name, ok in checks:
            if not ok:
                raise ValueError(f"timing setting {name} = {getattr(self, name)!r} is out of range"
                                 + (f": allowed {tuned[name].allowed()}" if name in tuned else ""))


def lead(a: float, b: float) -> float:
    """The relative lead of b over a, (b - a) / max(a, b) [-]; NaN when max(a, b) <= 0 (a tie:
    neither coefficient carries the response)."""
    m = a if a > b else b
    return (b - a) / m if m > 0.0 else float("nan")


def favoured(a: float, b: float, info: float, s: TimingSettings):
    """What (a, b) favour: 1 (b), 0 (a) or None, by the lead beyond margin + dead band (and, when
    ``s.identified`` > 0, on data whose identification ``info`` exceeds it); and the lead [-]."""
    d = lead(a, b)
    if s.identified > 0.0 and not info > s.identified:
        return None, d
    t = s.margin + s.dead_band
    if d > t:
        return 1, d
    if d < -t:
        return 0, d
    return None, d


class DelayEstimator:
    """Which voltage the coil currents respond to: the last sample's or the one before.

    The four coils share one regression (forgetting, fixed ridge) of the flux balance over the step
    h on e_k-1, e_k-2, the mean current and the gap's change (``docs/timing.md``): Gauss-Seidel
    gives b ~= 0, Jacobi a ~= 0. After a change of step ``_interval_test`` tells early sampling
    from late. ``params``: the nominal plant; ``settings``: the thresholds (default: the module's
    constants).
    """

    __slots__ = ("f0", "lPM", "pm", "settings", "prev", "e1", "e2", "S", "q", "count", "favour",
                 "updates", "lead", "info", "S5", "q5", "late_count", "late_favour",
                 "late_updates", "late_found", "late_lead", "late_info")

    def __init__(self, params, settings: TimingSettings | None = None):
        self.f0, self.lPM, self.pm = params.flux_constant, params.l_PM, params.E_PM / params.N
        self.settings = TimingSettings() if settings is None else settings
        self.reset()

    def reset(self) -> None:
        """Forget everything: no history, no information."""
        self.prev = None            # (gaps, currents) of the last sample
        self.e1 = self.e2 = None    # voltages output by the last sample and the one before [V]
        self.S = (0.0,) * 10        # normal equations, upper triangle by rows
        self.q = (0.0,) * 4
        self.count = 0              # informative samples in a row against the delay assumed
        self.favour = None          # the delay the last informative sample favoured
        self.updates = 0            # coil updates so far
        self.lead = self.info = float("nan")    # the last informative sample's lead, identification
        self.reset_interval()

    def reset_interval(self) -> None:
        """Forget the interval test's information (``observe``)."""
        self.S5 = (0.0,) * 15       # its normal equations, upper triangle by rows
        self.q5 = (0.0,) * 5
        self.late_count = 0         # informative samples in a row against the sampling assumed
        self.late_favour = None     # what the last informative one favoured: True late, False not
        self.late_updates = 0       # its informative samples so far
        self.late_found = False     # the last observe found the other sampling (not state)
        self.late_lead = self.late_info = float("nan")

    def get_state(self):
        return (self.prev, self.e1, self.e2, self.S, self.q, self.count, self.favour, self.updates,
                self.S5, self.q5, self.late_count, self.late_favour, self.late_updates,
                self.lead, self.info, self.late_lead, self.late_info)

    def set_state(self, state) -> None:
        (self.prev, self.e1, self.e2, self.S, self.q, self.count, self.favour, self.updates,
         self.S5, self.q5, self.late_count, self.late_favour, self.late_updates,
         self.lead, self.info, self.late_lead, self.late_info) = state

    @property
    def coefficients(self) -> tuple:
        """(a, b, c, d) of the regression so far."""
        return _solve4(self.S, self.q, self.settings.ridge)

    def observe(self, gaps, currents, h: float, assumed: int, h_step: float | None = None,
                late: bool = False) -> bool:
        """Take the sample's gaps [m] and currents [A]; is the delay assumed (``assumed``, 0 or 1)
        contradicted?

        ``h``: the last step [s] (the time since the last sample under early sampling); ``h_step``:
        this step [s] (default h; h_step != h runs the interval test too); ``late``: the sampling
        assumed, the balance regressed over h_step if late, else over h.

        Returns
        -------
        bool
            True when this sample informed the estimate and ``count`` >= ``persistence``.
        """
        self.late_found = False
        prev, e1, e2 = self.prev, self.e1, self.e2
        self.prev = (gaps, currents)
        h_step = h if h_step is None else h_step
        h_early = h
        if late:
            h = h_step
        if prev is None or e2 is None:
            return False
        g0, i0 = prev
        st = self.settings
        f0, lPM, pm, lam, excitation = self.f0, self.lPM, self.pm, st.forgetting, st.excitation
        s00, s01, s02, s03, s11, s12, s13, s22, s23, s33 = self.S
        q0, q1, q2, q3 = self.q
        informed = False
        for k in range(4):
            x0, x1 = e1[k], e2[k]
            if abs(x0 - x1) <= excitation:
                continue
            informed = True
            fa, fb = f0 / (gaps[k] + lPM), f0 / (g0[k] + lPM)
            y = (fa * (currents[k] + pm) - fb * (i0[k] + pm)) / h
            x2 = -(currents[k] + i0[k]) / 2.0
            x3 = (fa - fb) * pm / h
            s00 = lam * s00 + x0 * x0
            s01 = lam * s01 + x0 * x1
            s02 = lam * s02 + x0 * x2
            s03 = lam * s03 + x0 * x3
            s11 = lam * s11 + x1 * x1
            s12 = lam * s12 + x1 * x2
            s13 = lam * s13 + x1 * x3
            s22 = lam * s22 + x2 * x2
            s23 = lam * s23 + x2 * x3
            s33 = lam * s33 + x3 * x3
            q0 = lam * q0 + x0 * y
            q1 = lam * q1 + x1 * y
            q2 = lam * q2 + x2 * y
            q3 = lam * q3 + x3 * y
        if not informed:
            return False
        self.S = (s00, s01, s02, s03, s11, s12, s13, s22, s23, s33)
        self.q = (q0, q1, q2, q3)
        self.updates += 1
        a, b, _, _ = _solve4(self.S, self.q, st.ridge)
        if st.identified > 0.0:
            self.info = identification(self.S, 4, st.identified)
        favour, self.lead = favoured(a, b, self.info, st)
        self.favour = favour
        if favour is not None:
            self.count = 0 if favour == assumed else self.count + 1
        if h_step != h_early and favour == assumed:
            self._interval_test(g0, i0, gaps, currents, h_early, h_step, e2 if assumed else e1, late)
        return self.count >= st.persistence

    def _interval_test(self, g0, i0, gaps, currents, h_early, h_late, acting, late) -> None:
        """Which step the coils saw: the last (early sampling) or this one (late sampling).

        The flux balance over h_m = (h_early + h_late) / 2 [s] regressed on the ``acting`` voltages
        [V] and the mean current weighted by h_early / h_m and h_late / h_m; the two voltage
        coefficients decided by ``favoured`` (``late_favour``, ``late_count``, ``late_found``).
        """
        st = self.settings
        f0, lPM, pm, lam, excitation = self.f0, self.lPM, self.pm, st.forgetting, st.excitation
        hm = (h_early + h_late) / 2.0
        re, rl = h_early / hm, h_late / hm
        S = list(self.S5)
        q = list(self.q5)
        informed = False
        for k in range(4):
            if abs(self.e1[k] - self.e2[k]) <= excitation:
                continue
            informed = True
            fa, fb = f0 / (gaps[k] + lPM), f0 / (g0[k] + lPM)
            y = (fa * (currents[k] + pm) - fb * (i0[k] + pm)) / hm
            im = -(currents[k] + i0[k]) / 2.0
            z = (re * acting[k], rl * acting[k], re * im, rl * im, (fa - fb) * pm / hm)
            r = 0
            for i in range(5):
                zi = z[i]
                for j in range(i, 5):
                    S[r] = lam * S[r] + zi * z[j]
                    r += 1
                q[i] = lam * q[i] + zi * y
        if not informed:
            return
        self.S5, self.q5 = tuple(S), tuple(q)
        self.late_updates += 1
        p_e, p_l = _solve5(self.S5, self.q5, st.ridge)[:2]
        if st.identified > 0.0:
            self.late_info = identification(self.S5, 5, st.identified)
        favour, self.late_lead = favoured(p_e, p_l, self.late_info, st)
        favour = None if favour is None else favour == 1
        self.late_favour = favour
        if favour is not None:
            self.late_count = 0 if favour == late else self.late_count + 1
            self.late_found = self.late_count >= st.persistence

    def output(self, voltages) -> None:
        """Record the voltages [V] the sample output (they act from now, or a sample later)."""
        self.e2, self.e1 = self.e1, voltages

    def switched(self) -> None:
        """The assumed delay changed to the one favoured: the count starts again, and the interval
        test, whose data paired the currents with the other voltage, starts afresh."""
        self.count = 0
        self.reset_interval()

    def resampled(self) -> None:
        """The sampling assumed changed to the one favoured (``late_found``): the flux balance,
        regressed over the other interval, starts again, and so does the interval test's count."""
        self.S = (0.0,) * 10
        self.q = (0.0,) * 4
        self.count = 0
        self.favour = None
        self.late_count = 0
