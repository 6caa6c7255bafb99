"""A gap held at an end of the gap sensors' range (4 mm, 10 mm: also the ends of the paper's
gap command range) is not a sensor fault (issue 10, item 8).

Through the plain models (``maglev.closed_loop.run``, gap-length control, Table 1's plant, no
noise): the gap settles on the command to within nanometres, so with the bare range check its
readings crossed the end back and forth - 155 sensor warnings in 3 s at 4 mm, 175 at 10 mm, and
``sensor_fault`` flipping 31 and 35 times. With the range's tolerance band
(``maglev.sensors.RANGE_TOL``, hysteresis: invalid beyond the band, valid again inside the range):

- commanded there from z0: the overshoot takes the gap truly outside the sensors' range (3.915 mm,
  10.30 mm: beyond the band) once, flagged once (out, and back in: two changes of
  ``sensor_fault``), and nothing after it, while the gap sits on the command;
- the monitor alone: readings within nanometres either side of an end are valid; a reading
  beyond the band is invalid, and stays invalid inside the band until it is back in the range.

The native law's copy of the rule is compared with this one sample by sample in
tests/test_native_controller.py (its scenarios at the range ends).
"""
from __future__ import annotations

import numpy as np
import pytest

from maglev.closed_loop import run
from maglev.controller import MaglevController
from maglev.modes import GAP_LENGTH
from maglev.plant import MaglevPlant
from maglev.sensors import RANGE_TOL, SENSOR_MAX, SENSOR_MIN, GapSensorMonitor

SECONDS = 3.0


def _run(z_ref: float):
    """(result, sensor_fault per sample, events with their sample index) of a run from z0."""
    plant = MaglevPlant()
    ctrl = MaglevController(plant.p)
    faults, events = [], []
    check = ctrl.sensors.check

    def watched(gaps, currents=None):
        used = check(gaps, currents)
        faults.append(ctrl.sensors.fault)
        events.extend((len(faults) - 1, m) for m in ctrl.sensors.drain_events())
        return used

    ctrl.sensors.check = watched
    res = run(SECONDS, plant, ctrl, mode=GAP_LENGTH, z_ref=z_ref)
    return res, np.array(faults), events


def _gaps(res):
    return np.array([res[f"gap{k}"] for k in range(1, 5)])


@pytest.mark.parametrize("end", [SENSOR_MIN, SENSOR_MAX], ids=["4 mm", "10 mm"])
def test_a_command_to_a_range_end_flags_only_the_overshoot_beyond_the_range(end):
    res, faults, events = _run(end)
    g = _gaps(res)
    settled = np.abs(g - end).max(axis=0) < 1e-6
    first = len(settled) - int(np.argmin(settled[::-1]))   # after the last unsettled sample
    assert first * 1e-3 < 1.5                               # on the command from 1.5 s on
    assert np.abs(g[:, -1000:] - end).max() < 1e-9          # within nanometres at the end
    flips = int(np.count_nonzero(faults[1:] != faults[:-1]))
    assert flips <= 2, (flips, events[:6])
    assert not faults[first:].any()
    assert all(k < first for k, _ in events), [e for e in events if e[0] >= first][:4]
    if flips:      # flagged only while the overshoot took the gap beyond the band
        beyond = (g < SENSOR_MIN - RANGE_TOL) | (g > SENSOR_MAX + RANGE_TOL)
        assert beyond.any()


@pytest.mark.parametrize("end, outward", [(SENSOR_MIN, -1.0), (SENSOR_MAX, 1.0)], ids=["4 mm", "10 mm"])
def test_the_range_ends_have_a_tolerance_band_with_hysteresis(end, outward):
    mon = GapSensorMonitor()
    level = lambda x: (x, x, x, x)          # a level magnet: the parity residual is 0
    for k in range(200):                    # nanometres either side of the end: valid
        mon.check(level(end + outward * (-1.0) ** k * 1e-9))
    assert mon.fault == 0 and mon.drain_events() == []
    mon.check(level(end + outward * 0.9 * RANGE_TOL))                # inside the band: valid
    assert mon.fault == 0 and mon.drain_events() == []
    mon.check(level(end + outward * 1.1 * RANGE_TOL))                # beyond it: invalid
    assert mon.fault == 5 and len(mon.drain_events()) == 5
    mon.check(level(end + outward * 0.5 * RANGE_TOL))                # in the band: still invalid
    assert mon.fault == 5 and mon.drain_events() == []
    mon.check(level(end))                                            # in the range: valid again
    assert mon.fault == 0 and len(mon.drain_events()) == 5
    # one sensor beyond the band: excluded and reconstructed, as before
    mon.check((end + outward * 2 * RANGE_TOL, end, end, end))
    assert mon.fault == 1
