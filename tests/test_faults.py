"""Faults: what the magnet does when a part fails, against what the physics allows.

- Coil voltages switched off: nothing holds the magnet in its unstable
  equilibrium any more; it must end on the track or on its landing stops,
  with the plant saying so (``contact``) and nothing becoming NaN.
- A gap sensor that sticks, drops out (reads 0) or jumps to a constant: with
  four gap sensors for three degrees of freedom the controller detects it
  (``maglev.sensors``), goes on with the other three, and says so (the
  ``sensor_fault`` output and a warning in the log). These run through the
  FMUs and the master, whose exchange hook puts the fault between the
  plant's outputs and the controller's inputs.
- Sensor noise: 10 um rms white noise on every gap.
- Amplifier saturation: a small e_max.

Physics without FMI (plain models, ``maglev.closed_loop``, its ``measure``
hook for the faults and the noise) where that is what is asserted; every FMU
behaviour goes through the FMU.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.engine.fmu import CheckedFMU
from cosim.engine.master import simulate
from system.scenario import Scenario
from system.scenarios import fig19a
from maglev import closed_loop
from maglev.controller import MaglevController
from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
from maglev.geometry import S_A, S_B
from maglev.magnet import equilibrium_current, zero_power_gap
from maglev.parameters import G, GAP_STOPS, MagnetParameters, Z0
from maglev.plant import MaglevPlant, PlantInputs

H = 1e-3
P = MagnetParameters()
GAPS = [f"gap{k}" for k in range(1, 5)]
CURRENTS = [f"i{k}" for k in range(1, 5)]
VOLTS = [f"e{k}" for k in range(1, 5)]
SEMI_ZERO_POWER = 2


# -- coil voltages switched off ---------------------------------------------------------------
@pytest.mark.parametrize("push, contact", [({"F_z": 2.0}, 2), ({"F_z": -2.0}, 1),
                                           ({"m_load": 1.0}, 2)])
def test_voltages_off_the_plant_fmu_ends_on_the_track_or_the_stops(fmu_dir, push, contact):
    """The plant FMU alone, levitating at z0 on its permanent magnets, with e = 0 and a push."""
    f = CheckedFMU(fmu_dir / "MaglevPlant.fmu", "plant")
    try:
        f.call("setupExperiment", startTime=0.0)
        f.call("enterInitializationMode")
        f.call("exitInitializationMode")
        outs = [v.name for v in f.md.modelVariables if v.causality == "output" and v.type == "Real"]
        f.set({**{e: 0.0 for e in VOLTS}, **push})
        first = None
        for k in range(1000):
            f.do_step(k * H, H)
            vals = f.get(outs + ["contact"])
            assert all(math.isfinite(vals[n]) for n in outs), f"non-finite output at step {k}"
            if vals["contact"] and first is None:
                first = k
        assert vals["contact"] == contact
        assert first is not None and first < 500           # about 0.2 s to 0.3 s
        z = vals["z"]
        if contact == 2:
            assert GAP_STOPS <= z < GAP_STOPS + 1e-4        # resting on the stops
        else:
            assert -1e-4 < z <= 0.0                          # against the track
        assert all(abs(vals[i]) < 1e-6 for i in CURRENTS)   # no voltage, no current
    finally:
        f.free()


@pytest.mark.parametrize("kw, load, contact", [
    ({}, 1.0, 2),                  # gap-length at z0 with 1 kg (+1.07 A); off -> falls onto the stops
    ({"z_ref": 5e-3}, 0.0, 1),     # gap-length at 5 mm (-0.95 A); off -> pulled to the track
])
def test_voltages_off_from_a_levitating_state(kw, load, contact):
    plant = MaglevPlant()
    d = LinearMotorDisturbance(DisturbanceParameters(load_mass=load, t_load=0.0))
    closed_loop.run(2.0, plant=plant, controller=MaglevController(P), mode=0, disturbance=d, **kw)
    # levitating at the commanded gap on the current with which four poles hold the weight
    held = equilibrium_current(P, kw.get("z_ref", P.z0), (P.m + load) * G)
    assert plant.currents[0] == pytest.approx(held, abs=0.01)
    off = PlantInputs((0.0,) * 4, d.at(2.0))
    contacts = []
    for _ in range(1000):
        plant.step(H, off)
        assert all(math.isfinite(v) for v in plant.x)
        contacts.append(plant.contact)
    first = contacts.index(contact)
    assert 0.03 < first * H < 0.15                      # the coil current decays with L/R = 11 ms
    assert contacts[-1] == contact and set(contacts) <= {0, contact}   # never the other end
    last_free = max(k for k, c in enumerate(contacts) if c == 0)
    assert (last_free - first) * H < 0.1                # a bounce or two, then at rest
    assert max(abs(i) for i in plant.currents) < 1e-6


# -- gap sensor faults, through the FMUs --------------------------------------------------------
def fault_run(fmu_dir, seconds, fault=None, noise=0.0, t_load=0.3, load=1.0, seed=0):
    """The three FMUs under the master (Gauss-Seidel, semi-zero-power, a payload at t_load), with
    ``fault`` and ``noise`` [m rms] put on the gaps the plant sends the controller.

    Returns (the master's Result, the gaps the controller was sent [m] at every row's time).
    """
    rng = np.random.default_rng(seed)
    sent = []

    def on_exchange(t, src, dst, names, values):
        if (src, dst) != ("plant", "controller"):
            return
        g = values[:4]                    # a view: changing it changes what the controller gets
        assert names[:4] == tuple(GAPS)
        if noise:
            g += noise * rng.standard_normal(4)
        if fault is not None:
            fault(t, g)
        sent.append(g.copy())

    sc = Scenario("gap sensor fault", seconds, inputs={"controller.mode": SEMI_ZERO_POWER},
                  parameters={"disturbance.load_mass": load, "disturbance.t_load": t_load})
    r = simulate(sc, fmu_dir, exchange_hook=on_exchange)
    return r, np.array(sent)


@pytest.fixture(scope="module")
def reference(fmu_dir):
    """The same run without a fault."""
    r, _ = fault_run(fmu_dir, 2.0)
    assert r["plant.contact"].max() == 0 and r["controller.sensor_fault"].max() == 0
    assert not r.logs["controller"]
    return r


def stuck(k, value=None, t0=0.2):
    """Gap sensor k reads ``value`` (default: z0, where it was) from t0 on; changes ``g`` in place."""
    def f(t, g):
        if t >= t0:
            g[k - 1] = value if value is not None else Z0
        return g
    return f


@pytest.mark.slow
@pytest.mark.parametrize("sensor, fault, what", [
    (2, stuck(2), "is stuck at 5.49 mm"),           # sticks at its last value
    (3, stuck(3, 0.0), "reads 0 mm, outside its range"),      # drops out
    (4, stuck(4, 8e-3), "jumped to 8 mm"),           # jumps to a constant
    (1, stuck(1, 12e-3), "reads 12 mm, outside its range"),  # jumps to the far rail
])
def test_a_faulty_gap_sensor_is_excluded_and_the_magnet_levitates(fmu_dir, reference, sensor, fault, what):
    r, sent = fault_run(fmu_dir, 2.0, fault)
    z, code = r["plant.z"], r["controller.sensor_fault"]
    assert r["plant.contact"].max() == 0, "the magnet touched"
    assert len(sent) == len(r["time"]) and np.isfinite(sent).all() and np.isfinite(z).all()
    # the controller was sent the fault; the plant's recorded gap stays the true one, the pole's
    # gap of the recorded pose (gap_k = z - x_k theta - y_k phi)
    assert np.all(sent[r["time"] >= 0.2 + 1e-9, sensor - 1] == fault(1.0, [None] * 4)[sensor - 1])
    x_k, y_k = P.d * S_A[sensor - 1], P.d * S_B[sensor - 1]
    true_gap = z - x_k * r["plant.theta"] - y_k * r["plant.phi"]
    assert np.abs(r[f"plant.gap{sensor}"] - true_gap).max() < 1e-15
    # detected, and said so: the output and a warning naming the sensor
    assert code[-1] == sensor
    detected = r["time"][np.argmax(code == sensor)]
    msgs = [line for line in r.logs["controller"] if f"sensor_fault = {sensor}" in line]
    assert msgs and msgs[0].startswith("[WARNING]") and what in msgs[0]
    assert f"gap{sensor} reconstructed from" in msgs[0]
    # the 1 kg payload comes at 0.3 s: the magnet follows it as without the fault
    dev = np.abs(z - reference["plant.z"])
    assert dev.max() < 0.1e-3
    assert dev[-1] < 2e-6
    if sensor == 2:    # stuck: detected once the parity residual passes 0.2 mm
        assert 0.3 < detected < 0.5
    else:              # out of range or a jump: at once
        assert detected == pytest.approx(0.201, abs=1.5e-3)


@pytest.mark.slow
def test_without_detection_a_stuck_sensor_loses_the_magnet():
    """What the detection is for: the same stuck gap2 with the monitor switched off (plain models)."""
    results = {}
    for enabled in (True, False):
        ctrl = MaglevController(P)
        ctrl.sensors.enabled = enabled
        d = LinearMotorDisturbance(DisturbanceParameters(load_mass=1.0, t_load=0.3))
        fault = stuck(2)
        r = closed_loop.run(2.0, controller=ctrl, disturbance=d, mode=SEMI_ZERO_POWER,
                            measure=lambda t, g: fault(t, list(g)))
        results[enabled] = r.contact.max()
    assert results == {True: 0, False: 2}


def test_sensor_noise_10um_rms():
    """10 um rms white noise on each gap: levitates, no false alarm, gap deviation a few um."""
    rng = np.random.default_rng(1)
    ctrl = MaglevController(P)
    d = LinearMotorDisturbance(DisturbanceParameters(load_mass=1.0, t_load=0.5))
    r = closed_loop.run(5.0, controller=ctrl, disturbance=d, mode=SEMI_ZERO_POWER,
                        measure=lambda t, g: [x + 10e-6 * rng.standard_normal() for x in g])
    after = r[r.time > 3.0 + 1e-9]                  # the last 2 s, settled on the payload
    z, cur = after.z, np.c_[after.i1, after.i2, after.i3, after.i4]
    assert r.contact.max() == 0
    assert ctrl.sensors.fault == 0 and not ctrl.sensors.drain_events()   # no false alarm
    assert z.std() < 4e-6                       # measured 2.0 um
    assert np.abs(z - z.mean()).max() < 15e-6  # measured 6.2 um
    assert np.abs(np.c_[after.theta, after.phi]).max() * P.d < 20e-6   # tilt at the poles, measured ~10 um peak
    # the 1 kg zero-power gap, as without noise: the permanent magnets alone hold m g + 1 kg g
    assert z.mean() == pytest.approx(zero_power_gap(P, (P.m + 1.0) * G), abs=5e-6)
    assert np.sqrt((cur ** 2).mean()) < 0.05    # measured 18 mA rms


@pytest.mark.slow
def test_noise_and_a_stuck_sensor(fmu_dir, reference):
    r, _ = fault_run(fmu_dir, 2.0, stuck(2), noise=10e-6)
    assert r["plant.contact"].max() == 0 and r["controller.sensor_fault"][-1] == 2
    assert np.abs(r["plant.z"] - reference["plant.z"]).max() < 0.1e-3


# -- amplifier saturation ---------------------------------------------------------------------------
def step_5_to_7(e_max, ramp=0.0, seconds=3.0):
    ctrl = MaglevController(P, e_max=e_max)
    z_ref = (lambda t: 5e-3 + 2e-3 * min(max((t - 1.0) / ramp, 0.0), 1.0)) if ramp else \
        (lambda t: 5e-3 if t < 1.0 else 7e-3)
    return closed_loop.run(seconds, plant=MaglevPlant(z_start=5e-3), controller=ctrl, mode=0, z_ref=z_ref)


def settling(r, target=7e-3, band=20e-6, t0=1.0):
    after = r.time > t0
    out = np.nonzero(np.abs(r.z[after] - target) > band)[0]
    return (r.time[after][out[-1]] - t0) if len(out) else 0.0


@pytest.mark.slow
def test_e_max_3V_step_5_to_7mm_through_the_fmus(fmu_dir):
    sc = fig19a()
    sc.parameters["controller.e_max"] = 3.0
    r = simulate(sc, fmu_dir)
    e = np.stack([r[f"controller.e{k}"] for k in range(1, 5)])
    assert np.abs(e).max() <= 3.0
    assert r["plant.contact"].max() == 0
    after = r["time"] > 1.0
    overshoot = (r["plant.z"][after].max() - 7e-3) / 2e-3
    assert overshoot < 0.10                              # measured 6.7 %, as with 24 V
    assert abs(r["plant.z"][-1] - 7e-3) < 5e-6


def test_binding_saturation_settles_without_wind_up():
    """e_max = 1.9 V binds for a few samples of the 5 -> 7 mm step (it needs 1.92 V): no wind-up."""
    free, sat = step_5_to_7(24.0), step_5_to_7(1.9)
    assert (np.abs(np.abs(sat.e1) - 1.9) < 1e-12).sum() >= 5
    assert sat.contact.max() == 0
    over_free = (free.z[free.time > 1].max() - 7e-3) / 2e-3
    over_sat = (sat.z[sat.time > 1].max() - 7e-3) / 2e-3
    assert over_sat < over_free + 0.01                   # 6.9 % against 6.7 %
    assert settling(sat) < settling(free) + 0.05         # 0.164 s against 0.160 s


def test_too_small_an_amplifier_lands_the_magnet_safely():
    """e_max = 1.8 V: 7 mm needs 1.6 V steady, the step's transient 1.92 V. The overshoot carries
    the magnet past 7.6 mm, where 1.8 V / R = 3.3 A no longer holds it: it lands on its stops,
    with the voltage at its limit and nothing running away."""
    r = step_5_to_7(1.8)
    assert r.contact[r.time < 1.0].max() == 0
    assert r.contact[-1] == 2 and r.contact.max() == 2          # on the stops, never the track
    assert np.abs(np.stack([r.e1, r.e2, r.e3, r.e4])).max() <= 1.8
    i = np.stack([r.i1, r.i2, r.i3, r.i4])
    assert np.abs(i).max() < 5.0                                # 4.5 A while falling (motional EMF)
    assert i[:, -1] == pytest.approx(1.8 / P.R)                 # at rest: e_max / R, held
    assert np.isfinite(r.z).all()


def test_the_same_small_amplifier_holds_7mm_with_a_ramped_command():
    """What the physics allows with 1.8 V: a 0.2 s ramp instead of a step keeps the voltage in."""
    r = step_5_to_7(1.8, ramp=0.2)
    assert r.contact.max() == 0
    assert np.abs(r.e1).max() < 1.8
    assert abs(r.z[-1] - 7e-3) < 1e-6
