"""The coils' inductance and resistance, identified from the controller's own data.

Per coil the flux balance Delta lambda / Delta t = kappa <e> + rho (-<i>) + delta Delta f(g)
E_PM/N / Delta t (kappa = L_nominal / L, rho = kappa R) is regressed for each scale of ``SCALES``
on samples whose voltage moved; a coil differing from the present one beyond the dead band is
proposed and adopted on evidence (``CoilEstimator.decision``). Model, thresholds and what was
measured: ``docs/coil-adaptation.md``, ``docs/results/controller-notes.md``. C twin:
``native/controller/coil.c``.
"""
from __future__ import annotations

import dataclasses
import math

from .metadata import Param, ParameterTable, Range
from .numerics import ridged_solver

#: The regressions, each (samples between the two means it differences, samples in each mean),
#: the fast one first (quick, biased by gap noise), then the slow one (docs/coil-adaptation.md).
SCALES = ((1, 1), (20, 10))
#: The lengths of the means the regressions use, ascending [-].
MEANS = tuple(sorted({sc[1] for sc in SCALES}))
#: Per length of ``MEANS``: how many means back the regressions look [-].
LOOKBACK = tuple(max(sc[0] for sc in SCALES if sc[1] == m) for m in MEANS)
#: The running sums are summed afresh every this many samples (no rounding drift) [-].
RESUM = 30
#: A sample's running values: lambda (4 coils), f(g) (4), the integral of the last
#: voltage output (4) and of the one before (4), of the current (4), and time [-].
_SAMPLE = 21
#: ``CoilEstimator.observe``'s constants: the running integrals of a first sample, the samples
#: kept before the new one, the sum of no samples, each scale's index into ``MEANS``.
_STARTED = (0.0,) * (_SAMPLE - 8)
_KEEP = MEANS[-1]
_NOTHING = (0.0,) * _SAMPLE
_MEAN_INDEX = tuple(MEANS.index(m) for _, m in SCALES)
#: Ridge on the normal equations [-] (tiny: ``CoilSettings.information`` makes it negligible).
RIDGE = 1e-9
_RIDGES = (RIDGE,) * 4
#: A coil's sample counts only when its last two voltages differ by more than this [V]
#: (``CoilSettings.excitation``): at rest the data are collinear and an estimate drifts.
EXCITATION = 1e-3
#: Identified factors are rounded to whole steps of this ratio (2.5 %): designs are reused.
FACTOR_STEP = 1.025
#: The designs follow the identified coil when its L or R differs by more than this part.
ADAPT_TOLERANCE = 0.1
#: The evidence the slow regression's first adoption needs, and the most any adoption needs [-]
#: (``CoilSettings.evidence``, ``evidence_max``).
EVIDENCE, EVIDENCE_MAX = 12.0, 768.0

#: The thresholds a control engineer tunes, as the controller FMUs' parameters (their ranges are
#: the ones ``CoilSettings`` checks; ``maglev.config.TUNING_PARAMETERS``).
COIL_TUNING = ParameterTable([
    Param("coil_tolerance", ADAPT_TOLERANCE, "1", "coil adaptation: the designs follow an "
          "identified coil when its L or R differs from the present design's by more than this "
          "part (the dead band of both regressions); higher adopts less often",
          Range(0.0, 1.0)),
    Param("coil_evidence", EVIDENCE, "1", "coil adaptation: the evidence (squared dead bands "
          "beyond the band, summed over a run of proposals) the slow regression needs for a first "
          "adoption; each later one needs twice the one before, up to 768; higher adopts later "
          "and more surely (0 at once)", Range(0.0, EVIDENCE_MAX, lo_inclusive=True)),
    Param("coil_evidence_fast", 0.0, "1", "coil adaptation: the evidence the fast regression "
          "needs for a first adoption at the start (0: at once)",
          Range(0.0, EVIDENCE_MAX, lo_inclusive=True)),
    Param("coil_evidence_max", EVIDENCE_MAX, "1", "coil adaptation: the most evidence any "
          "adoption needs (at least coil_evidence's largest value)",
          Range(EVIDENCE_MAX, 1e6, lo_inclusive=True)),
    Param("coil_step_evidence", 4.0, "1", "coil adaptation: the most evidence one sample adds "
          "before the first adoption (halved per adoption)", Range(0.0, EVIDENCE_MAX)),
    Param("coil_least_fast", 0.1, "V2", "coil adaptation: the least mean squared voltage of the "
          "fast regression's data before its estimate is taken", Range(0.0, 100.0, lo_inclusive=True)),
    Param("coil_least_slow", 0.0, "V2", "coil adaptation: the least mean squared voltage of the "
          "slow regression's data before its estimate is taken", Range(0.0, 100.0, lo_inclusive=True)),
    Param("coil_forgetting", 0.995, "1", "coil adaptation: forgetting factor per coil update "
          "(1: nothing forgotten)", Range(0.5, 1.0)),
    Param("coil_information", 1e-2, "1", "coil adaptation: each coil's sums of squared voltage "
          "[V2] and current [A2] before an estimate is taken", Range(0.0, 1e3, lo_inclusive=True)),
    Param("coil_confidence", 3.0, "1", "coil adaptation: a factor is proposed only this many "
          "standard errors from the present one", Range(0.0, 100.0, lo_inclusive=True)),
    Param("coil_agreement", 0.1, "1", "coil adaptation: the four coils' factors must agree within "
          "this part before they are taken (at most coil_noisy_agreement's least value)",
          Range(0.0, 0.15, lo_inclusive=True)),
    Param("coil_noisy_agreement", 0.15, "1", "coil adaptation: where the fast regression fits "
          "badly (gap noise), the four coils' slow estimates are heard within this part",
          Range(0.15, 1.0, lo_inclusive=True)),
    Param("coil_stability", 0.05, "1", "coil adaptation: the part within which the proposals of "
          "a run must stay of its first", Range(0.0, 1.0)),
    Param("coil_consistency", 0.1, "1", "coil adaptation: a slow regression's proposal is refused "
          "while the fast one fits well and differs from it by more than this part",
          Range(0.0, 1.0, lo_inclusive=True)),
    Param("coil_fit", 1e-2, "1", "coil adaptation: the part of its data the fast regression "
          "leaves unexplained below which it fits well", Range(0.0, 1.0, lo_inclusive=True)),
    Param("coil_exact", 1e-4, "1", "coil adaptation: the part below which the fast regression "
          "fits exactly (its proposal, agreed by the slow one, is then taken)",
          Range(0.0, 1.0, lo_inclusive=True)),
    Param("coil_samples", 60.0, "1", "coil adaptation: after a restart, the slow regression "
          "proposes only once each coil's data count this many (forgetting-weighted) updates",
          Range(0.0, 1e4, lo_inclusive=True)),
    Param("coil_excitation", 1e-3, "V", "coil adaptation: a coil's sample informs its "
          "regressions only when its voltage changed by more than this",
          Range(0.0, 1.0, lo_inclusive=True)),
])


@dataclasses.dataclass(frozen=True)
class CoilSettings:
    """The thresholds of ``CoilEstimator``: when an estimate is taken and when it is adopted.

    A factor is L or R over the nominal one [-]; "part" is a relative difference [-]. Per
    regression of ``SCALES``: ``tolerance`` (the dead band), ``least`` and ``evidence``.

    Attributes
    ----------
    tolerance, least : tuple of float
        The part by which a factor must differ from the present one to be proposed [-]; the least
        mean squared voltage of the data before an estimate is taken [V^2].
    forgetting, information : float
        Forgetting factor per coil update, in (0, 1] [-]; each coil's sums of squared voltage
        [V^2] and current [A^2] before an estimate is taken.
    confidence : float
        A factor is proposed only this many standard errors from the present one [-].
    agreement, noisy_agreement : float
        The four coils' factors must agree within this part [-]; the second where the fast
        regression has no estimate or fits badly (>= ``agreement``).
    factor_range : tuple of 2 float
        Factors outside (lo, hi), 0 < lo < 1 < hi, are taken for bad data [-].
    consistency, fit, exact : float
        Parts [-]: a slow proposal is refused while the fast regression fits and differs by
        ``consistency``; below ``fit`` and ``exact`` of its squares unexplained the fast one fits
        well and exactly (``CoilEstimator.proposed``).
    evidence, evidence_max, step_evidence : float
        The evidence the first adoption needs, the most any needs (>= max(evidence)) and the most
        one sample adds before the first adoption (> 0) [-] (``CoilEstimator.decision``).
    stability : float
        The part within which the proposals of a run must stay of its first (quantised) [-].
    samples : float
        After a restart, the slow regression proposes only on this many updates per coil [-].
    excitation : float
        A coil's sample counts only when its last two voltages differ by more than this [V].
    """

    tolerance: tuple = (ADAPT_TOLERANCE, ADAPT_TOLERANCE)
    least: tuple = (0.1, 0.0)
    forgetting: float = 0.995
    information: float = 1e-2
    confidence: float = 3.0
    agreement: float = 0.1
    factor_range: tuple = (0.4, 2.5)
    evidence: tuple = (0.0, EVIDENCE)
    evidence_max: float = EVIDENCE_MAX
    step_evidence: float = 4.0
    stability: float = 0.05
    consistency: float = 0.1
    fit: float = 1e-2
    exact: float = 1e-4
    samples: float = 60.0
    noisy_agreement: float = 0.15
    excitation: float = EXCITATION

    def __post_init__(self):
        n = len(SCALES)
        for name in ("tolerance", "least", "evidence"):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != n or not all(math.isfinite(x) and x >= 0.0 for x in v):
                raise ValueError(f"coil setting {name} = {getattr(self, name)!r}: {n} finite "
                                 f"numbers >= 0 are needed")
            object.__setattr__(self, name, v)
            tuned = COIL_TUNING[f"coil_{name}"] if f"coil_{name}" in COIL_TUNING else None
            if tuned is not None and not all(tuned.ok(x) for x in v):
                raise ValueError(f"coil setting {name} = {getattr(self, name)!r} is out of range: "
                                 f"allowed {tuned.allowed()} each")
        lo, hi = (float(x) for x in self.factor_range)
        if not 0.0 < lo < 1.0 < hi:
            raise ValueError(f"coil setting factor_range = {self.factor_range!r}: allowed "
                             f"0 < lo < 1 < hi")
        object.__setattr__(self, "factor_range", (lo, hi))
        for name, ok in (("forgetting", 0.0 < self.forgetting <= 1.0),
                         ("information", self.information >= 0.0),
                         ("confidence", self.confidence >= 0.0),
                         ("agreement", self.agreement >= 0.0),
                         ("evidence", all(x >= 0.0 for x in self.evidence)),
                         ("evidence_max", self.evidence_max >= max(self.evidence)),
                         ("step_evidence", self.step_evidence > 0.0),
                         ("stability", self.stability > 0.0),
                         ("consistency", self.consistency >= 0.0),
                         ("fit", self.fit >= 0.0),
                         ("exact", self.exact >= 0.0),
                         ("samples", self.samples >= 0.0),
                         ("noisy_agreement", self.noisy_agreement >= self.agreement),
                         ("excitation", self.excitation >= 0.0)):
            if not ok:
                raise ValueError(f"coil setting {name} = {getattr(self, name)!r} is out of range")


#: The tuned settings.
DEFAULT_SETTINGS = CoilSettings()
#: The default settings' values by their former names (the C header's MGL_COIL_* defaults).
FORGETTING = DEFAULT_SETTINGS.forgetting
INFORMATION = DEFAULT_SETTINGS.information
CONFIDENCE = DEFAULT_SETTINGS.confidence
AGREEMENT = DEFAULT_SETTINGS.agreement
FACTOR_RANGE = DEFAULT_SETTINGS.factor_range

#: The coil regressions' solver: (S, q, ridge) -> (kappa, rho, delta) (``maglev.numerics``).
_solve3 = ridged_solver(3)


def quantise(factor: float) -> float:
    """A factor [-] rounded to a whole power of ``FACTOR_STEP``."""
    return FACTOR_STEP ** round(math.log(factor) / math.log(FACTOR_STEP))


def differs(a: float, b: float, tolerance: float = ADAPT_TOLERANCE) -> bool:
    """Whether two factors [-] differ by more than ``tolerance`` (as ratios)."""
    return abs(math.log(a / b)) > math.log(1.0 + tolerance)


class CoilEstimator:
    """Each coil's L and R from its flux balance (module docstring).

    Parameters
    ----------
    params : MagnetParameters
        The nominal plant (flux_constant, l_PM, E_PM, N, L, R) the factors are relative to.
    settings : CoilSettings
        The thresholds (default: the tuned ones).
    """

    __slots__ = ("f0", "lPM", "pm", "R0", "settings", "prev", "ring", "sums", "past", "count",
                 "S", "q", "yy", "n", "seen", "restarted", "streak", "first", "adoptions", "solved")

    def __init__(self, params, settings: CoilSettings = DEFAULT_SETTINGS):
        if not isinstance(settings, CoilSettings):
            raise TypeError(f"settings = {settings!r}: a maglev.coil.CoilSettings is needed")
        self.f0, self.lPM, self.pm = params.flux_constant, params.l_PM, params.E_PM / params.N
        self.R0 = params.R
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        """Forget everything, the adoptions counted too."""
        self.adoptions = 0              # coils adopted since the reset (``adopted``)
        self.seen = False               # the slow regression has given an estimate since the reset
        self.restarted = False          # restarted since (``CoilSettings.samples``)
        self.interrupt()
        self.restart()

    def restart(self) -> None:
        """Forget the regressions, keep the samples and what was seen (``seen``: the delay
        assumed changed, no new start; ``restarted`` once it has)."""
        ns = len(SCALES)
        self.restarted = self.seen
        self.S = (((0.0,) * 6,) * 4,) * ns   # per scale and coil: normal equations (upper, by rows)
        self.q = (((0.0,) * 3,) * 4,) * ns
        self.yy = ((0.0,) * 4,) * ns         # per scale and coil: sum of y^2, of the weights
        self.n = ((0.0,) * 4,) * ns
        self.solved = {}                # per scale: its four coils' solutions (``solutions``)
        self.streak = 0.0               # evidence of the run of samples with a proposal
        self.first = None               # the first proposal of the run, quantised

    def interrupt(self) -> None:
        """The data stop being usable (a sensor flagged): the running values start again."""
        self.prev = None                # currents of the last sample
        self.ring = ()                  # the last MEANS[-1] + 1 samples (``_SAMPLE`` layout)
        self.sums = ((0.0,) * _SAMPLE,) * len(MEANS)    # running sums of the last m samples
        # per m: the running sums of the last LOOKBACK[m] + 1 samples (a mean is its sum over m)
        self.past = ((),) * len(MEANS)
        self.count = 0                  # samples in the running values
        self.streak = 0.0
        self.first = None

    def get_state(self):
        return (self.prev, self.ring, self.sums, self.past, self.count, self.S, self.q,
                self.yy, self.n, self.seen, self.restarted, self.streak, self.first,
                self.adoptions)

    def set_state(self, state) -> None:
        (self.prev, self.ring, self.sums, self.past, self.count, self.S, self.q, self.yy,
         self.n, self.seen, self.restarted, self.streak, self.first,
         self.adoptions) = state
        self.solved = {}

    def solutions(self, scale: int) -> tuple:
        """Per coil, (kappa, rho, delta) of regression ``scale``'s normal equations (kept
        until the next update of its data: ``estimate``, ``unexplained`` and
        ``standard_errors`` ask for them on the same sample)."""
        found = self.solved.get(scale)
        if found is None:
            found = self.solved[scale] = tuple(map(_solve3, self.S[scale], self.q[scale], _RIDGES))
        return found

    def observe(self, gaps, currents, h: float, delay: int, e1, e2) -> None:
        """Take the sample's gaps [m] and currents [A], h [s] after the last one.

        ``delay``: the voltage that acted over the step, 0 ``e1``, 1 ``e2`` (the voltages [V]
        output by the last sample and the one before; either None: the running values start here).
        ``_regress`` updates the coils whose voltages moved; written out for the four coils as the
        C twin's loops.
        """
        f0, lPM, pm = self.f0, self.lPM, self.pm
        prev, ring = self.prev, self.ring
        self.prev = currents
        g0, g1, g2, g3 = gaps
        c0, c1, c2, c3 = currents
        a0 = f0 / (g0 + lPM)
        a1 = f0 / (g1 + lPM)
        a2 = f0 / (g2 + lPM)
        a3 = f0 / (g3 + lPM)
        head = (a0 * (c0 + pm), a1 * (c1 + pm), a2 * (c2 + pm), a3 * (c3 + pm), a0, a1, a2, a3)
        if prev is None or e1 is None or e2 is None or not ring:
            new = head + _STARTED
            self.interrupt()
            self.prev = currents
        else:
            last = ring[-1]
            u0, u1, u2, u3 = e1
            v0, v1, v2, v3 = e2
            p0, p1, p2, p3 = prev
            new = head + (last[8] + u0 * h, last[9] + u1 * h, last[10] + u2 * h,
                          last[11] + u3 * h,
                          last[12] + v0 * h, last[13] + v1 * h, last[14] + v2 * h,
                          last[15] + v3 * h,
                          last[16] + (c0 + p0) / 2.0 * h, last[17] + (c1 + p1) / 2.0 * h,
                          last[18] + (c2 + p2) / 2.0 * h, last[19] + (c3 + p3) / 2.0 * h,
                          last[20] + h)
        ring = self.ring[-_KEEP:] + (new,)
        count = self.count + 1
        self.ring, self.count = ring, count
        sums, past = list(self.sums), list(self.past)
        for j, m in enumerate(MEANS):
            s = sums[j]
            if m == 1:
                s = new         # the mean of one sample is the sample: no running sum
            elif count % RESUM == 0 and count >= m:
                acc = _NOTHING
                for x in ring[-m:]:
                    acc = tuple([a + b for a, b in zip(acc, x)])
                s = acc
            elif count > m:
                s = tuple([a + b - c for a, b, c in zip(s, new, ring[-m - 1])])
            else:
                s = tuple([a + b for a, b in zip(s, new)])
            sums[j] = s
            if count >= m:
                past[j] = past[j][-LOOKBACK[j]:] + (s,)
        self.sums, self.past = tuple(sums), tuple(past)
        if e1 is None or e2 is None:
            return      # the running values started here: nothing to regress
        u0, u1, u2, u3 = e1
        v0, v1, v2, v3 = e2
        excitation = self.settings.excitation
        excited = [k for k, moved in enumerate((abs(u0 - v0) > excitation,
                                                abs(u1 - v1) > excitation,
                                                abs(u2 - v2) > excitation,
                                                abs(u3 - v3) > excitation)) if moved]
        if not excited:
            return
        self._regress(excited, past, 12 if delay else 8)

    def _regress(self, excited, past, field: int) -> None:
        """Update each regression of ``SCALES`` with the coils ``excited`` from the running sums
        ``past``; ``field`` the index of the acting voltage's integral.
        """
        pm, lm = self.pm, self.settings.forgetting
        S_all, q_all, yy_all, n_all = list(self.S), list(self.q), list(self.yy), list(self.n)
        for j, (w, m) in enumerate(SCALES):
            hist = past[_MEAN_INDEX[j]]
            if len(hist) <= w:
                continue
            now, then = hist[-1], hist[-w - 1]
            if m != 1:
                # the means, the sums over m, taken only where a regression updates (over a float m:
                # faster, the same quotient)
                mf = float(m)
                now, then = tuple([a / mf for a in now]), tuple([a / mf for a in then])
            T = now[20] - then[20]
            S, q, yy, n = list(S_all[j]), list(q_all[j]), list(yy_all[j]), list(n_all[j])
            for k in excited:
                y = (now[k] - then[k]) / T
                x0 = (now[field + k] - then[field + k]) / T
                x1 = -(now[16 + k] - then[16 + k]) / T
                x2 = (now[4 + k] - then[4 + k]) * pm / T
                s00, s01, s02, s11, s12, s22 = S[k]
                q0, q1, q2 = q[k]
                S[k] = (lm * s00 + x0 * x0, lm * s01 + x0 * x1, lm * s02 + x0 * x2,
                        lm * s11 + x1 * x1, lm * s12 + x1 * x2, lm * s22 + x2 * x2)
                q[k] = (lm * q0 + x0 * y, lm * q1 + x1 * y, lm * q2 + x2 * y)
                yy[k] = lm * yy[k] + y * y
                n[k] = lm * n[k] + 1.0
            S_all[j], q_all[j], yy_all[j], n_all[j] = tuple(S), tuple(q), tuple(yy), tuple(n)
        self.S, self.q, self.yy, self.n = tuple(S_all), tuple(q_all), tuple(yy_all), tuple(n_all)
        self.solved = {}

    def informed(self, scale: int) -> bool:
        """Every coil's data of regression ``scale`` hold the settings' ``information`` in
        voltage and current, and a mean squared voltage of the scale's ``least`` [V^2]."""
        st = self.settings
        least, information = st.least[scale], st.information
        return all(s[0] > information and s[3] > information and s[0] > least * n
                   for s, n in zip(self.S[scale], self.n[scale]))

    def estimate(self, scale: int, agreement: float | None = None):
        """(L, R) factors [-] of regression ``scale``, the mean of the four coils' estimates.

        None before ``informed``, for a kappa or rho not positive and finite, outside
        ``factor_range``, or while the coils disagree by more than ``agreement`` (default: the
        settings').
        """
        if not self.informed(scale):
            return None
        Ls, Rs = [], []
        R0 = self.R0
        for kappa, rho, _ in self.solutions(scale):
            if not (kappa > 0.0 and rho > 0.0 and math.isfinite(kappa) and math.isfinite(rho)):
                return None
            Ls.append(1.0 / kappa)
            Rs.append(rho / kappa / R0)
        agreement = self.settings.agreement if agreement is None else agreement
        if max(Ls) > (1.0 + agreement) * min(Ls) or max(Rs) > (1.0 + agreement) * min(Rs):
            return None
        # left to right, as the C twin adds (Python 3.12's sum() of floats is compensated)
        L = (((Ls[0] + Ls[1]) + Ls[2]) + Ls[3]) / 4.0
        R = (((Rs[0] + Rs[1]) + Rs[2]) + Rs[3]) / 4.0
        lo, hi = self.settings.factor_range
        if not (lo <= L <= hi and lo <= R <= hi):
            return None
        return L, R

    def unexplained(self, scale: int) -> float:
        """The part of its data regression ``scale`` leaves unexplained [-]: the residual sum
        of squares over the sum of y^2, the largest of the four coils'."""
        worst = 0.0
        for (kappa, rho, delta), b, yy in zip(self.solutions(scale), self.q[scale],
                                              self.yy[scale]):
            rss = yy - (kappa * b[0] + rho * b[1] + delta * b[2])
            u = rss / yy if yy > 0.0 else 0.0
            if u > worst:
                worst = u
        return worst

    def standard_errors(self, scale: int) -> tuple[float, float]:
        """Standard errors [-] of ``estimate(scale)``'s L and R (the mean of four coils', by the
        delta method).
        """
        vL = vR = 0.0
        R0 = self.R0
        for (kappa, rho, delta), s, b, yy, n in zip(self.solutions(scale), self.S[scale],
                                                     self.q[scale], self.yy[scale],
                                                     self.n[scale]):
            rss = yy - (kappa * b[0] + rho * b[1] + delta * b[2])
            var = (rss if rss > 0.0 else 0.0) / (n - 3.0 if n > 4.0 else 1.0)
            i00, i10, _ = _solve3(s, (1.0, 0.0, 0.0), RIDGE)
            _, i11, _ = _solve3(s, (0.0, 1.0, 0.0), RIDGE)
            vL += var * i00 / (kappa * kappa * kappa * kappa)
            gk, gr = -rho / (kappa * kappa * R0), 1.0 / (kappa * R0)
            vR += var * (gk * gk * i00 + 2.0 * gk * gr * i10 + gr * gr * i11)
        return math.sqrt(vL) / 4.0, math.sqrt(vR) / 4.0

    def proposal(self, scale: int, present: tuple[float, float], found=None):
        """The coil (L, R) factors [-] regression ``scale`` proposes, or None: its ``estimate`` (or
        ``found``) beyond ``tolerance`` of ``present`` and by more than ``confidence`` standard
        errors.
        """
        if found is None:
            found = self.estimate(scale)
            if found is None:
                return None
        L, R = found
        st = self.settings
        tolerance = st.tolerance[scale]
        dL, dR = differs(L, present[0], tolerance), differs(R, present[1], tolerance)
        if not (dL or dR):
            return None
        se_L, se_R = self.standard_errors(scale)
        if ((dL and abs(L - present[0]) > st.confidence * se_L)
                or (dR and abs(R - present[1]) > st.confidence * se_R)):
            return L, R
        return None

    def decision(self, present: tuple[float, float]):
        """The coil (L, R) factors [-] to adopt now, or None; asked once a sample.

        Adopted when the run of samples proposing it (within ``stability`` of the run's first) holds
        the evidence ``required``. The caller says ``adopted`` when it has taken one.
        """
        st = self.settings
        found, scale, need = self.proposed(present)
        if found is None:
            self.streak, self.first = 0.0, None
            return None
        coil = (quantise(found[0]), quantise(found[1]))
        first, stability = self.first, st.stability
        band = math.log(1.0 + st.tolerance[scale])
        step = max(abs(math.log(found[0] / present[0])), abs(math.log(found[1] / present[1])))
        step = (step - band) / band
        step = step * step
        cap = st.step_evidence
        for _ in range(self.adoptions):
            cap = cap / 2.0
        if step > cap:
            step = cap
        if (first is not None and not differs(coil[0], first[0], stability)
                and not differs(coil[1], first[1], stability)):
            self.streak += step
        else:
            self.streak, self.first = step, coil
        return found if self.streak >= self.required(need) else None

    def proposed(self, present: tuple[float, float]):
        """(coil, scale, need): the proposal ``decision`` weighs [-], its regression and the one whose
        evidence it needs; coil and scale None where nothing is proposed
        (``docs/coil-adaptation.md``).
        """
        started = not self.restarted
        key = ("proposed", present, self.seen, started)
        kept = self.solved.get(key)
        if kept is not None:
            return kept
        st = self.settings
        last = len(SCALES) - 1
        slow = self.estimate(last)
        fast = self.estimate(0)
        found = scale = None
        need = last
        long = min(self.n[last]) >= st.samples
        fits = self.unexplained(0) if fast is not None else math.inf
        if slow is not None:
            self.seen = True
            c = st.consistency
            agree = fast is not None and not (differs(fast[0], slow[0], c)
                                              or differs(fast[1], slow[1], c))
            if agree and fits < st.exact:
                found, scale, need = self.proposal(0, present, fast), 0, (0 if started else last)
            elif (agree or fast is None or fits >= st.fit) and (long or started):
                found, scale = self.proposal(last, present, slow), last
        elif fast is not None and not self.seen:
            found, scale, need = self.proposal(0, present, fast), 0, 0
        elif (fast is None or fits >= st.fit) and (long or started):
            # the data the fast one fits badly (gap noise): the four coils' slow estimates heard
            # within the wider ``noisy_agreement``, on their own (no ``seen``)
            loose = self.estimate(last, st.noisy_agreement)
            if loose is not None:
                found, scale = self.proposal(last, present, loose), last
        kept = self.solved[("proposed", present, self.seen, started)] = (found, scale, need)
        return kept

    def required(self, scale: int) -> float:
        """The evidence the next adoption on regression ``scale`` needs [-]: the scale's ``evidence``,
        then the slow one's doubled per adoption, at most ``evidence_max``.
        """
        st = self.settings
        if not self.adoptions:
            return st.evidence[scale]
        need = st.evidence[-1]
        for _ in range(self.adoptions):
            need *= 2.0
            if need >= st.evidence_max:
                return st.evidence_max
        return need

    def adopted(self) -> None:
        """The caller has adopted ``decision``'s coil: the next one needs a longer run."""
        self.adoptions += 1
        self.streak, self.first = 0.0, None
