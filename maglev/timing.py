"""How a co-simulation master orders its calls, and what that means for the controller.

A master either steps the FMUs one after another at each communication point,
each getting the values its predecessors just computed (Gauss-Seidel:
disturbance, controller, plant), or exchanges all values first and then steps
every FMU (Jacobi). Under Gauss-Seidel the voltages the controller computes
from the samples at t act on the plant over [t, t + h]; under Jacobi they act
one sample late (``../shared/interface.md``, Timing).
"""
from __future__ import annotations

GAUSS_SEIDEL, JACOBI = "gauss-seidel", "jacobi"

#: The master orders, by name.
ORDERS = (GAUSS_SEIDEL, JACOBI)

#: The controller's delay_steps that matches each order: the samples of its
#: computational delay.
DELAY_STEPS = {GAUSS_SEIDEL: 0, JACOBI: 1}
