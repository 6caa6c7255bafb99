"""Models of the 4-pole hybrid electromagnet of Liu, Yakushi and Koseki.

Plain Python, importable and testable without any FMI machinery:

- ``maglev.parameters``: Table 1 of the paper and the quantities derived from it.
- ``maglev.geometry``: pole positions and the virtual quantities of eq. (1).
- ``maglev.magnet``: force and flux of one pole.
- ``maglev.plant``: the nonlinear rigid-body plant with coils and contacts.
- ``maglev.design``: linear models, Kessler poles, gains and observers.
- ``maglev.controller``: the discrete 3-degree-of-freedom controller.
- ``maglev.sensors``: plausibility of the gap measurements (out of range, stuck, dropped out).
- ``maglev.disturbance``: loads and the forces of a linear motor stator.
- ``maglev.modes``: the controller's three modes, by number.
- ``maglev.timing``: how a master orders its calls (Gauss-Seidel, Jacobi), by name.
- ``maglev.closed_loop``: the three models stepped together without FMI, with a master's timing.
- ``maglev.analysis``: the linear discrete closed loop as implemented (Bode diagrams, eigenvalues).

The package uses only relative imports, so ``build_fmu`` can bundle a copy of
it inside each FMU under a name unique to that FMU.
"""
