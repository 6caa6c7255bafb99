"""The observer's states of one degree of freedom: the layout, declared once.

Each degree of freedom (z, alpha, beta; ``maglev.geometry``) has an observer
whose state vector is, in this order:

========== ===== ============================================================
index      name  meaning [unit of the vertical degree of freedom]
========== ===== ============================================================
``LIFT``   lift  g_op - gap: positive when the magnet rises [m] (tilts: [rad])
``RATE``   rate  time derivative of the lift [m/s]
``DI``     di    coil current deviation i - i_op [A]
``FORCE``  F_d   disturbance force, positive downward [N] (disturbance observer)
``VOLT``   e_d   constant voltage disturbance of the coil [V] (with
                 ``VOLTAGE_DISTURBANCE``)
========== ===== ============================================================

The first ``PLANT`` states are the plant model's (eq. 12); the disturbance
observer (eq. 22) appends ``FORCE`` and, with ``VOLTAGE_DISTURBANCE``,
``VOLT``. The measured outputs are ``MEASURED``: y = (lift, di).

Everything that indexes an observer state uses these names: the design
(``maglev.design``), the law (``maglev.law``), the loop analysis, the C twin
(``native/controller/observer_states.h``, generated from this module by
``build_fmu/controller_table.py``) and its ctypes mirror.
"""
from __future__ import annotations

#: Index of the lift, g_op - gap [m].
LIFT = 0
#: Index of the lift rate [m/s].
RATE = 1
#: Index of the current deviation, i - i_op [A].
DI = 2
#: Index of the disturbance force F_d, downward positive [N].
FORCE = 3
#: Index of the coil's voltage disturbance [V].
VOLT = 4

#: The states' names, in index order.
NAMES = ("lift", "rate", "di", "F_d", "e_d")
#: States of the plant model (lift, rate, di).
PLANT = 3
#: Largest observer order (the plant's and both disturbances).
MAX = len(NAMES)
#: The measured outputs y = C x: the lift and the current deviation.
MEASURED = (LIFT, DI)

#: The disturbance observer estimates, beside the paper's force F_d (eq. 22), a constant voltage
#: in the coil's equation. Without it the observer explains a wrong R or L by a wrong gap rate
#: (the motional term K_A L / K_B of eq. 10 ties the current's rate to the gap's), and a plant
#: whose coil resistance is 20 % off the nominal one oscillates at rest in zero-power mode. With
#: it the estimated state stays unbiased and the loop keeps its poles.
VOLTAGE_DISTURBANCE = True


def order(disturbance_observer: bool) -> int:
    """Number of observer states of one degree of freedom: ``PLANT``, plus the force and (with
    ``VOLTAGE_DISTURBANCE``) the voltage for the disturbance observer."""
    if not disturbance_observer:
        return PLANT
    return VOLT + 1 if VOLTAGE_DISTURBANCE else FORCE + 1
