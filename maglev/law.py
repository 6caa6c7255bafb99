"""The law: one sample of the paper's controller for a given design (C twin: ``law.c``).

``sample`` runs, per degree of freedom: ``correct`` (the observer, a current estimator),
``lift_references`` (the gap command, or semi-zero-power's, eq. 25), ``control_law`` (state
feedback with the integral of eq. 18 or 21, or eq. 17's gain), ``limit`` (eq. 1, +/- e_max and
the current limits), ``integrate`` (back-calculation) and ``predict``.

The law owns its state (``LawState``): only this module writes it, through ``rest``, ``start``,
``sample``, ``switch`` (the one bumpless carry-over of every change of design) and
``repredict``. The supervisor chooses the design; the observer's states are named in
``maglev.observer_states``. Coordinates: lift = g_op - gap, di = i - i_op, F_d downward.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from operator import mul

from . import geometry
from .design import DofDesign
from .modes import MODES, SEMI_ZERO_POWER, ZERO_POWER
from .observer_states import DI, FORCE, LIFT, MAX, PLANT, RATE


@dataclass(frozen=True, slots=True)
class Design:
    """Everything one sample of the law needs, for one operating point, period, delay and coil.

    Attributes
    ----------
    dofs : tuple of 3 DofDesign
        The degrees of freedom's controllers and observers (``maglev.design``).
    g_op, i_op, e_op : tuple of 3 float
        Operating point: (gap [m], 0, 0), (current [A], 0, 0), (R i_op [V], 0, 0).
    period, delay : float, int
        Sample period [s] and delay (0 or 1) the design is made for.
    lpf : float
        Gain of the semi-zero-power low-pass, 1 - exp(-2 pi fc period) [-].
    limit : tuple of 3 float
        The current limiter's line (R - a, a i_min, a i_max), a = L / CURRENT_LIMIT_TAU [V].
    e_max, z_min, z_max : float
        Amplifier voltage limit per coil [V]; range of the gap command [m].
    disturbance_observer : bool
        Whether the observer estimates F_d (eq. 22).
    """

    dofs: tuple
    g_op: tuple
    i_op: tuple
    e_op: tuple
    period: float
    delay: int
    lpf: float
    limit: tuple
    e_max: float
    z_min: float
    z_max: float
    disturbance_observer: bool


@dataclass(slots=True)
class LawState:
    """What one sample of the law leaves for the next (every value immutable).

    Attributes
    ----------
    mode : int or None
        Mode of the last sample, or the one ``switch`` carried into (None before the first).
    xbar, xhat : tuple
        Observer predictions and last estimates per degree of freedom (``maglev.observer_states``).
    uI, e_prev : tuple
        Integral part of each virtual voltage, and the virtual voltage applied last [V].
    Flpf : tuple
        Low-passed disturbance estimates of semi-zero-power control [N].
    z_star, Fd : float
        Gap command followed [m] (the gap, in zero-power); vertical disturbance, downward [N].
    out : tuple of 4 float
        Coil voltages of the last sample [V].
    """

    mode: int | None
    xbar: tuple
    xhat: tuple
    uI: tuple
    e_prev: tuple
    Flpf: tuple
    z_star: float
    Fd: float
    out: tuple

    def copy(self) -> "LawState":
        """An exact, independent copy (the values are immutable)."""
        return LawState(self.mode, self.xbar, self.xhat, self.uI, self.e_prev, self.Flpf,
                        self.z_star, self.Fd, self.out)


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def feedback(D: DofDesign, xh, de_prev: float) -> float:
    """Proportional part F x of one degree of freedom [V]: estimate ``xh``, last voltage
    deviation ``de_prev`` = e_prev - e_op [V] (the delay design's state)."""
    F = D.Fx
    return F[0] * xh[LIFT] + F[1] * xh[RATE] + F[2] * xh[DI] + D.Fu * de_prev


def predict(design: Design, xhat, acting) -> tuple:
    """Observer predictions over the coming sample, x_bar+ = Phi x_hat + Gam de + off, with
    ``acting`` the virtual voltage [V] that acts over it."""
    xbar = []
    for D, xh, a, eo in zip(design.dofs, xhat, acting, design.e_op):
        de = a - eo
        if len(xh) == MAX and D.held:
            # the disturbance observer's five states written out (faster), the same sums in the
            # same order as the general case; its two disturbances hold (``DofDesign.held``)
            x0, x1, x2, x3, x4 = xh
            (a0, a1, a2, a3, a4), (b0, b1, b2, b3, b4), (c0, c1, c2, c3, c4) = D.Phi[:PLANT]
            g0, g1, g2 = D.Gam[:PLANT]
            o0, o1, o2 = D.off[:PLANT]
            xbar.append((a0 * x0 + a1 * x1 + a2 * x2 + a3 * x3 + a4 * x4 + g0 * de + o0,
                         b0 * x0 + b1 * x1 + b2 * x2 + b3 * x3 + b4 * x4 + g1 * de + o1,
                         c0 * x0 + c1 * x1 + c2 * x2 + c3 * x3 + c4 * x4 + g2 * de + o2,
                         x3, x4))
        elif D.held:
            xbar.append(tuple([sum(map(mul, row, xh)) + g * de + o
                               for row, g, o in zip(D.Phi[:PLANT], D.Gam, D.off)])
                        + tuple(xh[PLANT:]))
        else:
            xbar.append(tuple([sum(map(mul, row, xh)) + g * de + o
                               for row, g, o in zip(D.Phi, D.Gam, D.off)]))
    return tuple(xbar)


def correct(design: Design, xbar, gv, iv) -> tuple:
    """Observer correction (current estimator): x_hat = x_bar + M (y - C x_bar)."""
    xhat = []
    for D, xb, g_op, g, i, i_op in zip(design.dofs, xbar, design.g_op, gv, iv, design.i_op):
        r0 = g_op - g - xb[LIFT]     # measured lift minus predicted
        r1 = i - i_op - xb[DI]       # measured current deviation minus predicted
        if len(xb) == MAX:      # written out, as in ``predict``
            x0, x1, x2, x3, x4 = xb
            (a0, a1), (b0, b1), (c0, c1), (d0, d1), (f0, f1) = D.M
            xhat.append((x0 + a0 * r0 + a1 * r1, x1 + b0 * r0 + b1 * r1,
                         x2 + c0 * r0 + c1 * r1, x3 + d0 * r0 + d1 * r1,
                         x4 + f0 * r0 + f1 * r1))
        else:
            xhat.append(tuple([x + m0 * r0 + m1 * r1 for x, (m0, m1) in zip(xb, D.M)]))
    return tuple(xhat)


def _low_pass_start(design: Design, st: LawState) -> tuple:
    """The semi-zero-power low-pass at the force that carries the present command with zero
    current (eq. 25 solved for Flpf): the command then starts where it was [N]."""
    g_op, i_op = design.g_op, design.i_op
    flpf = []
    for j, D in enumerate(design.dofs):
        last = st.z_star if j == 0 else -(st.xhat[j][LIFT])
        flpf.append(D.f_off - D.K_B * i_op[j] + D.K_A * (g_op[j] - last))
    return tuple(flpf)


def lift_references(design: Design, st: LawState, xhat, z_ref: float, mode: int) -> list:
    """The lift each degree of freedom's gap-length loop follows [m] (``st.Flpf`` advanced)."""
    g_op, i_op = design.g_op, design.i_op
    if mode == SEMI_ZERO_POWER and design.disturbance_observer:
        flpf = list(st.Flpf)
        lift_ref = [0.0, 0.0, 0.0]
        a = design.lpf
        for j, D in enumerate(design.dofs):
            flpf[j] += a * (xhat[j][FORCE] - flpf[j])
            # eq. (25): the lift at which the current would be i* = 0
            zs = g_op[j] - (flpf[j] - D.f_off + D.K_B * i_op[j]) / D.K_A
            if j == 0:
                zs = _clamp(zs, design.z_min, design.z_max)
            lift_ref[j] = g_op[j] - zs
        st.Flpf = tuple(flpf)
        return lift_ref
    zs = _clamp(z_ref, design.z_min, design.z_max) if math.isfinite(z_ref) else st.z_star
    return [g_op[0] - zs, 0.0, 0.0]


def control_law(design: Design, st: LawState, xhat, lift_ref, starting: bool) -> list:
    """Virtual voltage deviations e - e_op before the limits [V] (on the ``starting`` sample
    ``st.uI`` is set to give the voltage at rest)."""
    e_op, e_prev = design.e_op, st.e_prev
    uI = list(st.uI)
    e_cmd = [0.0, 0.0, 0.0]
    for j, D in enumerate(design.dofs):
        # ``feedback``, written in
        F, xh = D.Fx, xhat[j]
        fb = F[0] * xh[LIFT] + F[1] * xh[RATE] + F[2] * xh[DI] + D.Fu * (e_prev[j] - e_op[j])
        if D.Fw == 0.0:        # eq. (17): preliminary gain, no integral
            e_cmd[j] = D.Kr * lift_ref[j] - fb
        else:
            if starting:
                # the integral part that gives the voltage just applied
                uI[j] = (e_prev[j] - e_op[j]) + fb
            e_cmd[j] = uI[j] - fb
    st.uI = tuple(uI)
    return e_cmd


def limit(design: Design, e_cmd, currents) -> tuple:
    """Coil voltages of eq. (1), within +/- e_max and the current limits [V]."""
    e_op = design.e_op
    coil = geometry.to_poles(e_cmd[0] + e_op[0], e_cmd[1] + e_op[1], e_cmd[2] + e_op[2])
    emax = design.e_max
    slope, lo0, hi0 = design.limit
    lim = []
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
    return tuple(lim)


def integrate(design: Design, st: LawState, ev, e_cmd, gv, iv, lift_ref, mode: int) -> None:
    """Back-calculation: the integral part that gives the limited voltage ``ev``, then the
    integral of the current (zero-power, command 0) or of the lift error."""
    e_op, g_op, Ts = design.e_op, design.g_op, design.period
    zero_power = mode == ZERO_POWER
    uI = list(st.uI)
    for j, D in enumerate(design.dofs):
        if D.Fw != 0.0:
            err = iv[j] if zero_power else (g_op[j] - gv[j]) - lift_ref[j]
            uI[j] += (ev[j] - e_op[j]) - e_cmd[j] - D.Fw * Ts * err
    st.uI = tuple(uI)


def sample(design: Design, st: LawState, gv, iv, currents, z_ref: float, mode: int) -> tuple:
    """One sample of the law: the four coil voltages [V]; ``st`` advanced.

    ``gv``, ``iv``: virtual gaps [m, rad] and currents [A] (eq. 1); ``currents``: the four coil
    currents [A]; ``z_ref``: gap command [m] (not finite: the last one); ``mode``: 0 gap-length,
    1 zero-power, 2 semi-zero-power, ``st.mode`` or any on the first sample.

    Raises
    ------
    ValueError
        For a mode other than the state's (a change of mode goes through ``switch``); ``st`` is
        then unchanged.
    """
    starting = st.mode is None
    if not starting and mode != st.mode:
        raise ValueError(f"the law runs in mode {st.mode}, not {mode}: a change of mode goes "
                         f"through switch")
    xhat = correct(design, st.xbar, gv, iv)                                 # 1
    if starting and mode == SEMI_ZERO_POWER and design.disturbance_observer:
        st.Flpf = _low_pass_start(design, st)
    lift_ref = lift_references(design, st, xhat, z_ref, mode)               # 2
    e_cmd = control_law(design, st, xhat, lift_ref, starting)               # 3
    coil = limit(design, e_cmd, currents)                                   # 4
    ev = geometry.to_virtual(coil)
    integrate(design, st, ev, e_cmd, gv, iv, lift_ref, mode)                # 5
    st.xbar = predict(design, xhat, st.e_prev if design.delay else ev)      # 6
    # 7: what the sample leaves
    st.xhat = xhat
    st.e_prev = ev
    st.z_star = gv[0] if mode == ZERO_POWER else design.g_op[0] - lift_ref[0]
    st.Fd = xhat[0][FORCE] if design.disturbance_observer else 0.0
    st.mode = mode
    st.out = coil
    return coil


def rest(g_op: float, i_op: float, gap: float, current: float, voltage: float,
         states: int) -> LawState:
    """The law at rest at ``gap`` [m] with ``current`` [A] and coil ``voltage`` [V], waiting for a
    measurement; ``g_op`` [m], ``i_op`` [A] the first design's operating point, ``states`` the
    observer's order (``maglev.observer_states.order``).
    """
    zeros = (0.0,) * states
    vertical = [0.0] * states
    vertical[LIFT] = g_op - gap
    vertical[DI] = current - i_op
    vertical = tuple(vertical)
    return LawState(mode=None, xbar=(vertical, zeros, zeros), xhat=(vertical, zeros, zeros),
                    uI=(0.0, 0.0, 0.0), e_prev=(voltage, 0.0, 0.0), Flpf=(0.0, 0.0, 0.0),
                    z_star=gap, Fd=0.0, out=(voltage,) * 4)


def start(st: LawState, gv, iv) -> None:
    """The tilts' predictions and the gap command started at the first measurement, virtual gaps
    ``gv`` [m, rad] and currents ``iv`` [A].
    """
    n = len(st.xbar[1])
    tilts = []
    for j in (1, 2):
        x = [0.0] * n
        x[LIFT] = -gv[j]
        x[DI] = iv[j]
        tilts.append(tuple(x))
    st.xbar = (st.xbar[0], *tilts)
    st.z_star = gv[0]


def repredict(design: Design, st: LawState, acting) -> None:
    """The last prediction made again, from the last estimates with ``design``, for the coil
    voltages ``acting`` [V] (four): those that acted over the sample under another delay."""
    st.xbar = predict(design, st.xhat, geometry.to_virtual(acting))


def switch(old: Design, new: Design, st: LawState, mode: int) -> None:
    """Carry the law over from design ``old`` to ``new`` run in ``mode``, bumplessly: the one
    carry-over of every change of design (``docs/controller.md``). ValueError for a mode not 0, 1,
    2, or before the first sample; ``st`` is then unchanged.
    """
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r} is out of range: allowed 0, 1, 2")
    if st.mode is None:
        raise ValueError("the law has run no sample: there is nothing to carry over")
    xhat, e_prev, uI = st.xhat, st.e_prev, st.uI
    e_old, e_new = old.e_op, new.e_op
    dg, di = new.g_op[0] - old.g_op[0], old.i_op[0] - new.i_op[0]
    st.xbar = (_moved(st.xbar[0], dg, di), *st.xbar[1:])
    st.xhat = moved = (_moved(xhat[0], dg, di), *xhat[1:])
    # per degree of freedom uI = u + F_new x - F_old x + e_op_old - e_op_new, ``feedback``
    # written out (the same sums in the same order: a changing-step host switches at every step)
    out = []
    for D, N, x, y, u, ep, eo, en in zip(old.dofs, new.dofs, xhat, moved, uI, e_prev, e_old,
                                         e_new):
        F, G = D.Fx, N.Fx
        fo = F[0] * x[LIFT] + F[1] * x[RATE] + F[2] * x[DI] + D.Fu * (ep - eo)
        fn = G[0] * y[LIFT] + G[1] * y[RATE] + G[2] * y[DI] + N.Fu * (ep - en)
        if D.Fw == 0.0:
            u = (ep - eo) + fo
        out.append(u + (fn - fo + eo - en))
    st.uI = tuple(out)
    if (mode == SEMI_ZERO_POWER and st.mode != SEMI_ZERO_POWER
            and new.disturbance_observer):
        st.Flpf = _low_pass_start(new, st)
    st.mode = mode


def _moved(x: tuple, dg: float, di: float) -> tuple:
    """A vertical observer state re-expressed about an operating point ``dg`` [m] higher in
    gap and ``di`` [A] lower in current."""
    y = list(x)
    y[LIFT] += dg
    y[DI] += di
    return tuple(y)


def estimate(st: LawState, dof: int, state: int) -> float:
    """The last estimate of observer state ``state`` (``maglev.observer_states``) of degree of
    freedom ``dof`` (0 z, 1 alpha, 2 beta); 0 for a state the observer does not have."""
    x = st.xhat[dof]
    return x[state] if state < len(x) else 0.0
