"""The nonlinear plant against the paper's physics (no FMI)."""
import math

import numpy as np
import pytest

from maglev import magnet
from maglev.design import dof_model
from maglev.parameters import G, GAP_STOPS, MagnetParameters, ideal_force, K_FORCE, Z0
from maglev.disturbance import DisturbanceOutputs
from maglev.plant import LEVITATING, ON_STOPS, TOUCHING_TRACK, MaglevPlant, PlantInputs

from range_probes import probes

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
        assert len(probes(p)) == 4      # both ends constant
        for value, inside in probes(p):
            if inside:
                make(p.name, value)
                continue
            with pytest.raises(ValueError) as err:
                make(p.name, value)
            assert str(err.value) == (f"parameter {p.name} = {value!r} is out of range: "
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


# -- the leakage part of the coils' inductance (plant parameter leakage) -------------------------
@pytest.mark.parametrize("leak", [0.3, 0.6])
def test_leakage_links_the_coil_carries_no_force_and_keeps_L_at_z0(leak):
    """With a leakage part l of L (maglev.magnet): at a given gap and current the force is the
    one without leakage (the leakage path is in parallel with the gap, fed by the coil alone);
    d lambda / d i at z0 is Table 1's L; d lambda / d gap at a constant current is (1 - l) of
    the one without leakage; the current read back from the flux is the one put in."""
    plant = MaglevPlant(leakage=leak)
    for gap, current in ((Z0, 0.0), (4.5e-3, 1.3), (7e-3, -2.0)):
        lam = magnet.flux_from_current(P, current, gap, 1.0, leak)
        assert magnet.current_from_flux(P, lam, gap, 1.0, leak) == pytest.approx(current, abs=1e-12)
        plant.x = [gap, 0.0, 0.0, 0.0, 0.0, 0.0] + [lam] * 4
        assert plant.currents == pytest.approx((current,) * 4, abs=1e-12)
        assert plant.forces == pytest.approx((magnet.pole_force(P, gap, current),) * 4, rel=1e-12)
        dg, di = 1e-7, 1e-5
        motional = (magnet.flux_from_current(P, current, gap + dg, 1.0, leak)
                    - magnet.flux_from_current(P, current, gap - dg, 1.0, leak)) / (2 * dg)
        motional0 = (magnet.flux_from_current(P, current, gap + dg)
                     - magnet.flux_from_current(P, current, gap - dg)) / (2 * dg)
        assert motional == pytest.approx((1.0 - leak) * motional0, rel=1e-6)
    L_z0 = (magnet.flux_from_current(P, di, Z0, 1.0, leak)
            - magnet.flux_from_current(P, -di, Z0, 1.0, leak)) / (2 * di)
    assert L_z0 == pytest.approx(P.L, rel=1e-9)
    # the magnet at rest at z0 with zero current, as without leakage
    acc = MaglevPlant(leakage=leak).derivative(MaglevPlant(leakage=leak).x, PlantInputs())
    assert max(abs(a) for a in acc) < 1e-9


def test_leakage_changes_the_coils_response_to_motion_only():
    """Coil voltages held, the magnet let go from 6 mm: with leakage the currents differ (the
    motional back-EMF is smaller) while at a fixed pose the current's response to a voltage is
    the same at z0 (the whole L links the coil there)."""
    u = PlantInputs((0.5,) * 4)
    a, b = MaglevPlant(z_start=6e-3), MaglevPlant(z_start=6e-3, leakage=0.5)
    a.step(0.02, u)
    b.step(0.02, u)
    assert abs(a.currents[0] - b.currents[0]) > 1e-3
    # d i / d t at z0, at rest: e / L with or without leakage (over 1 us the magnet barely moves)
    for leak in (0.0, 0.5):
        pl = MaglevPlant(leakage=leak)
        pl.step(1e-6, u)
        assert pl.currents[0] / 1e-6 == pytest.approx(0.5 / P.L, rel=1e-3)
