#!/usr/bin/env bash
# The main job: build the FMUs, run the paper's experiments, write the report (results/).
. "$(dirname "$0")/setup_env.sh"
python -m build_fmu
python -m cosim report --out results "$@"
