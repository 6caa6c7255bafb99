"""The parameters of the paper's experimental machine (Table 1), written once.

Everything else in the project takes its defaults from here: the plant, the
controller's nominal model, the disturbance's geometry and the FMUs' parameter
defaults. Quantities not in Table 1 are derived here, and where they are
derived the derivation is written beside them.

All quantities are SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .metadata import Bound, Param, ParameterTable, Range, documented, parameter, table_of
from .sensors import SENSOR_MAX, SENSOR_MIN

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


#: Default bound of the plant's internal integration step [s]. The plant's own
#: dynamics are slow against it (unstable pole ~50 rad/s, coil ~90 1/s, contacts
#: ~1100 rad/s, the latter still well inside RK4's stability region): against
#: solve_ivp at rtol 1e-10, a closed-loop run differs by far less than a micrometre.
H_MAX = 1e-3


@documented
@dataclass(frozen=True)
class MagnetParameters:
    """Physical parameters of the 4-pole hybrid electromagnet.

    The defaults are Table 1 of the paper plus the derived quantities above.
    The plant uses them as the truth; the controller uses them as its
    nominal model. Each field is declared once, with its unit, range and
    meaning (``maglev.metadata.parameter``); ``MAGNET_PARAMETERS`` is that
    metadata as a table, and the section below is made from it.
    """

    m: float = parameter(M, "kg", "mass of the magnet without payload (Table 1)", Range(0.0, 1e3))
    J_alpha: float = parameter(J, "kg.m2", "moment of inertia about the alpha axis (Table 1)",
                               Range(0.0, 1e2))
    J_beta: float = parameter(J, "kg.m2", "moment of inertia about the beta axis (Table 1)",
                              Range(0.0, 1e2))
    N: float = parameter(N_TURNS, "1", "turns per coil (Table 1)", Range(0.0, 1e5))
    R: float = parameter(R_COIL, "Ohm", "coil resistance (Table 1)", Range(0.0, 1e3))
    L: float = parameter(L_COIL, "H", "coil inductance at z0, measured (Table 1)", Range(0.0, 10.0))
    S: float = parameter(S_POLE, "m2", "area of one pole (Table 1)", Range(0.0, 1.0))
    E_PM: float = parameter(E_PM, "A", "magnetomotive force of one permanent magnet (Table 1)",
                            Range(0.0, 1e6))
    l_PM: float = parameter(L_PM, "m", "thickness of a permanent magnet (Table 1)", Range(0.0, 0.1))
    z0: float = parameter(Z0, "m", "nominal equilibrium gap (Table 1)", Range(GAP_TRACK, GAP_STOPS))
    d: float = parameter(D_POLE, "m", "distance of each pole from the tilt axes (not in the paper: "
                         "corners of a uniform square plate with Table 1's m and J)", Range(0.0, 10.0))
    k_force: float = parameter(K_FORCE, "1", "force calibration for leakage and fringing: "
                               "m g / f_z(z0, 0) of eq. (3), so that the permanent magnets alone "
                               "hold m at z0", Range(0.0, 10.0))

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first parameter out of its range."""
        for p in MAGNET_PARAMETERS:
            p.check(getattr(self, p.name))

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


#: The magnet's parameters (the fields of ``MagnetParameters``) with their metadata.
MAGNET_PARAMETERS = table_of(MagnetParameters)


def parameter_names() -> list[str]:
    """Names of the fields of ``MagnetParameters``, in order."""
    return MAGNET_PARAMETERS.names()


#: Unit and meaning of each field of ``MagnetParameters`` (a view of
#: ``MAGNET_PARAMETERS``).
PARAMETER_INFO = {p.name: (p.unit, p.description) for p in MAGNET_PARAMETERS}


def check_range(name: str, value: float, lo: float, hi: float,
                lo_inclusive: bool = False) -> None:
    """Raise ``ValueError`` if ``value`` is not a finite number in (lo, hi] ([lo, hi] with
    ``lo_inclusive``); for a check whose range is not one of the tables' below.

    The message names the parameter, its value and the allowed range, so that
    an FMU can pass it on verbatim in its log.
    """
    Param(name, value, "", "", Range(lo, hi, lo_inclusive)).check(value)


# --- the plant's own parameters ---------------------------------------------
#: Parameters of ``maglev.plant.MaglevPlant`` besides its ``MagnetParameters``.
PLANT_PARAMETERS = ParameterTable([
    *(Param(f"pm_scale{k}", 1.0, "1", f"relative strength of the permanent magnet of pole {k} "
            f"(1 = nominal)", Range(0.0, 2.0)) for k in range(1, 5)),
    Param("z_start", Z0, "m", f"initial centre gap, at rest and level with zero current "
          f"(0 = track .. {GAP_STOPS:g} = stops)", Range(GAP_TRACK, GAP_STOPS, lo_inclusive=True)),
    Param("h_max", H_MAX, "s", "largest internal integration step (Runge-Kutta 4)", Range(0.0, 1e-3)),
    Param("leakage", 0.0, "1", "fraction of each coil's inductance in a leakage path that does "
          "not follow the 1/gap law (links the coil only, carries no force; L stays the total "
          "at z0)", Range(0.0, 0.9, lo_inclusive=True, hi_inclusive=False)),
])


# --- the controller's parameters --------------------------------------------
def flux_reversal(p: MagnetParameters) -> float:
    """The coil current at which a pole's flux reverses, -E_PM / N [A]."""
    return -p.E_PM / p.N


#: Default lowest coil current of the controller, as a fraction of the flux reversal [-].
I_MIN_FRACTION = 0.8


def default_i_min(p: MagnetParameters) -> float:
    """The default lowest coil current of the controller [A]: I_MIN_FRACTION of the flux
    reversal at -E_PM / N (the one definition: the controller's default and the controller
    FMU's start value of i_min)."""
    return I_MIN_FRACTION * flux_reversal(p)


#: Settings of ``maglev.controller.MaglevController`` (its nominal plant is a
#: ``MagnetParameters``). Ends that depend on other parameters name them;
#: i_min's on the nominal plant's E_PM and N.
CONTROLLER_PARAMETERS = ParameterTable([
    Param("Ts", 1e-3, "s", "sample period", Range(0.0, 0.01)),
    Param("tau", 0.05, "s", "Kessler equivalent time constant of the controller poles",
          Range(Bound("10 Ts", ("Ts",), lambda v: 10 * v["Ts"], c="10 * p->Ts", static=0.0), 10.0)),
    Param("fc", 0.5, "Hz", "cut-off of the semi-zero-power low-pass filter",
          Range(0.0, Bound("0.5 / Ts", ("Ts",), lambda v: 0.5 / v["Ts"], c="0.5 / p->Ts"), lo_inclusive=True)),
    Param("e_max", 24.0, "V", "amplifier voltage limit per coil", Range(0.0, 1e4)),
    Param("delay_steps", -1, "", "computational delay the design assumes: -1 auto (the default: "
          "found from the measurements, starting at 0), 0 (Gauss-Seidel master, voltages act at "
          "once) or 1 (Jacobi master, one sample late); an explicit 0 or 1 the measurements "
          "contradict is logged as a warning", choices=(-1, 0, 1), integer=True),
    Param("observer", 1, "", "1 disturbance observer (eq. 22), 0 Luenberger observer (eq. 12)",
          choices=(0, 1), integer=True),
    Param("integral", 1, "", "1 gap-length control with the integral of the gap deviation "
          "(eq. 18), 0 with the preliminary gain of eq. (17) only", choices=(0, 1), integer=True),
    Param("adapt_coil", 1, "", "1 identify the coils' L and R while running and design for them "
          "when they differ from L and R by more than 10 % (the default), 0 keep L and R",
          choices=(0, 1), integer=True),
    Param("z_min", 4e-3, "m", "lowest gap command", Range(GAP_TRACK, GAP_STOPS)),
    Param("z_max", 10e-3, "m", "highest gap command",
          Range(Bound("z_min", ("z_min",), lambda v: v["z_min"], c="p->z_min", static=0.0), GAP_STOPS)),
    Param("i_min", default_i_min(MagnetParameters()), "A",
          "lowest coil current the controller drives to (above the flux reversal at -E_PM/N)",
          Range(Bound("-E_PM / N", ("E_PM", "N"),
                      lambda v: flux_reversal(MagnetParameters(E_PM=v["E_PM"], N=v["N"])),
                      c="-p->nominal.E_PM / p->nominal.N"), 0.0)),
    Param("i_max", 15.0, "A", "highest coil current the controller drives to", Range(0.0, 1e3)),
    Param("gap_sensor_min", SENSOR_MIN, "m", "lower end of the gap sensors' range; a reading below "
          "it is invalid", Range(0.0, Bound("gap_sensor_max", ("gap_sensor_max",),
                                            lambda v: v["gap_sensor_max"], c="p->gap_sensor_max"),
                                 lo_inclusive=True, hi_inclusive=False)),
    Param("gap_sensor_max", SENSOR_MAX, "m", "upper end of the gap sensors' range; a reading above "
          "it is invalid", Range(Bound("gap_sensor_min", ("gap_sensor_min",),
                                       lambda v: v["gap_sensor_min"], c="p->gap_sensor_min", static=0.0), None)),
])

_TABLES = (MAGNET_PARAMETERS, PLANT_PARAMETERS, CONTROLLER_PARAMETERS)
_ALL = MAGNET_PARAMETERS + PLANT_PARAMETERS + CONTROLLER_PARAMETERS


def check(name: str, value, values=None) -> None:
    """Check a parameter of the magnet, the plant or the controller against its declared range.

    Raises ``ValueError`` naming the parameter, its value and its allowed
    range. ``values``: the values of the parameters its range depends on
    (e.g. ``{"Ts": Ts}`` for tau, ``{"E_PM": p.E_PM, "N": p.N}`` for i_min);
    the defaults stand in for those not given.
    """
    _ALL.check(name, value, values)
