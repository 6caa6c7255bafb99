"""Run the replay harness: under qemu-system-arm (semihosting, -icount) or on the host.

Instructions are counted by QEMU's -icount: with ``shift=ICOUNT_SHIFT`` every guest instruction
advances the virtual clock by exactly 2**shift ns, and CMSDK APB timer 0, which the harness reads
around each sample, counts that clock at 25 MHz (40 ns a tick): 25.6 ticks an instruction, so an
interval's ticks give its instructions to the instruction (an MMIO read ends its translation
block, so the clock is exact at each read). The harness calibrates this at every start: the
ticks of 1000 nops, less those of an empty window, must be 1000 instructions' worth
(``Replay.ticks_per_instruction``; tests/test_embedded.py holds it to 25.6). Unlike
``-singlestep -d exec,nochain`` (a log line per instruction, counted between markers) it costs
no log and gives every sample of a whole trace. QEMU counts instructions, not cycles: on a board
the DWT cycle counter gives those (docs/embedded.md: instructions x1 to x2 as the estimate).
"""
from __future__ import annotations

import shutil
import struct
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from native.embedded.build import TARGETS

QEMU = "qemu-system-arm"
ICOUNT_SHIFT = 10
OUT_HEADER, OUT_RECORD = 9, 17
#: columns of a replay's record
COLUMNS = ("e1", "e2", "e3", "e4", "Fd_hat", "z_star", "z_hat", "dz_hat", "T_alpha_hat",
           "T_beta_hat", "gap_residual", "sensor_fault", "status", "ticks", "events", "designs", "stack")
OUTPUTS = slice(0, 12)
INSTALL_HINT = "sudo apt-get install qemu-system-arm (Debian/Ubuntu)"


def qemu() -> str | None:
    return shutil.which(QEMU)


@dataclass
class Replay:
    records: np.ndarray            #: (n, OUT_RECORD)
    ticks_empty: float
    ticks_nop1000: float
    ticks_init: float
    ticks_design: float
    init_status: int
    ticks_design3: float

    @property
    def outputs(self) -> np.ndarray:
        return self.records[:, OUTPUTS]

    @property
    def ticks_per_instruction(self) -> float:
        return (self.ticks_nop1000 - self.ticks_empty) / 1000.0

    def instructions(self, ticks) -> np.ndarray:
        """Instructions of intervals of ``ticks`` (the empty window's taken off)."""
        return np.rint((np.asarray(ticks, dtype=float) - self.ticks_empty)
                       / (2 ** ICOUNT_SHIFT / 40.0)).astype(np.int64)

    @property
    def per_sample(self) -> np.ndarray:
        return self.instructions(self.records[:, 13])

    @property
    def init_instructions(self) -> int:
        return int(self.instructions(self.ticks_init))

    @property
    def design_instructions(self) -> int:
        return int(self.instructions(self.ticks_design))

    @property
    def design3_instructions(self) -> int:
        """The three degrees of freedom designed one after the other (the supervisor shares the
        tilts' design when their models are equal: then two are made)."""
        return int(self.instructions(self.ticks_design3))


def parse(path: Path) -> Replay:
    b = Path(path).read_bytes()
    head = struct.unpack_from(f"<{OUT_HEADER}d", b)
    n = int(head[2])
    rec = np.frombuffer(b, dtype="<f8", offset=8 * OUT_HEADER)
    if rec.size != n * OUT_RECORD:
        raise RuntimeError(f"{path}: {rec.size // OUT_RECORD} of {n} samples written")
    return Replay(rec.reshape(n, OUT_RECORD), *head[3:7], int(head[7]), head[8])


def run_qemu(elf: Path, target: str, trace: Path, timeout: float = 600.0) -> Replay:
    """Replay ``trace`` with the image ``elf`` of ``target`` (m7, m4f) under qemu-system-arm."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.bin"
        # semihosting's paths are the host's: relative ones from QEMU's working directory
        cmd = [qemu(), "-M", TARGETS[target].machine, "-nographic", "-monitor", "none",
               "-serial", "none", "-icount", f"shift={ICOUNT_SHIFT},align=off,sleep=off",
               "-semihosting-config",
               f"enable=on,target=native,arg=harness,arg={Path(trace).resolve()},arg={out}",
               "-kernel", str(elf)]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if r.returncode != 0 or not out.exists():
            raise RuntimeError(f"{' '.join(cmd)}: status {r.returncode}\n{r.stdout}{r.stderr}")
        return parse(out)


def run_host(exe: Path, trace: Path) -> Replay:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.bin"
        r = subprocess.run([str(exe), str(trace), str(out)], capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"{exe} {trace}: status {r.returncode}\n{r.stderr}")
        return parse(out)


def timer_read_pc(elf: Path) -> int:
    """The address of the load of timer 0's VALUE in mgl_board_ticks."""
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", "--disassemble=mgl_board_ticks", str(elf)],
                         capture_output=True, text=True).stdout
    for line in dis.splitlines():
        parts = line.split("\t")
        if len(parts) >= 3 and parts[2].startswith("ldr") and "[r" in line:
            return int(parts[0].strip().rstrip(":"), 16)
    raise RuntimeError(f"{elf}: no load in mgl_board_ticks")


def count_singlestep(elf: Path, target: str, trace: Path, timeout: float = 600.0) -> np.ndarray:
    """The other count, as a cross-check of -icount's: QEMU with ``-singlestep -d exec,nochain``
    logs every instruction it executes (one per translation block); the lines between the
    harness's timer reads are the instructions of each window. Returns each window's count less
    the empty window's: [nop1000, init, one design, three designs, sample 0, sample 1, ...], to
    compare with ``Replay``'s figures. Slow (a log line per instruction): for short traces."""
    pc = f"/{timer_read_pc(elf):08x}/"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.bin"
        cmd = [qemu(), "-M", TARGETS[target].machine, "-nographic", "-monitor", "none",
               "-serial", "none", "-singlestep", "-d", "exec,nochain",
               "-semihosting-config",
               f"enable=on,target=native,arg=harness,arg={Path(trace).resolve()},arg={out}",
               "-kernel", str(elf)]
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        hits, k = [], 0
        for line in p.stderr:
            if line.startswith("Trace"):
                if pc in line:
                    hits.append(k)
                k += 1
        if p.wait(timeout) != 0:
            raise RuntimeError(f"{' '.join(cmd)}: status {p.returncode}")
    w = np.diff(np.asarray(hits))[::2]
    return w[1:] - w[0]
