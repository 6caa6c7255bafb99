"""Parameter studies and Monte-Carlo robustness on Dask distributed: ``python -m cosim sweep SPEC``."""
