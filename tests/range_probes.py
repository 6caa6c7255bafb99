"""Values just outside and just inside each end of a declared parameter range, shared by the
tests that check a model's (or an FMU's) range checks against ``maglev.metadata``.
"""
from __future__ import annotations

import math


def probes(p, values=None) -> list:
    """(value, inside) just outside and just inside each end of ``p``'s range (or choices).

    ``p`` is a ``maglev.metadata.Param``; ends that depend on other parameters are evaluated
    on ``values`` (name -> value). An open end is probed at the end itself (outside) and the
    next float inside; a closed end at the next float outside and the end itself (inside); a
    missing end not at all. Choices are probed at their smallest and largest (inside) and one
    beyond each (outside).
    """
    if p.choices is not None:
        lo, hi = min(p.choices), max(p.choices)
        return [(lo - 1, False), (lo, True), (hi, True), (hi + 1, False)]
    lo, hi = p.range.ends(values)
    out = []
    if lo is not None:
        edge = math.nextafter(lo, -math.inf) if p.range.lo_inclusive else lo
        out += [(edge, False), (math.nextafter(edge, math.inf), True)]
    if hi is not None:
        edge = math.nextafter(hi, math.inf) if p.range.hi_inclusive else hi
        out += [(edge, False), (math.nextafter(edge, -math.inf), True)]
    return out
