"""``python -m cosim.bench``: the benchmark (``cosim.bench.bench``) and the floor it is
measured against, three pythonfmu FMUs that do nothing (``cosim.bench.floor``)."""
