"""The nonlinear plant against the paper's physics (no FMI)."""
import math

import numpy as np
import pytest

from maglev import magnet
from maglev.design import dof_model
from maglev.parameters import G, GAP_STOPS, MagnetParameters, ideal_force, K_FORCE, Z0
from maglev.disturbance import DisturbanceOutputs
from maglev.plant import LEVITATING, ON_STOPS, TOUCHING_TRACK, MaglevPlant, PlantInputs

P = MagnetParameters()


def test_calibration_follows_table1():
    # eq. (3) with Table 1 gives 115.7 N at z0 (design notes); the calibration scales it to m g
    assert ideal_force(Z0, 0.0) == pytest.approx(115.7, abs=0.05)
    assert K_FORCE == pytest.approx(P.m * G / ideal_force(Z0, 0.0), rel=1e-12)


def test_permanent_magnets_alone_hold_the_mass_at_z0():
    plant = MaglevPlant()
    assert plant.currents == pytest.approx((0.0,) * 4, abs=1e-12)
    assert plant.F_mag == pytest.approx(P.m * G, rel=1e-12)
    acc = plant.derivative(plant.x, PlantInputs())
    assert max(abs(a) for a in acc) < 1e-9
    plant.step(0.1)
    assert plant.x[0] == pytest.approx(Z0, abs=1e-12)


def _vertical_state(plant, gap, rate, current):
    x = [gap, 0.0, 0.0, rate, 0.0, 0.0]
    x += [magnet.flux_from_current(plant.p, current, gap)] * 4
    return x


def test_numerical_linearisation_matches_eq12():
    """Jacobian of the nonlinear plant in the paper's coordinates (lift, lift rate, i) vs eq. (12)."""
    plant = MaglevPlant()
    p = plant.p

    def f(xp, e=0.0):
        lift, rate, i = xp
        x = _vertical_state(plant, p.z0 - lift, -rate, i)
        dx = plant.derivative(x, PlantInputs(e=(e,) * 4))
        gap = x[0]
        # d i / dt from d lambda / dt and the motion: i = lambda (g + l) / fl - E / N
        di = (dx[6] * (gap + p.l_PM) + x[6] * dx[0]) / p.flux_constant
        return np.array([-dx[0], -dx[3], di])

    eps = np.array([1e-7, 1e-5, 1e-4])
    A = np.column_stack([(f(np.eye(3)[k] * eps[k]) - f(-np.eye(3)[k] * eps[k])) / (2 * eps[k]) for k in range(3)])
    B = (f(np.zeros(3), 1e-3) - f(np.zeros(3), -1e-3)) / 2e-3
    A12, B12, _, _ = dof_model(p, 0).matrices()
    # entries of eq. (12): K_A/m, K_B/m, -K_A/K_B, -R/L, 1 and 1/L
    mask = A12 != 0
    np.testing.assert_allclose(A[mask], A12[mask], rtol=0.01)
    assert np.abs(A[~mask]).max() < 1e-6 * np.abs(A12).max()
    np.testing.assert_allclose(B, B12[:, 0], rtol=0.01, atol=1e-9)


def test_tilt_linearisation_has_the_vertical_form_with_J_over_d2():
    plant = MaglevPlant()
    p = plant.p
    th = 1e-5
    x = list(plant.x)
    x[1] = th
    # the same (zero) currents at the tilted gaps: eq. (12)'s state is (lift, rate, current)
    gaps = [p.z0 - p.d * sa * th for sa in (-1, 1, 1, -1)]
    x[6:] = [magnet.flux_from_current(p, 0.0, g) for g in gaps]
    acc = plant.derivative(x, PlantInputs())[4]
    # lift of the alpha degree of freedom is d theta: (d theta)'' = K_A / (J/d^2) * d theta
    KA = dof_model(p, 1).K_A
    assert p.d * acc == pytest.approx(KA / (p.J_alpha / p.d ** 2) * p.d * th, rel=0.01)


def test_result_does_not_depend_on_how_a_master_splits_time():
    u = PlantInputs(e=(0.3, -0.2, 0.1, 0.05), disturbance=DisturbanceOutputs(F_z=2.0))
    results = []
    for n in (1, 10, 20, 7):
        plant = MaglevPlant(z_start=5.2e-3)
        for _ in range(n):
            plant.step(0.01 / n, u)
        results.append(np.array(plant.gaps + plant.currents))
    for r in results[1:]:
        np.testing.assert_allclose(r[:4], results[0][:4], atol=1e-9)    # 1 nm
        np.testing.assert_allclose(r[4:], results[0][4:], atol=1e-6)    # 1 uA
    # with the same sub-steps the result is the same to the last bit
    a, b = MaglevPlant(), MaglevPlant()
    a.step(2e-3, u)
    b.step(1e-3, u)
    b.step(1e-3, u)
    assert a.x == b.x


def test_payload_weight_and_torque():
    plant = MaglevPlant()
    d = plant.p.d
    dx = plant.derivative(plant.x, PlantInputs(disturbance=DisturbanceOutputs(m_load=1.0, x_load=-d)))
    # at rest and balanced, the payload's weight accelerates the gap and tilts poles 1 and 4 down
    assert dx[3] > 0
    # its torque m g d about alpha over the total inertia turns theta positive (poles 1,4 go down)
    assert dx[4] > 0
    # a centred payload: pure vertical acceleration m_l g / (m + m_l)
    dx = plant.derivative(plant.x, PlantInputs(disturbance=DisturbanceOutputs(m_load=1.0)))
    assert dx[3] == pytest.approx(G * 1.0 / (plant.p.m + 1.0), rel=1e-9)
    assert dx[4] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("volts, expected", [(+5.0, TOUCHING_TRACK), (-5.0, ON_STOPS)])
def test_contacts_are_states_not_failures(volts, expected):
    plant = MaglevPlant()
    for _ in range(2000):
        plant.step(1e-3, PlantInputs(e=(volts,) * 4))
        assert all(math.isfinite(v) for v in plant.x)
    assert plant.contact == expected
    gaps = plant.gaps
    if expected == TOUCHING_TRACK:
        assert min(gaps) > -0.5e-3          # the contact holds it at the track
    else:
        assert max(gaps) < GAP_STOPS + 0.5e-3
    assert MaglevPlant().contact == LEVITATING


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="parameter m = 0"):
        MaglevPlant(MagnetParameters(m=0.0))
    with pytest.raises(ValueError, match="z_start"):
        MaglevPlant(z_start=0.02)
    with pytest.raises(ValueError, match="pm_scale2"):
        MaglevPlant(pm_scale=(1.0, -1.0, 1.0, 1.0))


def _edges(p):
    """(just outside, just inside) each constant end of p's range."""
    lo, hi = p.range.ends()
    out_lo = math.nextafter(lo, -math.inf) if p.range.lo_inclusive else lo
    out_hi = math.nextafter(hi, math.inf) if p.range.hi_inclusive else hi
    return [(out_lo, math.nextafter(out_lo, math.inf)), (out_hi, math.nextafter(out_hi, -math.inf))]


def test_magnet_parameters_are_declared_once_with_unit_range_and_description():
    """The dataclass's fields are the metadata table's parameters, with the same defaults;
    the docstring lists each with its unit and range; PARAMETER_INFO is a view of them."""
    import dataclasses

    from maglev.parameters import MAGNET_PARAMETERS, PARAMETER_INFO

    fields = dataclasses.fields(MagnetParameters)
    assert [f.name for f in fields] == MAGNET_PARAMETERS.names() == list(PARAMETER_INFO)
    doc = " ".join(MagnetParameters.__doc__.split())
    for f in fields:
        p = MAGNET_PARAMETERS[f.name]
        assert f.default == p.default and p.unit and p.description and p.range is not None
        assert PARAMETER_INFO[f.name] == (p.unit, p.description)
        assert f"{f.name} : float" in doc and f"allowed {p.allowed()}" in doc


def test_each_plant_range_check_refuses_just_outside_and_accepts_just_inside():
    """MagnetParameters.validate and the plant's own checks (pm_scale, z_start, h_max) follow the
    declared ranges to the last bit, with messages naming the parameter and its range."""
    from maglev.parameters import MAGNET_PARAMETERS, PLANT_PARAMETERS

    def make(name, value):
        if name in MAGNET_PARAMETERS:
            return MagnetParameters(**{name: value}).validate()
        if name.startswith("pm_scale"):
            k = int(name[-1]) - 1
            return MaglevPlant(pm_scale=[value if j == k else 1.0 for j in range(4)])
        return MaglevPlant(**{name: value})

    for p in (*MAGNET_PARAMETERS, *PLANT_PARAMETERS):
        for outside, inside in _edges(p):
            make(p.name, inside)
            with pytest.raises(ValueError) as err:
                make(p.name, outside)
            assert str(err.value) == (f"parameter {p.name} = {outside!r} is out of range: "
                                      f"allowed {p.allowed()}")


def test_check_range_keeps_its_signature():
    from maglev.parameters import check, check_range

    check_range("x", 1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match=r"parameter x = 0.0 is out of range: allowed \(0, 1\]"):
        check_range("x", 0.0, 0.0, 1.0)
    check_range("x", 0.0, 0.0, 1.0, lo_inclusive=True)
    # the single check of the tables, with an end that depends on another parameter
    check("tau", 0.0101, {"Ts": 1e-3})
    with pytest.raises(ValueError, match=r"parameter tau = 0.01 is out of range: allowed \(0.01, 10\]"):
        check("tau", 0.01, {"Ts": 1e-3})
    with pytest.raises(ValueError, match=r"allowed \(-1.488, 0\]"):
        check("i_min", -2.0, {"E_PM": 148.8, "N": 100.0})
