"""The coils' inductance and resistance, identified from the controller's own data.

Why. Table 1's L is the least certain number of the paper (6.05 mH measured,
about 2 mH from the ideal magnetic circuit), and the observer's model of the
coil is what breaks first when the plant's coil differs from it: with the
nominal design the sampled loop is unstable for L <= 0.8 and at 1.5 of
Table 1's, and at R = 0.7 of it, in every mode (``studies/linear_envelope.py``,
``studies/results/linear_envelope.md``); designed for the plant's true L and R
the same structure is stable over all of L 0.6 .. 1.5 x R 0.7 .. 1.3. So the
controller identifies the coil while it runs and, when the identified coil
differs from the one its designs were made for by more than
``ADAPT_TOLERANCE``, designs for it (``MaglevController``, stage 2c: the whole
nominal model that the controller is configured with takes the identified L and
R: the designs, the operating-point voltage R i_op and the current limiter).

How (``CoilEstimator``). Each coil's flux linkage in the nominal model is
lambda = f(g) (i + E_PM / N), f(g) = flux_constant / (g + l_PM), and the plant
obeys d lambda_true / dt = e - R i with lambda_true = (L / L_nominal) lambda
(L scales the whole magnetic circuit's permeance). Over one step h, per coil k,

    (f(g_k) (i_k + E_PM/N) - f(g_k-1) (i_k-1 + E_PM/N)) / h
        = kappa e + rho (-(i_k + i_k-1) / 2) + delta (f(g_k) - f(g_k-1)) E_PM/N / h,

with e the voltage that acted over the step (the last sample's output, or the
one before under a one-sample delay: the delay ``maglev.timing`` has found),
kappa = L_nominal / L, rho = kappa R and delta the pole's own permanent-magnet
error (one magnet 0.8 .. 1.2 of nominal: why each coil has its own regression;
one regression shared by the four coils took a weak magnet for a large L).
Least squares with forgetting ``FORGETTING`` per update, a coil's sample
counted only when its voltage moved (``maglev.timing.EXCITATION``: at rest the
data are collinear and an estimate drifts). The estimate is taken once every
coil's data hold ``INFORMATION`` (sum of squared voltages [V^2] and of squared
currents [A^2]): then the fixed ``RIDGE`` biases it by less than 1e-7.
L / L_nominal is the mean of the coils' 1 / kappa, R the mean of rho / kappa, taken only
when the four agree within ``AGREEMENT`` (one design serves the four coils; a coil
that disagrees is a gap sensor's fault not found yet, or coils that differ).

Measured (plain closed loop, the robustness study's scenario: 20 N step at
0.5 s, 3 s, fc = 0.5 Hz; prototype of this module): every case of plant L 0.6,
0.7, 0.8, 1, 1.2, 1.5 x R 0.7, 1, 1.3 x the three modes held, at rest, the
current back to zero in zero-power and semi-zero-power, with one adoption
each, within 2.5 % of the plant's L and R, 35 to 280 ms after the start where
the nominal design is unstable (at the step, 0.5 s, where it was stable); at
Table 1's plant, with one magnet at 0.8 or 1.2, or the mass at 0.8 .. 1.5, no
wrong adoption.
"""
from __future__ import annotations

import math

from .timing import EXCITATION

#: Forgetting factor per coil update [-].
FORGETTING = 0.995
#: Ridge on the normal equations [-] (tiny: ``INFORMATION`` makes it negligible).
RIDGE = 1e-9
#: Each coil's sums of squared voltage [V^2] and current [A^2] before an estimate is taken.
INFORMATION = 1e-2
#: The designs follow the identified coil when its L or R differs by more than this part.
ADAPT_TOLERANCE = 0.1
#: Identified factors are rounded to whole steps of this ratio (2.5 %): designs are reused.
FACTOR_STEP = 1.025
#: The four coils' factors must agree within this part before they are taken [-].
AGREEMENT = 0.1
#: Identified factors outside this range of the nominal value are taken for bad data [-].
FACTOR_RANGE = (0.4, 2.5)


def _solve3(S, q):
    """x of (S + RIDGE I) x = q, S the 6 entries of a symmetric 3x3 by rows (upper), q 3 entries.

    Gaussian elimination without pivoting (the matrix is positive definite), written out so that
    the C twin (``native/controller/coil.c``) does the same operations in the same order.
    """
    a00, a01, a02, a11, a12, a22 = S
    a00 += RIDGE
    a11 += RIDGE
    a22 += RIDGE
    b0, b1, b2 = q
    l1 = a01 / a00
    l2 = a02 / a00
    a11 -= l1 * a01
    a12 -= l1 * a02
    b1 -= l1 * b0
    a22 -= l2 * a02
    b2 -= l2 * b0
    l2 = a12 / a11
    a22 -= l2 * a12
    b2 -= l2 * b1
    x2 = b2 / a22
    x1 = (b1 - a12 * x2) / a11
    x0 = (b0 - a01 * x1 - a02 * x2) / a00
    return x0, x1, x2


def quantise(factor: float) -> float:
    """A factor [-] rounded to a whole power of ``FACTOR_STEP``."""
    return FACTOR_STEP ** round(math.log(factor) / math.log(FACTOR_STEP))


def differs(a: float, b: float) -> bool:
    """Whether two factors [-] differ by more than ``ADAPT_TOLERANCE`` (as ratios)."""
    return abs(math.log(a / b)) > math.log(1.0 + ADAPT_TOLERANCE)


class CoilEstimator:
    """Each coil's L and R from its flux balance (module docstring).

    Parameters
    ----------
    params : MagnetParameters
        The nominal plant (flux_constant, l_PM, E_PM, N, L, R) the factors are relative to.
    """

    __slots__ = ("f0", "lPM", "pm", "R0", "prev", "S", "q")

    def __init__(self, params):
        self.f0, self.lPM, self.pm = params.flux_constant, params.l_PM, params.E_PM / params.N
        self.R0 = params.R
        self.reset()

    def reset(self) -> None:
        """Forget everything."""
        self.prev = None                # (gaps, currents) of the last sample
        self.S = ((0.0,) * 6,) * 4      # per coil: normal equations, upper triangle by rows
        self.q = ((0.0,) * 3,) * 4

    def get_state(self):
        return (self.prev, self.S, self.q)

    def set_state(self, state) -> None:
        self.prev, self.S, self.q = state

    def observe(self, gaps, currents, h: float, acting, e1, e2) -> None:
        """Take the sample's gaps [m] and currents [A], h [s] after the last one.

        ``acting``: the voltages [V] that acted over the step; ``e1``, ``e2``: the
        voltages output by the last sample and by the one before (a coil counts
        when they differ by more than ``EXCITATION``). With ``acting`` None (no
        voltage behind the step yet) only the sample is kept.
        """
        prev = self.prev
        self.prev = (gaps, currents)
        if prev is None or acting is None or e2 is None:
            return
        g0, i0 = prev
        f0, lPM, pm, lam = self.f0, self.lPM, self.pm, FORGETTING
        S, q = list(self.S), list(self.q)
        for k in range(4):
            if abs(e1[k] - e2[k]) <= EXCITATION:
                continue
            fa, fb = f0 / (gaps[k] + lPM), f0 / (g0[k] + lPM)
            y = (fa * (currents[k] + pm) - fb * (i0[k] + pm)) / h
            x0 = acting[k]
            x1 = -(currents[k] + i0[k]) / 2.0
            x2 = (fa - fb) * pm / h
            s00, s01, s02, s11, s12, s22 = S[k]
            q0, q1, q2 = q[k]
            S[k] = (lam * s00 + x0 * x0, lam * s01 + x0 * x1, lam * s02 + x0 * x2,
                    lam * s11 + x1 * x1, lam * s12 + x1 * x2, lam * s22 + x2 * x2)
            q[k] = (lam * q0 + x0 * y, lam * q1 + x1 * y, lam * q2 + x2 * y)
        self.S, self.q = tuple(S), tuple(q)

    @property
    def informed(self) -> bool:
        """Every coil's data hold ``INFORMATION`` in voltage and in current."""
        return all(s[0] > INFORMATION and s[3] > INFORMATION for s in self.S)

    def estimate(self):
        """(L, R) of the coils as factors of the nominal [-], or None before ``informed``.

        None too when a coil's regression gives a kappa or rho that is not positive and finite,
        or factors outside ``FACTOR_RANGE``: data that no coil of this magnet explains; and
        None while the four coils disagree by more than ``AGREEMENT`` (a gap sensor's fault
        that the monitor has not found yet corrupts its coil's balance: measured, a sensor
        stuck at the gap it read, 0.3 s before the magnet moves and the monitor sees it).
        """
        if not self.informed:
            return None
        Ls, Rs = [], []
        for s, b in zip(self.S, self.q):
            kappa, rho, _ = _solve3(s, b)
            if not (kappa > 0.0 and rho > 0.0 and math.isfinite(kappa) and math.isfinite(rho)):
                return None
            Ls.append(1.0 / kappa)
            Rs.append(rho / kappa / self.R0)
        if max(Ls) > (1.0 + AGREEMENT) * min(Ls) or max(Rs) > (1.0 + AGREEMENT) * min(Rs):
            return None
        # left to right, as the C twin adds (Python 3.12's sum() of floats is compensated)
        L = (((Ls[0] + Ls[1]) + Ls[2]) + Ls[3]) / 4.0
        R = (((Rs[0] + Rs[1]) + Rs[2]) + Rs[3]) / 4.0
        lo, hi = FACTOR_RANGE
        if not (lo <= L <= hi and lo <= R <= hi):
            return None
        return L, R
