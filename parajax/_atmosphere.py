"""The 1976 U.S. Standard Atmosphere: temperature, pressure and density up to 86 km.

One set of constants (the standard's), used by the config loader (``[atmosphere]
altitude``), by the dimensional SAND table and by the descent through the
atmosphere (`parajax.descend`). `temperature_pressure` and `density` take plain
floats and check the range; `temperature_pressure_jnp` and `density_jnp`
compute the same formulas with jax.numpy, traceable and differentiable, for a
density that changes along a solve.

The geometric altitude z is converted to geopotential height
H = r0 z / (r0 + z) (r0 = 6356.766 km). In each layer the temperature is
linear in H with the layer's lapse rate L; the pressure follows the
hydrostatic equation, p = p_b (T/T_b)^(-g0/(R L)), or
p = p_b exp(-g0 (H - H_b)/(R T_b)) where L = 0, from sea level
(288.15 K, 101325 Pa). Density is rho = p/(R T) with R = R*/M0.
"""

from __future__ import annotations

import math

__all__ = [
    "G0",
    "R_AIR",
    "R_EARTH",
    "ALTITUDE_RANGE",
    "LAYERS",
    "LAYER_BASES",
    "temperature_pressure",
    "density",
    "temperature_pressure_jnp",
    "density_jnp",
]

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


def _layer_bases() -> tuple[tuple[float, float, float, float], ...]:
    """(base geopotential height m, lapse rate K/m, base temperature K, base
    pressure Pa) of each layer, from `LAYERS` and the sea-level values."""
    out = []
    T, P = T0, P0
    for (hb, lapse), (htop, _) in zip(LAYERS[:-1], LAYERS[1:]):
        out.append((hb, lapse, T, P))
        T, P = _layer(htop, hb, lapse, T, P, math.exp)
    return tuple(out)


def _layer(h, hb, lapse, Tb, Pb, exp):
    """(T, P) at geopotential height h in the layer with base (hb, Tb, Pb)."""
    dh = h - hb
    if lapse == 0.0:
        return Tb + 0.0 * dh, Pb * exp(-G0 * dh / (R_AIR * Tb))
    T = Tb + lapse * dh
    return T, Pb * (T / Tb) ** (-G0 / (R_AIR * lapse))


#: the layers' bases: (geopotential height m, lapse K/m, temperature K, pressure Pa)
LAYER_BASES = _layer_bases()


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
    # 86 km geometric is 84852.05 m geopotential: the standard ends at the top base
    h = min(R_EARTH * z / (R_EARTH + z), LAYERS[-1][0])
    j = 0
    while j + 1 < len(LAYER_BASES) and h > LAYER_BASES[j + 1][0]:
        j += 1
    hb, lapse, Tb, Pb = LAYER_BASES[j]
    T, P = _layer(h, hb, lapse, Tb, Pb, math.exp)
    return float(T), float(P)


def density(altitude, altitude_range=ALTITUDE_RANGE) -> float:
    """Air density (kg/m^3) at a geometric altitude in m (sea level: 1.2250).

    `altitude_range` as in `temperature_pressure`."""
    T, P = temperature_pressure(altitude, altitude_range)
    return P / (R_AIR * T)


# ---------------------------------------------------------------------------
# Traceable versions (jax.numpy), for a density that changes along a solve
# ---------------------------------------------------------------------------


def temperature_pressure_jnp(altitude):
    """(temperature K, pressure Pa) at geometric altitudes in m, as jnp arrays.

    The same layers and constants as `temperature_pressure`, written with
    jax.numpy: traceable under jit, vmap and grad, elementwise over any
    array. No range check (a traced value cannot raise): the standard holds
    on `ALTITUDE_RANGE`; below it the first layer is extended, above its
    top the values are those of the top. The temperature is continuous and piecewise
    linear in the geopotential height, so the pressure and density are once
    continuously differentiable; at a layer base the derivative of the
    temperature is that of the layer above.
    """
    import jax.numpy as jnp

    z = jnp.asarray(altitude, dtype=float)
    h = jnp.minimum(R_EARTH * z / (R_EARTH + z), LAYERS[-1][0])  # as the float version
    hb, lapse, Tb, Pb = (jnp.asarray(c, dtype=h.dtype) for c in zip(*LAYER_BASES))
    # the layer of each height: the last base at or below it (the first layer below sea level)
    j = jnp.clip(jnp.searchsorted(hb, h, side="left") - 1, 0, len(LAYER_BASES) - 1)
    hb, lapse, Tb, Pb = hb[j], lapse[j], Tb[j], Pb[j]
    dh = h - hb
    iso = lapse == 0.0
    # both branches stay finite inside every layer (an isothermal layer takes
    # a stand-in lapse of 1 in the power branch, whose value is then unused),
    # so the one where passes finite values and gradients
    safe = jnp.where(iso, 1.0, lapse)
    T = Tb + lapse * dh
    P_iso = Pb * jnp.exp(-G0 * dh / (R_AIR * Tb))
    P_pow = Pb * (jnp.where(iso, Tb, T) / Tb) ** (-G0 / (R_AIR * safe))
    return T, jnp.where(iso, P_iso, P_pow)


def density_jnp(altitude):
    """Air density (kg/m^3) at geometric altitudes in m, as a jnp array
    (traceable, differentiable; see `temperature_pressure_jnp`)."""
    T, P = temperature_pressure_jnp(altitude)
    return P / (R_AIR * T)
