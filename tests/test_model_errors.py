"""Model errors: the paper's robustness claim, with the controller designed for the nominal plant.

The plant differs from the controller's nominal model (Table 1): its mass is
30 % larger, one permanent magnet is 20 % weaker (pm_scale2 = 0.8, pole 2 as
in Fig. 21), the coil resistance is off. In semi-zero-power mode the magnet
must levitate and the steady current go to zero: the three virtual currents
(eq. 1: i_z, i_alpha, i_beta) by the control, and the fourth pattern
(+1, -1, +1, -1), the "twist" that no rigid-body motion has and the controller
does not drive, by itself with L / R.

The disturbance observer estimates a constant voltage in the coil's equation
as well as the force (maglev.design.VOLTAGE_DISTURBANCE): without it the
observer read a wrong R as a wrong gap rate (the motional term K_A L / K_B of
eq. 10 ties the current's rate to the gap's), and with R 20 % off the magnet
oscillated at rest. These tests found that.
"""
from __future__ import annotations

import numpy as np
import pytest

from cosim.engine.master import simulate
from system.scenario import Scenario
from maglev import closed_loop
from maglev import magnet
from maglev.controller import MaglevController
from maglev.parameters import G, MagnetParameters
from maglev.plant import MaglevPlant

P = MagnetParameters()
SEMI_ZERO_POWER = 2
SECONDS = 8.0


def patterns(i):
    """(i_z, i_alpha, i_beta, twist) of four coil currents (rows of ``i``), eq. (1)."""
    i1, i2, i3, i4 = i
    return ((i1 + i2 + i3 + i4) / 4, (-i1 + i2 + i3 - i4) / 4, (-i1 - i2 + i3 + i4) / 4,
            (i1 - i2 + i3 - i4) / 4)


def run(params=P, pm_scale=(1.0, 1.0, 1.0, 1.0)):
    plant = MaglevPlant(params, pm_scale)
    return closed_loop.run(SECONDS, plant=plant, controller=MaglevController(P), mode=SEMI_ZERO_POWER)


CASES = {
    "mass +30 %": dict(params=P.with_(m=1.3 * P.m)),
    "pole 2 magnet -20 %": dict(pm_scale=(1.0, 0.8, 1.0, 1.0)),
    "R +10 %": dict(params=P.with_(R=1.1 * P.R)),
    "R -10 %": dict(params=P.with_(R=0.9 * P.R)),
    "mass +30 %, pole 2 -20 %, R +10 %": dict(params=P.with_(m=1.3 * P.m, R=1.1 * P.R),
                                              pm_scale=(1.0, 0.8, 1.0, 1.0)),
    "R +20 %": dict(params=P.with_(R=1.2 * P.R)),
    "R -20 %": dict(params=P.with_(R=0.8 * P.R)),
    "mass +30 %, pole 2 -20 %, R +20 %": dict(params=P.with_(m=1.3 * P.m, R=1.2 * P.R),
                                              pm_scale=(1.0, 0.8, 1.0, 1.0)),
}


def zero_power_gaps(p: MagnetParameters, s2: float) -> np.ndarray:
    """Gaps of poles 1..4 [m] at which the permanent magnets alone hold the magnet, pole 2's weaker.

    Closed form of the statics with zero currents (``maglev.magnet``'s force law, pm_scale
    (1, s2, 1, 1)): the two moments about the centre (poles at (-d, -d), (d, -d), (d, d), (-d, d),
    ``maglev.geometry``) give f1 = f3 = a and f2 = f4 = b; a rigid magnet has
    gap1 - gap2 + gap3 - gap4 = 0, and with gap_k + l_PM = s_k E_PM sqrt(c / f_k) that is
    2 / sqrt(a) = (1 + s2) / sqrt(b), so b = a ((1 + s2) / 2)^2; 2 a + 2 b = m g.
    """
    W = p.m * G
    a = W / (2.0 * (1.0 + ((1.0 + s2) / 2.0) ** 2))
    b = W / 2.0 - a
    return np.array([magnet.zero_power_gap(p.with_(E_PM=s * p.E_PM), 4.0 * f)
                     for s, f in ((1.0, a), (s2, b), (1.0, a), (1.0, b))])


def check_levitates_at_zero_power(r):
    assert r.contact.max() == 0, "the magnet touched"
    i = np.stack([r.i1, r.i2, r.i3, r.i4])
    last = r.time > SECONDS - 1.0
    for name, x in zip(("i_z", "i_alpha", "i_beta", "twist"), patterns(i)):
        assert np.abs(x[last]).max() < 2e-3, f"{name} does not go to zero: {x[-1]:+.4g} A"
    # every coil, not only the patterns
    assert np.abs(i[:, last]).max() < 3e-3
    # at rest
    assert np.abs(np.diff(r.z[last])).max() < 1e-8
    gaps = np.stack([r.gap1, r.gap2, r.gap3, r.gap4])[:, -1]
    return gaps, np.abs(i[:, -1]).max()


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_nominal_controller_levitates_and_current_goes_to_zero(case):
    kw = CASES[case]
    p, s2 = kw.get("params", P), kw.get("pm_scale", (1.0,) * 4)[1]
    gaps, i_end = check_levitates_at_zero_power(run(**kw))
    # Where the permanent magnets alone hold the true plant (closed form above). Tolerance: the
    # shift of a pole's equilibrium that the residual current makes, K_B / K_A per ampere, twice
    # (the weak pole's slopes differ from the nominal point's), plus 1 nm of integration
    # (measured: within 0.4 nm in every case; residual currents below 1 uA).
    K_A, K_B = magnet.force_slopes(P, P.z0, 0.0)
    tol = 1e-9 + 2.0 * K_B / K_A * i_end
    assert gaps == pytest.approx(zero_power_gaps(p, s2), abs=tol)
    if case == "mass +30 %":
        # heavier: the permanent magnets hold 1.3 m g nearer the track, level
        assert np.all(gaps < P.z0 - 0.9e-3)
    if "pole 2" in case:
        # Fig. 21: pole 2, with the weak magnet, nearer the track; the magnet tilts about the
        # diagonal 1-3 until each pole's magnet carries its share: poles 2 and 4 give equal
        # forces, poles 1 and 3 equal ones; every coil's current, the twist's too, goes to zero
        assert gaps[1] < gaps[0] < gaps[3]
        assert gaps[0] == pytest.approx(gaps[2], abs=1e-9)
        f = np.array([1.0, 0.8, 1.0, 1.0]) ** 2 / (gaps + P.l_PM) ** 2
        assert f[1] == pytest.approx(f[3], rel=1e-6) and f[0] == pytest.approx(f[2], rel=1e-6)
        # (pole 2 -20 % alone: from the level 5.49 mm, pole 2 goes 1.19 mm nearer the track,
        # poles 1 and 3 0.37 mm, pole 4 0.44 mm further away)


@pytest.mark.slow
def test_model_errors_through_the_fmus(fmu_dir):
    """The combined case (mass +30 %, pole 2 -20 %, R +20 %) through the FMUs."""
    sc = Scenario("model_errors", SECONDS,
                  parameters={"plant.m": 1.3 * P.m, "plant.pm_scale2": 0.8, "plant.R": 1.2 * P.R},
                  inputs={"controller.mode": SEMI_ZERO_POWER})
    r = simulate(sc, fmu_dir)
    assert r["plant.contact"].max() == 0
    i = np.stack([r[f"plant.i{k}"] for k in range(1, 5)])
    last = r["time"] > SECONDS - 1.0
    assert np.abs(i[:, last]).max() < 3e-3
    for x in patterns(i):
        assert np.abs(x[last]).max() < 2e-3
    # the controller (nominal m) sees the extra weight as a disturbance, downward
    assert r["controller.Fd_hat"][-1] > 0.25 * P.m * 9.81
