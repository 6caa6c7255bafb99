"""Parameter metadata, written once per parameter: name, default, unit, description, allowed range.

A model's parameters are declared once, as a ``Param`` each (or a dataclass
field made by ``parameter``), and everything else is made from that
declaration: the range checks (``ParameterTable.check``, whose messages name
the parameter, its value and the allowed range), the FMUs' variables, the
``min`` and ``max`` attributes of their model descriptions and their
documentation pages.

A range has an inclusive or exclusive end on either side, and an end may
depend on other parameters (``Bound``: tau > 10 Ts, z_max > z_min, ...). FMI
2.0's ``min`` and ``max`` are inclusive and constant, so ``fmi_min`` and
``fmi_max`` give the smallest and largest value a check accepts: the end
itself where it is inclusive, the next floating-point number inside it where
it is exclusive (``math.nextafter``), and None where the end depends on other
parameters (a model description cannot say so).

Plain Python with no import from the rest of the package (it is bundled
into every FMU with ``maglev``).
"""
from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass, field, fields, replace
from typing import Callable, Iterable, Mapping


@dataclass(frozen=True)
class Bound:
    """An end of a range that depends on other parameters.

    Attributes
    ----------
    text : str
        How the documentation writes it, e.g. ``"10 Ts"``.
    names : tuple of str
        The parameters it depends on.
    value : callable
        ``value(values)`` with ``values`` a mapping name -> value of (at
        least) ``names``; returns the bound in the parameter's unit.
    c : str
        The same bound as a C expression on the native controller's
        parameters ``p`` (``MglControllerParams``; ``build_fmu.parameters``
        generates the C range checks from it).
    static : float or None
        The constant end the FMU declares where this bound stands (the bound
        never passes it), or None: unbounded.
    """

    text: str
    names: tuple
    value: Callable[[Mapping], float]
    c: str = ""
    static: float | None = None


@dataclass(frozen=True)
class Range:
    """Allowed values ``lo .. hi``; each end a number, a ``Bound`` or None (unbounded).

    The default, (lo, hi], is what most physical parameters need: a positive
    quantity up to a generous limit.
    """

    lo: float | Bound | None
    hi: float | Bound | None
    lo_inclusive: bool = False
    hi_inclusive: bool = True

    def ends(self, values: Mapping | None = None) -> tuple:
        """(lo, hi) as numbers (None: unbounded), dependent ends evaluated on ``values``."""
        return tuple(b.value(values) if isinstance(b, Bound) else b for b in (self.lo, self.hi))

    def contains(self, value, values: Mapping | None = None) -> bool:
        """Whether ``value`` is a finite number in the range."""
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            return False
        lo, hi = self.ends(values)
        if lo is not None and not (value >= lo if self.lo_inclusive else value > lo):
            return False
        return hi is None or (value <= hi if self.hi_inclusive else value < hi)

    def text(self, values: Mapping | None = None) -> str:
        """The range in interval notation, e.g. ``(0, 1000]``; dependent ends as numbers
        when ``values`` are given, as their text (``(10 Ts, 10]``) otherwise."""
        def end(b, missing):
            if b is None:
                return missing
            if isinstance(b, Bound):
                return b.text if values is None else f"{b.value(values):g}"
            return f"{b:g}"
        left = "[" if self.lo_inclusive and self.lo is not None else "("
        right = "]" if self.hi_inclusive and self.hi is not None else ")"
        return f"{left}{end(self.lo, '-inf')}, {end(self.hi, 'inf')}{right}"


@dataclass(frozen=True)
class Param:
    """One parameter of a model.

    Attributes
    ----------
    name : str
        Name (the model's keyword, the FMU's variable).
    default : float or int
        Default value, in ``unit``.
    unit : str
        SI unit ("1" dimensionless, "" for an Integer).
    description : str
        What it is, with its sign convention and origin.
    range : Range or None
        Allowed values of a Real (None: any finite number).
    choices : tuple of int or None
        Allowed values of an Integer that takes a few values.
    integer : bool
        An Integer rather than a Real.
    """

    name: str
    default: float
    unit: str
    description: str
    range: Range | None = None
    choices: tuple | None = None
    integer: bool = False

    def allowed(self, values: Mapping | None = None) -> str:
        """The allowed values as the checks' messages write them ("" if any)."""
        if self.choices is not None:
            if len(self.choices) > 3 and _contiguous(self.choices):
                return f"[{min(self.choices)}, {max(self.choices)}]"
            c = [str(x) for x in self.choices]
            return ", ".join(c[:-1]) + " or " + c[-1] if len(c) > 1 else c[0]
        return self.range.text(values) if self.range is not None else ""

    def ok(self, value, values: Mapping | None = None) -> bool:
        """Whether ``value`` is allowed (a finite number, in the range or one of the choices)."""
        if self.choices is not None:
            return value in self.choices
        if self.range is not None:
            return self.range.contains(value, values)
        return isinstance(value, (int, float)) and math.isfinite(value)

    def check(self, value, values: Mapping | None = None) -> None:
        """Raise ``ValueError`` naming the parameter, its value and its range if not ``ok``.

        ``values``: the other parameters' values, for the ends that depend on them.
        """
        if not self.ok(value, values):
            raise ValueError(f"parameter {self.name} = {value!r} is out of range: "
                             f"allowed {self.allowed(values)}")

    @property
    def fmi_min(self):
        """The smallest allowed value (FMI 2.0 ``min``, inclusive), or None if not a constant."""
        return self._fmi_end(0)

    @property
    def fmi_max(self):
        """The largest allowed value (FMI 2.0 ``max``, inclusive), or None if not a constant."""
        return self._fmi_end(1)

    def _fmi_end(self, side: int):
        """The lower (side 0) or upper (side 1) end as an inclusive constant, or None."""
        if self.choices is not None:
            return (min, max)[side](self.choices) if _contiguous(self.choices) else None
        r = self.range
        end = None if r is None else (r.lo, r.hi)[side]
        if end is None or isinstance(end, Bound):
            return None
        inclusive = (r.lo_inclusive, r.hi_inclusive)[side]
        return end if inclusive else math.nextafter(end, (math.inf, -math.inf)[side])


def _contiguous(choices) -> bool:
    return sorted(choices) == list(range(min(choices), max(choices) + 1))


class ParameterTable:
    """The parameters of one model, by name, in declaration order."""

    def __init__(self, params: Iterable[Param]):
        self._params = {p.name: p for p in params}

    def __iter__(self):
        return iter(self._params.values())

    def __getitem__(self, name: str) -> Param:
        return self._params[name]

    def __contains__(self, name) -> bool:
        return name in self._params

    def __len__(self) -> int:
        return len(self._params)

    def names(self) -> list:
        return list(self._params)

    def defaults(self) -> dict:
        """name -> default value."""
        return {p.name: p.default for p in self}

    def check(self, name: str, value, values: Mapping | None = None) -> None:
        """Check one parameter (``Param.check``); ``values`` defaults to the table's defaults."""
        self._params[name].check(value, self._with_defaults(values))

    def check_all(self, values: Mapping) -> None:
        """Check every parameter of the table present in ``values``, in declaration order."""
        full = self._with_defaults(values)
        for p in self:
            if p.name in values:
                p.check(values[p.name], full)

    def pick(self, values: Mapping) -> dict:
        """The entries of ``values`` that name a parameter of the table, in declaration order."""
        return {p.name: values[p.name] for p in self if p.name in values}

    def _with_defaults(self, values):
        return {**self.defaults(), **values} if values else self.defaults()

    def __add__(self, other: "ParameterTable") -> "ParameterTable":
        return ParameterTable([*self, *other])

    def numpydoc(self) -> str:
        """An ``Attributes`` section listing the parameters, with unit and range."""
        lines = ["Attributes", "----------"]
        for p in self:
            unit = f" [{p.unit}]" if p.unit not in ("", "1") else ""
            allowed = p.allowed()
            lines.append(f"{p.name} : {'int' if p.integer else 'float'}")
            text = (f"{p.description[0].upper()}{p.description[1:]}{unit}"
                    + (f"; allowed {allowed.replace(' ', chr(0))}." if allowed else "."))
            lines.extend(line.replace(chr(0), " ") for line in textwrap.wrap(
                text, 88, initial_indent="    ", subsequent_indent="    "))
        return "\n".join(lines)


def refuse_unknown(values: Mapping, tables: Iterable[ParameterTable], model: str) -> None:
    """Raise ``ValueError`` if ``values`` names a parameter that none of ``tables`` declares.

    The message names the unknown names and lists the allowed ones, e.g.
    ``unknown plant parameter(s) x: allowed m, J_alpha, ...`` (``model``: "plant").
    """
    allowed = [name for t in tables for name in t.names()]
    unknown = sorted(set(values) - set(allowed))
    if unknown:
        raise ValueError(f"unknown {model} parameter(s) {', '.join(unknown)}: allowed "
                         f"{', '.join(allowed)}")


def parameter(default, unit: str, description: str, range: Range | None = None, **kw):
    """A dataclass field declaring a parameter: its default and its ``Param`` metadata."""
    return field(default=default, metadata={"param": Param("", default, unit, description,
                                                           range, **kw)})


def table_of(cls) -> ParameterTable:
    """The ``ParameterTable`` of a dataclass whose fields were made by ``parameter``."""
    return ParameterTable(replace(f.metadata["param"], name=f.name) for f in fields(cls))


def documented(cls):
    """Class decorator (over ``@dataclass``): append the parameters' ``Attributes`` section,
    made from the fields' metadata, to the class docstring."""
    doc = (cls.__doc__ or "").rstrip()
    cls.__doc__ = f"{doc}\n\n{_indent(table_of(cls).numpydoc())}\n"
    return cls


def _indent(text: str) -> str:
    return "\n".join("    " + line if line else line for line in text.splitlines())
