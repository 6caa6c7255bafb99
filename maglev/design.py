"""Control design for one degree of freedom: models, Kessler poles, gains, observers.

The linear model of eq. (12) about an operating point (``dof_model``), discretised with a
zero-order hold, its poles placed at exp(s Ts) for Kessler's (eq. 19, 20); the observers (eq. 12
or 22) are current estimators with poles ``OBSERVER_SPEEDS`` times faster. ``docs/modelling.md``.
"""
from __future__ import annotations

import warnings
from contextlib import nullcontext
from dataclasses import dataclass, fields

import numpy as np
import scipy.signal

try:
    from threadpoolctl import ThreadpoolController
except ImportError:     # optional: without it the designs are the same, only slower
    ThreadpoolController = None

from .magnet import force_slopes, pole_force
from .modes import ZERO_POWER
from .observer_states import DI, LIFT, PLANT, VOLTAGE_DISTURBANCE  # noqa: F401 (the layout's)
from .parameters import G, MagnetParameters


#: Observer poles, as multiples of the magnitude of the controller's Kessler poles: 4 to 6 times
#: faster, as the paper's disturbance observer must be. An observer of n states takes the first n.
OBSERVER_SPEEDS = (4.0, 4.5, 5.0, 5.5, 6.0)


#: Iterations of KNV0 in the observer's pole placement (``scipy.signal.place_poles``): five place
#: the poles as thirty do, at a fraction of the cost.
KNV0_MAXITER = 5


def kessler_coefficients(order: int, tau: float, gamma: float = 2.0) -> np.ndarray:
    """Coefficients a_0 .. a_n of Kessler's polynomial, eq. (19), (20): a_0 = 1, a_1 = tau [s],
    a_k^2 / (a_{k+1} a_{k-1}) = gamma.
    """
    a = [1.0, tau]
    for _ in range(order - 1):
        a.append(a[-1] ** 2 / (gamma * a[-2]))
    return np.array(a[: order + 1])


def kessler_poles(order: int, tau: float, gamma: float = 2.0) -> np.ndarray:
    """Roots of Kessler's polynomial [rad/s], sorted by imaginary part."""
    a = kessler_coefficients(order, tau, gamma)
    roots = np.roots(a[::-1])
    return roots[np.lexsort((roots.real, roots.imag))]


_BLAS = []


def one_blas_thread():
    """A context in which numpy's and scipy's BLAS run on one thread (the designs' matrices are
    at most 7 x 7; the results are the same to the bit). Without threadpoolctl, a null context.
    """
    if ThreadpoolController is None:
        return nullcontext()
    if not _BLAS:
        _BLAS.append(ThreadpoolController())
    return _BLAS[0].limit(limits=1, user_api="blas")


def c2d(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation (Phi, Gam) of x' = A x + B u with period Ts [s]."""
    n = A.shape[0]
    Phi, Gam, _, _, _ = scipy.signal.cont2discrete((A, B, np.eye(n), np.zeros((n, B.shape[1]))),
                                                    Ts, method="zoh")
    return Phi, Gam


def ackermann(A: np.ndarray, B: np.ndarray, poles) -> np.ndarray:
    """State-feedback row F with eig(A - B F) = poles, for one input (B of shape (n, 1)).

    Ackermann's formula on scaled states, which accepts repeated poles (Kessler's are a double pair).
    ValueError when there are not n poles, or (A, B) is not controllable (python-control's
    ``place_acker`` test).
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    B = np.asarray(B, dtype=float)
    if A.shape != (n, n) or B.size != n:
        raise ValueError(f"ackermann needs a square A and one input column B: got A {A.shape}, "
                         f"B {B.shape}")
    B = B.reshape(n, 1)
    poles = np.asarray(poles)
    if poles.shape != (n,):
        raise ValueError(f"ackermann: {poles.size} poles given for {n} states")
    # scale: x = S xs, with S from the columns of the controllability matrix
    Wc = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
    s = np.maximum(np.abs(Wc).max(axis=1), 1e-300)
    S, Si = np.diag(s), np.diag(1.0 / s)
    As, Bs = Si @ A @ S, Si @ B
    Wcs = np.hstack([np.linalg.matrix_power(As, k) @ Bs for k in range(n)])
    rank = np.linalg.matrix_rank(Wcs)
    if rank < n:
        raise ValueError(f"ackermann: the pair (A, B) is not controllable (the controllability "
                         f"matrix has rank {rank} < {n}): its poles cannot all be placed")
    coeffs = np.real(np.poly(poles))
    phi = sum(c * np.linalg.matrix_power(As, n - k) for k, c in enumerate(coeffs))
    e_n = np.zeros((1, n))
    e_n[0, -1] = 1.0
    Fs = e_n @ np.linalg.solve(Wcs, phi)
    return (Fs @ Si).ravel()


@dataclass(frozen=True)
class DofModel:
    """Linear model of one degree of freedom about an operating point (eq. 12).

    Attributes
    ----------
    m : float
        Mass [kg] (J / d^2 for a tilt).
    K_A, K_B : float
        Force per lift [N/m] and per current [N/A], eq. (5), (6).
    R, L : float
        Resistance [ohm] and incremental inductance at the operating point [H].
    f_off : float
        Force of the operating point beyond the nominal weight [N].
    """

    m: float
    K_A: float
    K_B: float
    R: float
    L: float
    f_off: float = 0.0

    def matrices(self):
        """(A, B, E, C) of eq. (12): x' = A x + B de + E F_d, y = C x = (lift, di)."""
        m, KA, KB, R, L = self.m, self.K_A, self.K_B, self.R, self.L
        A = np.array([[0.0, 1.0, 0.0],
                      [KA / m, 0.0, KB / m],
                      [0.0, -KA / KB, -R / L]])
        B = np.array([[0.0], [0.0], [1.0 / L]])
        E = np.array([[0.0], [-1.0 / m], [0.0]])
        C = np.zeros((2, PLANT))
        C[0, LIFT] = C[1, DI] = 1.0      # the measured outputs
        return A, B, E, C


def dof_model(p: MagnetParameters, dof: int, g_op: float | None = None,
              i_op: float = 0.0) -> DofModel:
    """Model of degree of freedom ``dof`` (0 z, 1 alpha, 2 beta) at g_op [m] (default z0) and
    i_op [A]; the tilts linearised level, every pole carrying i_op.
    """
    g_op = p.z0 if g_op is None else g_op
    KA, KB = force_slopes(p, g_op, i_op)
    L_op = p.flux_constant / (g_op + p.l_PM)
    if dof == 0:
        return DofModel(p.m, KA, KB, p.R, L_op, 4.0 * pole_force(p, g_op, i_op) - p.m * G)
    J = p.J_alpha if dof == 1 else p.J_beta
    return DofModel(J / p.d ** 2, KA, KB, p.R, L_op, 0.0)


@dataclass(frozen=True)
class DofDesign:
    """Discrete controller and observer of one degree of freedom at one operating point.

    Attributes
    ----------
    Phi, Gam, off : tuple
        Observer model x[k+1] = Phi x[k] + Gam de[k] + off (the force offset's effect per sample).
    M : tuple
        Observer (current estimator) gain, x_hat = x_bar + M (y - C x_bar).
    Fx, Fu : tuple, float
        State-feedback gains on (lift, lift rate, di) [V/m, V s/m, V/A] and on the previous
        voltage (one-sample delay design; else 0) [-].
    Fw, Kr : float
        Gain on the integral state [V/(m s)] or [V/(A s)] (0 without); eq. (17)'s gain [V/m].
    held : bool
        Whether the states after the first three hold over a sample (``held_rows``).
    """

    Phi: tuple
    Gam: tuple
    off: tuple
    M: tuple
    Fx: tuple
    Fu: float
    Fw: float
    Kr: float
    K_A: float
    K_B: float
    f_off: float
    held: bool = False

    @classmethod
    def of(cls, **values) -> "DofDesign":
        """The design of ``values`` (every field by name, TypeError otherwise), made without the
        frozen ``__init__``'s per-field ``object.__setattr__`` (faster).
        """
        if values.keys() != _DOF_FIELDS:
            raise TypeError(f"DofDesign.of needs exactly the fields {sorted(_DOF_FIELDS)}")
        d = object.__new__(cls)
        d.__dict__.update(values)
        return d


#: The fields of ``DofDesign`` (``DofDesign.of`` checks them).
_DOF_FIELDS = frozenset(f.name for f in fields(DofDesign))


def _tup(a) -> tuple:
    a = np.asarray(a, dtype=float)
    return tuple(tuple(float(v) for v in row) for row in a) if a.ndim == 2 else tuple(float(v) for v in a)


def _observer(matrices, f_off: float, Ts: float, wc: float, disturbance_observer: bool,
              observer_speeds):
    """The observer of ``design_dof``: its model (Phi, Gam, offset) over Ts [s] and gain M, poles
    at exp(-wc speed_k Ts), wc the Kessler poles' magnitude [rad/s].
    """
    A, B, E, C = matrices
    if disturbance_observer:
        # eq. (22), and a second constant disturbance, a voltage in the coil's
        # equation (see VOLTAGE_DISTURBANCE)
        Ed = np.hstack([E, B]) if VOLTAGE_DISTURBANCE else E
        nd = Ed.shape[1]
        Ao = np.block([[A, Ed], [np.zeros((nd, PLANT + nd))]])
        Bo = np.vstack([B, np.zeros((nd, 1))])
        Co = np.hstack([C, np.zeros((2, nd))])
    else:
        Ao, Bo, Co = A, B, C
    no = Ao.shape[0]
    # the operating point's force offset acts like -F_d: an extra input column
    Phio, GEo = c2d(Ao, np.hstack([Bo, np.vstack([-E, np.zeros((no - PLANT, 1))])]), Ts)
    Gamo, offo = GEo[:, :1], GEo[:, 1] * f_off
    obs = np.exp(-wc * np.array(observer_speeds[:no]) * Ts)
    with warnings.catch_warnings():
        # KNV0 places the poles exactly; with five states it may stop its optimisation of the
        # eigenvectors' conditioning early, and says so (KNV0_MAXITER)
        warnings.simplefilter("ignore", UserWarning)
        M = scipy.signal.place_poles(Phio.T, (Co @ Phio).T, obs, method="KNV0",
                                     maxiter=KNV0_MAXITER).gain_matrix.T
    return Phio, Gamo, offo, M


def design_dof(model: DofModel, Ts: float, tau: float, mode: int,
               delay_steps: int = 0, disturbance_observer: bool = True,
               integral: bool = True, observer_speeds=OBSERVER_SPEEDS) -> DofDesign:
    """Design the discrete controller and observer of one degree of freedom.

    Parameters
    ----------
    Ts, tau : float
        Sample period and Kessler equivalent time constant [s].
    mode : int
        GAP_LENGTH (integral of the lift, eq. 18; also semi-zero-power) or ZERO_POWER (eq. 21).
    delay_steps : int
        0, or 1 for a design that knows the voltage acts one sample late.
    disturbance_observer, integral : bool
        Estimate F_d (eq. 22); with the integral state, else (gap-length only) eq. (17)'s gain.
    observer_speeds : sequence of float
        The observer's poles as multiples of |Kessler pole| [-]; n states take the first n.

    Raises
    ------
    ValueError
        For zero-power control without integral.
    """
    A, B, E, C = model.matrices()
    Phi, Gam = c2d(A, B, Ts)
    # controller: plant [+ delay state] [+ integral state]
    n = PLANT
    if delay_steps:
        Pa = np.block([[Phi, Gam], [np.zeros((1, n)), np.zeros((1, 1))]])
        Ga = np.vstack([np.zeros((n, 1)), [[1.0]]])
    else:
        Pa, Ga = Phi, Gam
    na = Pa.shape[0]
    if integral:
        cw = np.zeros((1, na))
        cw[0, LIFT if mode != ZERO_POWER else DI] = Ts
        Pa = np.block([[Pa, np.zeros((na, 1))], [cw, np.ones((1, 1))]])
        Ga = np.vstack([Ga, [[0.0]]])
        poles_c = kessler_poles(4, tau)
    else:
        if mode == ZERO_POWER:
            raise ValueError("zero-power control needs the integral of the current")
        poles_c = kessler_poles(3, tau)
    poles_z = list(np.exp(poles_c * Ts)) + [0.0] * delay_steps
    F = ackermann(Pa, Ga, poles_z)
    Fx = F[:PLANT]
    Fu = float(F[PLANT]) if delay_steps else 0.0
    Fw = float(F[-1]) if integral else 0.0
    Kr = 0.0
    if not integral:
        # eq. (17) in discrete time: unit DC gain from the command to the lift
        Acl = Pa - Ga @ F.reshape(1, -1)
        c = np.zeros((1, na))
        c[0, 0] = 1.0
        Kr = float(1.0 / (c @ np.linalg.solve(np.eye(na) - Acl, Ga))[0, 0])
    Phio, Gamo, offo, M = _observer((A, B, E, C), model.f_off, Ts, abs(poles_c[0]),
                                    disturbance_observer, observer_speeds)
    Phi, Gam, off = _tup(Phio), _tup(Gamo[:, 0]), _tup(offo)
    return DofDesign(Phi, Gam, off, _tup(M), _tup(Fx), Fu, Fw, Kr, model.K_A, model.K_B,
                     model.f_off, held=held_rows(Phi, Gam, off) == tuple(range(PLANT, len(Phi))))


def held_rows(Phi, Gam, off) -> tuple:
    """The rows k of the observer model that hold their state (a row of the identity in ``Phi``,
    no input, no offset): ``maglev.law.predict`` copies those states.
    """
    n = len(Phi)
    return tuple(k for k in range(n)
                 if Gam[k] == 0.0 and off[k] == 0.0
                 and all(Phi[k][j] == (1.0 if j == k else 0.0) for j in range(n)))
