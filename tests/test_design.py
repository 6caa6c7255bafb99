"""Kessler poles, pole placement and the observers (no FMI)."""
import numpy as np
import pytest

from maglev.analysis import closed_loop_poles
from maglev.design import (ackermann, c2d, design_dof, dof_model, kessler_coefficients,
                           kessler_poles)
from maglev.modes import GAP_LENGTH, ZERO_POWER
from maglev.parameters import MagnetParameters

P = MagnetParameters()
TS, TAU = 1e-3, 0.05


def test_kessler_canonical_form_is_a_double_pair():
    # (x^2 + 4x + 8)^2 with x = tau s (design notes): -40 +/- 40j twice at tau = 0.05 s
    a = kessler_coefficients(4, TAU)
    x4 = np.polymul([1, 4, 8], [1, 4, 8])
    # in x = tau s the coefficient of x^k is a_k / tau^k; made monic it is (x^2 + 4x + 8)^2
    in_x = a / TAU ** np.arange(5)
    np.testing.assert_allclose((in_x / in_x[4])[::-1], x4, rtol=1e-12)
    # ratios of eq. (20)
    assert a[1] / a[0] == pytest.approx(TAU)
    for k in (1, 2, 3):
        assert a[k] ** 2 / (a[k + 1] * a[k - 1]) == pytest.approx(2.0)
    poles = kessler_poles(4, TAU)
    # a double pair: roots of a polynomial with a double root are accurate to ~sqrt(eps)
    np.testing.assert_allclose(poles.real, -40.0, atol=1e-4)
    np.testing.assert_allclose(np.sort(poles.imag), [-40, -40, 40, 40], atol=1e-4)


def test_c2d_of_a_double_integrator_is_its_closed_form():
    # x'' = u with a zero-order hold: Phi = [[1, T], [0, 1]], Gam = [T^2 / 2, T]
    T = 0.37
    Phi, Gam = c2d(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), T)
    np.testing.assert_allclose(Phi, [[1.0, T], [0.0, 1.0]], rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(Gam, [[T * T / 2.0], [T]], rtol=1e-15)


def test_ackermann_places_repeated_poles():
    A, B, _, _ = dof_model(P, 0).matrices()
    Phi, Gam = c2d(A, B, TS)
    poles = np.exp(np.array([-40 + 40j, -40 - 40j, -60]) * TS)
    F = ackermann(Phi, Gam, poles)
    ev = np.linalg.eigvals(Phi - Gam @ F.reshape(1, -1))
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(poles), atol=1e-9)


@pytest.mark.parametrize("mode", [GAP_LENGTH, ZERO_POWER])
@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("gap", [4e-3, 5.49e-3, 10e-3])
def test_discrete_closed_loop_eigenvalues_are_the_kessler_poles(mode, delay, gap):
    from maglev.magnet import equilibrium_current
    model = dof_model(P, 0, gap, equilibrium_current(P, gap))
    d = design_dof(model, TS, TAU, mode, delay)
    ev = closed_loop_poles(model, d, TS, mode, delay)
    want = np.concatenate([np.exp(kessler_poles(4, TAU) * TS), np.zeros(delay)])
    # a double pole moves by ~sqrt(rounding) of the characteristic polynomial: compare in s
    s_ev = np.log(ev[np.abs(ev) > 1e-6].astype(complex)) / TS
    s_want = np.log(want[np.abs(want) > 1e-6].astype(complex)) / TS
    np.testing.assert_allclose(np.sort_complex(s_ev), np.sort_complex(s_want), atol=0.01)  # rad/s
    assert np.sum(np.abs(ev) < 1e-6) == delay


@pytest.mark.parametrize("dob", [True, False])
def test_observer_poles_are_placed_faster_than_the_controller(dob):
    model = dof_model(P, 0)
    d = design_dof(model, TS, TAU, GAP_LENGTH, 0, disturbance_observer=dob)
    Phi, M = np.array(d.Phi), np.array(d.M)
    n = Phi.shape[0]
    C = np.zeros((2, n))
    C[0, 0] = C[1, 2] = 1.0
    ev = np.linalg.eigvals(Phi - M @ C @ Phi)            # current estimator error dynamics
    s = np.sort(np.log(ev).real / TS)
    wc = abs(kessler_poles(4, TAU)[0])
    from maglev.design import OBSERVER_SPEEDS
    np.testing.assert_allclose(s, np.sort(-wc * np.array(OBSERVER_SPEEDS[:n])), rtol=1e-6)


def test_design_follows_the_parameters():
    """A user who changes m, tau or Ts gets a controller designed for them."""
    heavy = P.with_(m=9.0)
    for p, tau, ts in ((heavy, TAU, TS), (P, 0.1, TS), (P, TAU, 0.5e-3)):
        model = dof_model(p, 0)
        d = design_dof(model, ts, tau, GAP_LENGTH, 0)
        ev = closed_loop_poles(model, d, ts, GAP_LENGTH, 0)
        s = np.log(ev.astype(complex)) / ts
        np.testing.assert_allclose(np.sort(np.abs(s)), [np.sqrt(8) / tau] * 4, rtol=1e-3)
    base = design_dof(dof_model(P, 0), TS, TAU, GAP_LENGTH, 0)
    assert design_dof(dof_model(heavy, 0), TS, TAU, GAP_LENGTH, 0).Fx != base.Fx


def test_zero_power_needs_the_integral():
    with pytest.raises(ValueError, match="zero-power"):
        design_dof(dof_model(P, 0), TS, TAU, ZERO_POWER, 0, integral=False)


def _matched_distance(a, b) -> float:
    """Largest |a_k - b_pi(k)| over the best one-to-one pairing pi of two sets of poles."""
    from scipy.optimize import linear_sum_assignment
    cost = np.abs(np.subtract.outer(a, b))
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max())


def test_closed_loop_eigenvalues_are_the_requested_kessler_poles_over_random_designs():
    """Property: whatever the operating point, tau, Ts, law, delay and integral, the state
    feedback places exactly the Kessler poles it was asked for (and the delay's pole at 0).

    Tolerance 0.1 % of the poles' magnitude sqrt(8) / tau: a double pole placed in floating
    point moves by about the square root of the rounding of the characteristic polynomial
    (measured here: up to 0.02 %), and 0.1 % changes the step response invisibly.
    """
    from maglev.magnet import equilibrium_current
    rng = np.random.default_rng(2024)
    for _ in range(60):
        gap = rng.uniform(4e-3, 10e-3)
        i_op = equilibrium_current(P, gap) + rng.uniform(-1.0, 1.0)
        tau, ts = rng.uniform(0.03, 0.2), rng.uniform(0.5e-3, 2e-3)
        mode = int(rng.choice([GAP_LENGTH, ZERO_POWER]))
        delay = int(rng.integers(0, 2))
        integral = mode == ZERO_POWER or bool(rng.integers(0, 2))
        model = dof_model(P, int(rng.integers(0, 3)), gap, i_op)
        d = design_dof(model, ts, tau, mode, delay, integral=integral)
        ev = closed_loop_poles(model, d, ts, mode, delay)
        assert np.sum(np.abs(ev) < 1e-6) == delay                 # the delay state's pole at 0
        s_ev = np.log(ev[np.abs(ev) >= 1e-6].astype(complex)) / ts
        s_want = kessler_poles(4 if integral else 3, tau)
        case = dict(gap=gap, i_op=i_op, tau=tau, Ts=ts, mode=mode, delay=delay, integral=integral)
        assert len(s_ev) == len(s_want), case
        assert _matched_distance(s_ev, s_want) < 1e-3 * np.sqrt(8.0) / tau, case


def test_ackermann_refuses_an_uncontrollable_pair():
    # the second state is neither driven nor coupled: its pole cannot be moved
    A = np.array([[0.9, 0.0], [0.0, 0.5]])
    B = np.array([[1.0], [0.0]])
    with pytest.raises(ValueError, match="not controllable"):
        ackermann(A, B, [0.1, 0.2])
    # two equal modes driven alike by one input cannot be told apart
    with pytest.raises(ValueError, match="not controllable"):
        ackermann(0.9 * np.eye(2), np.array([[1.0], [1.0]]), [0.1, 0.2])
    # the plant's own pair is controllable, and the wrong number of poles is refused
    Phi, Gam = c2d(*dof_model(P, 0).matrices()[:2], TS)
    with pytest.raises(ValueError, match="3 states"):
        ackermann(Phi, Gam, [0.1, 0.2])
