"""The discrete controller: observers, gap-length, zero-power and semi-zero-power control.

One instance controls all three degrees of freedom. Each sample it

1. decomposes the measured gaps and currents into virtual (z, alpha, beta)
   quantities with eq. (1) (``maglev.geometry``);
2. picks the operating point its linear models are taken at (gain
   scheduling, below) and corrects each degree of freedom's observer
   (Luenberger, or the disturbance observer of eq. 22) with the measurement;
3. computes each degree of freedom's virtual voltage by state feedback with
   the integral of the gap deviation (gap-length control, eq. 18), of the
   current (zero-power control, eq. 21), or, in semi-zero-power control
   (Fig. 10, eq. 25), gap-length control whose command is moved by the
   low-passed disturbance estimate so that the steady current goes to zero;
4. composes the coil voltages with eq. (1), limits them to the amplifier's
   +/- e_max and so that no coil current is driven past i_min (the flux of a
   pole reverses at -E_PM / N) or i_max, and feeds the limited voltages back to
   the integrators (no wind-up) and the observers.

Sample period. Ts defaults to 1 ms: the paper's controller is a PC with A/D
and D/A boards, the Kessler poles (|s| = 57 rad/s at tau = 0.05 s) and the
observer's (about 4 to 5.5 times faster) lie far inside the Nyquist band of
1 kHz, so the discrete design behaves like the paper's continuous one while a
sample stays cheap enough for a software controller.

Gain scheduling. A design made only at z0 = 5.49 mm is unstable at 7 mm and
beyond in gap-length mode (see ``../shared/design-notes.md``); the linear
model depends on the gap and on the current. The controller therefore
designs at the operating point it is at: the measured centre gap and common
current, low-passed, select a cell of a grid (0.25 mm by 0.5 A) with
hysteresis, and each cell's design is computed from the nominal parameters
when it is first used (``maglev.design.cached_design``). A change of cell or of
mode keeps the voltage continuous: the integral states carry over a change of
cell, whose operating points all are equilibria of the nominal model (the
voltage moves only by the small change of the gains times the small deviation
from the operating point), and a change of mode resets them so that the new
law gives the voltage just applied (bumpless transfer).

Coordinates are the paper's: lift = g_op - gap (positive when the magnet
rises), current deviation di = i - i_op, and F_d positive downward.
"""
from __future__ import annotations

import math
from operator import mul

from . import geometry
from .design import VOLTAGE_DISTURBANCE, cached_design
from .modes import GAP_LENGTH, MODES, SEMI_ZERO_POWER, ZERO_POWER
from .parameters import GAP_STOPS, GAP_TRACK, MagnetParameters, check_range
from .sensors import GapSensorMonitor

#: Grid of the gain schedule: gap [m] and current [A] per cell.
CELL_GAP, CELL_CURRENT = 0.25e-3, 0.5
#: A cell is left when the operating point is this many cell widths from its centre.
HYSTERESIS = 0.75
#: Time constant of the low-pass filter on the scheduling variables [s]. The
#: schedule must follow the magnet closely: with 2 ms a 5 mm -> 7 mm step
#: overshoots by 6.7 % (Kessler's linear response: 6.2 %), with 20 ms by 9 %.
SCHEDULE_TAU = 2e-3
#: Time constant with which the current limiter lets a current approach its limit [s].
CURRENT_LIMIT_TAU = 2e-3


class MaglevController:
    """Discrete 3-degree-of-freedom controller of the 4-pole hybrid magnet.

    Parameters
    ----------
    params : MagnetParameters
        Nominal plant the design uses (Table 1 by default).
    Ts : float
        Sample period [s].
    tau : float
        Kessler equivalent time constant [s].
    fc : float
        Cut-off of the semi-zero-power low-pass filter [Hz].
    e_max : float
        Amplifier voltage limit per coil [V].
    delay_steps : int
        Computational delay the design assumes: 0 (the voltage computed from
        the samples at t acts from t) or 1 (it acts one sample later, as under
        a Jacobi master).
    disturbance_observer : bool
        Use the disturbance observer of eq. (22) (default) or the plain
        Luenberger observer of eq. (12).
    integral : bool
        Gap-length control with the integral of the gap deviation (default)
        or with the preliminary gain of eq. (17) only (Fig. 6 (a)).
    z_min, z_max : float
        Range of the gap command [m]; the semi-zero-power command is kept in it.
    i_min, i_max : float
        Coil current limits [A]; i_min must stay above -E_PM / N.
    """

    def __init__(self, params: MagnetParameters | None = None, Ts: float = 1e-3,
                 tau: float = 0.05, fc: float = 0.5, e_max: float = 24.0,
                 delay_steps: int = 0, disturbance_observer: bool = True,
                 integral: bool = True, z_min: float = 4e-3, z_max: float = 10e-3,
                 i_min: float | None = None, i_max: float = 15.0):
        self.p = params or MagnetParameters()
        self.p.validate()
        p = self.p
        check_range("Ts", Ts, 0.0, 0.01)
        check_range("tau", tau, 10 * Ts, 10.0)
        check_range("fc", fc, 0.0, 0.5 / Ts, lo_inclusive=True)
        check_range("e_max", e_max, 0.0, 1e4)
        if delay_steps not in (0, 1):
            raise ValueError(f"parameter delay_steps = {delay_steps!r} is out of range: allowed 0 or 1")
        flux_reversal = -p.E_PM / p.N
        i_min = 0.8 * flux_reversal if i_min is None else i_min
        check_range("i_min", i_min, flux_reversal, 0.0)
        check_range("i_max", i_max, 0.0, 1e3)
        check_range("z_min", z_min, GAP_TRACK, GAP_STOPS)
        check_range("z_max", z_max, z_min, GAP_STOPS)
        self.Ts, self.tau, self.fc, self.e_max = Ts, tau, fc, e_max
        self.delay_steps = delay_steps
        self.dob = bool(disturbance_observer)
        self.integral = bool(integral)
        self.z_min, self.z_max, self.i_min, self.i_max = z_min, z_max, i_min, i_max
        self._lpf = 1.0 - math.exp(-2.0 * math.pi * fc * Ts)
        self._sched = 1.0 - math.exp(-Ts / SCHEDULE_TAU)
        a = p.L / CURRENT_LIMIT_TAU
        self._limit = (p.R - a, a * i_min, a * i_max)
        #: plausibility of the gap readings (maglev.sensors); its ``fault`` and ``events`` say what it did
        self.sensors = GapSensorMonitor(Ts, i_min=i_min, i_max=i_max)
        self.reset()

    # -- state ---------------------------------------------------------------
    def reset(self, gap: float | None = None, current: float = 0.0) -> None:
        """Start afresh, at rest at ``gap`` (default z0) with ``current``."""
        gap = self.p.z0 if gap is None else gap
        no = (5 if VOLTAGE_DISTURBANCE else 4) if self.dob else 3   # observer states
        self.cell = self._cell_of(gap, current)
        g_op, i_op = self._cell_centre(self.cell)
        xbar_z = [g_op - gap, 0.0, current - i_op] + [0.0] * (no - 3)
        self.s = {
            "xbar": [xbar_z, [0.0] * no, [0.0] * no],   # observer predictions
            "uI": [0.0, 0.0, 0.0],          # integral part of each virtual voltage [V]
            "e_prev": [self.p.R * current, 0.0, 0.0],  # virtual voltage applied last [V]
            "Flpf": [0.0, 0.0, 0.0],        # low-passed disturbance estimates [N]
            "sched": [gap, current],        # low-passed scheduling variables
            "cell": list(self.cell),
            "mode": None, "count": 0,
            "out": [self.p.R * current] * 4,
            "zstar": gap, "Fd": 0.0, "xhat": [list(xbar_z), [0.0] * no, [0.0] * no],
        }
        self._initialised = False
        self._sync_designs()

    def get_state(self):
        """The whole internal state (a deep copy), for a rollback."""
        # every value of self.s is a number, a list of numbers or a list of lists of numbers:
        # copying two levels deep copies it all (this runs before every FMU step)
        state = {k: ([x[:] if type(x) is list else x for x in v] if type(v) is list else v)
                 for k, v in self.s.items()}
        state["init"] = self._initialised
        state["sensors"] = self.sensors.get_state()
        return state

    def set_state(self, state) -> None:
        state = dict(state)
        self._initialised = state.pop("init")
        self.sensors.set_state(state.pop("sensors", None))
        self.s = {k: ([list(v) if isinstance(v, list) else v for v in state[k]] if isinstance(state[k], list) else state[k])
                  for k in state}
        self.cell = tuple(self.s["cell"])
        self._sync_designs()

    # -- scheduling ----------------------------------------------------------
    def _cell_of(self, gap, current):
        g = min(max(gap, 3e-3), 11e-3)
        i = min(max(current, self.i_min), self.i_max)
        return (round(g / CELL_GAP), round(i / CELL_CURRENT))

    @staticmethod
    def _cell_centre(cell):
        return cell[0] * CELL_GAP, cell[1] * CELL_CURRENT

    def _design(self, dof, mode):
        g_op, i_op = self._cell_centre(self.cell)
        integral = self.integral or mode == ZERO_POWER
        return cached_design(self.p, dof, g_op, i_op, self.Ts, self.tau,
                             ZERO_POWER if mode == ZERO_POWER else GAP_LENGTH,
                             self.delay_steps, self.dob, integral)

    def _sync_designs(self):
        self.g_op, self.i_op = self._cell_centre(self.cell)
        self.e_op = (self.p.R * self.i_op, 0.0, 0.0)
        self._gop3, self._iop3 = (self.g_op, 0.0, 0.0), (self.i_op, 0.0, 0.0)
        self._designs = {}

    def designs(self, mode):
        """The three degrees of freedom's designs for ``mode`` in the present cell."""
        d = self._designs.get(mode)
        if d is None:
            d = self._designs[mode] = [self._design(j, mode) for j in range(3)]
        return d

    def _feedback(self, D, j, xh):
        """Proportional part F x of degree of freedom j with design D [V]."""
        de_prev = self.s["e_prev"][j] - self.e_op[j]
        return D.Fx[0] * xh[0] + D.Fx[1] * xh[1] + D.Fx[2] * xh[2] + D.Fu * de_prev

    def _reschedule(self, gz, iz, mode):
        """Follow the operating point; on a change of cell, carry the control law over.

        The voltage is e = e_op + uI - F x_hat. On a change of cell the
        estimates are re-expressed about the new operating point and uI is
        moved so that the new law would have given the voltage just applied
        (the velocity form of the scheduled controller): the next voltage then
        differs from it only by the new law's increment.
        """
        s = self.s
        a = self._sched
        s["sched"][0] += a * (gz - s["sched"][0])
        s["sched"][1] += a * (iz - s["sched"][1])
        if not self.integral and mode != ZERO_POWER:
            # The law without integral (eq. 17) is positional, e = e_op + Kr lift_ref - F x,
            # with no integral state to absorb a change of cell: a schedule that follows the
            # magnet would cancel its own feedback (a 1 kg payload sets off a growing
            # oscillation). It keeps the design of the cell it started in.
            return False
        g_c, i_c = self._cell_centre(self.cell)
        if (abs(s["sched"][0] - g_c) <= HYSTERESIS * CELL_GAP and
                abs(s["sched"][1] - i_c) <= HYSTERESIS * CELL_CURRENT):
            return False
        new = self._cell_of(*s["sched"])
        if new == self.cell:
            return False
        old_fb = [self._feedback(self.designs(mode)[j], j, s["xhat"][j]) for j in range(3)]
        old_eop = self.e_op
        self.cell = new
        s["cell"] = list(new)
        self._sync_designs()
        # re-express the vertical estimates about the new point
        for xv in (s["xbar"][0], s["xhat"][0]):
            xv[0] += self.g_op - g_c
            xv[2] += i_c - self.i_op
        for j in range(3):
            new_fb = self._feedback(self.designs(mode)[j], j, s["xhat"][j])
            s["uI"][j] += new_fb - old_fb[j] + old_eop[j] - self.e_op[j]
        return True

    # -- one sample ----------------------------------------------------------
    def sample(self, gaps, currents, z_ref: float, mode: int):
        """One controller sample: measurements in, four coil voltages [V] out.

        Parameters
        ----------
        gaps : sequence of 4 float
            Measured gaps of poles 1..4 [m].
        currents : sequence of 4 float
            Measured coil currents [A].
        z_ref : float
            Gap command of gap-length mode [m].
        mode : int
            0 gap-length, 1 zero-power, 2 semi-zero-power.
        """
        s = self.s
        if mode not in MODES:
            raise ValueError(f"input mode = {mode!r} is out of range: allowed 0, 1, 2")
        if not self._initialised and max(gaps) <= GAP_TRACK and not any(currents):
            # No measurement yet: every gap at or below 0 and no current at all is what
            # unconnected inputs read (fmpy.ssp starts every connector at 0). Starting the
            # observers there and seeing the magnet 5 mm away a sample later would read as
            # a fall at 5 m/s; the controller waits, with zero voltage, for a measurement.
            return tuple(s["out"])
        gaps = self.sensors.check(gaps, currents)   # a stuck or dropped-out gap sensor replaced
        gv = geometry.to_virtual(gaps)
        iv = geometry.to_virtual(currents)
        if not self._initialised:
            # first sample: start the observers at the measurement
            self.reset(gv[0], iv[0])
            s = self.s
            s["xbar"][1][0] = -gv[1]
            s["xbar"][2][0] = -gv[2]
            s["xbar"][1][2] = iv[1]
            s["xbar"][2][2] = iv[2]
            s["zstar"] = gv[0]
            self._initialised = True
        changed = s["mode"] != mode   # includes the first sample: start bumpless
        designs = self.designs(mode)
        g_op, i_op, e_op = self._gop3, self._iop3, self.e_op
        xbar, e_prev, Flpf, uI = s["xbar"], s["e_prev"], s["Flpf"], s["uI"]
        szp = mode == SEMI_ZERO_POWER and self.dob
        e_cmd = [0.0, 0.0, 0.0]
        lift_ref = [0.0, 0.0, 0.0]
        xhat_all = [None, None, None]
        for j, D in enumerate(designs):
            # observer correction (current estimator) with the lift and current measured
            xb = xbar[j]
            r0 = g_op[j] - gv[j] - xb[0]
            r1 = iv[j] - i_op[j] - xb[2]
            xh = [a + m0 * r0 + m1 * r1 for a, (m0, m1) in zip(xb, D.M)]
            xhat_all[j] = xh
            # the command the gap-length loop follows
            if szp:
                if changed:
                    # bumpless: the command starts where the last one was
                    last = s["zstar"] if j == 0 else -(s["xhat"][j][0])
                    Flpf[j] = D.f_off - D.K_B * i_op[j] + D.K_A * (g_op[j] - last)
                Flpf[j] += self._lpf * (xh[3] - Flpf[j])
                # eq. (25): the lift at which the current would be i* = 0
                zs = g_op[j] - (Flpf[j] - D.f_off + D.K_B * i_op[j]) / D.K_A
                if j == 0:
                    zs = self.z_min if zs < self.z_min else (self.z_max if zs > self.z_max else zs)
                lift_ref[j] = g_op[j] - zs
            elif j == 0:
                zs = min(max(z_ref, self.z_min), self.z_max) if math.isfinite(z_ref) else s["zstar"]
                lift_ref[0] = g_op[0] - zs
            Fx = D.Fx
            de_prev = e_prev[j] - e_op[j]
            fb = Fx[0] * xh[0] + Fx[1] * xh[1] + Fx[2] * xh[2] + D.Fu * de_prev
            if D.Fw == 0.0:        # eq. (17): preliminary gain, no integral
                e_cmd[j] = D.Kr * lift_ref[j] - fb
            else:
                if changed:
                    # bumpless: the integral part that gives the voltage just applied
                    uI[j] = de_prev + fb
                e_cmd[j] = uI[j] - fb
        # compose, limit, project back
        coil = geometry.to_poles(e_cmd[0] + e_op[0], e_cmd[1] + e_op[1], e_cmd[2] + e_op[2])
        lim = []
        emax = self.e_max
        slope, lo0, hi0 = self._limit
        for ek, i in zip(coil, currents):
            # the voltage that would take the current to its limit in CURRENT_LIMIT_TAU
            lo_raw = slope * i + lo0
            hi_raw = slope * i + hi0
            lo = lo_raw if lo_raw > -emax else -emax
            hi = hi_raw if hi_raw < emax else emax
            if lo > hi:
                # a current so far beyond a limit that even the full voltage cannot bring it
                # back in CURRENT_LIMIT_TAU: the full voltage against it
                lo = hi = -emax if hi_raw < -emax else emax
            lim.append(lo if ek < lo else (hi if ek > hi else ek))
        ev = geometry.to_virtual(lim)
        zero_power = mode == ZERO_POWER
        Ts = self.Ts
        for j, D in enumerate(designs):
            de_applied = ev[j] - e_op[j]
            if D.Fw != 0.0:
                # back-calculation: the integral part that gives the limited voltage,
                # then the integral of the current (command 0) or of the lift error
                err = iv[j] if zero_power else (g_op[j] - gv[j]) - lift_ref[j]
                uI[j] += de_applied - e_cmd[j] - D.Fw * Ts * err
            # observer prediction over the coming sample
            de_int = (e_prev[j] if self.delay_steps else ev[j]) - e_op[j]
            xh = xhat_all[j]
            xbar[j] = [sum(map(mul, row, xh)) + g * de_int + o
                       for row, g, o in zip(D.Phi, D.Gam, D.off)]
            e_prev[j] = ev[j]
        s["xhat"] = xhat_all
        s["zstar"] = gv[0] if zero_power else g_op[0] - lift_ref[0]
        s["Fd"] = xhat_all[0][3] if self.dob else 0.0
        s["mode"] = mode
        s["count"] += 1
        s["out"] = lim
        # gain scheduling for the next sample
        self._reschedule(gv[0], iv[0], mode)
        return tuple(lim)

    def step(self, h: float, gaps, currents, z_ref: float, mode: int):
        """Run the samples of a communication step of ``h`` = n Ts, inputs held."""
        n = round(h / self.Ts)
        if n < 1 or abs(n * self.Ts - h) > 1e-9 * max(1.0, h):
            raise ValueError(f"step size {h!r} s is not a whole number of sample periods Ts = {self.Ts!r} s")
        out = None
        for _ in range(n):
            out = self.sample(gaps, currents, z_ref, mode)
        return out

    # -- outputs -------------------------------------------------------------
    @property
    def voltages(self):
        """Coil voltage commands e1..e4 [V] of the last sample."""
        return tuple(self.s["out"])

    @property
    def Fd_hat(self) -> float:
        """Estimated vertical disturbance force, downward positive [N]."""
        return self.s["Fd"]

    @property
    def z_star(self) -> float:
        """Gap command the gap-length loop follows [m] (the gap, in zero-power mode)."""
        return self.s["zstar"]

    @property
    def torque_hat(self):
        """Estimated disturbance torques (T_alpha, T_beta) [N m]: F_d of a tilt is -T / d."""
        if not self.dob:
            return (0.0, 0.0)
        return (-self.p.d * self.s["xhat"][1][3], -self.p.d * self.s["xhat"][2][3])

    @property
    def gap_rate_hat(self) -> float:
        """Estimated rate of the centre gap [m/s] (minus the lift rate)."""
        return -self.s["xhat"][0][1]

    @property
    def gap_hat(self) -> float:
        """Estimated centre gap [m]."""
        return self.g_op - self.s["xhat"][0][0]
