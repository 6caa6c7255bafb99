"""``python -m cosim.bench``: see ``cosim.bench.bench``."""
from cosim.bench.bench import main
from cosim.engine.fmu import exit_process

exit_process(main())
