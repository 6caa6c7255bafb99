"""A host whose step varies: designs at the nodes of the design grid, interpolated between them.

``maglev.timing.design_nodes`` and ``maglev.interpolation.interpolate_dofs`` (the C:
``mgl_design_nodes``, ``mgl_interpolate_dof``). What the interpolation may lose is checked on
the whole sampled loop (``maglev.analysis.sampled_loop_poles``: plant, observer, state feedback and
integral), against the design made exactly for the period.
"""
from __future__ import annotations

import random
from functools import lru_cache

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from maglev import supervisor, timing
from maglev.closed_loop import run
from maglev.config import ControllerConfig
from maglev.controller import MaglevController
from maglev.analysis import sampled_loop_poles
from maglev.design import OBSERVER_SPEEDS, design_dof, dof_model, kessler_poles
from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
from maglev.interpolation import flatten_dof, interpolate_dofs
from maglev.modes import GAP_LENGTH, ZERO_POWER

CONFIG = ControllerConfig()
TS = CONFIG.Ts
H_MIN, H_MAX = CONFIG.served_steps

#: Largest distance of an eigenvalue of the interpolated design's sampled loop from the matched
#: one of the exact design's: for steps within Ts / 2 .. 2 Ts, and anywhere in the served range
#: (the observer's five poles lie close together, so a gain error e moves them by about
#: sqrt(e); the controller's dominant pair moves far less).
EIG_TOL_NEAR_TS = 0.01
EIG_TOL = 0.08
#: How much slower the interpolated loop's slowest mode may decay than the exact one's: its rate
#: -ln(spectral radius) / h at least (1 - DECAY_TOL) of the exact loop's.
DECAY_TOL = 0.01


@lru_cache(maxsize=None)
def _exact(dof: int, g_op: float, kind: int, delay: int, h: float):
    model = dof_model(CONFIG.params, dof, g_op, 0.0)
    return model, design_dof(model, h, CONFIG.tau, kind, delay, True, True, CONFIG.observer_speeds)


def _interpolated(dof, g_op, kind, delay, h):
    nodes, weights = timing.design_nodes(h, TS, H_MIN, H_MAX)
    stacks = [np.array(flatten_dof(_exact(dof, g_op, kind, delay, t)[1])) for t in nodes]
    return interpolate_dofs(stacks, weights, [_exact(dof, g_op, kind, delay, nodes[0])[1]])[0]


def _matched_distance(a, b) -> float:
    cost = np.abs(a[:, None] - b[None, :])
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())


def _between_nodes(lo, hi, n):
    """n periods of ``design_period`` between lo and hi [s] that are no nodes."""
    out = []
    for h in np.geomspace(lo, hi, n):
        h = timing.design_period(float(h), TS, H_MIN, H_MAX)
        if timing.design_nodes(h, TS, H_MIN, H_MAX) is not None:
            out.append(h)
    return out


@pytest.mark.parametrize("kind", [GAP_LENGTH, ZERO_POWER])
@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("h", [0.3e-3, 1e-3, 2.3e-3])
def test_sampled_loop_of_the_exact_design_has_the_placed_poles(kind, delay, h):
    """The check's own reference: made for h on its own model, the whole sampled loop has the
    eigenvalues placed, exp(s h) of Kessler's fourth-order poles, 0 for the delay, and the
    observer's exp(-k |s_K| h) (separation principle)."""
    model, D = _exact(0, CONFIG.params.z0, kind, delay, h)
    s = kessler_poles(4, CONFIG.tau)
    wc = abs(s[0])
    placed = np.concatenate([np.exp(s * h), np.zeros(delay),
                             np.exp(-wc * np.array(OBSERVER_SPEEDS) * h)])
    got = sampled_loop_poles(D, model, h, kind, delay)
    assert got.shape == placed.shape
    # the double pair of Kessler's poles is computed to about sqrt(machine epsilon)
    assert _matched_distance(got, placed) < 1e-5


@pytest.mark.parametrize("kind", [GAP_LENGTH, ZERO_POWER])
@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("dof", [0, 1])
def test_interpolated_design_keeps_the_loop_of_the_exact_one(kind, delay, dof):
    """Between the nodes, the sampled loop with the interpolated design (the plant held over the
    exact h) has its eigenvalues within EIG_TOL of the exact design's, inside the unit circle, and
    its slowest mode decaying at most DECAY_TOL slower; within EIG_TOL_NEAR_TS near Ts."""
    near = _between_nodes(0.5 * TS, 2.0 * TS, 11)
    periods = near + _between_nodes(H_MIN, H_MAX, 13) + [H_MIN, H_MAX]
    assert len(near) >= 8
    for g_op in (4e-3, CONFIG.params.z0, 8e-3):
        for h in periods:
            model, exact = _exact(dof, g_op, kind, delay, h)
            want = sampled_loop_poles(exact, model, h, kind, delay)
            got = sampled_loop_poles(_interpolated(dof, g_op, kind, delay, h), model, h, kind, delay)
            tol = EIG_TOL_NEAR_TS if 0.5 * TS <= h <= 2.0 * TS else EIG_TOL
            assert _matched_distance(got, want) <= tol, (g_op, h)
            radius = np.abs(got).max()
            assert radius < 1.0, (g_op, h)
            assert np.log(radius) <= (1.0 - DECAY_TOL) * np.log(np.abs(want).max()), (g_op, h)


def test_nodes_are_designed_exactly():
    """Ts and every node of the grid are no interpolation; the design at Ts is the design made
    for Ts (the paper's runs are unchanged)."""
    assert timing.design_nodes(TS, TS, H_MIN, H_MAX) is None
    for k in range(-13, 10):
        t = timing.node_period(k, TS)
        if H_MIN <= t <= H_MAX:
            assert timing.design_nodes(t, TS, H_MIN, H_MAX) is None
    assert timing.node_period(0, TS) == TS
    cell = CONFIG.schedule_cell(CONFIG.params.z0, 0.0)
    for kind in (GAP_LENGTH, ZERO_POWER):
        law = supervisor.law_design(CONFIG, cell, kind, TS, 0)
        assert law.dofs == supervisor.cell_designs(CONFIG, cell, kind, TS, 0)


def test_nodes_bracket_the_period_and_weights_interpolate_cubics():
    """The nodes are consecutive grid nodes around the period, never beyond those bracketing the
    served range, and the weights are Lagrange's: a cubic in h is reproduced exactly (to
    rounding), whatever its coefficients."""
    grid = timing._grid(TS, H_MIN, H_MAX)
    assert grid[0] <= H_MIN and grid[-1] >= H_MAX
    rng = np.random.default_rng(3)
    coeffs = rng.normal(size=(4, 7))
    for h in _between_nodes(H_MIN, H_MAX, 40) + [H_MIN, H_MAX]:
        nodes, weights = timing.design_nodes(h, TS, H_MIN, H_MAX)
        assert len(nodes) == timing.INTERPOLATION_NODES
        i = grid.index(nodes[0])
        assert nodes == grid[i:i + len(nodes)]
        assert any(a < h < b for a, b in zip(nodes, nodes[1:]))
        assert sum(weights) == pytest.approx(1.0, abs=1e-12)
        x = np.array(nodes) / TS
        values = [coeffs[0] + coeffs[1] * t + coeffs[2] * t ** 2 + coeffs[3] * t ** 3 for t in x]
        want = coeffs[0] + coeffs[1] * (h / TS) + coeffs[2] * (h / TS) ** 2 + coeffs[3] * (h / TS) ** 3
        v = weights[0] * values[0]
        for w, f in zip(weights[1:], values[1:]):
            v = v + w * f
        np.testing.assert_allclose(v, want, rtol=1e-9, atol=1e-9 * np.abs(coeffs).max() * 8.0)


def test_c_design_nodes_equal_the_python():
    """``mgl_design_nodes`` gives the Python's nodes and weights bit for bit (the twins then
    interpolate the same designs with the same weights), for every period on the Ts / 1000 grid
    of the served range and for other Ts, tau and fc."""
    from native import controller_ctypes as cc
    if cc.compiler() is None:
        pytest.skip("no C compiler on this machine")
    lib = cc.Library(cc.build()[0])
    for Ts, tau, fc in ((1e-3, 0.05, 0.5), (0.7e-3, 0.03, 2.0), (2.5e-3, 0.1, 0.0)):
        h_min, h_max = timing.served_steps(Ts, tau, fc)
        rng = random.Random(5)
        steps = [h_min, h_max, Ts] + [rng.uniform(h_min, h_max) for _ in range(3000)]
        for h in steps:
            period = timing.design_period(h, Ts, h_min, h_max)
            assert cc.c_design_nodes(lib, period, Ts, h_min, h_max) == \
                timing.design_nodes(period, Ts, h_min, h_max), (Ts, period)


@pytest.mark.slow
def test_mixed_steps_follow_the_exact_designs(monkeypatch):
    """1500 random steps of 0.5-2 ms, zero-power control, 20 N at 1 s: the interpolated designs
    move the gap by at most 0.1 um from a run with designs made for every period exactly
    (measured: 0.0026 um; the Ts / 20 grid of periods measured last session moved it by 3.6 to
    5.3 um)."""
    rng = random.Random(16)
    hs = [rng.uniform(0.5e-3, 2e-3) for _ in range(1500)]

    def go():
        supervisor.law_design.cache_clear()
        d = LinearMotorDisturbance(DisturbanceParameters(F_step=20.0, t_step=1.0))
        return run(sum(hs), controller=MaglevController(), disturbance=d, mode=ZERO_POWER, h=hs)

    interpolated = go()
    with monkeypatch.context() as m:
        m.setattr(timing, "design_nodes", lambda *a: None)     # every period designed exactly
        exact = go()
    supervisor.law_design.cache_clear()
    assert np.isfinite(interpolated["z"]).all() and np.ptp(interpolated["z"]) > 0.1e-3
    assert np.abs(interpolated["z"] - exact["z"]).max() <= 0.1e-6


def test_coefficients_equal_at_every_node_are_kept():
    """What does not vary with h (the disturbances' constant models: rows of the identity in Phi,
    no input, no offset; a zero Fu) is the same in the interpolated design, exactly, so the law
    still copies the held states (``DofDesign.held``)."""
    cell = CONFIG.schedule_cell(CONFIG.params.z0, 0.0)
    for kind in (GAP_LENGTH, ZERO_POWER):
        for h in _between_nodes(0.3 * TS, 3.0 * TS, 7):
            node = supervisor.cell_designs(CONFIG, cell, kind, TS, 0)
            law = supervisor.law_design(CONFIG, cell, kind, h, 0)
            for D, N in zip(law.dofs, node):
                no = len(D.Gam)
                assert N.held and D.held
                assert D.Phi[3:] == N.Phi[3:] and D.Gam[3:] == (0.0,) * (no - 3)
                assert D.Fu == 0.0 and D.Fx != N.Fx
