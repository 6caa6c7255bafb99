"""``python -m cosim.runner [--force]``: build the C runner's library (if it is not built for this
source) and print its path; exit 1, saying why, where it cannot be built."""
import sys

from .build import RunnerUnavailable, library_path

try:
    print(library_path(force="--force" in sys.argv[1:]))
except RunnerUnavailable as err:
    print(f"cosim.runner: {err}", file=sys.stderr)
    sys.exit(1)
