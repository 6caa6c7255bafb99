"""Force and flux of one pole of the hybrid electromagnet.

The attractive force of pole k has the form of eq. (3) of the paper, for one
pole and with the calibration ``k_force`` (see ``maglev.parameters``)::

    f_k = k_force mu0 S / 2 * (E_k + N i_k)^2 / (gap_k + l_PM)^2

where E_k = pm_scale_k E_PM is that pole's permanent-magnet MMF. The coil's
flux linkage is::

    lambda_k = L (z0 + l_PM) / (gap_k + l_PM) * (i_k + E_k / N)

which has Table 1's inductance L at z0 and whose linearisation at the
operating point is eq. (10), motional term K_A L / K_B included.

Leakage (the plant's ``leakage`` parameter, l in [0, 0.9), default 0). A real
hybrid magnet's coil also drives flux through paths beside the air gap (pole
to pole, coil to yoke). Such a path is in parallel with the gap, fed by the
coil's MMF N i_k alone (the permanent magnet sits in the pole, in series with
the gap), and its permeance does not depend on the gap. So it changes neither
the gap's MMF E_k + N i_k nor the force above (it stores energy that does not
change with the gap: no force), only the flux linkage::

    lambda_k = L [(1 - l) (z0 + l_PM) / (gap_k + l_PM) (i_k + E_k / N) + l i_k]

L stays the coil's whole inductance at z0 (what is measured: d lambda / d i
there), of which the part l does not follow the 1/gap law; the motional
term, d lambda / d gap at a constant current, is (1 - l) of the one without
leakage. The controller's model has no leakage (l = 0).
"""
from __future__ import annotations

from .parameters import MagnetParameters


def pole_force(p: MagnetParameters, gap: float, current: float,
               pm_scale: float = 1.0) -> float:
    """Attractive force of one pole [N] at ``gap`` [m] and ``current`` [A].

    The force law has no pole at gap = 0: the permanent magnet's thickness
    l_PM stays in the magnetic circuit, so a pole touching the track still
    gives a finite force. Gaps below zero (inside the track) are clamped.
    """
    g = gap if gap > 0.0 else 0.0
    mmf = pm_scale * p.E_PM + p.N * current
    return p.force_constant * mmf * mmf / ((g + p.l_PM) * (g + p.l_PM))


def current_from_flux(p: MagnetParameters, flux: float, gap: float,
                      pm_scale: float = 1.0, leakage: float = 0.0) -> float:
    """Coil current [A] of a pole whose flux linkage is ``flux`` [Wb] (``leakage`` [-]: the
    module docstring's l)."""
    g = gap if gap > 0.0 else 0.0
    if leakage == 0.0:
        return flux * (g + p.l_PM) / p.flux_constant - pm_scale * p.E_PM / p.N
    return (leaky_mmf(p, flux, g + p.l_PM, pm_scale * p.E_PM, leakage)[0] - pm_scale * p.E_PM) / p.N


def flux_from_current(p: MagnetParameters, current: float, gap: float,
                      pm_scale: float = 1.0, leakage: float = 0.0) -> float:
    """Flux linkage [Wb] of a pole at ``gap`` [m] carrying ``current`` [A] (``leakage`` [-]:
    the module docstring's l)."""
    g = gap if gap > 0.0 else 0.0
    if leakage == 0.0:
        return p.flux_constant * (current + pm_scale * p.E_PM / p.N) / (g + p.l_PM)
    return ((1.0 - leakage) * p.flux_constant * (current + pm_scale * p.E_PM / p.N) / (g + p.l_PM)
            + leakage * p.L * current)


def leaky_mmf(p: MagnetParameters, flux: float, reluctance_length: float, E: float,
              leakage: float) -> tuple[float, float]:
    """(E + N i [A], (E + N i) / (gap + l_PM) [A/m]) of a pole with leakage, from its flux linkage.

    ``reluctance_length`` is gap + l_PM [m] (the gap clamped at 0), ``E`` the pole's
    permanent-magnet MMF [A]. From lambda = (1 - l) F (E + N i) / (N g') + l L i, F the
    flux constant, g' = gap + l_PM: (E + N i) / g' = (N lambda + l L E) / ((1 - l) F + l L g').
    """
    a = leakage * p.L
    per_length = (p.N * flux + a * E) / ((1.0 - leakage) * p.flux_constant + a * reluctance_length)
    return per_length * reluctance_length, per_length


def equilibrium_current(p: MagnetParameters, gap: float, weight: float | None = None) -> float:
    """Current of every pole [A] with which four poles at ``gap`` hold ``weight`` [N].

    ``weight`` defaults to the magnet's own, m g.
    """
    from .parameters import G
    w = p.m * G if weight is None else weight
    mmf = (w / (4.0 * p.force_constant)) ** 0.5 * (gap + p.l_PM)
    return (mmf - p.E_PM) / p.N


def zero_power_gap(p: MagnetParameters, weight: float) -> float:
    """Gap [m] at which four permanent magnets alone hold ``weight`` [N]."""
    return p.E_PM * (4.0 * p.force_constant / weight) ** 0.5 - p.l_PM


def force_slopes(p: MagnetParameters, gap: float, current: float) -> tuple[float, float]:
    """K_A and K_B of eqs. (5), (6) for the four poles together at one operating point.

    Returns
    -------
    K_A : float
        -d f_z / d gap [N/m]: the force's rise as the gap shrinks.
    K_B : float
        d f_z / d i_z [N/A].
    """
    f = 4.0 * pole_force(p, gap, current)
    mmf = p.E_PM + p.N * current
    return 2.0 * f / (gap + p.l_PM), 2.0 * f * p.N / mmf
