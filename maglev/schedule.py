"""The gain schedule's rule: which cell of operating points a design is made for.

The measured centre gap and common current, low-passed with ``SCHEDULE_TAU``
(``schedule_coefficient``), select a cell of a grid of ``CELL_GAP`` by
``CELL_CURRENT`` (``schedule_cell``); its design is made at the cell's centre
(``cell_centre``). The schedule stays in a cell while the low-passed point is
within ``HYSTERESIS`` cell widths of its centre (``within_cell``: a new cell's
centre is then at most a quarter width away, a hysteresis of half a cell). The
supervisor (``maglev.supervisor``) follows this rule; its settings are fields of
``maglev.config.ControllerConfig`` of the same names in lower case. The C twin
is ``native/controller/schedule.c``.
"""
from __future__ import annotations

import math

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


def schedule_coefficient(Ts: float, tau: float = SCHEDULE_TAU) -> float:
    """Gain a of the scheduling low-pass, x += a (measured - x), for sample period Ts [s] [-]."""
    return 1.0 - math.exp(-Ts / tau)


def schedule_cell(gap: float, current: float, i_min: float, i_max: float,
                  cell_gap: float = CELL_GAP, cell_current: float = CELL_CURRENT,
                  gaps: tuple = SCHEDULE_GAPS) -> tuple[int, int]:
    """The cell (gap index, current index) of an operating point (gap [m], current [A]).

    The gap is held to ``gaps`` [m] and the current to [i_min, i_max] first.
    """
    g = min(max(gap, gaps[0]), gaps[1])
    i = min(max(current, i_min), i_max)
    return (round(g / cell_gap), round(i / cell_current))


def cell_centre(cell: tuple[int, int], cell_gap: float = CELL_GAP,
                cell_current: float = CELL_CURRENT) -> tuple[float, float]:
    """Operating point (g_op [m], i_op [A]) a cell's design is made at."""
    return cell[0] * cell_gap, cell[1] * cell_current


def cell_test(cell: tuple[int, int], cell_gap: float = CELL_GAP, cell_current: float = CELL_CURRENT,
              hysteresis: float = HYSTERESIS) -> tuple[float, float, float, float]:
    """The numbers ``within`` tests a point against: the centre of ``cell`` (g_op [m], i_op [A])
    and how far the point may be from it (gap [m], current [A])."""
    g_c, i_c = cell_centre(cell, cell_gap, cell_current)
    return g_c, i_c, hysteresis * cell_gap, hysteresis * cell_current


def within(test: tuple[float, float, float, float], gap: float, current: float) -> bool:
    """Whether the schedule stays in the cell of ``test`` (``cell_test``) at the (low-passed)
    point (gap [m], current [A]): while both are within their distance of the centre (a NaN
    leaves the cell)."""
    g_c, i_c, tol_g, tol_i = test
    return abs(gap - g_c) <= tol_g and abs(current - i_c) <= tol_i


def within_cell(cell: tuple[int, int], gap: float, current: float, cell_gap: float = CELL_GAP,
                cell_current: float = CELL_CURRENT, hysteresis: float = HYSTERESIS) -> bool:
    """Whether the schedule stays in ``cell`` at (gap [m], current [A]): ``within`` the cell's
    ``cell_test``, ``hysteresis`` cell widths from its centre."""
    return within(cell_test(cell, cell_gap, cell_current, hysteresis), gap, current)
