"""The unit of each sweep input, as the store labels it (a ``units`` attribute).

Config keys (``lines.length``, ...) carry the config schema's units
(`parajax._config_data.unit_of`); the dimensionless constructors' parameters,
disturbances and wind parameters are listed here. "1" is a dimensionless
number (the dimensionless rates p and q, and the wind parameters in V0, L or
t* included), "1/rad" a slope per radian.
"""

from __future__ import annotations

from .._config_data import unit_of

__all__ = ["UNITS", "input_units"]

_DEG = ("alpha0_deg", "pitch_deg", "lateral_deg", "psi_deg")
_DEG += ("gust_heading_deg", "gust_elevation_deg")

#: unit of every input name that is not a config key
UNITS = {
    **dict.fromkeys(("k", "i", "r_c", "r_ch", "C_T0", "froude", "slenderness"), "1"),
    **dict.fromkeys(("mass_ratio", "B_m", "B_i", "porosity", "p", "q"), "1"),
    **dict.fromkeys(_DEG, "deg"),
    "C_Na": "1/rad",
    "C_Ta": "1/rad",
    "canopy_mass": "kg",
    "payload_mass": "kg",
    "diameter": "m",
    "line_length": "m",
    "density": "kg/m^3",
    "g": "m/s^2",
    "V0": "m/s",
    **dict.fromkeys(
        (
            "gust_amplitude",
            "gust_length",
            "gust_start",
            "turbulence_intensity",
            "turbulence_scale",
            "turbulence_seed",
            "turbulence_time",
            "turbulence_dt",
            "turbulence_step",
        ),
        "1",
    ),
}


def input_units(names) -> dict[str, str]:
    """name -> unit of each input in `names` (a config key ``table.key`` or a
    name of `UNITS`; a name not listed there, such as a new wind parameter,
    is an angle in degrees if it ends in ``_deg`` and dimensionless otherwise)."""
    return {n: unit_of(n) if "." in n else _unit(n) for n in names}


def _unit(name: str) -> str:
    if name in UNITS:
        return UNITS[name]
    return "deg" if name.endswith("_deg") else "1"
