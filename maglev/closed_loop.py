"""The three plain models stepped together, without FMI, in the master's timing.

This is the one place where ``MaglevPlant``, ``MaglevController`` and
``LinearMotorDisturbance`` are stepped together as plain Python: what the
co-simulation master (``cosim.engine.master``) does through FMI, so that the
models can be tested, and FMI's cost and accuracy measured, against it. At
each communication point t = t0 + k h (``maglev.timing``):

- Gauss-Seidel (disturbance, controller, plant): the disturbance gives its
  value at t + h, the controller samples the plant's gaps and currents at t,
  and the plant steps over [t, t + h] with the voltages just computed and
  that disturbance (the controller's ``delay_steps`` = 0);
- Jacobi: every value is exchanged before anyone steps, so the plant steps
  over [t, t + h] with the voltages computed at t - h and the disturbance's
  value at t (zero voltages and the disturbance at t0 in the first step; the
  controller's ``delay_steps`` = 1);
- reverse Gauss-Seidel (disturbance, plant, controller): the plant steps over
  [t, t + h] with the voltages the controller computed last (zero in the first
  step), then the controller samples the plant at t + h: its voltages act
  from the instant of their samples, as under Gauss-Seidel (no delay).

The controller's default ``delay_steps`` (auto) finds which of these it is
under (``maglev.delay.DelayEstimator``).

Three hooks change what the loop does without copying it:

- ``measure(t, gaps) -> gaps``: what the gap sensors give the controller at
  the sample time t [s] from the true gaps [m] (faults, noise);
- ``advance(plant, h, u)``: how the plant gets over one step of h seconds
  with the inputs ``u`` held (default ``plant.step(h, u)``; the benchmark
  passes a ``scipy.integrate.solve_ivp`` reference);
- ``steps`` yields after every step, so a caller records what it needs.
"""
from __future__ import annotations

import numpy as np

from .controller import MaglevController
from .disturbance import LinearMotorDisturbance
from .plant import MaglevPlant, PlantInputs
from .timing import GAUSS_SEIDEL, LOOP_ORDERS, REVERSE_GAUSS_SEIDEL

#: Columns of ``run``'s result: time [s], gaps [m], currents [A], pose (z [m], theta, phi [rad]),
#: voltages [V], the controller's force estimate [N] and gap command [m], the plant's contact code.
COLUMNS = ("time", "gap1", "gap2", "gap3", "gap4", "i1", "i2", "i3", "i4", "z", "theta", "phi",
           "e1", "e2", "e3", "e4", "Fd_hat", "z_star", "contact")

_NO_VOLTAGE = (0.0, 0.0, 0.0, 0.0)


def _hold(plant: MaglevPlant, h: float, u: PlantInputs) -> None:
    plant.step(h, u)


def _of_time(value):
    """A callable of time t [s]: ``value`` itself if callable, else the constant."""
    return value if callable(value) else (lambda t: value)


def steps(n: int, plant: MaglevPlant, controller: MaglevController, disturbance: LinearMotorDisturbance,
          h: float, z_ref, mode, order: str = GAUSS_SEIDEL, measure=None, advance=None, t0: float = 0.0):
    """Step the closed loop ``n`` times in the master's timing; a generator.

    Parameters
    ----------
    n : int
        Communication steps.
    plant, controller, disturbance
        The models; the loop calls ``disturbance.at(t)``, ``controller.step(h, gaps,
        currents, z_ref, mode)`` and (by default) ``plant.step(h, u)``.
    z_ref, mode : float / int, or callables of time t [s]
        The controller's gap command [m] and mode (``maglev.modes``).
    order : str
        ``maglev.timing.GAUSS_SEIDEL``, ``JACOBI`` or ``REVERSE_GAUSS_SEIDEL``.
    h : float or sequence of float
        Communication step [s], or the steps one by one (``n`` of them).
    measure : callable (t, gaps) -> gaps, optional
        The gaps [m] the controller samples at t, from the plant's (tuple of 4).
    advance : callable (plant, h, u), optional
        Integrates the plant over one step with ``u`` held (default ``plant.step``).
    t0 : float
        Start time [s].

    Yields
    ------
    (t, d, e)
        Before the first step and after each: the time [s] the plant has reached,
        the disturbance's value at t (``DisturbanceOutputs``) and the voltages the
        controller computed last [V] (zeros before its first sample): what the
        disturbance and controller FMUs show at t.
    """
    if order not in LOOP_ORDERS:
        raise ValueError(f"order {order!r}: allowed {' or '.join(map(repr, LOOP_ORDERS))}")
    z_ref, mode = _of_time(z_ref), _of_time(mode)
    advance = advance or _hold
    if isinstance(h, (int, float)):
        hs, times = [float(h)] * n, [t0 + k * h for k in range(n)]
    else:
        hs = [float(x) for x in h]
        if len(hs) != n:
            raise ValueError(f"{len(hs)} steps given for n = {n}")
        times = list(np.cumsum([t0] + hs[:-1])) if hs else []
    d, e = disturbance.at(t0), _NO_VOLTAGE
    yield t0, d, e
    for t, h in zip(times, hs):
        d_new = disturbance.at(t + h)
        if order == REVERSE_GAUSS_SEIDEL:
            advance(plant, h, PlantInputs(e, d_new))
            gaps = plant.gaps if measure is None else measure(t + h, plant.gaps)
            e = controller.step(h, gaps, plant.currents, z_ref(t + h), mode(t + h))
            d = d_new
        else:
            gaps = plant.gaps if measure is None else measure(t, plant.gaps)
            e_new = controller.step(h, gaps, plant.currents, z_ref(t), mode(t))
            if order == GAUSS_SEIDEL:
                d, e = d_new, e_new
            advance(plant, h, PlantInputs(e, d))
            d, e = d_new, e_new
        yield t + h, d, e


def run(t_end: float, plant: MaglevPlant | None = None, controller: MaglevController | None = None,
        disturbance: LinearMotorDisturbance | None = None, mode=0, z_ref=None,
        h: float | None = None, order: str = GAUSS_SEIDEL, measure=None, advance=None) -> np.ndarray:
    """Simulate the closed loop for ``t_end`` seconds; returns a record array of ``COLUMNS``.

    Parameters
    ----------
    t_end : float
        Simulated time [s], from t = 0.
    plant, controller, disturbance
        The models (defaults: Table 1's plant, the default controller, no disturbance).
    mode, z_ref : int / float, or callables of time t [s]
        The controller's mode and gap command [m] (default: z0).
    h : float or sequence of float
        Communication step [s] (default: the controller's Ts), or the steps one by
        one (then ``t_end`` is their sum).
    order : str
        ``maglev.timing.GAUSS_SEIDEL`` (default), ``JACOBI`` (each voltage acts one
        step late) or ``REVERSE_GAUSS_SEIDEL`` (plant before controller).
    measure, advance
        Hooks of ``steps``: the gaps the controller samples, and the plant's integrator.
    """
    plant = plant or MaglevPlant()
    controller = controller or MaglevController(plant.p)
    disturbance = disturbance or LinearMotorDisturbance()
    h = controller.Ts if h is None else h
    z_ref = plant.p.z0 if z_ref is None else z_ref
    n = int(round(t_end / h)) if isinstance(h, (int, float)) else len(h)
    out = np.empty((n + 1, len(COLUMNS)))
    for k, (t, _, e) in enumerate(steps(n, plant, controller, disturbance, h, z_ref, mode, order,
                                        measure, advance)):
        x = plant.x
        out[k] = (t, *plant.gaps, *plant.currents, x[0], x[1], x[2],
                  *e, controller.Fd_hat, controller.z_star, plant.contact)
    return np.rec.fromarrays(out.T, names=COLUMNS)
