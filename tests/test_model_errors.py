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
from scipy.optimize import fsolve

from cosim.engine.master import simulate
from system.scenario import Scenario
from maglev import closed_loop
from maglev.controller import MaglevController
from maglev.geometry import S_A, S_B
from maglev.magnet import pole_force, zero_power_gap
from maglev.parameters import G, MagnetParameters
from maglev.plant import MaglevPlant

P = MagnetParameters()
SEMI_ZERO_POWER = 2
SECONDS = 8.0
#: Tolerance of a steady gap [m]: the steady coil currents (below 3 mA, checked) move the gap
#: from its zero-current pose by under K_B / K_A * 3 mA = 1.6 um (at 4 to 6 mm); hence 2 um.
GAP_TOL = 2e-6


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
    return gaps


@pytest.mark.parametrize("case", list(CASES))
def test_nominal_controller_levitates_and_current_goes_to_zero(case):
    gaps = check_levitates_at_zero_power(run(**CASES[case]))
    if case == "mass +30 %":
        # heavier: the permanent magnets hold 1.3 m g nearer the track, level
        assert gaps == pytest.approx([zero_power_gap(P, 1.3 * P.m * G)] * 4, abs=GAP_TOL)
    if "pole 2" in case:
        # Fig. 21: pole 2, with the weak magnet, nearer the track; the magnet tilts about the
        # diagonal 1-3 until each pole's magnet carries its share: poles 2 and 4 give equal
        # forces, poles 1 and 3 equal ones; every coil's current, the twist's too, goes to zero
        assert gaps[1] < gaps[0] < gaps[3]
        assert gaps[0] == pytest.approx(gaps[2], abs=1e-9)
        f = np.array([1.0, 0.8, 1.0, 1.0]) ** 2 / (gaps + P.l_PM) ** 2
        assert f[1] == pytest.approx(f[3], rel=1e-6) and f[0] == pytest.approx(f[2], rel=1e-6)
    if case == "pole 2 magnet -20 %":
        # pole 2 up 0.81 mm, pole 4 down 0.44 mm from the level zero-power gap of 5.49 mm: the
        # rigid pose at which the permanent magnets alone carry the weight with no torque
        assert gaps == pytest.approx(zero_power_pose_gaps(P, (1.0, 0.8, 1.0, 1.0)), abs=GAP_TOL)


def zero_power_pose_gaps(p: MagnetParameters, pm_scale) -> list:
    """Gaps [m] of the rigid pose (z, theta, phi) at which the four poles with zero current
    carry m g and give no torque about either axis (eq. 3 per pole, calibrated)."""
    def gaps_of(x):
        z, theta, phi = x
        return [z - p.d * sa * theta - p.d * sb * phi for sa, sb in zip(S_A, S_B)]

    def residual(x):
        f = [pole_force(p.with_(E_PM=s * p.E_PM), g, 0.0) for s, g in zip(pm_scale, gaps_of(x))]
        return [sum(f) - p.m * G, sum(sa * fk for sa, fk in zip(S_A, f)),
                sum(sb * fk for sb, fk in zip(S_B, f))]

    x, _, ok, msg = fsolve(residual, [p.z0, 0.0, 0.0], xtol=1e-13, full_output=True)
    assert ok == 1, msg
    return gaps_of(x)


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
