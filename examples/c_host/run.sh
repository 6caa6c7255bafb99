#!/usr/bin/env bash
# Build the C host and run an FMU of this project with it, outside any Python process.
#
#   examples/c_host/run.sh FMU STOP_TIME STEP VAR [VAR ...]
#   examples/c_host/run.sh build/fmus/MaglevClosedLoop.fmu 1.5 0.001 plant.z plant.i1
#
# PYTHON (default: python3) is the Python whose libpython, standard library and numpy/scipy the
# FMUs' pythonfmu runtime uses: it must be a shared-library build (libpython3.x.so).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PY=${PYTHON:-python3}
fmu="$(realpath "$1")"; shift
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
gcc -std=c99 -O2 -Wall -I"$here/../../native/fmi/vendor" -o "$work/c_host" "$here/c_host.c" "$here/fmu_loader.c" -ldl
mkdir "$work/fmu" && (cd "$work/fmu" && unzip -q "$fmu")
eval "$("$PY" - <<'PY'
import os, sysconfig, sys, numpy, scipy
lib = os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME"))
paths = sorted({os.path.dirname(os.path.dirname(m.__file__)) for m in (numpy, scipy)})
print(f"LIBPYTHON={lib!r}; PYHOME={sys.base_prefix!r}; PYPATH={os.pathsep.join(paths)!r}")
PY
)"
LD_PRELOAD="$LIBPYTHON" PYTHONHOME="$PYHOME" PYTHONPATH="$PYPATH" "$work/c_host" "$work/fmu" "$@"
