"""``python -m cosim.longrun --hours 1``: a long run under the linear motor's ripple.

The three FMUs levitate the magnet in semi-zero-power mode while the mover
passes the linear motor stator at ``SPEED``: the slot ripple (``F_SLOT`` at
speed / slot_pitch = 5 Hz) and the armature interference (``F_ARMATURE`` at
speed / (2 pole_pitch) = 0.83 Hz) pull on the magnet, vertically and, with
``T_SLOT`` and ``T_ARMATURE``, as a pitching torque.
The run checks three things a short run cannot:

- **no drift of the equilibrium**: the means of the centre gap, the tilts and
  the coil currents over windows of whole periods of both ripples (12 s or
  60 s) must not wander from the first window after settling to the last;
- **memory that does not grow**: the process's resident set (``VmRSS`` of
  /proc/self/status, the FMUs run inside this process) is sampled while the
  master runs; its growth from the middle of the run to the end is
  reported (and the peak resident set);
- **results written as it goes**: ``simulate(..., csv=path, keep=False)``
  streams every step to the CSV file and keeps nothing in memory; the file's
  size is sampled with the memory, so that its growth during the run is seen.

The CSV file is then read back line by line (never whole) for the window
means. One simulated hour is 3.6 million rows (about 2.5 GB of CSV) and
costs about an hour of wall time on this kind of machine; the test suite runs
the same code for 60 s (``tests/test_long_run.py``).
"""
from __future__ import annotations

import argparse
import math
import resource
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from cosim.engine.master import simulate
from system.scenario import Scenario
from system.wiring import given_path

SEMI_ZERO_POWER = 2
#: Mover speed [m/s], slot pitch [m], pole pitch [m] and ripple amplitudes [N].
SPEED, SLOT_PITCH, POLE_PITCH = 0.1, 0.02, 0.06
# the loads of a stator with 4 N of slot ripple and 2 N of armature interference spread over
# four poles 2 d = 0.15 m apart (7.5 slot pitches: antiphase, a pure torque of 4 d 1 N;
# 1.25 pole pitches: a force of 2 cos(1.25 pi) N and a torque of 2 d 0.5 sin(1.25 pi) N m)
F_SLOT, F_ARMATURE = 0.0, 2.0 * math.cos(1.25 * math.pi)
T_SLOT, T_ARMATURE = 4 * 0.075 * 1.0, 2 * 0.075 * 2.0 * 0.5 * math.sin(1.25 * math.pi)
#: The period common to both ripples [s]: slots 0.2 s, armature 1.2 s.
COMMON_PERIOD = 2.0 * POLE_PITCH / SPEED
#: Columns analysed.
COLUMNS = ("plant.z", "plant.theta", "plant.phi", "plant.i1", "plant.i2", "plant.i3", "plant.i4",
           "plant.contact", "controller.z_star", "controller.Fd_hat")


def ripple_scenario(seconds: float) -> Scenario:
    """Semi-zero-power levitation for ``seconds`` under the stator's ripple from t = 0."""
    return Scenario(f"longrun_{seconds:g}s", float(seconds),
                    parameters={"disturbance.speed": SPEED, "disturbance.slot_pitch": SLOT_PITCH,
                                "disturbance.pole_pitch": POLE_PITCH, "disturbance.F_slot": F_SLOT,
                                "disturbance.F_armature": F_ARMATURE, "disturbance.T_slot": T_SLOT,
                                "disturbance.T_armature": T_ARMATURE, "disturbance.t_motor": 0.0},
                    inputs={"controller.mode": SEMI_ZERO_POWER})


def _proc_status(key: str) -> int:
    """A memory figure of this process from /proc/self/status [bytes] (0 if unknown)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


class _Sampler(threading.Thread):
    """Samples (wall time, VmRSS, CSV size) every ``every`` seconds while the run goes."""

    def __init__(self, csv: Path, every: float):
        super().__init__(daemon=True)
        self.csv, self.every = csv, every
        self.samples: list[tuple[float, int, int]] = []
        self._halt = threading.Event()

    def sample(self):
        size = self.csv.stat().st_size if self.csv.exists() else 0
        self.samples.append((time.perf_counter(), _proc_status("VmRSS"), size))

    def run(self):
        while not self._halt.wait(self.every):
            self.sample()

    def stop(self):
        self._halt.set()
        self.join()
        self.sample()


@dataclass
class Window:
    """Means (and peak-to-peak of z) over one window of the run. SI units."""

    t0: float
    t1: float
    mean: dict
    z_pp: float
    i_rms: float


@dataclass
class LongRunReport:
    """What ``run`` measured. Lengths [m], currents [A], memory [bytes], times [s]."""

    seconds: float
    wall: float
    rows: int
    csv: Path
    csv_bytes: int
    windows: list[Window]
    memory: list[tuple[float, int, int]] = field(default_factory=list)
    peak_rss: int = 0
    contact_max: int = 0

    @property
    def first(self) -> Window:
        """The first window after settling (the second of the run)."""
        return self.windows[1] if len(self.windows) > 2 else self.windows[0]

    @property
    def last(self) -> Window:
        return self.windows[-1]

    def drift(self, column: str) -> float:
        """Mean of ``column`` in the last window minus that in the first after settling."""
        return self.last.mean[column] - self.first.mean[column]

    @property
    def max_drift_z(self) -> float:
        """Largest distance of a window's mean gap from the first window's after settling [m]."""
        return max(abs(w.mean["plant.z"] - self.first.mean["plant.z"]) for w in self.windows[1:])

    @property
    def rss_growth(self) -> int:
        """Resident set at the end minus that at the middle of the run [bytes]."""
        mid, end = self._rss_at(0.5), self._rss_at(1.0)
        return end - mid

    def _rss_at(self, fraction: float) -> int:
        s = self.memory
        if not s:
            return 0
        t0, t1 = s[0][0], s[-1][0]
        t = t0 + fraction * (t1 - t0)
        # the largest resident set seen up to t (robust against a sample's noise)
        return max(r for tt, r, _ in s if tt <= t + 1e-9)

    @property
    def csv_growing(self) -> bool:
        """The CSV file grew during the run (while the master was still stepping)."""
        sizes = [c for _, _, c in self.memory[:-1]]
        return len(sizes) >= 3 and sizes[len(sizes) // 3] < sizes[-1] and sizes[-1] > 0

    def text(self) -> str:
        f, l = self.first, self.last
        lines = [
            f"simulated {self.seconds:g} s in {self.wall:.0f} s of wall time "
            f"({self.wall / self.seconds:.2f} s per simulated s), {self.rows} rows, "
            f"CSV {self.csv_bytes / 1e6:.1f} MB written as it went ({self.csv})",
            f"ripple: slots {F_SLOT:g} N at {SPEED / SLOT_PITCH:g} Hz, armature {F_ARMATURE:g} N at "
            f"{SPEED / (2 * POLE_PITCH):.3g} Hz; windows of {f.t1 - f.t0:g} s",
            f"centre gap: mean {f.mean['plant.z'] * 1e3:.6f} mm in [{f.t0:g}, {f.t1:g}] s, "
            f"{l.mean['plant.z'] * 1e3:.6f} mm in [{l.t0:g}, {l.t1:g}] s: drift "
            f"{self.drift('plant.z') * 1e9:+.3f} nm (largest window distance "
            f"{self.max_drift_z * 1e9:.3f} nm); peak-to-peak {l.z_pp * 1e6:.2f} um",
            f"tilts: drift theta {self.drift('plant.theta'):+.3e} rad, phi "
            f"{self.drift('plant.phi'):+.3e} rad",
            "mean coil currents, last window: " + ", ".join(
                f"i{k} {l.mean[f'plant.i{k}'] * 1e3:+.3f} mA" for k in range(1, 5)) +
            f"; rms {l.i_rms * 1e3:.1f} mA (first window {f.i_rms * 1e3:.1f} mA)",
            f"largest contact code seen: {self.contact_max} (0 = levitating throughout)",
            f"memory: resident set {self._rss_at(0.0) / 2**20:.1f} MiB at the start, "
            f"{self._rss_at(0.5) / 2**20:.1f} MiB at the middle, {self._rss_at(1.0) / 2**20:.1f} MiB "
            f"at the end: growth over the second half {self.rss_growth / 2**20:+.2f} MiB; "
            f"peak {self.peak_rss / 2**20:.1f} MiB",
        ]
        return "\n".join(lines)


def analyse_csv(path: Path, window: float, columns=COLUMNS) -> tuple[list[Window], int, int]:
    """Window means of ``columns`` from a CSV file of the master, read line by line.

    Returns (windows, rows, largest contact code).
    """
    with open(path) as f:
        header = [h.strip().strip('"') for h in f.readline().split(",")]
        idx = [header.index(c) for c in columns]
        iz, ic = columns.index("plant.z"), columns.index("plant.contact")
        icur = [columns.index(f"plant.i{k}") for k in range(1, 5)]
        windows: list[Window] = []
        rows = 0
        contact = 0
        n = 0
        sums = [0.0] * len(columns)
        zmin, zmax, isq = math.inf, -math.inf, 0.0
        w0 = 0.0
        for line in f:
            parts = line.split(",")
            t = float(parts[0])
            rows += 1
            if t > w0 + window + 1e-9:
                if n:
                    windows.append(Window(w0, w0 + window, {c: s / n for c, s in zip(columns, sums)},
                                          zmax - zmin, math.sqrt(isq / (4 * n))))
                w0 += window
                n, sums = 0, [0.0] * len(columns)
                zmin, zmax, isq = math.inf, -math.inf, 0.0
            vals = [float(parts[i]) for i in idx]
            for j, v in enumerate(vals):
                sums[j] += v
            z = vals[iz]
            zmin, zmax = min(zmin, z), max(zmax, z)
            isq += sum(vals[j] * vals[j] for j in icur)
            contact = max(contact, int(vals[ic]))
            n += 1
        if n and t >= w0 + window - 1e-9:
            windows.append(Window(w0, w0 + window, {c: s / n for c, s in zip(columns, sums)},
                                  zmax - zmin, math.sqrt(isq / (4 * n))))
    return windows, rows, contact


def run(seconds: float, fmu_dir, csv, window: float | None = None,
        sample_every: float = 1.0, progress: bool = False) -> LongRunReport:
    """Run ``ripple_scenario(seconds)`` streaming to ``csv``; measure drift, memory, the file."""
    csv = Path(csv)
    if window is None:
        window = 60.0 if seconds >= 600 else 12.0
    sampler = _Sampler(csv, sample_every)
    sampler.sample()
    sampler.start()
    t0 = time.perf_counter()
    try:
        result = simulate(ripple_scenario(seconds), fmu_dir, csv=csv, keep=False, progress=progress)
    finally:
        sampler.stop()
    wall = time.perf_counter() - t0
    assert result.data is None
    windows, rows, contact = analyse_csv(csv, window)
    # the kernel updates VmHWM lazily: take the largest of it, ru_maxrss and the samples
    peak = max([_proc_status("VmHWM"), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024]
               + [r for _, r, _ in sampler.samples])
    return LongRunReport(seconds, wall, rows, csv, csv.stat().st_size, windows, sampler.samples,
                         peak, contact)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.longrun", description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=None, help="simulated hours (default 1)")
    ap.add_argument("--seconds", type=float, default=None, help="simulated seconds instead of hours")
    ap.add_argument("--fmu-dir", type=given_path, default=None,
                    help="folder with the FMUs (default: build them afresh from this checkout)")
    ap.add_argument("--csv", type=given_path, default=None, help="CSV file of the results, kept (default: a temporary "
                                                "file, deleted; one hour is about 2 GB)")
    ap.add_argument("--window", type=float, default=None,
                    help="window of the means [s] (default 60 s for long runs, 12 s for short)")
    args = ap.parse_args(argv)
    seconds = args.seconds if args.seconds is not None else 3600.0 * (args.hours or 1.0)
    with tempfile.TemporaryDirectory(prefix="maglev_longrun_") as tmp:
        fmu_dir = args.fmu_dir
        if fmu_dir is None:
            from build_fmu import build
            fmu_dir = Path(tmp) / "fmus"
            build(fmu_dir)
        csv = Path(args.csv) if args.csv else Path(tmp) / "longrun.csv"
        print(f"running {seconds:g} simulated s, streaming to {csv} ...", file=sys.stderr)
        report = run(seconds, fmu_dir, csv, window=args.window, progress=True)
        print(report.text())
    return 0


if __name__ == "__main__":
    from .engine.fmu import exit_process
    exit_process(main())   # not sys.exit: pythonfmu 0.7.0's exit-time destructor (cosim.engine.fmu)
