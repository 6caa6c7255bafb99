"""The co-simulation engine: the one checked door to an FMU (``fmu``), the master's loop
(``master``), the checks of a scenario before it runs (``validation``) and the recording of
its rows (``record``). Everything else in ``cosim`` uses it."""
