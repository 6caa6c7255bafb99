"""Outside co-simulation hosts: finding them, the environment they need, reading what they write.

The hosts are OMSimulator (OpenModelica's FMI/SSP master: a Lua-scripted command line) and
fmusim (the Modelica Association's reference importer), built from their public sources (the
CI keeps them in a tools folder beside the checkout); none is a Python package. They are found
through environment variables, ``OMSIMULATOR`` and ``FMUSIM`` (the executables), which
``.ci/run`` sets when that folder holds them.

A host that is not a Python process runs the pythonfmu FMUs only with a shared libpython
preloaded (``python_host_env``); the native FMUs need nothing. ``docs/hosts.md`` is the table of
which host runs which FMU set, written from ``tests/test_omsimulator.py``, ``tests/test_fmusim.py``
and ``tests/test_hosts.py``.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np

#: Environment variable -> (what it names, how to get it).
TOOLS = {
    "OMSIMULATOR": ("OMSimulator's command line (bin/OMSimulator)",
                    "built from github.com/OpenModelica/OMSimulator; .ci/run sets it when the CI's "
                    "tools folder beside the checkout holds omsimulator"),
    "FMUSIM": ("fmusim (Reference-FMUs v0.0.39, the C one)",
               "built from github.com/modelica/Reference-FMUs; .ci/run sets it when the CI's "
               "tools folder beside the checkout holds fmusim; it needs the Debian packages libminizip1 "
               "and libsundials-cvode6"),
}


#: Variables a host's process gets from this one (the numerics' settings: a pythonfmu FMU in the
#: host then runs numpy's and OpenBLAS's kernels as this process does; where temporary files go).
PASSED = ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
          "HOME", "TMPDIR", "LANG", "LC_ALL")


def base_env() -> dict:
    """A host's environment: a PATH and the variables of ``PASSED`` that are set here; nothing
    else (no LD_PRELOAD, PYTHONPATH ... of this process)."""
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin")}
    env.update({k: os.environ[k] for k in PASSED if k in os.environ})
    return env


class HostMissing(RuntimeError):
    """A host is not there (or cannot start): the message says what is missing."""


def find_tool(var: str) -> Path:
    """The executable named by the environment variable ``var`` (a key of ``TOOLS``), checked to
    start; raises ``HostMissing`` saying what is missing otherwise."""
    what, how = TOOLS[var]
    value = os.environ.get(var)
    if not value:
        raise HostMissing(f"{what} not found: ${var} is not set ({how})")
    path = Path(value)
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise HostMissing(f"{what} not found: ${var} = {value} is not an executable file ({how})")
    probe = subprocess.run([str(path), "--help"], capture_output=True, text=True, timeout=60)
    if "error while loading shared libraries" in probe.stderr:
        raise HostMissing(f"{what} at {path} cannot start: {probe.stderr.strip()} ({how})")
    return path


def libpython() -> Path:
    """This Python's shared libpython (what a non-Python host preloads for a pythonfmu FMU)."""
    name, libdir = sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LIBDIR")
    path = Path(libdir or "", name or "")
    if not name or not name.startswith("libpython") or not path.exists():
        raise HostMissing(f"this Python ({sys.executable}) has no shared libpython: it cannot serve "
                          "a host that is not a Python process")
    return path


def python_host_env(base=None) -> dict:
    """The environment in which a host that is not a Python process runs the pythonfmu FMUs.

    LD_PRELOAD = this Python's libpython (pythonfmu's library calls into it without linking it),
    PYTHONHOME = its installation (the embedded interpreter finds its standard library there),
    PYTHONPATH = where numpy and scipy are. ``base``: the environment to extend (default:
    ``base_env()``).
    """
    import numpy
    import scipy

    env = dict(base) if base is not None else base_env()
    env["LD_PRELOAD"] = str(libpython())
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = os.pathsep.join(sorted({str(Path(m.__file__).parent.parent)
                                                for m in (numpy, scipy)}))
    return env


def run(cmd, cwd, env=None, timeout=600) -> subprocess.CompletedProcess:
    """Run a host's command line (``env``: default ``base_env()``); returns the completed process
    (text output)."""
    env = env if env is not None else base_env()
    return subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def exit_signal(returncode: int) -> int:
    """The signal that ended a process (0: none): a negative return code, or 128 + n from a shell."""
    if returncode < 0:
        return -returncode
    return returncode - 128 if returncode > 128 else 0


def read_oms_mat(path) -> dict:
    """OMSimulator's result file (OpenModelica's MAT v4 trajectory format) as {name: array}.

    The weakly coupled master writes two rows per communication point (the outputs after the
    step, then the inputs after the exchange), and the stop time once more; the last row of each
    time is kept, so the arrays hold one value per communication point. Parameters (``data_1``) come out constant.
    """
    from scipy.io import loadmat

    m = loadmat(str(path), chars_as_strings=False)
    chars = m["name"]
    names = ["".join(chars[:, j]).rstrip("\x00 ") for j in range(chars.shape[1])]
    info = m["dataInfo"]
    data1, data2 = m["data_1"], m["data_2"]
    time = data2[0]
    # rows of one communication point: equal times, or (at the stop time, which OMSimulator
    # writes once more) times a rounding apart
    keep = np.r_[np.diff(time) > 1e-9 * max(float(np.max(np.abs(time))), 1.0), True]
    out = {}
    for j, name in enumerate(names):
        matrix, index = int(info[0, j]), int(info[1, j])
        if matrix == 1:
            out[name] = np.full(int(keep.sum()), np.sign(index) * data1[abs(index) - 1, 0])
        else:
            out[name] = (np.sign(index) * data2[abs(index) - 1])[keep]
    return out


def read_csv(path):
    """fmusim's result file as a structured array (names as written: ``plant.z`` ...)."""
    return np.genfromtxt(str(path), delimiter=",", names=True, deletechars="", dtype=float,
                         ndmin=1)


def copy_fmus(paths, where) -> list[Path]:
    """Copy FMUs into ``where`` (a host's working folder); returns the copies."""
    where = Path(where)
    where.mkdir(parents=True, exist_ok=True)
    return [Path(shutil.copy2(p, where / Path(p).name)) for p in paths]
