"""The tuning page: ``python -m cosim app`` serves a Bokeh page that re-runs a paper experiment on
every change of its knobs and shows the traces, the paper's claims and the Bode view.

Modules, one concept each:

- ``knobs``: the knobs (read from the FMUs' model descriptions), parsing and checking what a
  visitor enters, the overrides and the ``cosim run`` command line they make;
- ``runner``: one page's simulations, one at a time, the newest request cancelling the one
  running;
- ``page``: the Bokeh document (widgets, plots, claims, status);
- ``server``: the embedded Bokeh server and the command line of ``cosim app``.
"""
