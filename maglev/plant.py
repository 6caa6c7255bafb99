"""The nonlinear plant: rigid body in three degrees of freedom, four hybrid poles.

State (10 numbers): the pose (z, theta, phi), its rates, and the flux linkage
of each coil. Inputs are held constant over a step (a co-simulation master's
zero-order hold): coil voltages e_k, an external force F_z (downward
positive), torques T_alpha, T_beta, and a payload m_load at (x_load, y_load)
(``PlantInputs``: the voltages and the disturbance's ``DisturbanceOutputs``).

Rigid body, in the generalised coordinates q = (z, theta, phi) with the pole
gaps gap_k = z - x_k theta - y_k phi: M q'' = Q, where a downward force F at
(x, y) contributes F (1, -x, -y) to Q. The payload adds its weight there and
m_load v v^T, v = (1, -x_load, -y_load), to the diagonal mass matrix
diag(m, J_alpha, J_beta).

The coils' flux linkage may have a leakage part (``leakage``, default 0; the
flux linkage and force of ``maglev.magnet``): with it the current and the
force come from the flux linkage through ``maglev.magnet.leaky_mmf``.

Mechanical limits are stiff, damped per-pole contacts: at gap_k = 0 the pole
touches the track, at gap_k = GAP_STOPS it rests on a landing stop. The
contacts keep the state finite whatever the inputs do; their stiffness is
chosen so that the integrator below stays stable with its step bound.

Integration: classical Runge-Kutta with a step of at most ``h_max``. A
communication step H is cut into ceil(H / h_max) equal sub-steps, so a master
that splits time differently gets the same result to within the integrator's
error (about 1e-12 m here), and exactly the same when the sub-steps agree.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from . import magnet
from .disturbance import DisturbanceOutputs
from .geometry import S_A, S_B
from .metadata import refuse_unknown
from .parameters import (G, GAP_STOPS, GAP_TRACK, H_MAX, MAGNET_PARAMETERS, PLANT_PARAMETERS,
                         MagnetParameters)

#: Contact stiffness of one pole against the track or a stop [N/m].
CONTACT_STIFFNESS = 2e6
#: Contact damping of one pole [N s/m]: about critical for the vertical mode.
CONTACT_DAMPING = math.sqrt(CONTACT_STIFFNESS * 6.7)

LEVITATING, TOUCHING_TRACK, ON_STOPS = 0, 1, 2


@dataclass
class PlantInputs:
    """Inputs held over one step: the coil voltages and what the disturbance applies.

    Attributes
    ----------
    e : tuple of 4 float
        Coil voltages of poles 1..4 [V].
    disturbance : DisturbanceOutputs
        External force, torques and payload (``maglev.disturbance``) [N, N m, kg, m];
        default: none.
    """

    e: tuple = (0.0, 0.0, 0.0, 0.0)
    disturbance: DisturbanceOutputs = DisturbanceOutputs()


def _contact(gap: float, rate: float) -> float:
    """Force of the track (+, pushing down) or a landing stop (-, pushing up) on a pole [N].

    Positive forces here act like the pole's attraction reversed: they are
    subtracted from it. Only compressive forces: a contact never pulls.
    """
    if gap < GAP_TRACK:
        c = CONTACT_STIFFNESS * (GAP_TRACK - gap) - CONTACT_DAMPING * rate
        return c if c > 0.0 else 0.0
    if gap > GAP_STOPS:
        c = CONTACT_STIFFNESS * (gap - GAP_STOPS) + CONTACT_DAMPING * rate
        return -(c if c > 0.0 else 0.0)
    return 0.0


class MaglevPlant:
    """Nonlinear model of the 4-pole hybrid electromagnet below its track.

    Parameters
    ----------
    params : MagnetParameters
        The magnet's physical parameters (Table 1 by default).
    pm_scale : sequence of 4 float
        Relative strength of each permanent magnet (1 = nominal) [-].
    z_start : float
        Initial centre gap [m]; the magnet starts at rest, level, with zero
        coil current.
    h_max : float
        Largest internal integration step [s].
    leakage : float
        Part of each coil's inductance in a leakage path beside the gap [-]
        (``maglev.magnet``: it links the coil and carries no force; 0, the default,
        is the paper's model).
    """

    def __init__(self, params: MagnetParameters | None = None,
                 pm_scale=(1.0, 1.0, 1.0, 1.0), z_start: float | None = None,
                 h_max: float = H_MAX, leakage: float = 0.0):
        self.p = params or MagnetParameters()
        self.p.validate()
        for k, s in enumerate(pm_scale):
            PLANT_PARAMETERS.check(f"pm_scale{k + 1}", s)
        self.pm_scale = tuple(float(s) for s in pm_scale)
        z_start = self.p.z0 if z_start is None else z_start
        PLANT_PARAMETERS.check("z_start", z_start)
        PLANT_PARAMETERS.check("h_max", h_max)
        PLANT_PARAMETERS.check("leakage", leakage)
        self.h_max = h_max
        self.leakage = float(leakage)
        p = self.p
        self._xk = tuple(p.d * s for s in S_A)
        self._yk = tuple(p.d * s for s in S_B)
        self._Ek = tuple(s * p.E_PM for s in self.pm_scale)
        # constants of the derivative, looked up once
        self._k = (p.l_PM, p.R, p.N / p.flux_constant, *self._Ek, p.force_constant, p.d)
        self._invN, self._weight = 1.0 / p.N, p.m * G
        self._inv_m, self._inv_Ja, self._inv_Jb = 1.0 / p.m, 1.0 / p.J_alpha, 1.0 / p.J_beta
        # with leakage l: (E_k + N i_k) / (gap_k + l_PM) = (N lambda_k + l L E_k) / ((1 - l) F
        # + l L (gap_k + l_PM)) (``maglev.magnet.leaky_mmf``); None without
        a = self.leakage * p.L
        self._leaky = ((p.N, tuple(a * E for E in self._Ek), (1.0 - self.leakage) * p.flux_constant,
                        a) if self.leakage else None)
        self._mass_key = None
        self.inputs = PlantInputs()
        flux = tuple(magnet.flux_from_current(p, 0.0, z_start, s, self.leakage)
                     for s in self.pm_scale)
        #: state: z, theta, phi, dz, dtheta, dphi, lambda_1..4
        self.x = [z_start, 0.0, 0.0, 0.0, 0.0, 0.0, *flux]
        self._out_of = None
        self.time = 0.0

    @classmethod
    def from_parameters(cls, values: Mapping[str, float]) -> "MaglevPlant":
        """The plant of the plant FMU's parameter values.

        The one mapping from the FMU's parameters to the model's arguments,
        used by the plant FMU (``fmu_src/maglev_plant_slave.py``) and by every
        plain-Python or linear model of a scenario (``cosim.bench``,
        ``cosim.paper``).

        Parameters
        ----------
        values : mapping
            FMU parameter name -> value: the names of ``MAGNET_PARAMETERS``
            (the ``params``) and of ``PLANT_PARAMETERS`` (``pm_scale1`` ..
            ``pm_scale4``, ``z_start``, ``h_max``). A name left out takes the
            FMU's default (z_start: Table 1's z0, whatever z0 is given).

        Raises
        ------
        ValueError
            For a name the plant FMU does not have, or a value out of range.
        """
        refuse_unknown(values, (MAGNET_PARAMETERS, PLANT_PARAMETERS), "plant")
        own = {**PLANT_PARAMETERS.defaults(), **PLANT_PARAMETERS.pick(values)}
        params = MagnetParameters(**{name: float(value) for name, value
                                     in MAGNET_PARAMETERS.pick(values).items()})
        return cls(params, [own[f"pm_scale{k}"] for k in range(1, 5)], z_start=own["z_start"],
                   h_max=own["h_max"], leakage=own["leakage"])

    # -- model ---------------------------------------------------------------
    def _inverse_mass(self, m_load, x_load, y_load):
        """Inverse of M = diag(m, Ja, Jb) + m_load v v^T (Sherman-Morrison), cached."""
        key = (m_load, x_load, y_load)
        if key != self._mass_key:
            p = self.p
            d = (1.0 / p.m, 1.0 / p.J_alpha, 1.0 / p.J_beta)
            v = (1.0, -x_load, -y_load)
            w = tuple(di * vi for di, vi in zip(d, v))
            den = 1.0 + m_load * sum(vi * wi for vi, wi in zip(v, w))
            if not den > 0.0:
                # M is positive definite iff den > 0: with the payload at the centre, iff the
                # total mass m + m_load is positive
                raise ValueError(f"input m_load = {m_load!r} kg at (x_load, y_load) = ({x_load!r}, "
                                 f"{y_load!r}) m is physically impossible: the total mass "
                                 f"m + m_load = {p.m + m_load:g} kg (and the inertia with it) is not "
                                 f"positive")
            self._minv = tuple(tuple((d[i] if i == j else 0.0) - m_load * w[i] * w[j] / den
                                     for j in range(3)) for i in range(3))
            self._mass_key = key
        return self._minv

    def derivative(self, x, u: PlantInputs):
        """Time derivative of the state ``x`` under inputs ``u``.

        Written out for speed (it is the innermost loop of every run): per
        pole, the gap from the pose, the attractive force of eq. (3)
        (calibrated) from the flux linkage, the contact force if any, and the
        coil's dlambda/dt = e - R i. With g = gap + l_PM, the MMF is
        E_k + N i_k = N lambda_k g / (L (z0 + l_PM)), so the force is
        c (N lambda_k / (L (z0 + l_PM)))^2: at a constant flux linkage it does
        not depend on the gap.
        """
        z, th, ph, dz, dth, dph, l1, l2, l3, l4 = x
        lp, R, nf, E1, E2, E3, E4, cf, d = self._k
        e1, e2, e3, e4 = u.e
        # gaps: s_a = (-1, +1, +1, -1), s_b = (-1, -1, +1, +1)
        a, b = d * th, d * ph
        g1, g2, g3, g4 = z + a + b, z - a + b, z - a - b, z + a - b
        if self._leaky is None:
            m1 = nf * l1 * ((g1 if g1 > 0.0 else 0.0) + lp)      # E_k + N i_k
            m2 = nf * l2 * ((g2 if g2 > 0.0 else 0.0) + lp)
            m3 = nf * l3 * ((g3 if g3 > 0.0 else 0.0) + lp)
            m4 = nf * l4 * ((g4 if g4 > 0.0 else 0.0) + lp)
            f1 = cf * (nf * l1) ** 2         # = c (E + N i)^2 / (gap + l_PM)^2
            f2 = cf * (nf * l2) ** 2
            f3 = cf * (nf * l3) ** 2
            f4 = cf * (nf * l4) ** 2
        else:
            (m1, f1), (m2, f2), (m3, f3), (m4, f4) = self._leaky_poles((l1, l2, l3, l4),
                                                                       (g1, g2, g3, g4))
        invN = self._invN
        dl = (e1 - R * (m1 - E1) * invN, e2 - R * (m2 - E2) * invN,
              e3 - R * (m3 - E3) * invN, e4 - R * (m4 - E4) * invN)
        if not (GAP_TRACK <= g1 <= GAP_STOPS and GAP_TRACK <= g2 <= GAP_STOPS and
                GAP_TRACK <= g3 <= GAP_STOPS and GAP_TRACK <= g4 <= GAP_STOPS):
            f1, f2, f3, f4 = (f - _contact(g, dz - xk * dth - yk * dph)
                              for f, g, xk, yk in zip((f1, f2, f3, f4), (g1, g2, g3, g4),
                                                      self._xk, self._yk))
        w = u.disturbance
        ml = w.m_load
        # an upward force f at (x_k, y_k) gives -f (1, -x_k, -y_k)
        Qz = self._weight + ml * G + w.F_z - (f1 + f2 + f3 + f4)
        Qa = w.T_alpha - ml * G * w.x_load + d * (-f1 + f2 + f3 - f4)
        Qb = w.T_beta - ml * G * w.y_load + d * (-f1 - f2 + f3 + f4)
        if ml == 0.0:
            return (dz, dth, dph, Qz * self._inv_m, Qa * self._inv_Ja, Qb * self._inv_Jb, *dl)
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = self._inverse_mass(ml, w.x_load, w.y_load)
        return (dz, dth, dph,
                m00 * Qz + m01 * Qa + m02 * Qb,
                m10 * Qz + m11 * Qa + m12 * Qb,
                m20 * Qz + m21 * Qa + m22 * Qb, *dl)

    def _leaky_poles(self, fluxes, gaps):
        """Per pole (E_k + N i_k [A], force [N]) from its flux linkage [Wb] and gap [m], with
        leakage (``maglev.magnet.leaky_mmf``, its constants looked up once)."""
        N, aE, F1, a = self._leaky
        lp, cf = self.p.l_PM, self._k[7]
        out = []
        for lam, g, ae in zip(fluxes, gaps, aE):
            gl = (g if g > 0.0 else 0.0) + lp
            per_length = (N * lam + ae) / (F1 + a * gl)
            out.append((per_length * gl, cf * per_length * per_length))
        return out

    def step(self, h: float, u: PlantInputs | None = None) -> None:
        """Advance the state by ``h`` seconds with inputs ``u`` held constant."""
        if u is not None:
            self.inputs = u
        u = self.inputs
        if h <= 0.0:
            return
        n = max(1, math.ceil(h / self.h_max - 1e-9))
        dt = h / n
        h2, h6 = 0.5 * dt, dt / 6.0
        f = self.derivative
        x = self.x
        for _ in range(n):
            # classical Runge-Kutta, written out for the ten states: the stages x + c h k and
            # the update x + h/6 (k1 + 2 (k2 + k3) + k4) as the loops over zip() computed them
            # (the same operations; measured: 19.5 against 27.0 us a 1 ms step)
            x0, x1, x2, x3, x4, x5, x6, x7, x8, x9 = x
            a0, a1, a2, a3, a4, a5, a6, a7, a8, a9 = f(x, u)
            b0, b1, b2, b3, b4, b5, b6, b7, b8, b9 = f(
                (x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3, x4 + h2 * a4,
                 x5 + h2 * a5, x6 + h2 * a6, x7 + h2 * a7, x8 + h2 * a8, x9 + h2 * a9), u)
            c0, c1, c2, c3, c4, c5, c6, c7, c8, c9 = f(
                (x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2, x3 + h2 * b3, x4 + h2 * b4,
                 x5 + h2 * b5, x6 + h2 * b6, x7 + h2 * b7, x8 + h2 * b8, x9 + h2 * b9), u)
            d0, d1, d2, d3, d4, d5, d6, d7, d8, d9 = f(
                (x0 + dt * c0, x1 + dt * c1, x2 + dt * c2, x3 + dt * c3, x4 + dt * c4,
                 x5 + dt * c5, x6 + dt * c6, x7 + dt * c7, x8 + dt * c8, x9 + dt * c9), u)
            x = [x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
                 x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2), x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3),
                 x4 + h6 * (a4 + 2.0 * (b4 + c4) + d4), x5 + h6 * (a5 + 2.0 * (b5 + c5) + d5),
                 x6 + h6 * (a6 + 2.0 * (b6 + c6) + d6), x7 + h6 * (a7 + 2.0 * (b7 + c7) + d7),
                 x8 + h6 * (a8 + 2.0 * (b8 + c8) + d8), x9 + h6 * (a9 + 2.0 * (b9 + c9) + d9)]
        self.x = x
        self.time += h

    # -- outputs -------------------------------------------------------------
    def _outputs(self):
        """(gaps, currents, forces) of the present state, computed once per state."""
        x = self.x
        if self._out_of is not x:
            z, th, ph = x[0], x[1], x[2]
            lp, _, nf, _, _, _, _, cf, d = self._k
            a, b = d * th, d * ph
            gaps = (z + a + b, z - a + b, z - a - b, z + a - b)
            invN = self._invN
            if self._leaky is None:
                # written out for the four poles, as ``derivative`` (generators over zip()
                # cost 3 times as much; the same operations)
                l1, l2, l3, l4 = x[6], x[7], x[8], x[9]
                g1, g2, g3, g4 = gaps
                E1, E2, E3, E4 = self._Ek
                cur = ((nf * l1 * ((g1 if g1 > 0.0 else 0.0) + lp) - E1) * invN,
                       (nf * l2 * ((g2 if g2 > 0.0 else 0.0) + lp) - E2) * invN,
                       (nf * l3 * ((g3 if g3 > 0.0 else 0.0) + lp) - E3) * invN,
                       (nf * l4 * ((g4 if g4 > 0.0 else 0.0) + lp) - E4) * invN)
                forces = (cf * (nf * l1) ** 2, cf * (nf * l2) ** 2, cf * (nf * l3) ** 2,
                          cf * (nf * l4) ** 2)
            else:
                poles = self._leaky_poles(x[6:], gaps)
                cur = tuple((m - E) * invN for (m, _), E in zip(poles, self._Ek))
                forces = tuple(f for _, f in poles)
            self._out = (gaps, cur, forces)
            self._out_of = x
        return self._out

    @property
    def gaps(self) -> tuple:
        """Air gaps of poles 1..4 [m]."""
        return self._outputs()[0]

    @property
    def currents(self) -> tuple:
        """Coil currents of poles 1..4 [A]."""
        return self._outputs()[1]

    @property
    def forces(self) -> tuple:
        """Attractive forces of poles 1..4 [N]."""
        return self._outputs()[2]

    @property
    def F_mag(self) -> float:
        """Total attractive force of the four poles [N]."""
        return sum(self.forces)

    @property
    def P_coil(self) -> float:
        """Total copper loss, sum of R i_k^2 [W]."""
        R = self.p.R
        i1, i2, i3, i4 = self.currents
        return R * i1 * i1 + R * i2 * i2 + R * i3 * i3 + R * i4 * i4

    @property
    def contact(self) -> int:
        """0 levitating, 1 touching the track, 2 resting on the landing stops."""
        gaps = self.gaps
        if min(gaps) <= GAP_TRACK:
            return TOUCHING_TRACK
        if max(gaps) >= GAP_STOPS:
            return ON_STOPS
        return LEVITATING

    def get_state(self) -> list:
        """The whole internal state, for a rollback."""
        return [list(self.x), self.time]

    def set_state(self, state) -> None:
        self.x = list(state[0])
        self.time = state[1]
