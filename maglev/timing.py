"""The host's timing: the master orders, the steps the controller serves, the design-node grid.

One sample per communication step h: h from ``MIN_STEP_FRACTION`` Ts to tau / 10 (and 0.01 s,
0.5 / fc) is served (``served_steps``), shorter than ``HOLD_FRACTION`` Ts is a hold. Designs are
made for h rounded to Ts / ``PERIOD_GRID`` (``design_period``) at the nodes of ``node_period``,
and interpolated between them (``design_nodes``, ``maglev.interpolation``). The master orders
and why these numbers: ``docs/timing.md``. C twin: ``native/controller/timing.c``.
"""
from __future__ import annotations

import bisect
import math
from functools import lru_cache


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
    """The shortest and longest communication step the controller serves [s], for sample period
    ``Ts`` [s], Kessler time constant ``tau`` [s] and low-pass cut-off ``fc`` [Hz].
    """
    h_max = min(tau / 10.0, 0.01)
    if fc > 0.0:
        h_max = min(h_max, 0.5 / fc)
    return MIN_STEP_FRACTION * Ts, h_max


def design_period(h: float, Ts: float, h_min: float, h_max: float) -> float:
    """The sample period designed for when stepped by h [s]: h rounded to a multiple of
    Ts / PERIOD_GRID, held to [h_min, h_max]; exactly Ts when h rounds to it.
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
    """The designs a ``period`` [s] of ``design_period`` is interpolated from, or None for a node.

    Returns ``INTERPOLATION_NODES`` nodes [s] around it (within the nodes bracketing the served
    range ``h_min``, ``h_max`` [s]) and their Lagrange weights [-], to be summed in this order.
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
