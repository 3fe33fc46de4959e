"""Named systems from the paper.

* `white_wolf(C_Na)`: the basic system of Eq. 31 with the Eq. 32 curves.
* `white_wolf_unstable()`: the same with C_Na = 0.152 (glide-unstable).
"""

from __future__ import annotations

import math

from ._aero import PolynomialAero
from ._system import System

__all__ = ["white_wolf", "white_wolf_unstable", "PRESETS", "get"]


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
