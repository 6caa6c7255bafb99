"""The tunables as configuration: ``ControllerConfig``'s fields, the FMU parameters that set them
(``maglev.config.TUNING_PARAMETERS``) and what they change.

The native twin at other tunables and settings is ``tests/test_native_controller.py`` (its
``TUNED`` scenarios, sample by sample); the FMUs' refusals are ``tests/test_fmus.py`` and
``tests/test_native_fmus.py``.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from maglev.coil import CoilSettings
from maglev.config import TUNING_PARAMETERS, TUNING_PATHS, ControllerConfig
from maglev.controller import MaglevController
from maglev.design import kessler_poles
from maglev.modes import GAP_LENGTH, ZERO_POWER
from maglev.sensors import SensorSettings
from maglev.supervisor import cell_designs
from maglev.delay import TimingSettings

#: The observer's measurement: the lift (state 0) and the current deviation (state 2).
MEASURED = (0, 2)


def observer_eigenvalues(design) -> np.ndarray:
    """Eigenvalues of the observer's error dynamics, Phi - M C Phi (``maglev.design.DofDesign``:
    x_hat = x_bar + M (y - C x_bar), x_bar the prediction by Phi), sorted."""
    Phi, M = np.array(design.Phi), np.array(design.M)
    C = np.eye(Phi.shape[0])[list(MEASURED)]
    return np.sort(np.linalg.eigvals(Phi - M @ C @ Phi).real)


@pytest.mark.parametrize("observer", [1, 0])
@pytest.mark.parametrize("kind", [GAP_LENGTH, ZERO_POWER])
def test_the_observer_poles_move_to_the_speeds_set_as_fmu_parameters(observer, kind):
    """observer_speedK set as FMU parameters: each degree of freedom's observer has its poles at
    exp(-|s_K| speed_k Ts), s_K the Kessler poles of maglev.design (order 4: with the integral),
    within 1e-9 (KNV0 places them exactly up to rounding); at the default speeds they are
    elsewhere."""
    speeds = (1.5, 2.5, 3.5, 7.0, 9.0)
    values = {f"observer_speed{k + 1}": s for k, s in enumerate(speeds)}
    config = ControllerConfig.from_parameters({**values, "observer": observer, "tau": 0.06})
    assert config.observer_speeds == speeds
    n = config.observer_states
    wc = abs(kessler_poles(4, config.tau)[0])
    want = np.sort(np.exp(-wc * np.array(speeds[:n]) * config.Ts))
    default = ControllerConfig.from_parameters({"observer": observer, "tau": 0.06})
    for dof, (tuned, nominal) in enumerate(zip(cell_designs(config, (22, 0), kind),
                                               cell_designs(default, (22, 0), kind))):
        got = observer_eigenvalues(tuned)
        assert np.abs(got - want).max() < 1e-9, (dof, got, want)
        assert np.abs(observer_eigenvalues(nominal) - want).max() > 1e-3


def test_schedule_tau_and_current_limit_tau_reach_the_law():
    """schedule_tau and current_limit_tau as FMU parameters: the schedule's low-pass gain is
    1 - exp(-Ts / schedule_tau) and the limiter's rate L / current_limit_tau in the law's design."""
    config = ControllerConfig.from_parameters({"schedule_tau": 8e-3, "current_limit_tau": 5e-3})
    c = MaglevController(config)
    assert c._sched == pytest.approx(1.0 - np.exp(-config.Ts / 8e-3), rel=1e-15)
    a = config.params.L / 5e-3
    assert c.design(GAP_LENGTH).limit == pytest.approx(
        (config.params.R - a, a * config.i_min, a * config.i_max), rel=1e-15)


def test_the_estimators_are_built_with_the_configuration_s_settings():
    set_ = {"timing_margin": 0.25, "timing_persistence": 7, "sensor_parity_tol": 0.5e-3,
            "sensor_jump_tol": 0.4e-3, "coil_tolerance": 0.15, "coil_evidence": 30.0}
    config = ControllerConfig.from_parameters(set_)
    assert config.timing == TimingSettings(margin=0.25, persistence=7)
    assert config.sensors == SensorSettings(parity_tol=0.5e-3, jump_tol=0.4e-3)
    assert config.coil == CoilSettings(tolerance=(0.15, 0.15), evidence=(0.0, 30.0))
    c = MaglevController(config)
    assert c.timing.settings is config.timing and c.coil.settings is config.coil
    assert c.sensors.settings is config.sensors
    assert (c.sensors.parity_tol, c.sensors.jump_tol) == (0.5e-3, 0.4e-3)
    sensors = SensorSettings(frozen_time=0.02)
    c = MaglevController(dataclasses.replace(config, sensors=sensors))
    assert c.sensors.settings is sensors and c.sensors.n_frozen == 20
    assert config.tuning() == {**{p.name: p.default for p in TUNING_PARAMETERS}, **set_}


def test_the_estimators_settings_are_no_part_of_the_design_key_the_tunables_are():
    """Configurations that differ in the estimators' settings only share their designs (the cache
    key is design_config); a design tunable is part of the key."""
    base = ControllerConfig()
    other = dataclasses.replace(base, timing=TimingSettings(persistence=5),
                                coil=CoilSettings(evidence=(0.0, 20.0)))
    assert other != base and other.design_config == base
    assert MaglevController(other).model == MaglevController(base).model == base
    assert cell_designs(other.design_config, (22, 0), GAP_LENGTH) is \
        cell_designs(base, (22, 0), GAP_LENGTH)
    tuned = base.tuned({"observer_speed5": 7.0})
    assert tuned.design_config == tuned and tuned != base
    assert cell_designs(tuned, (22, 0), GAP_LENGTH) != cell_designs(base, (22, 0), GAP_LENGTH)


@pytest.mark.parametrize("name, value, allowed", [
    ("observer_speed3", 0.0, "(0, 50]"), ("observer_speed1", 50.5, "(0, 50]"),
    ("schedule_tau", 0.0, "(0, 1]"), ("current_limit_tau", 1.5, "(0, 1]"),
    ("timing_margin", -0.1, "[0, 0.9]"), ("timing_margin", 0.95, "[0, 0.9]"),
    ("timing_persistence", 0, "[1, 100]"),
    ("timing_persistence", 101, "[1, 100]"),
    ("sensor_parity_tol", 0.0, "(0, 0.002]"), ("sensor_jump_tol", 0.0025, "(0, 0.002]"),
    ("coil_tolerance", 0.0, "(0, 1]"), ("coil_evidence", 769.0, "[0, 768]"),
    ("coil_evidence", float("nan"), "[0, 768]")])
def test_a_tunable_out_of_its_range_is_refused_naming_it_and_its_range(name, value, allowed):
    with pytest.raises(ValueError) as err:
        ControllerConfig.from_parameters({name: value})
    assert str(err.value) == f"parameter {name} = {value!r} is out of range: allowed {allowed}"


def test_equal_observer_speeds_are_refused():
    with pytest.raises(ValueError, match="observer_speed2 = observer_speed4 = 5.5: the observer's "
                                         "poles must be distinct"):
        ControllerConfig.from_parameters({"observer_speed2": 5.5})
    with pytest.raises(ValueError, match="unknown tunable"):
        ControllerConfig().tuned({"observer_speed6": 1.0})


def _moved(p):
    """A value of tunable ``p`` inside its range and off its default."""
    if p.integer:
        return p.default + 1
    for v in (p.default * 1.03, p.default * 0.97):
        if v != p.default and p.ok(v):
            return v
    lo, hi = p.range.ends()
    return lo + 0.01 * (hi - lo)        # a default of 0 at the range's lower end


def test_every_tunable_writes_every_path_it_names():
    """tuned() writes each tunable's value at each of its paths, and nowhere else."""
    base = ControllerConfig()
    for p in TUNING_PARAMETERS:
        value = _moved(p)
        assert p.ok(value) and value != p.default, p.name
        t = base.tuned({p.name: value})
        assert t.tuning() == {**base.tuning(), p.name: value}, p.name
        changed = {f.name for f in dataclasses.fields(base) if getattr(t, f.name) != getattr(base, f.name)}
        assert changed == {path.split(".")[0].split("[")[0] for path in TUNING_PATHS[p.name]}
