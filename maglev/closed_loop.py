"""The three plain models stepped together, without FMI, with the contract's timing.

At each communication point t: the disturbance gives its value at t + h,
the controller samples the plant's gaps and currents at t, and the plant
steps over [t, t + h] with the voltages just computed (``delay_steps = 0``,
a Gauss-Seidel master) or with those of the previous step (``delay = 1``, a
Jacobi master). This is what the co-simulation master does through FMI, so
the models can be tested, and FMI's cost measured, against it.
"""
from __future__ import annotations

import numpy as np

from .controller import MaglevController
from .disturbance import LinearMotorDisturbance
from .plant import MaglevPlant, PlantInputs

#: Columns of ``run``'s result.
COLUMNS = ("time", "gap1", "gap2", "gap3", "gap4", "i1", "i2", "i3", "i4", "z", "theta", "phi",
           "e1", "e2", "e3", "e4", "Fd_hat", "z_star", "contact")


def run(t_end: float, plant: MaglevPlant | None = None, controller: MaglevController | None = None,
        disturbance: LinearMotorDisturbance | None = None, mode=0, z_ref=None,
        h: float | None = None, delay: int = 0) -> np.ndarray:
    """Simulate the closed loop for ``t_end`` seconds; returns a record array of ``COLUMNS``.

    Parameters
    ----------
    mode, z_ref : int / float, or callables of time t [s]
        The controller's mode and gap command [m] (default: z0).
    h : float
        Communication step [s] (default: the controller's Ts).
    delay : int
        1 applies each voltage one step late, as a Jacobi master does.
    """
    plant = plant or MaglevPlant()
    controller = controller or MaglevController(plant.p)
    disturbance = disturbance or LinearMotorDisturbance()
    h = controller.Ts if h is None else h
    z_ref = plant.p.z0 if z_ref is None else z_ref
    mode_at = mode if callable(mode) else (lambda t: mode)
    zref_at = z_ref if callable(z_ref) else (lambda t: z_ref)
    n = int(round(t_end / h))
    out = np.empty((n + 1, len(COLUMNS)))
    e_applied = e = (0.0, 0.0, 0.0, 0.0)

    def record(k, t):
        out[k] = (t, *plant.gaps, *plant.currents, plant.x[0], plant.x[1], plant.x[2],
                  *e, controller.Fd_hat, controller.z_star, plant.contact)

    record(0, 0.0)
    for k in range(n):
        t = k * h
        d = disturbance.at(t + h)
        e_new = controller.step(h, plant.gaps, plant.currents, zref_at(t), mode_at(t))
        e_applied = e if delay else e_new
        e = e_new
        plant.step(h, PlantInputs(e_applied, d.F_z, d.T_alpha, d.T_beta, d.m_load, d.x_load, d.y_load))
        record(k + 1, t + h)
    return np.rec.fromarrays(out.T, names=COLUMNS)
