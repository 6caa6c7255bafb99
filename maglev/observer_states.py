"""The observer's states of one degree of freedom: the layout, declared once.

The state vector is (``LIFT``, ``RATE``, ``DI``[, ``FORCE``[, ``VOLT``]]): lift g_op - gap [m]
(tilts [rad]), its rate [m/s], current deviation [A], disturbance force downward [N], coil
voltage disturbance [V]. The first ``PLANT`` are eq. (12)'s; the disturbance observer (eq. 22)
appends the others; y = ``MEASURED``. Everything that indexes an observer state uses these
names; ``native/controller/observer_states.h`` is generated from this module.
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

#: The disturbance observer estimates a constant coil voltage beside F_d, so that a wrong R or L
#: is not explained by a wrong gap rate (``docs/robustness.md``).
VOLTAGE_DISTURBANCE = True


def order(disturbance_observer: bool) -> int:
    """Number of observer states of one degree of freedom: ``PLANT``, plus the force and (with
    ``VOLTAGE_DISTURBANCE``) the voltage for the disturbance observer."""
    if not disturbance_observer:
        return PLANT
    return VOLT + 1 if VOLTAGE_DISTURBANCE else FORCE + 1
