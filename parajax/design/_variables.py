"""The quantities a `Problem` may vary: their config keys, units and ranges.

A problem varies two of them (docs/design.md, "The spec file"); the others
stay at the problem's values. The table is read by `Problem` (its bounds), by
the spec loader (the config keys), and by the reports and the figure (the
units and the axis labels).
"""

from __future__ import annotations

import dataclasses

from .._config import ALTITUDE_RANGE as CONFIG_ALTITUDE_RANGE
from .._toml import Interval
from .._validate import check_range


@dataclasses.dataclass(frozen=True)
class Variable:
    """One quantity a design may vary.

    Attributes:
        name: the `Problem` keyword ("payload_mass").
        key: the config key it sets ("payload.mass"); None for D0/L, which
            no config key gives.
        unit: its unit ("kg"; "" for a dimensionless one).
        label: the axis label of the figure, with the unit.
        interval: the values it may take.
    """

    name: str
    key: str | None
    unit: str
    label: str
    interval: Interval

    def with_unit(self, value: float, fmt: str = "g") -> str:
        """`value` and the unit, e.g. "800 kg"."""
        return format(value, fmt) + (f" {self.unit}" if self.unit else "")

    @property
    def unit_text(self) -> str:
        """The unit for a report: "kg", or "fraction" / "1" for dimensionless ones."""
        if self.unit:
            return self.unit
        return "fraction" if self.name == "porosity" else "1"


_POS = dict(lo=0.0, lo_open=True)

#: the variables by `Problem` keyword, in the order the box holds them: line
#: length (or D0/L) first, porosity last, the others between
VARIABLES: dict[str, Variable] = {
    v.name: v
    for v in (
        Variable(
            "line_length",
            "lines.length",
            "m",
            "line length $L$ (m)",
            Interval(**_POS, unit=" m"),
        ),
        Variable("slenderness", None, "", "slenderness $D_0/L$ (-)", Interval(**_POS)),
        Variable(
            "payload_mass",
            "payload.mass",
            "kg",
            "payload mass $m_p$ (kg)",
            Interval(**_POS, unit=" kg"),
        ),
        Variable(
            "canopy_mass",
            "canopy.mass",
            "kg",
            "canopy mass $m_c$ (kg)",
            Interval(lo=0.0, unit=" kg"),
        ),
        Variable(
            "diameter",
            "canopy.diameter",
            "m",
            "nominal diameter $D_0$ (m)",
            Interval(**_POS, unit=" m"),
        ),
        Variable(
            "altitude",
            "atmosphere.altitude",
            "m",
            "altitude $z$ (m)",
            Interval(*CONFIG_ALTITUDE_RANGE, unit=" m"),
        ),
        Variable(
            "density",
            "atmosphere.density",
            "kg/m^3",
            r"air density $\rho$ (kg/m$^3$)",
            Interval(**_POS, unit=" kg/m^3"),
        ),
        Variable(
            "porosity",
            "canopy.porosity",
            "",
            r"porosity $\lambda$ (-)",
            Interval(0.0, 1.0, hi_open=True),
        ),
    )
}

#: the variables by the config keys they vary
BY_KEY: dict[str, str] = {v.key: v.name for v in VARIABLES.values() if v.key is not None}


def ordered(names) -> tuple[str, ...]:
    """`names` in the box's order: line length (or D0/L) first, porosity
    last, any other two in the order given."""
    rank = {"line_length": 0, "slenderness": 0, "porosity": 2}
    return tuple(sorted(names, key=lambda n: rank.get(n, 1)))


def check_bounds(name: str, bounds) -> tuple[float, float]:
    """The (min, max) bounds of variable `name`, each in its interval and
    min <= max; a ValueError names the variable and the allowed range."""
    iv = VARIABLES[name].interval
    try:
        b0, b1 = (float(v) for v in bounds)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} bounds must be a pair (min, max) of numbers, got {bounds!r}"
        ) from None
    for which, b in (("lower", b0), ("upper", b1)):
        check_range(
            f"{name} {which} bound",
            b,
            iv.lo,
            iv.hi,
            lo_open=iv.lo_open,
            hi_open=iv.hi_open,
            unit=iv.unit,
        )
    if b0 > b1:
        raise ValueError(f"{name} bounds: lower bound {b0:g} exceeds upper bound {b1:g}")
    return (b0, b1)
