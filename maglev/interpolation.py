"""Designs between the nodes of the design grid, interpolated coefficient by coefficient.

Every coefficient (``flatten_dof``) is the Lagrange-weighted sum over the nodes
(``maglev.timing.design_nodes``), in the nodes' order as ``mgl_interpolate_dof`` sums; one equal
at every node is kept exactly (``equal_at_nodes``, ``held_kept``).
"""
from __future__ import annotations

import numpy as np

from .design import DofDesign, held_rows


def flatten_dof(D: DofDesign) -> tuple:
    """The coefficients ``interpolate_dofs`` interpolates, in one tuple: Phi by rows, Gam, off,
    M by rows, Fx, Fu, Fw, Kr."""
    return (tuple([x for row in D.Phi for x in row]) + D.Gam + D.off
            + tuple([x for row in D.M for x in row]) + D.Fx + (D.Fu, D.Fw, D.Kr))


def interpolate_dofs(stacks, weights, like, same=None, held=None) -> tuple:
    """Designs interpolated from the designs at the periods of ``maglev.timing.design_nodes``.

    ``stacks``: per node, the ``flatten_dof`` coefficients of the designs ``like`` names;
    ``weights``: the nodes' weights [-], a coefficient equal at every node kept exactly; ``like``:
    one node's designs (their observer orders, K_A, K_B, f_off kept); ``same``, ``held``:
    ``equal_at_nodes`` and ``held_kept`` (computed when not given). Returns one ``DofDesign`` per
    design of ``like``.
    """
    v = weights[0] * stacks[0]
    for w, f in zip(weights[1:], stacks[1:]):
        v += w * f
    v = np.where(equal_at_nodes(stacks) if same is None else same, stacks[0], v).tolist()
    out = []
    b = 0
    for i, D in enumerate(like):
        no = len(D.Gam)
        it = iter(v[b:b + no * no])
        Phi = tuple(zip(*[it] * no))         # the rows, no at a time
        b += no * no
        Gam, off = tuple(v[b:b + no]), tuple(v[b + no:b + 2 * no])
        b += 2 * no
        it = iter(v[b:b + 2 * no])
        M = tuple(zip(it, it))
        b += 2 * no
        out.append(DofDesign.of(Phi=Phi, Gam=Gam, off=off, M=M, Fx=tuple(v[b:b + 3]),
                                Fu=v[b + 3], Fw=v[b + 4], Kr=v[b + 5], K_A=D.K_A, K_B=D.K_B,
                                f_off=D.f_off,
                                held=(held_rows(Phi, Gam, off) == tuple(range(3, no))
                                      if held is None else held[i])))
        b += 6
    return tuple(out)


def held_kept(like, same) -> tuple:
    """Per design of ``like``, whether it is ``held`` and its held rows are equal at every node
    (``same``): then the interpolated design's are too.
    """
    out = []
    b = 0
    for D in like:
        no = len(D.Gam)
        g = b + no * no
        rows = [*range(b + 3 * no, g), *range(g + 3, g + no), *range(g + no + 3, g + 2 * no)]
        out.append(bool(D.held and same[rows].all()))
        b += no * no + 4 * no + 6
    return tuple(out)


def equal_at_nodes(stacks) -> np.ndarray:
    """Where the coefficient stacks of ``interpolate_dofs`` are equal at every node."""
    same = np.ones(len(stacks[0]), dtype=bool)
    for f in stacks[1:]:
        same &= f == stacks[0]
    return same
