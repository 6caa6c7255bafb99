"""How long the tuning page takes from a change to the new plotted data, measured in Chromium.

    python -m cosim.app.redraw [--experiment fig11] [--changes 8] [--screenshot docs/app.png]

Starts ``python -m cosim app`` on a free loopback port, loads the page in headless Chromium,
and types alternately two values of a field (``--knob``, default controller.tau: 0.06 and 0.05 s)
``--changes`` times (even: the page ends at the second value, the experiment's own). For each change it takes the browser's clock when the field's change event
fires (Enter) and when the plotted data source changes, and prints each time, their median and
largest, with the date, the machine and its load, and the server's own time of each run
(the rest is the page: widgets, transfer, drawing). ``--screenshot`` writes a PNG of the page as
left at the end (the experiment's own values again).
"""
from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

from . import browser as B

ROOT = Path(__file__).resolve().parents[2]


def _cpu() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def measure(experiment: str, knob: str, values, changes: int, screenshot=None) -> list[float]:
    """The browser's change-to-new-data times [s] of ``changes`` changes of ``knob``."""
    from selenium.webdriver.common.keys import Keys
    times = []
    with B.app_server(ROOT / "build" / "fmus" / "native", experiment, tempfile.mkdtemp()) as url, \
            B.chromium(1600, 1150) as d:
        d.get(url)
        if not B.wait_for(lambda: "claims of the paper" in (B.model_text(d, "claims") or ""), 120.0):
            raise RuntimeError("the page showed no result")
        field = B.shadow_element(d, f"field:{knob}", "input")
        d.execute_script("arguments[0].addEventListener('change', () => { window.__sent = performance.now(); });",
                         field)
        B.watch(d)
        for k in range(changes):
            value = values[k % 2]
            field.clear()
            t0 = B.now(d)
            field.send_keys(value, Keys.ENTER)
            if not B.wait_for(lambda: B.changed_since(d, t0), 120.0):
                raise RuntimeError(f"no new data after setting {knob} = {value}")
            sent, got = d.execute_script("return [window.__sent, window.__changed];")
            times.append((got - sent) / 1e3)
            ran = B.wait_for(lambda: re.search(r"ran in ([0-9.]+) s", B.model_text(d, "status") or ""), 30.0)
            print(f"  change {k + 1}: {knob} = {value}: {times[-1]:.3f} s (the experiment's run on the "
                  f"server: {ran.group(1) if ran else '?'} s)", flush=True)
            time.sleep(0.3)
        if screenshot:
            time.sleep(0.5)
            d.save_screenshot(str(screenshot))
    return times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.app.redraw", description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default="fig11")
    ap.add_argument("--knob", default="controller.tau", help="the field to change (default controller.tau)")
    ap.add_argument("--values", nargs=2, default=["0.06", "0.05"], help="the two values typed, in the field's unit")
    ap.add_argument("--changes", type=int, default=8)
    ap.add_argument("--screenshot", type=Path, default=None)
    args = ap.parse_args(argv)
    why = B.missing()
    if why:
        print(f"cosim.app.redraw: {why}", file=sys.stderr)
        return 2
    load = os.getloadavg()
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {_cpu()}, {os.cpu_count()} cores, "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (1, 5, 15 min) at the start")
    print(f"{args.experiment}: {args.changes} changes of {args.knob}, browser's time from the change event "
          "to the new plotted data:")
    times = measure(args.experiment, args.knob, args.values, args.changes, args.screenshot)
    load = os.getloadavg()
    print(f"median {statistics.median(times):.3f} s, largest {max(times):.3f} s "
          f"(load average {load[0]:.2f} at the end)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
