"""How a co-simulation master times its calls, and what the controller makes of it.

Master orders. A master either steps the FMUs one after another at each
communication point, each getting the values its predecessors just computed
(Gauss-Seidel: disturbance, controller, plant), or exchanges all values first
and then steps every FMU (Jacobi). Under Gauss-Seidel the voltages the
controller computes from the samples at t act on the plant over [t, t + h];
under Jacobi they act one sample late (``docs/timing.md``).
Reverse Gauss-Seidel (plant before controller, ``maglev.closed_loop`` only)
samples the plant at t + h and applies the voltages over the next step: for
the controller that is no delay, as Gauss-Seidel, but it samples *late*: in
doStep(t, h_k) the time since its last sample is h_k, the present step, not
h_k-1 as under Gauss-Seidel and Jacobi (below).

Steps the controller serves (``served_steps``, ``design_period``). The
controller outputs one voltage per communication step, so its sample period
*is* the host's step h: it samples once per doStep and designs for h (the
Kessler and observer design discretised at h and every per-sample coefficient
at h) when it first sees it. Running h / Ts samples with the inputs held, the
old rule, drops the magnet for every h >= 2 Ts (prototype measurement, issue
10). It serves h from ``MIN_STEP_FRACTION`` Ts up to tau / 10 (and 0.01 s, and
0.5 / fc, the ends ``ControllerConfig`` puts on Ts): at tau / 10 the Kessler
poles, |s| = 2 / tau (third order: gap-length control without integral) to
2 sqrt(2) / tau = 2.83 / tau (fourth order), lie at |s| h = 0.20 to 0.28, and
the observer's (4 to 6 times the largest Kessler |s|, ``maglev.design.OBSERVER_SPEEDS``)
at |s| h = 0.8 to 1.7 (computed from ``maglev.design.kessler_poles``), so the
discrete design still behaves like the continuous one (measured with delay 0/1, tau = 0.05 s: a 5 -> 7
mm step overshoots 7.2 / 8.5 % at h = 5 ms; at 10 ms the delay-1 design falls
in zero-power). Below Ts / 10 the poles exp(s h) crowd at 1 and the design's
numerics, not the loop, would set the limit; no host needs it. A step shorter
than ``HOLD_FRACTION`` Ts (hosts that add up time end on steps of about
1e-13 s) is a hold: no sample, the voltages unchanged. Designs are made for h
rounded to a multiple of Ts / ``PERIOD_GRID`` (1 us at Ts = 1 ms: a host whose
steps differ in their last bits reuses one design). The design's period is then
off the step by at most half a grid step, 0.5 us: 0.05 % of h at h = Ts, 0.5 %
at the shortest step served, Ts / 10 (0.4975 % at h = 0.1005 ms, computed with
``design_period``); each discrete pole exp(s hd) then differs from exp(s h) by a
factor exp(s (hd - h)), |s| |hd - h| <= 2.83 / tau * 0.5 us = 2.8e-5 at tau = 0.05 s
for the Kessler poles (1.7e-4 for the observer's). A step equal to Ts within that
rounding uses Ts itself (the paper's runs are unchanged).

Varying steps (``node_period``, ``design_nodes``). A design costs 3 to 10 ms in Python (the
observer's ``place_poles`` and two matrix exponentials) and 50 to 60 us in C, so a host whose
step changes all the time paid a design per new period: 5000 random steps in 0.5-2 ms took
2.2 to 4.7 ms a step through the Python controller (54 to 90 times a fixed step) and 54 to 89
us through the C one (8 to 12 times; ``python -m cosim.bench.controller --impl python,native``,
CPU time, on 2 shared cores). Designs are therefore computed only at the nodes
Ts 2^(k / ``NODES_PER_OCTAVE``) (rounded to the period grid: node 0 is Ts), and the design for
a period between nodes is interpolated, coefficient by coefficient (Phi, Gam, the offset, the
observer gain M, Fx, Fu, Fw, Kr: all smooth in h), by cubic Lagrange interpolation over the
``INTERPOLATION_NODES`` = 4 nodes around it (none beyond the nodes that bracket the served
range); a coefficient equal at the four nodes is kept exactly (the held disturbance rows).
Steps equal to Ts, and any node, get the design made for them: the paper's runs are bit for
bit as before (``python -m cosim report``: every CSV identical but the Bode points'
wall_time_s). The C (``mgl_design_nodes``, ``mgl_interpolate_dof``, a cache of 24 node
designs) computes the same nodes, weights and sums, so the twins stay equal (1.2e-13 V at most
over 3000 mixed steps in each mode). Measured options, each on the whole sampled loop at h
(plant held over the exact h, the observer, state feedback and integral:
``maglev.design.sampled_loop_poles``), as the largest distance of an eigenvalue from the
matched one of the exact design's loop (gap-length and zero-power kinds, delay 0 and 1, z and a
tilt, g_op 4, 5.49 and 8 mm), within Ts / 2 .. 2 Ts and over the served range, and how much
slower the slowest mode decays:

- a coarser grid of periods alone (Ts / 20, measured last session): 280-550 us a step cold,
  the gap 3.6-5.3 um off over 3000 steps;
- linear interpolation, 8 nodes an octave (17 node designs for 0.5-2 ms): 0.15-0.23 (the
  observer's five poles lie close together, so a gain error e moves them by about sqrt(e));
- cubic, 2 nodes an octave (7 node designs): 0.021, 0.16, 2.4 %;
- cubic, 3 an octave (9 node designs; the choice): 0.0042, 0.063, 0.61 %, every eigenvalue
  inside the unit circle (``tests/test_varying_steps.py`` asserts 0.01, 0.08 and 1 %); over
  3000 random steps of 0.5-2 ms with a 20 N step the gap differs from a run with designs made
  for every period exactly by at most 0.0026 um in each mode;
- cubic, 4 an octave (11 node designs): 0.0016, 0.070, 0.55 %, the gap within 0.001 um; two
  more node designs, 2.6 us a step of the 5000.

What it costs is in ``docs/timing.md`` (bench figures). The cold node designs are the largest
part of what is left in Python: with two OpenBLAS threads ``scipy.linalg.expm`` of a 7 x 7 matrix took 4 ms of
CPU instead of 22 us, so the designs run on one BLAS thread (``maglev.design.one_blas_thread``).

Late sampling (``DelayEstimator`` interval test, ``ControllerState.late``).
With constant steps early and late sampling are the same sequence and the
controller cannot, and need not, tell them apart. With steps that vary they
differ: sampled late, the coils saw the present step h_k since the last
sample, and the voltage output now acts over the host's next step, which no
one tells the controller. Measured (1, 2, 3 ms in turn, the early
assumption throughout): the magnet falls within 0.1 s in every mode. The
controller finds which step the coils saw from the flux balance regressed on
both (``DelayEstimator._interval_test``, on samples after a change of step
only) and, when ``PERSISTENCE`` informative samples in a row favour late
sampling, takes it: the observers' prediction for a sample is then made again
at its start over h_k (the designs for h_k, from the last estimates, as on a
switch of the delay), the flux balances of the delay estimate and of the
coil identification are regressed over h_k, and the gains for the coming,
unknown hold are the design for h_k (the one guess the controller has). Measured on the nominal plant, 1, 2, 3 ms in turn:
found 13 ms (gap-length), 33 ms (zero-power), 43 ms (semi-zero-power)
after the start, a 5 -> 7 mm step then overshoots 6.05 % (6.15 % under
Gauss-Seidel), and the current returns to zero under 20 N. The sampling is
no setting: it is followed with an explicit delay_steps too (an explicit
delay 0 under reverse Gauss-Seidel with mixed steps stays delay 0, late),
but the test runs only on samples whose delay regression favours the delay
assumed, so an explicit delay the data contradict is reported, not confused
with late sampling. With mismatched plants mixed steps are no better served
under reverse Gauss-Seidel than under Gauss-Seidel: a coil L x0.8 or x1.5
falls in gap-length and zero-power control under both (prototype
measurement, 1, 2, 3 ms in turn and random steps of 1 to 3 ms), m x1.3 in
zero-power under reverse Gauss-Seidel with 1, 2, 3 ms in turn only.

The delay the coils saw (``DelayEstimator``). With ``delay_steps`` = ``AUTO``
the controller finds the host's timing from its measurements: per coil, the
flux linkage of the nominal model lambda = flux_constant (i + E_PM / N) /
(g + l_PM) obeys d lambda / dt = e - R i, so over the last step the measured
change of lambda tells which voltage acted: the one output last (Gauss-
Seidel, reverse Gauss-Seidel) or the one before (Jacobi). The controller
starts at delay 0: a delay-0 design under Jacobi is barely stable at 1 ms
(largest eigenvalue 0.978 to 0.997) and diverges at 2 ms and more, which
excites the coils, so the estimator sees it; a delay-1 design under
Gauss-Seidel is unstable (1.24 to 1.35). ``PERSISTENCE`` = 3 informative
samples: measured, under Jacobi at 5 ms, 4 loses the magnet in gap-length
control before the switch (3 holds, 8.5 % overshoot); under Gauss-Seidel
no plant of the prototype's set (L x0.8, x1.5, R x1.3, m x1.3, one PM x0.8;
the three modes, a 20 N step or a 5 -> 7 mm step) made it switch.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from functools import lru_cache

from .metadata import Param, ParameterTable, Range


GAUSS_SEIDEL, JACOBI = "gauss-seidel", "jacobi"
REVERSE_GAUSS_SEIDEL = "reverse-gauss-seidel"

#: The master orders of ``cosim.engine.master``, by name.
ORDERS = (GAUSS_SEIDEL, JACOBI)
#: The orders ``maglev.closed_loop`` steps the plain models in.
LOOP_ORDERS = ORDERS + (REVERSE_GAUSS_SEIDEL,)

#: The controller's delay_steps that matches each order: the samples of its
#: computational delay.
DELAY_STEPS = {GAUSS_SEIDEL: 0, JACOBI: 1, REVERSE_GAUSS_SEIDEL: 0}

#: delay_steps value that lets the controller find the delay itself (its default).
AUTO = -1
#: delay_steps values allowed: AUTO, 0 (no delay) or 1 (one sample).
DELAY_CHOICES = (AUTO, 0, 1)

#: A step shorter than this fraction of Ts is a hold [-].
HOLD_FRACTION = 1e-6
#: The shortest step served, as a fraction of Ts [-].
MIN_STEP_FRACTION = 0.1
#: Designs are made for steps rounded to a multiple of Ts / PERIOD_GRID.
PERIOD_GRID = 1000
#: Relative slack on the ends of the served range [-].
STEP_SLACK = 1e-9
#: Designs are computed at the nodes Ts 2^(k / NODES_PER_OCTAVE) (``node_period``); a period
#: between nodes gets the design interpolated from the nodes around it (``design_nodes``).
NODES_PER_OCTAVE = 3
#: Nodes a design between them is interpolated from (4: cubic Lagrange interpolation).
INTERPOLATION_NODES = 4


def served_steps(Ts: float, tau: float, fc: float) -> tuple[float, float]:
    """The shortest and longest communication step the controller serves [s].

    Parameters
    ----------
    Ts : float
        Sample period of the configuration [s].
    tau : float
        Kessler equivalent time constant [s].
    fc : float
        Cut-off of the semi-zero-power low-pass filter [Hz].
    """
    h_max = min(tau / 10.0, 0.01)
    if fc > 0.0:
        h_max = min(h_max, 0.5 / fc)
    return MIN_STEP_FRACTION * Ts, h_max


def design_period(h: float, Ts: float, h_min: float, h_max: float) -> float:
    """The sample period the controller designs for when stepped by h [s] (``served_steps``).

    h rounded to a multiple of Ts / PERIOD_GRID, held to [h_min, h_max]; exactly
    Ts when h rounds to it.
    """
    q = round(h / Ts * PERIOD_GRID)
    if q == PERIOD_GRID:
        return Ts
    hd = Ts * q / PERIOD_GRID
    return h_min if hd < h_min else (h_max if hd > h_max else hd)


def node_period(k: int, Ts: float) -> float:
    """The k-th node of the design grid [s]: Ts 2^(k / NODES_PER_OCTAVE) rounded to a multiple of
    Ts / PERIOD_GRID (as ``design_period`` rounds: node 0 is Ts itself)."""
    q = round(PERIOD_GRID * 2.0 ** (k / NODES_PER_OCTAVE))
    return Ts if q == PERIOD_GRID else Ts * q / PERIOD_GRID


def _node_below(period: float, Ts: float) -> int:
    """The largest k with node_period(k, Ts) <= period."""
    k = math.floor(NODES_PER_OCTAVE * math.log2(period / Ts))
    while node_period(k, Ts) > period:
        k -= 1
    while node_period(k + 1, Ts) <= period:
        k += 1
    return k


@lru_cache(maxsize=64)
def _grid(Ts: float, h_min: float, h_max: float) -> tuple:
    """The nodes of the design grid from the one at or below h_min to the one at or above h_max [s]."""
    k_lo, k_hi = _node_below(h_min, Ts), _node_below(h_max, Ts)
    if node_period(k_hi, Ts) < h_max:
        k_hi += 1
    return tuple(node_period(k, Ts) for k in range(k_lo, k_hi + 1))


def design_nodes(period: float, Ts: float, h_min: float,
                 h_max: float) -> tuple[tuple, tuple] | None:
    """The designs a period's design is interpolated from, or None for a node.

    Parameters
    ----------
    period : float
        A period ``design_period`` gives [s].
    Ts, h_min, h_max : float
        Sample period of the configuration and the steps served [s] (``served_steps``).

    Returns
    -------
    None, or (nodes, weights)
        None when ``period`` is a node (``node_period``): its design is computed. Else
        ``INTERPOLATION_NODES`` nodes [s] around it, the two neighbours of ``period`` among them,
        none beyond the nodes that bracket the served range, and their Lagrange weights [-]:
        every coefficient of the design is sum_j weights[j] c(nodes[j]), the sum in this order
        (``maglev.design.interpolate_dofs``).
    """
    grid = _grid(Ts, h_min, h_max)
    k = bisect.bisect_right(grid, period) - 1
    if k >= 0 and grid[k] == period:
        return None
    n = min(INTERPOLATION_NODES, len(grid))
    first = max(0, min(k - (INTERPOLATION_NODES - 2) // 2, len(grid) - n))
    nodes = grid[first:first + n]
    if n == 4:
        # the loop below written out: the same products in the same order (its first factor,
        # 1.0 times the first quotient, is that quotient exactly)
        a, b, c, d = nodes
        pa, pb, pc, pd = period - a, period - b, period - c, period - d
        return nodes, (pb / (a - b) * (pc / (a - c)) * (pd / (a - d)),
                       pa / (b - a) * (pc / (b - c)) * (pd / (b - d)),
                       pa / (c - a) * (pb / (c - b)) * (pd / (c - d)),
                       pa / (d - a) * (pb / (d - b)) * (pc / (d - c)))
    weights = []
    for j in range(n):
        w = 1.0
        for m in range(n):
            if m != j:
                w *= (period - nodes[m]) / (nodes[j] - nodes[m])
        weights.append(w)
    return nodes, tuple(weights)


def step_refusal(h: float, Ts: float, h_min: float, h_max: float) -> str:
    """The message of a refused step h [s]: names Ts and the steps served."""
    return (f"step size {h!r} s is not served: the controller (Ts = {Ts!r} s) serves steps from "
            f"{h_min!r} s to {h_max!r} s, and takes a step shorter than {HOLD_FRACTION * Ts!r} s "
            f"as a hold")


# -- which voltage the coils saw -------------------------------------------------------------
#: A coil's sample informs the estimate only when its voltage changed by more than this [V]:
#: with the voltage still, the last and the one before are the same and cannot be told apart.
EXCITATION = 1e-3
#: Forgetting factor per coil update [-].
FORGETTING = 0.995
#: Ridge on the normal equations (the inverse of RLS's initial covariance 1e4) [-].
RIDGE = 1e-4
#: The data favours a delay when its coefficient exceeds the other's by this part of the larger.
MARGIN = 0.5
#: Informative samples in a row that must favour the other delay before it is taken (or reported).
PERSISTENCE = 3
#: Dead band on the relative lead: a sample favours a delay (or a sampling) only when its lead
#: exceeds MARGIN by more than this [-]; within it the sample is a tie and decides nothing. Far
#: above what rounding does to the lead (1e-16 here, 1e-11 between the twins' runs,
#: ``docs/decisions.md``) and far below the leads of data that tell (0.8 to 1 and more).
DEAD_BAND = 1e-3
#: With a value above 0, a regression decides only when every regressor varies by more than
#: this part of its own variation independently of the ones before it (the smallest pivot of
#: the normal equations' elimination over its diagonal entry, ``_identification``) [-]: data of
#: too few samples (a rank-one first sample, one step ratio only) give 1e-13 and less, the
#: ridge's solution is then proportional to the regressor and its lead says nothing of the data
#: (a first sample after a 1 -> 2 ms step leads by exactly MARGIN: issue 16); informed data give
#: 1e-5 to 0.3. Off (0) by default: measured with 1e-6 (``studies/decision_gate.py``), the
#: Jacobi switch at h = 3 ms comes at 24 ms instead of 18 (two rank-deficient samples no longer
#: count) and the magnet touches in gap-length control; under reverse Gauss-Seidel with 1, 2,
#: 3 ms in turn late sampling is found at 61 ms instead of 31 (zero-power) and 79 instead of 42
#: (semi-zero-power), and the magnet touches (``docs/decisions.md``). The dead band alone keeps
#: the ties from deciding.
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
])


@dataclass(frozen=True)
class TimingSettings:
    """The thresholds of ``DelayEstimator`` (defaults: the module's constants).

    Parameters
    ----------
    excitation : float
        A coil's sample informs the regressions only when its voltage changed by more than this [V].
    forgetting : float
        Forgetting factor per coil update [-].
    ridge : float
        Ridge on the normal equations [-].
    margin : float
        A sample favours a delay when its coefficient exceeds the other's by this part of the larger [-].
    dead_band : float
        The lead must exceed ``margin`` by more than this [-] (a tie decides nothing).
    identified : float
        Smallest pivot ratio of the normal equations for the data to decide anything [-]
        (0: no such gate).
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


def _identification(S, n: int, least: float) -> float:
    """How well the data determine every coefficient [-]: the smallest ratio of a pivot of the
    (unridged) normal equations' elimination to its diagonal entry, S the upper triangle by rows
    of a symmetric n x n; 0 for a diagonal entry that is not positive.

    The ratio of coefficient k is the part of its regressor's variation that the regressors
    before it do not explain (1 - R^2): about 1e-16 for data that cannot tell the coefficients
    apart, 1e-5 to 0.3 for data that can. Stops at the first ratio not above ``least`` and
    returns it (the rest need not be computed). The C twin, ``mgl_identification``, runs the
    same loops.
    """
    A, r = [], 0
    for i in range(n):
        A.append([0.0] * i + list(S[r:r + n - i]))
        r += n - i
    diag = [A[i][i] for i in range(n)]
    worst = 1.0
    for k in range(n):
        Ak = A[k]
        if not diag[k] > 0.0:
            return 0.0
        ratio = Ak[k] / diag[k]
        if ratio < worst:
            worst = ratio
        if not ratio > least:
            return worst
        for i in range(k + 1, n):
            Ai = A[i]
            l = Ak[i] / Ak[k]
            for j in range(i, n):
                Ai[j] -= l * Ak[j]
    return worst


def _solve4(S, q, ridge: float = RIDGE):
    """x of (S + ridge I) x = q, S the 10 entries of a symmetric 4x4 by rows (upper), q 4 entries.

    Gaussian elimination without pivoting (the matrix is positive definite), written out: the
    operations of ``_solve`` in the same order (equal to the bit), which the C twin runs as
    ``mgl_solve_ridged``.
    Measured here (timeit, best of 7, idle machine): 2.0 us a call, against 5.6 us for the loop
    of ``_solve`` and 3.6 us for ``numpy.linalg.solve`` of the same system with the matrix
    already built (which agrees to 1e-16).
    """
    a00, a01, a02, a03, a11, a12, a13, a22, a23, a33 = S
    a00 += ridge
    a11 += ridge
    a22 += ridge
    a33 += ridge
    b0, b1, b2, b3 = q
    # eliminate column 0
    l1 = a01 / a00
    l2 = a02 / a00
    l3 = a03 / a00
    a11 -= l1 * a01
    a12 -= l1 * a02
    a13 -= l1 * a03
    b1 -= l1 * b0
    a22 -= l2 * a02
    a23 -= l2 * a03
    b2 -= l2 * b0
    a33 -= l3 * a03
    b3 -= l3 * b0
    # column 1
    l2 = a12 / a11
    l3 = a13 / a11
    a22 -= l2 * a12
    a23 -= l2 * a13
    b2 -= l2 * b1
    a33 -= l3 * a13
    b3 -= l3 * b1
    # column 2
    l3 = a23 / a22
    a33 -= l3 * a23
    b3 -= l3 * b2
    x3 = b3 / a33
    x2 = (b2 - a23 * x3) / a22
    x1 = (b1 - a12 * x2 - a13 * x3) / a11
    x0 = (b0 - a01 * x1 - a02 * x2 - a03 * x3) / a00
    return x0, x1, x2, x3


def _solve(S, q, ridge: float = RIDGE):
    """x of (S + ridge I) x = q, S the upper triangle by rows of a symmetric n x n, q n entries.

    Gaussian elimination without pivoting (the matrix is positive definite) on the upper
    triangle, in loops that the C twin (native/controller/timing.c, ``mgl_solve_ridged``, which
    serves the C delay, interval and coil regressions alike) runs in the same order; here for
    n = 5 (``DelayEstimator``'s interval test). ``_solve4`` and ``maglev.coil._solve3`` are the
    same operations unrolled (equal to the bit, tests/test_timing.py) for the per-sample paths,
    where this loop costs about three times as much (measured here, best of 7: 5.6 us against
    2.0 us for n = 4, 3.7 us against 1.0 us for n = 3).
    """
    n = len(q)
    A, r = [], 0
    for i in range(n):
        A.append([0.0] * i + list(S[r:r + n - i]))
        A[i][i] += ridge
        r += n - i
    b = list(q)
    for k in range(n):
        Ak = A[k]
        for i in range(k + 1, n):
            Ai = A[i]
            l = Ak[i] / Ak[k]
            for j in range(i, n):
                Ai[j] -= l * Ak[j]
            b[i] -= l * b[k]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        Ai = A[i]
        v = b[i]
        for j in range(i + 1, n):
            v -= Ai[j] * x[j]
        x[i] = v / Ai[i]
    return tuple(x)


class DelayEstimator:
    """Which voltage the coil currents respond to: the last sample's or the one before.

    Per coil and sample k, with f(g) = flux_constant / (g + l_PM) of the nominal
    plant and h the step from sample k-1 to k, the flux balance is regressed,

        (f(g_k)(i_k + E_PM/N) - f(g_k-1)(i_k-1 + E_PM/N)) / h
            = a e_k-1 + b e_k-2 + c (-(i_k + i_k-1) / 2) + d (f(g_k) - f(g_k-1)) E_PM/N / h,

    e_k-1 the voltage output by the last sample and e_k-2 by the one before; the
    four coils share (a, b, c, d) (least squares with forgetting ``FORGETTING``
    per coil update, on normal equations with a fixed ``RIDGE``). A coil's sample
    counts only when its voltage changed, |e_k-1 - e_k-2| > ``EXCITATION``: without
    excitation the two hypotheses are the same (and an ungated estimate winds up
    and flips at rest). A Gauss-Seidel host gives a ~= kappa, b ~= 0, a Jacobi
    host a ~= 0, b ~= kappa (kappa = L_nominal / L_true: a wrong L scales both,
    a wrong R or PM flux goes into c and d). Prototype measurement over the three
    modes with the plant's L x0.8 and x1.5, R x1.3, m x1.3 and one pole's PM flux
    x0.8: the sign of a - b right on every informative sample but the first.

    A sample favours delay 1 when the lead (b - a) / max(a, b) exceeds
    ``MARGIN`` + ``DEAD_BAND``, delay 0 when it is below -(MARGIN + DEAD_BAND),
    and only when the data determine a and b (``_identification`` above
    ``IDENTIFIED``: a regression of too few samples is the ridge's, proportional
    to its regressor, and its lead says nothing of the data); otherwise it is
    ambiguous (``favoured``; ``docs/decisions.md``). ``PERSISTENCE`` informative
    samples in a row that favour the delay other than the one assumed make
    ``contradicted`` true (the controller then switches, in auto, or reports it,
    with an explicit delay_steps); one that favours the one assumed clears the
    count, an ambiguous one leaves it. ``lead`` and ``info`` (``late_lead``,
    ``late_info`` for the interval test) keep the last informative sample's
    statistics, for a report of how far a decision stood from its threshold.

    After a change of step (``observe``'s h_step != h) the interval test
    (``_interval_test``) tells early sampling from late by the same rule:
    ``late_found``; ``resampled`` starts the flux balance again when the
    controller takes the other sampling, ``switched`` the interval test.

    Parameters
    ----------
    params : MagnetParameters
        Nominal plant (flux_constant, l_PM, E_PM, N).
    settings : TimingSettings, optional
        The thresholds (default: the module's constants).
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
        """Take the sample's gaps [m] and currents [A]; is the delay assumed contradicted?

        Parameters
        ----------
        gaps, currents : sequence of 4 float
            The sample's gaps [m] and coil currents [A].
        h : float
            The last step [s]: the time since the last sample when the host
            samples early (Gauss-Seidel, Jacobi).
        assumed : int
            The delay assumed, 0 or 1.
        h_step : float, optional
            This step [s] (default h): the time since the last sample when the
            host samples late (reverse Gauss-Seidel). When it differs from h the
            interval test runs too (``late_found``).
        late : bool
            The sampling assumed: the flux balance is regressed over h_step if
            late, else over h.

        Returns
        -------
        bool
            Whether this sample informed the estimate and the data has favoured
            the delay other than ``assumed`` on ``persistence`` or more
            informative samples in a row (``count``: exactly PERSISTENCE when
            the contradiction is new).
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
            self.info = _identification(self.S, 4, st.identified)
        favour, self.lead = favoured(a, b, self.info, st)
        self.favour = favour
        if favour is not None:
            self.count = 0 if favour == assumed else self.count + 1
        if h_step != h_early and favour == assumed:
            self._interval_test(g0, i0, gaps, currents, h_early, h_step, e2 if assumed else e1, late)
        return self.count >= st.persistence

    def _interval_test(self, g0, i0, gaps, currents, h_early, h_late, acting, late) -> None:
        """Which step the coils saw, the last (early sampling) or this one (late sampling).

        Run by ``observe`` on a sample after a change of step whose flux balance
        favoured the delay assumed, with ``acting`` the voltage that acted under
        it. Per excited coil (as ``observe``), with h_m = (h_early + h_late) / 2,
        r_e = h_early / h_m, r_l = h_late / h_m and the mean current i_m,

            (f(g_k)(i_k + E_PM/N) - f(g_k-1)(i_k-1 + E_PM/N)) / h_m
                = p r_e e + q r_l e + u r_e (-i_m) + v r_l (-i_m) + w (f(g_k) - f(g_k-1)) E_PM/N / h_m,

        regressed as ``observe``'s (forgetting, ridge): early sampling gives
        p ~= kappa, q ~= 0, late sampling p ~= 0, q ~= kappa. The rule on (p, q)
        is ``observe``'s on (a, b) (``favoured``: lead beyond margin and dead
        band, on data that determine all five coefficients: with one step ratio
        only, r_e e and r_l e are proportional and p and q cannot be told apart):
        ``late_favour``, ``late_count``, and ``late_found`` when ``persistence``
        informative samples in a row favour the sampling other than ``late``.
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
        p_e, p_l = _solve(self.S5, self.q5, st.ridge)[:2]
        if st.identified > 0.0:
            self.late_info = _identification(self.S5, 5, st.identified)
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
