"""The parameters of the paper's experimental machine (Table 1), written once.

Everything else in the project takes its defaults from here: the plant, the
controller's nominal model, the disturbance's geometry and the FMUs' parameter
defaults. Quantities not in Table 1 are derived here, and where they are
derived the derivation is written beside them.

All quantities are SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

#: Permeability of vacuum [H/m].
MU0 = 4e-7 * math.pi
#: Gravity acceleration [m/s^2].
G = 9.81

# --- Table 1 of the paper -------------------------------------------------
M = 6.7              #: mass of the electromagnet [kg]
J = 0.0195           #: moment of inertia about either tilt axis [kg m^2]
N_TURNS = 100        #: turns per coil [-]
R_COIL = 0.55        #: coil resistance [ohm]
L_COIL = 0.00605     #: coil inductance at z0 (measured) [H]
Z0 = 5.49e-3         #: equilibrium gap [m]
I_Z0 = 0.0           #: equilibrium current [A]
S_POLE = 12.3e-4     #: area of each pole [m^2]
E_PM = 1488.0        #: magnetomotive force of a permanent magnet [A]
L_PM = 2.2e-3        #: thickness of a permanent magnet [m]

# --- Not in the paper -------------------------------------------------------
#: Distance of each pole from the two tilt axes [m]. The paper does not give
#: it. J = 0.0195 kg m^2 with m = 6.7 kg is a uniform square plate of side
#: sqrt(6 J / m) = 0.187 m; poles of 12.3 cm^2 (3.5 cm square) at its corners
#: sit about 0.075 m from each axis.
D_POLE = 0.075

#: Gap at which the poles touch the track [m].
GAP_TRACK = 0.0
#: Gap at which the magnet rests on its landing stops, below the 4 mm..10 mm
#: range of the gap sensors [m].
GAP_STOPS = 12e-3


def ideal_force(gap: float, current: float, E: float = E_PM) -> float:
    """Total attractive force of four ideal poles, eq. (3) of the paper [N].

    Parameters
    ----------
    gap : float
        Air gap of every pole [m].
    current : float
        Coil current of every pole [A].
    E : float
        Magnetomotive force of each permanent magnet [A].
    """
    return 2.0 * MU0 * S_POLE * (E + N_TURNS * current) ** 2 / (gap + L_PM) ** 2


#: Force calibration [-]. Eq. (3) with Table 1 gives 115.7 N at z0 and zero
#: current, but the weight is m g = 65.7 N while Table 1 says the equilibrium
#: current at z0 is 0 A. The paper disregards leakage and fringing; this
#: coefficient scales the ideal force so that the permanent magnets alone hold
#: m at z0, as Table 1 states: k_force = m g / f_z(z0, 0) = 0.568.
K_FORCE = M * G / ideal_force(Z0, I_Z0)


@dataclass(frozen=True)
class MagnetParameters:
    """Physical parameters of the 4-pole hybrid electromagnet.

    The defaults are Table 1 of the paper plus the derived quantities above.
    The plant uses them as the truth; the controller uses them as its
    nominal model.

    Attributes
    ----------
    m : float
        Mass of the magnet without payload [kg].
    J_alpha, J_beta : float
        Moments of inertia about the alpha and beta axes [kg m^2].
    N : float
        Turns per coil [-].
    R : float
        Coil resistance [ohm].
    L : float
        Coil inductance at z0 with the flux of the permanent magnet [H].
    S : float
        Area of one pole [m^2].
    E_PM : float
        Magnetomotive force of one permanent magnet [A].
    l_PM : float
        Thickness of a permanent magnet [m].
    z0 : float
        Nominal equilibrium gap [m].
    d : float
        Distance of each pole from the tilt axes [m].
    k_force : float
        Force calibration (leakage and fringing) [-], see ``K_FORCE``.
    """

    m: float = M
    J_alpha: float = J
    J_beta: float = J
    N: float = N_TURNS
    R: float = R_COIL
    L: float = L_COIL
    S: float = S_POLE
    E_PM: float = E_PM
    l_PM: float = L_PM
    z0: float = Z0
    d: float = D_POLE
    k_force: float = K_FORCE

    # Allowed ranges, checked by ``validate``: (low, high, low inclusive).
    _RANGES = {
        "m": (0.0, 1e3), "J_alpha": (0.0, 1e2), "J_beta": (0.0, 1e2),
        "N": (0.0, 1e5), "R": (0.0, 1e3), "L": (0.0, 10.0), "S": (0.0, 1.0),
        "E_PM": (0.0, 1e6), "l_PM": (0.0, 0.1), "z0": (GAP_TRACK, GAP_STOPS),
        "d": (0.0, 10.0), "k_force": (0.0, 10.0),
    }

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first parameter out of its range."""
        for name, (lo, hi) in self._RANGES.items():
            check_range(name, getattr(self, name), lo, hi)

    def with_(self, **changes) -> "MagnetParameters":
        """A copy with some parameters changed."""
        return replace(self, **changes)

    @property
    def force_constant(self) -> float:
        """c in f_k = c (E_k + N i_k)^2 / (gap_k + l_PM)^2, for one pole [N m^2/A^2]."""
        return self.k_force * MU0 * self.S / 2.0

    @property
    def flux_constant(self) -> float:
        """L (z0 + l_PM): lambda_k = flux_constant (i_k + E_k/N) / (gap_k + l_PM) [H m]."""
        return self.L * (self.z0 + self.l_PM)


def check_range(name: str, value: float, lo: float, hi: float,
                lo_inclusive: bool = False) -> None:
    """Raise ``ValueError`` if ``value`` is not a finite number in (lo, hi].

    The message names the parameter, its value and the allowed range, so that
    an FMU can pass it on verbatim in its log.
    """
    ok = isinstance(value, (int, float)) and math.isfinite(value)
    ok = ok and (value >= lo if lo_inclusive else value > lo) and value <= hi
    if not ok:
        left = "[" if lo_inclusive else "("
        raise ValueError(f"parameter {name} = {value!r} is out of range: "
                         f"allowed {left}{lo:g}, {hi:g}]")


def parameter_names() -> list[str]:
    """Names of the fields of ``MagnetParameters``, in order."""
    return [f.name for f in fields(MagnetParameters)]


#: Unit and meaning of each field of ``MagnetParameters``, for the FMUs'
#: modelDescription.xml and the documentation.
PARAMETER_INFO = {
    "m": ("kg", "mass of the magnet without payload (Table 1)"),
    "J_alpha": ("kg.m2", "moment of inertia about the alpha axis (Table 1)"),
    "J_beta": ("kg.m2", "moment of inertia about the beta axis (Table 1)"),
    "N": ("1", "turns per coil (Table 1)"),
    "R": ("Ohm", "coil resistance (Table 1)"),
    "L": ("H", "coil inductance at z0, measured (Table 1)"),
    "S": ("m2", "area of one pole (Table 1)"),
    "E_PM": ("A", "magnetomotive force of one permanent magnet (Table 1)"),
    "l_PM": ("m", "thickness of a permanent magnet (Table 1)"),
    "z0": ("m", "nominal equilibrium gap (Table 1)"),
    "d": ("m", "distance of each pole from the tilt axes (not in the paper: corners of a "
               "uniform square plate with Table 1's m and J)"),
    "k_force": ("1", "force calibration for leakage and fringing: m g / f_z(z0, 0) of eq. (3), "
                     "so that the permanent magnets alone hold m at z0"),
}
