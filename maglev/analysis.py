"""Linear discrete closed loops, as implemented: the Bode diagrams of Figs. 13, 14 and eigenvalues.

``closed_loop`` builds the vertical loop sample by sample as ``MaglevController.sample`` computes
it, about the operating point the implementation settles at: the plant (eq. 12 with the force
input of eq. 22) held over Ts; the design of the gain-schedule cell the controller uses there
(current estimator, state feedback with integral, the semi-zero-power low-pass and zero-power
calculator); the master's order (Gauss-Seidel: the voltage acts over [t_k, t_k+1] with F_d(t_k+1);
Jacobi: one sample late with F_d(t_k)). Constant offsets cancel; the limiters are assumed
inactive. Input: the sampled downward force F_d [N]; outputs: the centre gap's deviation [m]
(positive: the gap grows) and the common coil current's deviation [A].

``closed_loop_poles`` and ``sampled_loop_poles`` give the eigenvalues of one degree of freedom's
loop for any design and plant (the state-feedback loop alone, and the whole sampled loop with the
observer).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .design import DofDesign, DofModel, c2d, dof_model
from .magnet import equilibrium_current, force_slopes, zero_power_gap
from .modes import GAP_LENGTH, MODES, SEMI_ZERO_POWER, ZERO_POWER
from .observer_states import DI, FORCE, LIFT, PLANT
from .parameters import G, MagnetParameters
from .timing import GAUSS_SEIDEL, JACOBI


@dataclass(frozen=True)
class ClosedLoop:
    """The linear discrete closed loop from F_d to (gap, current).

    x[k+1] = A x[k] + B F_d[k],  y[k] = C x[k] + D F_d[k].

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        State-space matrices; y = (gap deviation [m], current deviation [A]),
        F_d [N].
    Ts : float
        Sample period [s].
    mode : int
        0 gap-length, 1 zero-power, 2 semi-zero-power.
    fc : float
        Cut-off of the semi-zero-power low-pass filter [Hz].
    states : tuple of str
        Names of the states.
    gap0, i0 : float
        True operating point the plant is linearised at [m], [A].
    g_op, i_op : float
        Centre of the gain-schedule cell the controller designs at [m], [A].
    K_A, K_B : float
        The plant's force slopes at (gap0, i0) [N/m], [N/A].
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ts: float
    mode: int
    fc: float
    states: tuple
    gap0: float
    i0: float
    g_op: float
    i_op: float
    K_A: float
    K_B: float

    @property
    def name(self) -> str:
        """Mode name (``maglev.modes.MODES``)."""
        return MODES[self.mode]

    def eigenvalues(self) -> np.ndarray:
        """Discrete closed-loop eigenvalues [-], largest magnitude first."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.argsort(-np.abs(ev))]

    def spectral_radius(self) -> float:
        """Largest eigenvalue magnitude [-]; the loop is stable when it is below 1."""
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))

    def is_stable(self, margin: float = 0.0) -> bool:
        """True if every eigenvalue lies inside the circle of radius 1 - margin."""
        return self.spectral_radius() < 1.0 - margin

    def frequency_response(self, f) -> np.ndarray:
        """C (zI - A)^-1 B + D at z = exp(j 2 pi f Ts).

        Parameters
        ----------
        f : array_like
            Frequencies [Hz], below the Nyquist frequency 1 / (2 Ts).

        Returns
        -------
        numpy.ndarray, complex, shape (2, len(f))
            Row 0: gap per force [m/N]; row 1: current per force [A/N].
        """
        f = np.atleast_1d(np.asarray(f, dtype=float))
        n = self.A.shape[0]
        eye = np.eye(n)
        out = np.empty((self.C.shape[0], f.size), dtype=complex)
        for k, fk in enumerate(f):
            z = np.exp(2j * np.pi * fk * self.Ts)
            out[:, k] = (self.C @ np.linalg.solve(z * eye - self.A, self.B))[:, 0] + self.D[:, 0]
        return out

    def dc_gain(self) -> np.ndarray:
        """Static gains (gap [m/N], current [A/N]): C (I - A)^-1 B + D."""
        n = self.A.shape[0]
        return (self.C @ np.linalg.solve(np.eye(n) - self.A, self.B) + self.D)[:, 0]

    def simulate(self, F) -> np.ndarray:
        """Response (2, len(F)) from rest to the sampled force sequence ``F`` [N].

        Row 0: gap deviation [m]; row 1: current deviation [A], at the same
        sample instants as ``F``.
        """
        F = np.asarray(F, dtype=float)
        x = np.zeros(self.A.shape[0])
        y = np.empty((self.C.shape[0], F.size))
        A, B, C, D = self.A, self.B[:, 0], self.C, self.D[:, 0]
        for k, u in enumerate(F):
            y[:, k] = C @ x + D * u
            x = A @ x + B * u
        return y


def operating_point(mode: int, plant: MagnetParameters, z_ref: float | None = None,
                    ) -> tuple[float, float]:
    """Equilibrium (gap [m], current [A]) the closed loop settles at without disturbance.

    Gap-length control holds the gap at ``z_ref`` (default z0) with the
    current that carries the weight there; zero-power and semi-zero-power
    control settle where the permanent magnets alone carry the weight, with
    zero current (semi-zero-power exactly so when the controller's nominal
    resistance is the plant's; eq. 25).
    """
    if mode == GAP_LENGTH:
        gap = plant.z0 if z_ref is None else z_ref
        return gap, equilibrium_current(plant, gap)
    return zero_power_gap(plant, plant.m * G), 0.0


def _loop_rows(D, Phi_p, Gam_p, Gd_p, Ts: float, mode: int, a: float, has_lpf: bool,
               assumed_delay: int, voltage_delay: int):
    """The state names and (A, B) of ``closed_loop``'s sampled loop: the plant's zero-order hold
    (Phi_p, Gam_p, Gd_p: voltage [V] and force [N] columns) under the law of design ``D``, over
    Ts [s]; ``a`` the low-pass coefficient [-], used when ``has_lpf``; ``assumed_delay`` the
    design's delay and ``voltage_delay`` the master's (0 or 1)."""
    Phi_o = np.array(D.Phi)
    Gam_o = np.array(D.Gam)
    M = np.array(D.M)
    no = Phi_o.shape[0]
    Co = np.zeros((2, no))
    Co[0, LIFT] = Co[1, DI] = 1.0
    Fx = np.array(D.Fx)
    has_int = D.Fw != 0.0
    has_prev = bool(assumed_delay or voltage_delay)

    names = ["lift", "lift_rate", "di"] + [f"xbar{k}" for k in range(no)]
    if has_int:
        names.append("uI")
    if has_lpf:
        names.append("Flpf")
    if has_prev:
        names.append("e_prev")
    n = len(names)
    ix = {s: k for k, s in enumerate(names)}
    nw = n + 1                                  # affine rows over (x, w): w = force on the plant

    def sel(name):
        r = np.zeros(nw)
        r[ix[name]] = 1.0
        return r

    xp = np.array([sel("lift"), sel("lift_rate"), sel("di")])          # (3, nw)
    xb = np.array([sel(f"xbar{k}") for k in range(no)])                # (no, nw)
    w = np.zeros(nw)
    w[n] = 1.0
    y = np.array([xp[LIFT], xp[DI]])            # measured lift and current deviation
    xh = (np.eye(no) - M @ Co) @ xb + M @ y     # current estimator
    zero = np.zeros(nw)
    e_prev = sel("e_prev") if has_prev else zero
    if has_lpf:
        flpf_new = (1.0 - a) * sel("Flpf") + a * xh[FORCE]
        lift_ref = flpf_new / D.K_A             # zero-power calculator, eq. (25), i* = 0
    else:
        flpf_new = None
        lift_ref = zero                         # constant command: no small-signal part
    fb = Fx @ xh[:PLANT] + D.Fu * e_prev
    if has_int:
        u_I = sel("uI")
        e = u_I - fb
        err = y[1] if mode == ZERO_POWER else y[0] - lift_ref
        uI_new = u_I - D.Fw * Ts * err
    else:                                       # eq. (17): preliminary gain
        e = D.Kr * lift_ref - fb
    de_int = e_prev if assumed_delay else e
    xb_new = Phi_o @ xh + np.outer(Gam_o, de_int)
    e_plant = e_prev if voltage_delay else e
    xp_new = Phi_p @ xp + np.outer(Gam_p, e_plant) + np.outer(Gd_p, w)

    rows = {}
    for k, s in enumerate(("lift", "lift_rate", "di")):
        rows[s] = xp_new[k]
    for k in range(no):
        rows[f"xbar{k}"] = xb_new[k]
    if has_int:
        rows["uI"] = uI_new
    if has_lpf:
        rows["Flpf"] = flpf_new
    if has_prev:
        rows["e_prev"] = e
    AB = np.array([rows[s] for s in names])
    A, B = AB[:, :n], AB[:, n:]
    return names, ix, A, B


def closed_loop(mode: int, fc: float = 0.5, *, plant: MagnetParameters | None = None,
                z_ref: float | None = None, order: str = GAUSS_SEIDEL,
                controller=None, **controller_kwargs) -> ClosedLoop:
    """The vertical closed loop of ``mode`` as ``MaglevController`` implements it.

    Parameters
    ----------
    mode : int
        0 gap-length, 1 zero-power, 2 semi-zero-power.
    fc : float
        Cut-off of the semi-zero-power low-pass filter [Hz] (ignored when
        ``controller`` is given: its own fc is used).
    plant : MagnetParameters, optional
        The true plant (default: the controller's nominal parameters).
    z_ref : float, optional
        Gap command of gap-length mode [m] (default z0).
    order : str
        "gauss-seidel" (the voltage acts at once, the plant gets F_d(t_k+1)
        over [t_k, t_k+1]) or "jacobi" (the voltage acts one sample late, the
        plant gets F_d(t_k)).
    controller : maglev.controller.MaglevController, optional
        The controller whose designs are used; default: one made with ``fc``
        and ``controller_kwargs`` (Ts, tau, delay_steps, params, ...).

    Returns
    -------
    ClosedLoop
    """
    from .controller import MaglevController  # the implementation analysed

    if mode not in MODES:
        raise ValueError(f"mode = {mode!r}: allowed 0, 1, 2")
    if order not in (GAUSS_SEIDEL, JACOBI):
        raise ValueError(f"order = {order!r}: allowed {GAUSS_SEIDEL!r} or {JACOBI!r}")
    ctl = controller if controller is not None else MaglevController(fc=fc, **controller_kwargs)
    cfg = ctl.config
    plant = plant or cfg.params
    Ts = cfg.Ts
    gap0, i0 = operating_point(mode, plant, z_ref)
    ctl.reset(gap0, i0)                       # selects the cell the controller uses there
    D = ctl.designs(mode)[0]
    g_op, i_op = ctl.g_op, ctl.i_op

    # -- true plant at (gap0, i0), ZOH; inputs (de, F_d) -------------------------
    Ap, Bp, Ep, _ = dof_model(plant, 0, gap0, i0).matrices()
    Phi_p, GE = c2d(Ap, np.hstack([Bp, Ep]), Ts)
    Gam_p, Gd_p = GE[:, 0], GE[:, 1]
    KA_p, KB_p = force_slopes(plant, gap0, i0)

    szp = mode == SEMI_ZERO_POWER and cfg.disturbance_observer
    a = cfg.lpf_coefficient                    # 1 - exp(-2 pi fc Ts), as the controller uses
    has_lpf = szp and a > 0.0                  # fc = 0: the filter output is a constant
    names, ix, A, B = _loop_rows(D, Phi_p, Gam_p, Gd_p, Ts, mode, a, has_lpf, ctl.assumed_delay,
                                 1 if order == JACOBI else 0)
    n = len(names)
    # outputs: gap deviation = -lift, current deviation
    C = np.zeros((2, n))
    C[0, ix["lift"]] = -1.0
    C[1, ix["di"]] = 1.0
    Dm = np.zeros((2, 1))
    if order == GAUSS_SEIDEL:
        # x[k+1] = A x[k] + B F[k+1]: with v[k] = x[k] - B F[k],
        # v[k+1] = A v[k] + A B F[k] and y[k] = C v[k] + C B F[k].
        B, Dm = A @ B, C @ B
    return ClosedLoop(A, B, C, Dm, Ts, mode, cfg.fc, tuple(names), gap0, i0, g_op, i_op,
                      KA_p, KB_p)


def frequency_grid(f_min: float = 0.01, f_max: float = 100.0, n: int = 400) -> np.ndarray:
    """Logarithmically spaced frequencies [Hz]."""
    return np.logspace(math.log10(f_min), math.log10(f_max), n)


def bode_curves(fc: float, f=None, **kwargs) -> dict:
    """Frequency responses of the three modes, for one LPF cut-off ``fc`` [Hz].

    Returns
    -------
    dict
        "f": frequencies [Hz]; for each mode name (``maglev.modes.MODES``)
        a complex array (2, len(f)): gap [m/N] and current [A/N] per force;
        "loops": the ``ClosedLoop`` of each mode name.
    """
    f = frequency_grid() if f is None else np.asarray(f, dtype=float)
    out = {"f": f, "loops": {}}
    for mode, name in MODES.items():
        cl = closed_loop(mode, fc, **kwargs)
        out["loops"][name] = cl
        out[name] = cl.frequency_response(f)
    return out


def db(x) -> np.ndarray:
    """20 log10 |x| [dB]."""
    return 20.0 * np.log10(np.abs(x))


def phase_deg(x, unwrap: bool = True) -> np.ndarray:
    """Phase of x [deg], unwrapped along the last axis by default."""
    ph = np.angle(x)
    if unwrap:
        ph = np.unwrap(ph, axis=-1)
    return np.degrees(ph)


# -- the loop of one degree of freedom, for any design and plant -----------------------------------
def closed_loop_poles(model: DofModel, design: DofDesign, Ts: float, mode: int,
                      delay_steps: int = 0, plant: DofModel | None = None) -> np.ndarray:
    """Discrete eigenvalues of the state-feedback loop (observer left out).

    ``plant`` is the model of the true plant (default: the design model), so
    that the robustness of a design to another operating point can be read off.
    """
    plant = plant or model
    A, B, _, _ = plant.matrices()
    Phi, Gam = c2d(A, B, Ts)
    Fx = np.array(design.Fx).reshape(1, 3)
    rows = [np.hstack([Phi - (0 if delay_steps else Gam @ Fx), Gam if delay_steps else np.zeros((3, 0))])]
    n = 3 + delay_steps
    if delay_steps:
        rows.append(np.hstack([-Fx, [[-design.Fu]]]))
    Acl = np.vstack(rows)
    if design.Fw:
        cw = np.zeros((1, n))
        cw[0, LIFT if mode != ZERO_POWER else DI] = Ts
        gcol = np.zeros((n, 1))
        if delay_steps:
            gcol[3, 0] = -design.Fw
        else:
            gcol[:3] = -Gam * design.Fw
        Acl = np.block([[Acl, gcol], [cw, np.ones((1, 1))]])
    return np.linalg.eigvals(Acl)


def sampled_loop_poles(design: DofDesign, plant: DofModel, h: float, mode: int,
                       delay_steps: int = 0, period: float | None = None) -> np.ndarray:
    """Discrete eigenvalues of the whole sampled loop of one degree of freedom: the plant
    ``plant`` held over h [s], the law with ``design``'s observer (current estimator), state
    feedback and integral, the voltages unlimited.

    State: plant (lift, lift rate, di), observer prediction x_bar, integral part uI[, the last
    voltage under a one-sample delay]. Per sample, as ``maglev.law.sample``:
    x_hat = x_bar + M (y - C x_bar), e = uI - Fx x_hat - Fu e_prev,
    uI += -Fw period err (err = di in zero-power control, the lift otherwise), the voltage that
    acts (e, or e_prev under the delay) held over h by the plant and by the observer's model.
    ``period`` is the integral's (``maglev.law.Design.period``; default h). With the design made
    for h on the plant it was made for, the eigenvalues are the placed ones: exp(s h) of the
    Kessler poles, 0 for the delay, and the observer's.
    """
    period = h if period is None else period
    A, B, _, _ = plant.matrices()
    Phi_p, Gam_p = c2d(A, B, h)
    Phi_o, Gam_o, M = np.array(design.Phi), np.array(design.Gam), np.array(design.M)
    Fx = np.array(design.Fx)
    no = Phi_o.shape[0]
    n = 3 + no + 1 + delay_steps
    err = DI if mode == ZERO_POWER else LIFT

    def step(z):
        x, xb, uI = z[:3], z[3:3 + no], z[3 + no]
        ep = z[4 + no] if delay_steps else 0.0
        xh = xb + M @ (np.array([x[LIFT], x[DI]]) - np.array([xb[LIFT], xb[DI]]))
        e = uI - Fx @ xh[:PLANT] - design.Fu * ep
        acting = ep if delay_steps else e
        uI_next = uI - design.Fw * period * x[err] if design.Fw else 0.0
        out = [Phi_p @ x + Gam_p[:, 0] * acting, Phi_o @ xh + Gam_o * acting, [uI_next]]
        if delay_steps:
            out.append([e])
        return np.concatenate(out)

    return np.linalg.eigvals(np.column_stack([step(col) for col in np.eye(n)]))
