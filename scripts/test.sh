#!/usr/bin/env bash
# The tests: build the FMUs, then run the test suite against them.
. "$(dirname "$0")/setup_env.sh"
python -m build_fmu
python -m pytest -q "$@"
