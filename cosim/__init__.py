"""Running the closed loop: the co-simulation engine (``cosim.engine``), the paper's experiments
and their report (``cosim.paper``), the benchmark (``cosim.bench``), the long run
(``cosim.longrun``) and the command line (``python -m cosim``)."""
