"""The discrete controller in closed loop with the nonlinear plant (plain models, no FMI).

Tolerances: a steady current is "zero" below 1 mA (0.05 % of the 2.3 A that
20 N asks of K_B = 8.83 N/A); a steady gap error is "none" below 1 um (0.02 % of
the gap, far below the gap sensors' resolution).
"""
import numpy as np
import pytest

from maglev.closed_loop import run
from maglev.controller import MaglevController
from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
from maglev.magnet import zero_power_gap
from maglev.parameters import G, MagnetParameters
from maglev.plant import MaglevPlant
from maglev.timing import DELAY_STEPS, ORDERS
from range_probes import probes

P = MagnetParameters()
I_TOL, GAP_TOL = 1e-3, 1e-6


def disturbance(**kw):
    return LinearMotorDisturbance(DisturbanceParameters(**kw))


def overshoot(z, start, target):
    excess = (z - target) if target > start else (target - z)
    return excess.max() / abs(target - start)


def test_zero_power_20N_step_drives_the_current_to_zero_and_lowers_the_gap():
    r = run(3.0, mode=1, disturbance=disturbance(F_step=20.0, t_step=1.0))
    tail = r[r.time > 2.5]
    assert np.abs(np.c_[tail.i1, tail.i2, tail.i3, tail.i4]).max() < I_TOL
    # the permanent magnets alone now hold m g + 20 N: an independent closed form
    assert tail.z[-1] == pytest.approx(zero_power_gap(P, P.m * G + 20.0), abs=GAP_TOL)
    assert tail.z[-1] < P.z0 - 0.8e-3
    assert r.Fd_hat[-1] == pytest.approx(20.0, abs=0.2)


def test_gap_length_1kg_payload_leaves_no_steady_gap_error():
    r = run(3.0, mode=0, disturbance=disturbance(load_mass=1.0, t_load=1.0))
    assert abs(r.z[-1] - P.z0) < GAP_TOL
    assert np.abs(r.z[r.time > 1.0] - P.z0).max() > 0.1e-3    # it was disturbed
    # the coils now carry the payload: 4 poles' force increase = its weight
    assert np.mean([r.i1[-1], r.i2[-1], r.i3[-1], r.i4[-1]]) > 0.9 * G / 8.83


@pytest.mark.parametrize("target", [4.0e-3, 5.0e-3, 7.0e-3, 8.5e-3, 10.0e-3])
def test_holds_any_gap_command_from_4_to_10mm(target):
    r = run(1.6, z_ref=lambda t: P.z0 if t < 0.3 else target)
    after = r.z[r.time > 0.3]
    assert overshoot(after, P.z0, target) < 0.10
    assert abs(r.z[-1] - target) < GAP_TOL


@pytest.mark.parametrize("start, target", [(5e-3, 7e-3), (7e-3, 5e-3), (4e-3, 10e-3), (10e-3, 4e-3)])
def test_steps_settle_with_less_than_10_percent_overshoot(start, target):
    r = run(2.0, z_ref=lambda t: start if t < 0.8 else target)
    after = r.z[r.time > 0.8]
    assert overshoot(after, start, target) < 0.10
    assert abs(r.z[-1] - target) < GAP_TOL


@pytest.mark.parametrize("order", ORDERS)
def test_levitates_under_both_timings(order):
    """Jacobi: the plant gets each voltage one step late, design told so (delay_steps = 1)."""
    c = MaglevController(delay_steps=DELAY_STEPS[order])
    r = run(2.0, controller=c, order=order, z_ref=lambda t: 5e-3 if t < 0.8 else 7e-3)
    assert overshoot(r.z[r.time > 0.8], 5e-3, 7e-3) < 0.10
    assert abs(r.z[-1] - 7e-3) < GAP_TOL
    assert r.contact.max() == 0


def test_voltage_limit_is_respected_without_wind_up():
    load = dict(load_mass=1.0, t_load=0.5)
    free = run(3.0, disturbance=disturbance(**load))
    peak = np.abs(np.c_[free.e1, free.e2, free.e3, free.e4]).max()
    steady = P.R * G / 8.83              # the voltage that holds the payload's current
    e_max = 0.9 * peak                   # binds in the transient, holds the steady state
    assert e_max > 1.5 * steady
    r = run(3.0, controller=MaglevController(e_max=e_max), disturbance=disturbance(**load))
    e = np.abs(np.c_[r.e1, r.e2, r.e3, r.e4])
    assert e.max() <= e_max + 1e-12
    assert (e >= e_max - 1e-9).sum() > 5              # it did saturate
    assert abs(r.z[-1] - P.z0) < GAP_TOL              # and recovered
    # No wind-up: out of saturation the limited loop behaves as the free one. Its largest
    # excursion stays within 10 % of the free loop's (measured: +7 %), and on the way back it
    # crosses z0 by no more than the free loop's Kessler response does (measured: 0.05 mm
    # against 0.08 mm); an integrator that wound up while the voltage was limited carries its
    # surplus into a larger crossing (without back-calculation: 0.21 mm).
    dz, dz_free = r.z[r.time > 0.5] - P.z0, free.z[free.time > 0.5] - P.z0
    assert dz.max() < 1.10 * dz_free.max()
    crossing = -dz[dz.argmax():].min()
    assert crossing <= -dz_free[dz_free.argmax():].min()


def test_current_commands_stay_above_the_flux_reversal():
    c = MaglevController()
    r = run(2.0, controller=c, z_ref=lambda t: 10e-3 if t < 0.8 else 4e-3)
    i = np.c_[r.i1, r.i2, r.i3, r.i4]
    assert i.min() > -P.E_PM / P.N          # -14.9 A: a pole's flux reverses there
    assert i.min() >= c.config.i_min - 0.2          # the limiter's own bound, with the coil's lag


def test_mode_changes_do_not_jump_the_voltages():
    modes = lambda t: 0 if t < 1 else (1 if t < 2 else (2 if t < 3 else 0))
    r = run(4.0, mode=modes, disturbance=disturbance(F_step=10.0, t_step=0.5))
    de = np.abs(np.diff(np.c_[r.e1, r.e2, r.e3, r.e4], axis=0))
    for t_switch in (1.0, 2.0, 3.0):
        k = int(round(t_switch / 1e-3))
        assert de[k - 2:k + 3].max() < 0.05       # V, against a 24 V amplifier
    assert r.contact.max() == 0


def test_semi_zero_power_current_decays_to_zero_slowly():
    r = run(8.0, mode=2, disturbance=disturbance(F_step=20.0, t_step=1.0))
    iz = (r.i1 + r.i2 + r.i3 + r.i4) / 4
    assert abs(iz[r.time >= 2.0][0]) > 0.02          # still decaying a second after the step
    assert np.abs(iz[r.time > 7.0]).max() < I_TOL     # and gone in the end
    assert r.z[-1] == pytest.approx(zero_power_gap(P, P.m * G + 20.0), abs=GAP_TOL)


def test_semi_zero_power_balances_an_unbalanced_payload_by_tilting():
    """Fig. 21: 0.4 kg at the midpoint of poles 1 and 4; poles 2 and 3 keep their gaps."""
    r = run(6.0, mode=2, disturbance=disturbance(load_mass=0.4, load_x=-P.d, t_load=0.5))
    end = r[-1]
    assert end.gap1 < P.z0 - 0.2e-3 and end.gap4 < P.z0 - 0.2e-3
    assert abs(end.gap2 - P.z0) < 0.02e-3 and abs(end.gap3 - P.z0) < 0.02e-3
    assert max(abs(end.i1), abs(end.i2), abs(end.i3), abs(end.i4)) < I_TOL


def test_without_integral_a_load_leaves_a_gap_error():
    r = run(3.0, controller=MaglevController(integral=False), disturbance=disturbance(load_mass=1.0, t_load=1.0))
    assert abs(r.z[-1] - P.z0) > 0.1e-3


def test_controller_rejects_bad_parameters_by_name():
    for kw, name in ((dict(Ts=-1e-3), "Ts"), (dict(fc=-0.1), "fc"), (dict(tau=0.0), "tau"),
                     (dict(delay_steps=2), "delay_steps"), (dict(i_min=-20.0), "i_min")):
        with pytest.raises(ValueError, match=name):
            MaglevController(**kw)
    with pytest.raises(ValueError, match=r"step size 0\.006 s is not served.*Ts = 0\.001 s"):
        MaglevController().step(6e-3, (P.z0,) * 4, (0.0,) * 4, P.z0, 0)


def test_state_round_trip_is_exact():
    plant, c = MaglevPlant(), MaglevController()
    r1 = run(0.3, plant=plant, controller=c, mode=2, disturbance=disturbance(F_step=5.0))
    saved_c, saved_p = c.get_state(), plant.get_state()
    a = run(0.2, plant=plant, controller=c, mode=2, disturbance=disturbance(F_step=5.0))
    c.set_state(saved_c)
    plant.set_state(saved_p)
    b = run(0.2, plant=plant, controller=c, mode=2, disturbance=disturbance(F_step=5.0))
    assert np.array_equal(np.asarray(a.tolist()), np.asarray(b.tolist()))


def _immutable(value) -> bool:
    if value is None or type(value) in (bool, int, float):
        return True
    return type(value) is tuple and all(_immutable(v) for v in value)


def test_state_holds_only_immutable_values_so_its_copy_is_exact():
    """get_state copies the fields of ControllerState (the supervisor's) and of its LawState (the
    law's) only: that is a copy of it all only while every value is immutable (a list in it would
    be shared by the copy and changed under it)."""
    from dataclasses import fields
    c = MaglevController()
    run(0.3, controller=c, mode=2, disturbance=disturbance(F_step=5.0, load_mass=0.4, load_x=-P.d))
    own, _, timing_state, coil_state = c.get_state()
    for part, name in ((own, "ControllerState"), (own.law, "LawState")):
        for f in fields(part):
            if part is own and f.name == "law":
                continue
            value = getattr(part, f.name)
            assert _immutable(value), f"{name}.{f.name} = {value!r}"
    assert _immutable(timing_state), f"DelayEstimator state {timing_state!r}"
    assert _immutable(coil_state), f"CoilEstimator state {coil_state!r}"
    assert own == c.state and own is not c.state and own.law is not c.state.law


def test_config_from_fmu_parameters_is_the_keyword_construction():
    from maglev.controller import ControllerConfig, default_i_min
    values = dict(Ts=0.5e-3, tau=0.08, fc=1.0, e_max=12.0, delay_steps=1, observer=0, integral=0,
                  z_min=4.5e-3, z_max=9e-3, i_max=10.0, gap_sensor_min=3e-3, gap_sensor_max=11e-3,
                  m=7.0, R=0.6)
    cfg = ControllerConfig.from_parameters(values)
    want = ControllerConfig(P.with_(m=7.0, R=0.6), Ts=0.5e-3, tau=0.08, fc=1.0, e_max=12.0,
                            delay_steps=1, disturbance_observer=False, integral=False, z_min=4.5e-3,
                            z_max=9e-3, i_max=10.0, gap_sensor_min=3e-3, gap_sensor_max=11e-3)
    assert cfg == want and hash(cfg) == hash(want)
    assert cfg.i_min == default_i_min(cfg.params) == 0.8 * -cfg.params.E_PM / cfg.params.N
    # the controller builds its sensor monitor from the configuration
    c = MaglevController(cfg)
    assert (c.sensors.lo, c.sensors.hi) == (3e-3, 11e-3)
    assert (c.sensors.i_min, c.sensors.i_max) == (cfg.i_min, 10.0)
    for bad, name in ((dict(observer=2), "observer"), (dict(integral=0.5), "integral"),
                      (dict(gap_sensor_min=5e-3, gap_sensor_max=4e-3), "gap_sensor_min"),
                      (dict(z_ref=5e-3), "z_ref"), (dict(m=-1.0), "m")):
        with pytest.raises(ValueError, match=name):
            ControllerConfig.from_parameters(bad)
    with pytest.raises(TypeError):
        MaglevController(cfg, Ts=1e-3)


def test_each_setting_check_is_the_declared_range_to_the_last_bit():
    """ControllerConfig checks every setting against CONTROLLER_PARAMETERS (and every tunable
    against TUNING_PARAMETERS): the value next to
    each end on the outside is refused with the metadata's message (the gap sensors' pair
    with its own), the next one inside not refused for its own range; dependent ends (tau > 10 Ts, fc <= 0.5 / Ts,
    z_max > z_min, i_min > -E_PM / N, the sensors' order) at the other settings' defaults."""
    from maglev.config import TUNING_PARAMETERS
    from maglev.controller import ControllerConfig
    from maglev.parameters import CONTROLLER_PARAMETERS

    values = {**CONTROLLER_PARAMETERS.defaults(), "E_PM": P.E_PM, "N": P.N}
    probed = 0
    for p in CONTROLLER_PARAMETERS + TUNING_PARAMETERS:
        for value, inside in probes(p, values):
            if inside:      # not refused for its own range (Ts at 10 ms refuses tau = 0.05 s)
                try:
                    ControllerConfig.from_parameters({p.name: value})
                except ValueError as err:
                    assert not str(err).startswith(f"parameter {p.name} ="), err
                continue
            with pytest.raises(ValueError) as err:
                ControllerConfig.from_parameters({p.name: value})
            probed += 1
            if p.name.startswith("gap_sensor_"):
                assert str(err.value).startswith("parameters gap_sensor_min = ")
            else:
                assert str(err.value) == (f"parameter {p.name} = {value!r} is out of range: "
                                          f"allowed {p.allowed(values)}")
    # gap_sensor_max has no upper end
    assert probed >= 2 * len(CONTROLLER_PARAMETERS + TUNING_PARAMETERS) - 1


def test_gain_schedule_rule():
    from maglev.controller import (CELL_CURRENT, CELL_GAP, HYSTERESIS, cell_centre,
                                   schedule_cell, within_cell)
    cell = schedule_cell(5.49e-3, 0.1, -11.9, 15.0)
    assert cell_centre(cell) == pytest.approx((5.5e-3, 0.0))
    # hysteresis: the cell is kept up to HYSTERESIS cell widths from its centre, beyond a cell's half
    assert within_cell(cell, 5.5e-3 + 0.99 * HYSTERESIS * CELL_GAP, 0.0)
    assert not within_cell(cell, 5.5e-3 + 1.01 * HYSTERESIS * CELL_GAP, 0.0)
    assert not within_cell(cell, 5.5e-3, -1.01 * HYSTERESIS * CELL_CURRENT)
    assert not within_cell(cell, float("nan"), 0.0)
    # beyond the grid and the current limits: the nearest cell
    assert cell_centre(schedule_cell(20e-3, 40.0, -11.9, 15.0)) == pytest.approx((11e-3, 15.0))
    assert cell_centre(schedule_cell(0.0, -40.0, -11.9, 15.0)) == pytest.approx((3e-3, -12.0))
