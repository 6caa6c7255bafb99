"""The disturbance model: every part off by default, each part as specified (no FMI)."""

import numpy as np
import pytest

from maglev.disturbance import DisturbanceOutputs, DisturbanceParameters, LinearMotorDisturbance

from range_probes import probes


def test_everything_defaults_to_no_disturbance():
    d = LinearMotorDisturbance()
    for t in np.linspace(0.0, 100.0, 37):
        assert d.at(t) == DisturbanceOutputs()


def test_step_sine_and_payload():
    d = LinearMotorDisturbance(DisturbanceParameters(F_step=20.0, t_step=1.0, F_amp=3.0, f_dist=2.0,
                                                     t_periodic=2.0, load_mass=0.4, load_x=-0.075,
                                                     t_load=3.0, t_unload=5.0))
    assert d.at(0.999).F_z == 0.0 and d.at(1.0).F_z == 20.0
    assert d.at(2.125).F_z == pytest.approx(20.0 + 3.0)        # a quarter period of 2 Hz
    assert d.at(4.0).m_load == 0.4 and d.at(4.0).x_load == -0.075
    assert d.at(2.9).m_load == 0.0 and d.at(5.0).m_load == 0.0
    never = LinearMotorDisturbance(DisturbanceParameters(load_mass=1.0, t_load=1.0, t_unload=-1.0))
    assert never.at(1e6).m_load == 1.0


def test_slot_ripple_frequency_is_speed_over_slot_pitch():
    p = DisturbanceParameters(speed=0.1, slot_pitch=0.025, F_slot=4.0)   # 4 Hz
    d = LinearMotorDisturbance(p)
    t = np.arange(0.0, 5.0, 1e-3)
    fz = np.array([d.at(tt).F_z for tt in t])
    spectrum = np.abs(np.fft.rfft(fz))
    freqs = np.fft.rfftfreq(len(t), 1e-3)
    assert freqs[np.argmax(spectrum)] == pytest.approx(p.speed / p.slot_pitch, abs=0.25)
    # F_slot is the whole magnet's force amplitude (sampled at 1 ms, a 4 Hz sine's peak is
    # missed by at most 1 - cos(2 pi 4 Hz 0.5 ms) = 8e-5), and there is no torque
    assert np.abs(fz).max() <= p.F_slot + 1e-12
    assert np.abs(fz).max() >= p.F_slot * (1.0 - 1e-4)
    assert all(d.at(tt).T_alpha == 0.0 for tt in t[:300])


@pytest.mark.parametrize("pitch", [0.02, 0.025, 0.06])
def test_ripple_amplitudes_are_the_whole_magnets_at_any_pitch(pitch):
    """F_slot and F_armature are what the magnet as a whole feels: at the default slot pitch
    0.02 m (front and rear poles 0.15 m apart, 7.5 pitches: in antiphase, which gave a zero
    force before) the force amplitude is F_slot, and F_armature = 10 N gives 10 N (not 7.07 N);
    T_slot and T_armature are the torque amplitudes."""
    speed = 0.1
    slot = DisturbanceParameters(speed=speed, slot_pitch=pitch, F_slot=4.0, T_slot=0.3)
    quarter = pitch / speed / 4.0              # sin(2 pi s / pitch) = 1
    out = LinearMotorDisturbance(slot).at(quarter)
    assert out.F_z == pytest.approx(4.0, rel=1e-12) and out.T_alpha == pytest.approx(0.3, rel=1e-12)
    arm = DisturbanceParameters(speed=speed, pole_pitch=pitch, F_armature=10.0, T_armature=-0.2)
    quarter = 2.0 * pitch / speed / 4.0        # sin(pi s / pole_pitch) = 1
    out = LinearMotorDisturbance(arm).at(quarter)
    assert out.F_z == pytest.approx(10.0, rel=1e-12) and out.T_alpha == pytest.approx(-0.2, rel=1e-12)


@pytest.mark.parametrize("t_load, t_unload", [(3.0, 2.0), (3.0, 3.0), (3.0, 0.0)])
def test_a_payload_taken_off_before_it_is_put_on_is_refused(t_load, t_unload):
    with pytest.raises(ValueError, match=r"t_unload = .* and t_load = .* contradict each other"):
        LinearMotorDisturbance(DisturbanceParameters(load_mass=1.0, t_load=t_load, t_unload=t_unload))
    # never taken off, or after: fine
    LinearMotorDisturbance(DisturbanceParameters(load_mass=1.0, t_load=t_load, t_unload=-1.0))
    LinearMotorDisturbance(DisturbanceParameters(load_mass=1.0, t_load=t_load, t_unload=t_load + 0.5))


def test_stator_forces_start_with_the_mover():
    d = LinearMotorDisturbance(DisturbanceParameters(speed=0.2, F_slot=2.0, F_armature=3.0, t_motor=2.0))
    assert d.at(1.9).F_z == 0.0 and d.at(1.9).T_alpha == 0.0
    assert any(d.at(t).F_z != 0.0 for t in np.linspace(2.01, 2.5, 20))


@pytest.mark.parametrize("name, value", [("f_dist", -1.0), ("slot_pitch", 0.0), ("load_mass", -1.0),
                                         ("t_step", float("nan"))])
def test_bad_parameters_are_named(name, value):
    with pytest.raises(ValueError, match=name):
        LinearMotorDisturbance(DisturbanceParameters(**{name: value}))


def test_every_parameter_is_declared_once_with_unit_range_and_description():
    """The dataclass's fields are the metadata table's parameters, with the same defaults;
    the docstring lists each with its unit and range."""
    import dataclasses

    from maglev.disturbance import DISTURBANCE_PARAMETERS

    fields = dataclasses.fields(DisturbanceParameters)
    assert [f.name for f in fields] == DISTURBANCE_PARAMETERS.names()
    for f in fields:
        p = DISTURBANCE_PARAMETERS[f.name]
        assert f.default == p.default and p.unit and p.description and p.range is not None
        assert f"{f.name} : float" in DisturbanceParameters.__doc__
        assert f"allowed {p.allowed()}" in " ".join(DisturbanceParameters.__doc__.split())


def test_each_range_check_refuses_just_outside_and_accepts_just_inside():
    from maglev.disturbance import DISTURBANCE_PARAMETERS

    for p in DISTURBANCE_PARAMETERS:
        assert len(probes(p)) == 4      # both ends constant
        for value, inside in probes(p):
            if inside:
                LinearMotorDisturbance(DisturbanceParameters(**{p.name: value}))
                continue
            with pytest.raises(ValueError) as err:
                LinearMotorDisturbance(DisturbanceParameters(**{p.name: value}))
            assert str(err.value) == (f"parameter {p.name} = {value!r} is out of range: "
                                      f"allowed {p.allowed()}")
