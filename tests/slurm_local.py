"""A real single-node SLURM in a folder of its own, for the tests: munged, slurmctld and slurmd
(Debian's ``munge`` and ``slurm-wlm``) started in the foreground as this process's children, with
their own key, socket, ports, state and logs, and stopped at the end.

    with local_slurm(tmp_path) as env:      # env: the environment to run sbatch/squeue in
        ...                                 # (SLURM_CONF set; also set in os.environ meanwhile)

``why_not()`` says why it cannot run here (None if it can): the programs missing, or not root
(slurmd runs jobs as their users and must be root). Nothing outside the folder is touched: the
system's munge socket and /etc/slurm are not used.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import time
from pathlib import Path

PROGRAMS = ("munged", "slurmctld", "slurmd", "sbatch", "squeue", "scancel", "sinfo")
NODE = "cosimnode"


def why_not() -> str | None:
    missing = [p for p in PROGRAMS if shutil.which(p) is None and not Path("/usr/sbin", p).exists()]
    if missing:
        return (f"SLURM is not installed here (no {', '.join(missing)}): install Debian's slurm-wlm and "
                f"munge (apt-get install slurm-wlm munge; .ci/run does it as root)")
    if os.geteuid() != 0:
        return "slurmd must run as root to start jobs, and this test runs as a user"
    return None


def _which(p: str) -> str:
    return shutil.which(p) or str(Path("/usr/sbin", p))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _tail(path: Path, n: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return "(no log)"


class SlurmDidNotStart(RuntimeError):
    pass


@contextlib.contextmanager
def local_slurm(folder: Path, cpus: int = 2, timeout: float = 40.0):
    folder = Path(folder)
    munge = folder / "munge"
    sock_dir = folder / "munge-socket"
    for d in (munge, sock_dir, folder / "state", folder / "spool", folder / "log"):
        d.mkdir(parents=True, exist_ok=True)
    munge.chmod(0o700)
    sock_dir.chmod(0o755)
    key = munge / "munge.key"
    key.write_bytes(os.urandom(1024))
    key.chmod(0o600)
    sock = sock_dir / "munge.socket"
    conf = folder / "slurm.conf"
    conf.write_text(f"""ClusterName=cosimtest
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort={_free_port()}
SlurmdPort={_free_port()}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={sock}
StateSaveLocation={folder / 'state'}
SlurmdSpoolDir={folder / 'spool'}
SlurmctldPidFile={folder / 'slurmctld.pid'}
SlurmdPidFile={folder / 'slurmd.pid'}
SlurmctldLogFile={folder / 'log' / 'slurmctld.log'}
SlurmdLogFile={folder / 'log' / 'slurmd.log'}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SlurmdTimeout=30
NodeName={NODE} NodeHostname=localhost NodeAddr=127.0.0.1 CPUs={cpus} RealMemory=4000 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
""")
    env = {**os.environ, "SLURM_CONF": str(conf)}
    procs = []
    old = os.environ.get("SLURM_CONF")
    try:
        procs.append(subprocess.Popen(
            [_which("munged"), "-F", "-f", f"--key-file={key}", f"--socket={sock}",
             f"--pid-file={munge / 'munged.pid'}", f"--log-file={munge / 'munged.log'}",
             f"--seed-file={munge / 'munged.seed'}"],
            stdout=subprocess.DEVNULL, stderr=open(folder / "log" / "munged.out", "w")))
        _wait(lambda: sock.exists(), timeout, "munged", folder / "log" / "munged.out")
        procs.append(subprocess.Popen([_which("slurmctld"), "-D", "-i", "-f", str(conf)], env=env,
                                      stdout=subprocess.DEVNULL,
                                      stderr=open(folder / "log" / "slurmctld.out", "w")))
        procs.append(subprocess.Popen([_which("slurmd"), "-D", "-f", str(conf), "-N", NODE], env=env,
                                      stdout=subprocess.DEVNULL,
                                      stderr=open(folder / "log" / "slurmd.out", "w")))

        def idle():
            for p in procs:
                if p.poll() is not None:
                    raise SlurmDidNotStart(f"{p.args[0]} exited with {p.returncode}:\n"
                                           f"{_tail(folder / 'log' / 'slurmctld.log')}\n"
                                           f"{_tail(folder / 'log' / 'slurmd.log')}")
            r = subprocess.run([_which("sinfo"), "-h", "-o", "%T"], env=env, capture_output=True, text=True)
            return r.returncode == 0 and r.stdout.strip() == "idle"
        _wait(idle, timeout, "slurmctld and slurmd (node idle)", folder / "log" / "slurmctld.log")
        os.environ["SLURM_CONF"] = str(conf)
        yield env
    finally:
        if old is None:
            os.environ.pop("SLURM_CONF", None)
        else:
            os.environ["SLURM_CONF"] = old
        subprocess.run([_which("scancel"), "--full", "-u", "root"], env=env, capture_output=True)
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _wait(ready, timeout, what, log):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if ready():
            return
        time.sleep(0.25)
    raise SlurmDidNotStart(f"{what} not up after {timeout:g} s:\n{_tail(log)}")
