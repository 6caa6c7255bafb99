"""The gain schedule's rule: which cell of operating points a design is made for.

The low-passed (``SCHEDULE_TAU``) centre gap and common current select a cell of ``CELL_GAP`` by
``CELL_CURRENT``, designed at its centre; the schedule stays while the point is within
``HYSTERESIS`` cell widths of it. Settings: ``ControllerConfig``'s fields of the same names in
lower case. C twin: ``native/controller/schedule.c``.
"""
from __future__ import annotations

import math

#: Grid of the gain schedule: gap [m] and current [A] per cell.
CELL_GAP, CELL_CURRENT = 0.25e-3, 0.5
#: A cell is left when the operating point is this many cell widths from its centre.
HYSTERESIS = 0.75
#: Gaps the schedule has cells for [m]: a gap beyond them uses the nearest cell.
SCHEDULE_GAPS = (3e-3, 11e-3)
#: Time constant of the low-pass filter on the scheduling variables [s] (short: the schedule
#: must follow the magnet).
SCHEDULE_TAU = 2e-3


def schedule_coefficient(Ts: float, tau: float = SCHEDULE_TAU) -> float:
    """Gain a of the scheduling low-pass, x += a (measured - x), for sample period Ts [s] [-]."""
    return 1.0 - math.exp(-Ts / tau)


def schedule_cell(gap: float, current: float, i_min: float, i_max: float,
                  cell_gap: float = CELL_GAP, cell_current: float = CELL_CURRENT,
                  gaps: tuple = SCHEDULE_GAPS) -> tuple[int, int]:
    """The cell (gap index, current index) of an operating point (gap [m], current [A]), held to
    ``gaps`` [m] and [i_min, i_max] [A] first.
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
    """Whether the schedule stays in the cell of ``test`` (``cell_test``) at (gap [m], current [A]);
    a NaN leaves it.
    """
    g_c, i_c, tol_g, tol_i = test
    return abs(gap - g_c) <= tol_g and abs(current - i_c) <= tol_i


def within_cell(cell: tuple[int, int], gap: float, current: float, cell_gap: float = CELL_GAP,
                cell_current: float = CELL_CURRENT, hysteresis: float = HYSTERESIS) -> bool:
    """Whether the schedule stays in ``cell`` at (gap [m], current [A]): ``within`` the cell's
    ``cell_test``, ``hysteresis`` cell widths from its centre."""
    return within(cell_test(cell, cell_gap, cell_current, hysteresis), gap, current)
