"""Geometry of the 4-pole magnet and the virtual quantities of eq. (1).

Pole k sits at (x_k, y_k) = d (s_a[k], s_b[k]) in the magnet's plane. For small
angles its gap is gap_k = z - x_k theta - y_k phi (``docs/interface.md``).
Eq. (1) maps the three virtual currents (i_z, i_alpha, i_beta) onto the four
coils, i = T (i_z, i_alpha, i_beta), row k of T being (1, s_a[k], s_b[k])
(``to_poles``). The columns of T are orthogonal with norm
2, so the virtual quantities of four measured values x are T^T x / 4; the
fourth pattern (+1, -1, +1, -1), the "twist", is not controlled: no rigid-body
motion has it.

A degree of freedom j has a virtual gap g_j, a virtual current i_j and a
virtual voltage e_j. The virtual gaps are (z, -d theta, -d phi), so that each
degree of freedom looks like the vertical one with the "mass" m, J_alpha/d^2
or J_beta/d^2 (see ``maglev.design``).
"""
from __future__ import annotations

#: Signs of the poles' positions along the alpha axis (x), poles 1..4.
S_A = (-1.0, +1.0, +1.0, -1.0)
#: Signs of the poles' positions along the beta axis (y), poles 1..4.
S_B = (-1.0, -1.0, +1.0, +1.0)


def to_virtual(values) -> tuple[float, float, float]:
    """Virtual (z, alpha, beta) components of four pole values: T^T x / 4."""
    a, b, c, e = values
    return ((a + b + c + e) * 0.25,
            (-a + b + c - e) * 0.25,
            (-a - b + c + e) * 0.25)


def to_poles(vz: float, va: float, vb: float) -> tuple[float, float, float, float]:
    """Four pole values from virtual ones, eq. (1): T (vz, va, vb)."""
    return (vz - va - vb, vz + va - vb, vz + va + vb, vz - va + vb)
