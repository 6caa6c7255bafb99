"""The nonlinear plant: rigid body in three degrees of freedom, four hybrid poles.

State (10 numbers): the pose (z, theta, phi), its rates, and the flux linkage
of each coil. Inputs are held constant over a step (a co-simulation master's
zero-order hold): coil voltages e_k, an external force F_z (downward
positive), torques T_alpha, T_beta, and a payload m_load at (x_load, y_load).

Rigid body, in the generalised coordinates q = (z, theta, phi) with the pole
gaps gap_k = z - x_k theta - y_k phi: M q'' = Q, where a downward force F at
(x, y) contributes F (1, -x, -y) to Q. The payload adds its weight there and
m_load v v^T, v = (1, -x_load, -y_load), to the diagonal mass matrix
diag(m, J_alpha, J_beta).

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
from dataclasses import dataclass

from . import magnet
from .geometry import S_A, S_B
from .parameters import G, GAP_STOPS, GAP_TRACK, MagnetParameters, check_range

#: Contact stiffness of one pole against the track or a stop [N/m].
CONTACT_STIFFNESS = 2e6
#: Contact damping of one pole [N s/m]: about critical for the vertical mode.
CONTACT_DAMPING = math.sqrt(CONTACT_STIFFNESS * 6.7)

LEVITATING, TOUCHING_TRACK, ON_STOPS = 0, 1, 2

#: Default bound of the internal step [s]. The plant's own dynamics are slow
#: against it (unstable pole ~50 rad/s, coil ~90 1/s, contacts ~1100 rad/s, the
#: latter still well inside RK4's stability region): against solve_ivp at
#: rtol 1e-10, a closed-loop run differs by far less than a micrometre.
H_MAX = 1e-3


@dataclass
class PlantInputs:
    """Inputs held over one step. Units: V, N, N m, kg, m."""

    e: tuple = (0.0, 0.0, 0.0, 0.0)
    F_z: float = 0.0
    T_alpha: float = 0.0
    T_beta: float = 0.0
    m_load: float = 0.0
    x_load: float = 0.0
    y_load: float = 0.0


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
    """

    def __init__(self, params: MagnetParameters | None = None,
                 pm_scale=(1.0, 1.0, 1.0, 1.0), z_start: float | None = None,
                 h_max: float = H_MAX):
        self.p = params or MagnetParameters()
        self.p.validate()
        for k, s in enumerate(pm_scale):
            check_range(f"pm_scale{k + 1}", s, 0.0, 2.0)
        self.pm_scale = tuple(float(s) for s in pm_scale)
        z_start = self.p.z0 if z_start is None else z_start
        check_range("z_start", z_start, GAP_TRACK, GAP_STOPS, lo_inclusive=True)
        check_range("h_max", h_max, 0.0, 1e-3)
        self.h_max = h_max
        p = self.p
        self._xk = tuple(p.d * s for s in S_A)
        self._yk = tuple(p.d * s for s in S_B)
        self._Ek = tuple(s * p.E_PM for s in self.pm_scale)
        # constants of the derivative, looked up once
        self._poles = tuple(zip(self._xk, self._yk, self._Ek, (E / p.N for E in self._Ek)))
        self._cf, self._fl, self._lp, self._R = p.force_constant, p.flux_constant, p.l_PM, p.R
        self._N, self._invN, self._weight = p.N, 1.0 / p.N, p.m * G
        self._mass_key = None
        self.inputs = PlantInputs()
        flux = tuple(magnet.flux_from_current(p, 0.0, z_start, s) for s in self.pm_scale)
        #: state: z, theta, phi, dz, dtheta, dphi, lambda_1..4
        self.x = [z_start, 0.0, 0.0, 0.0, 0.0, 0.0, *flux]
        self._out_of = None
        self.time = 0.0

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
            self._minv = tuple(tuple((d[i] if i == j else 0.0) - m_load * w[i] * w[j] / den
                                     for j in range(3)) for i in range(3))
            self._mass_key = key
        return self._minv

    def derivative(self, x, u: PlantInputs):
        """Time derivative of the state ``x`` under inputs ``u``.

        Written out for speed (it is the innermost loop of every run): per
        pole, the gap from the pose, the current from the flux linkage, the
        attractive force of eq. (3) (calibrated), the contact force if any, and
        the coil's dlambda/dt = e - R i.
        """
        z, th, ph, dz, dth, dph = x[0], x[1], x[2], x[3], x[4], x[5]
        cf, fl, lp, R = self._cf, self._fl, self._lp, self._R
        Qz = self._weight + u.m_load * G + u.F_z
        Qa = u.T_alpha - u.m_load * G * u.x_load
        Qb = u.T_beta - u.m_load * G * u.y_load
        e = u.e
        dflux = [0.0, 0.0, 0.0, 0.0]
        for k, (xk, yk, Ek, EkN) in enumerate(self._poles):
            gap = z - xk * th - yk * ph
            g = (gap if gap > 0.0 else 0.0) + lp
            mmf = x[6 + k] * g / fl * self._N          # E_k + N i_k
            f = cf * mmf * mmf / (g * g)
            dflux[k] = e[k] - R * (mmf - Ek) * self._invN
            if gap < GAP_TRACK or gap > GAP_STOPS:
                # contacts: the track pushes down (+), the stops push up (-)
                rate = dz - xk * dth - yk * dph
                if gap < GAP_TRACK:
                    c = CONTACT_STIFFNESS * (GAP_TRACK - gap) - CONTACT_DAMPING * rate
                    f -= c if c > 0.0 else 0.0
                else:
                    c = CONTACT_STIFFNESS * (gap - GAP_STOPS) + CONTACT_DAMPING * rate
                    f += c if c > 0.0 else 0.0
            # an upward force f at (xk, yk) gives -f (1, -xk, -yk)
            Qz -= f
            Qa += f * xk
            Qb += f * yk
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = self._inverse_mass(
            u.m_load, u.x_load, u.y_load)
        return (dz, dth, dph,
                m00 * Qz + m01 * Qa + m02 * Qb,
                m10 * Qz + m11 * Qa + m12 * Qb,
                m20 * Qz + m21 * Qa + m22 * Qb,
                dflux[0], dflux[1], dflux[2], dflux[3])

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
            k1 = f(x, u)
            k2 = f([a + h2 * b for a, b in zip(x, k1)], u)
            k3 = f([a + h2 * b for a, b in zip(x, k2)], u)
            k4 = f([a + dt * b for a, b in zip(x, k3)], u)
            x = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4)
                 for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
        self.x = x
        self.time += h

    # -- outputs -------------------------------------------------------------
    def _outputs(self):
        """(gaps, currents, forces) of the present state, computed once per state."""
        x = self.x
        if self._out_of is not x:
            z, th, ph = x[0], x[1], x[2]
            p = self.p
            gaps = tuple(z - xk * th - yk * ph for xk, yk in zip(self._xk, self._yk))
            cur = tuple(magnet.current_from_flux(p, x[6 + k], g, s)
                        for k, (g, s) in enumerate(zip(gaps, self.pm_scale)))
            forces = tuple(magnet.pole_force(p, g, i, s) for g, i, s in zip(gaps, cur, self.pm_scale))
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
        return sum(self.p.R * i * i for i in self.currents)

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
