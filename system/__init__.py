"""The closed loop as data: which FMUs, how they are wired, how they are stepped, and the
paper's scenarios.

This is neither packaging nor running: ``build_fmu`` (which writes the SSP file and the
container FMU from it) and ``cosim`` (which co-simulates it) both import it, and it imports
only the models (``maglev``), so the dependencies run one way::

    maglev  <-  system  <-  build_fmu, cosim

- ``system.wiring``: the instances, their FMUs, the connections and the stepping order.
- ``system.scenario``: what a run is (``Scenario``) and the rule of a scheduled input.
- ``system.scenarios``: the paper's experiments as scenarios.
"""
