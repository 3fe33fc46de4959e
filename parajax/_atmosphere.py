"""The 1976 U.S. Standard Atmosphere: temperature, pressure and density up to 86 km.

One set of constants (the standard's), used by the config loader (``[atmosphere]
altitude``) and by the dimensional SAND table. Plain floats: this feeds inputs
of a simulation, not the differentiable core.

The geometric altitude z is converted to geopotential height
H = r0 z / (r0 + z) (r0 = 6356.766 km). In each layer the temperature is
linear in H with the layer's lapse rate L; the pressure follows the
hydrostatic equation, p = p_b (T/T_b)^(-g0/(R L)), or
p = p_b exp(-g0 (H - H_b)/(R T_b)) where L = 0, from sea level
(288.15 K, 101325 Pa). Density is rho = p/(R T) with R = R*/M0.
"""

from __future__ import annotations

import math

__all__ = ["G0", "R_AIR", "R_EARTH", "ALTITUDE_RANGE", "LAYERS", "temperature_pressure", "density"]

G0 = 9.80665  # m/s^2, standard gravity
R_AIR = 8.31432 / 0.0289644  # J/(kg K), R*/M0 of the 1976 standard (287.0531)
R_EARTH = 6_356_766.0  # m, effective earth radius of the standard (geopotential)
T0, P0 = 288.15, 101_325.0  # sea-level temperature (K) and pressure (Pa)

#: (base geopotential height m, lapse rate K/m) of the layers; the last row is the top.
LAYERS = (
    (0.0, -0.0065),
    (11_000.0, 0.0),
    (20_000.0, 0.0010),
    (32_000.0, 0.0028),
    (47_000.0, 0.0),
    (51_000.0, -0.0028),
    (71_000.0, -0.0020),
    (84_852.0, None),
)

#: geometric altitudes (m) the standard tabulates: -5 km (the first layer
#: extended below sea level) to 86 km (the top of the layers above).
ALTITUDE_RANGE = (-5_000.0, 86_000.0)


def _check(altitude, altitude_range) -> float:
    lo, hi = altitude_range
    try:
        z = float(altitude)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(
            f"altitude must be a number in [{lo:g}, {hi:g}] m, got {altitude!r}"
        ) from None
    if not (math.isfinite(z) and lo <= z <= hi):
        raise ValueError(f"altitude must be in [{lo:g}, {hi:g}] m, got {z:g}")
    return z


def temperature_pressure(altitude, altitude_range=ALTITUDE_RANGE) -> tuple[float, float]:
    """(temperature K, pressure Pa) at a geometric altitude in m.

    Arguments:
        altitude: geometric altitude z in m.
        altitude_range: the (low, high) altitudes accepted; at most
            `ALTITUDE_RANGE`. Outside it a ValueError names the range.
    """
    lo, hi = altitude_range
    if lo < ALTITUDE_RANGE[0] or hi > ALTITUDE_RANGE[1]:
        raise ValueError(f"altitude_range must lie within {ALTITUDE_RANGE}, got {altitude_range}")
    z = _check(altitude, altitude_range)
    h = R_EARTH * z / (R_EARTH + z)
    T, P = T0, P0
    for (hb, lapse), (htop, _) in zip(LAYERS[:-1], LAYERS[1:]):
        top = min(h, htop)
        dh = top - hb
        if lapse == 0.0:
            P = P * math.exp(-G0 * dh / (R_AIR * T))
        else:
            Tn = T + lapse * dh
            P = P * (Tn / T) ** (-G0 / (R_AIR * lapse))
            T = Tn
        if h <= htop:
            break
    return T, P


def density(altitude, altitude_range=ALTITUDE_RANGE) -> float:
    """Air density (kg/m^3) at a geometric altitude in m (sea level: 1.2250).

    `altitude_range` as in `temperature_pressure`."""
    T, P = temperature_pressure(altitude, altitude_range)
    return P / (R_AIR * T)
