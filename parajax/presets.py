"""Named systems from the paper.

* `white_wolf(C_Na)`: the basic system of Eq. 31 with the Eq. 32 curves.
* `white_wolf_unstable()`: the same with C_Na = 0.152 (glide-unstable).
"""

from __future__ import annotations

import math

from ._aero import PolynomialAero
from ._system import System

__all__ = [
    "white_wolf",
    "white_wolf_unstable",
    "sand",
    "SAND_TABLE1",
    "SAND_C_TA",
    "PRESETS",
    "get",
]


def white_wolf(C_Na: float = 0.552, *, C_Ta: float = -0.1, alpha0_deg: float = 25.0) -> System:
    """Basic system of Eq. 31: C_T0 = 0.7, C_Ta = -0.1, alpha0 = 25 deg,
    k = i = 1, r_c = r_ch = 0.1, polynomial curves of Eq. 32."""
    return System(
        k=1.0,
        i=1.0,
        r_c=0.1,
        r_ch=0.1,
        C_T0=0.7,
        aero=PolynomialAero(math.radians(alpha0_deg), C_Na, C_Ta),
    )


def white_wolf_unstable() -> System:
    """Basic system with C_Na = 0.152, below C_Na(min) = 0.352 (Eq. 31 text)."""
    return white_wolf(C_Na=0.152)


#: CLI name -> zero-argument factory. Other modules may register more.
PRESETS = {
    "white-wolf": white_wolf,
    "white-wolf-unstable": white_wolf_unstable,
}


def get(name: str) -> System:
    """Look up a preset by its CLI name."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(
            f"unknown preset {name!r}; choose one of: {', '.join(sorted(PRESETS))}"
        ) from None


# ---------------------------------------------------------------------------
# SAND sampler (Table 1 and the "Comparison with Coning Data" section)
# ---------------------------------------------------------------------------

#: Table 1 exactly as printed: altitude (ft) -> (k, i, r_c, r_ch). The one
#: copy of these numbers; the reproduction report lists them from here.
TABLE1_AS_PRINTED = {
    180600: ("198", "11.0", "0.051", "0.0006"),
    143300: ("49.8", "2.76", "0.052", "0.0023"),
    121800: ("20.0", "1.11", "0.057", "0.0066"),
}

#: Table 1: altitude (ft) -> (k, i, r_c, r_ch).
SAND_TABLE1 = {alt: tuple(float(x) for x in row) for alt, row in TABLE1_AS_PRINTED.items()}

#: ASSUMPTION: the paper does not give C_Ta, nor the curve shape it used for
#: SAND. The default is the Eq. 32 polynomial with C_Ta = -0.1, the value of
#: the paper's own basic system (Eq. 31), inside the range 0 ... -0.4 that
#: the paper quotes for the ten canopies of its Ref. 2. Override it with
#: `sand(..., C_Ta=...)`; docs/coning.md shows Table 2 for 0, -0.1 and -0.4.
SAND_C_TA = -0.1


def sand(
    altitude_ft: int = 180600,
    *,
    C_T0: float = 0.8,
    alpha0_deg: float = 19.0,
    C_Na: float = 0.2,
    C_Ta: float = SAND_C_TA,
) -> System:
    """The SAND sampler parachute at one altitude of Table 1.

    k, i, r_c, r_ch come from Table 1. C_T0 = 0.8, alpha0 = 19 deg and
    C_Na = 0.2 are the values the paper takes from its Ref. 2 for an
    effective porosity of 0.042. C_Ta and the curve shape are not given in the
    paper: the curves are those of Eq. 32 and C_Ta defaults to `SAND_C_TA`
    (an assumption, see there). Every coefficient can be overridden.
    """
    try:
        k, i, r_c, r_ch = SAND_TABLE1[int(altitude_ft)]
    except (KeyError, ValueError, TypeError):
        raise ValueError(
            f"altitude_ft must be one of the Table 1 altitudes {sorted(SAND_TABLE1)}, "
            f"got {altitude_ft!r}"
        ) from None
    return System(
        k=k,
        i=i,
        r_c=r_c,
        r_ch=r_ch,
        C_T0=C_T0,
        aero=PolynomialAero(math.radians(alpha0_deg), C_Na, C_Ta),
    )


def _sand_factory(altitude_ft: int):
    def factory() -> System:
        return sand(altitude_ft)

    factory.__name__ = f"sand_{altitude_ft}"
    factory.__doc__ = f"SAND sampler at {altitude_ft} ft (Table 1), default coefficients."
    return factory


for _alt in SAND_TABLE1:
    PRESETS[f"sand-{_alt}"] = _sand_factory(_alt)
del _alt
