"""Wind in a sweep: the `[wind]` table, wind parameters as sweep dimensions,
and the solve of a case in a gust or in turbulence (docs/sweeps.md, "Wind").

A case with a gust is flown through it with `simulate_ensemble` (whose
lanes integrate the library's winds, with `simulate`'s steps) and classified
over the run's late window. A case with turbulence crosses
`turbulence_time` of it (`simulate_turbulence`, one noise draw per step),
then meets air that stops fluctuating, which leaves the attitude dynamics
those of still air (docs/wind.md), and settles and is classified from there
exactly as a still-air case is.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

__all__ = ["WIND_KEYS", "build_case_wind", "parse_wind_table", "has_wind", "wind_start"]

#: numeric wind parameters (fixed in [wind], or swept in [grid.*]/[random.*])
#: -> (allowed range, open below, meaning)
WIND_KEYS = {
    "gust_amplitude": ((-10.0, 10.0), False, "peak gust speed, in V0"),
    "gust_length": ((0.0, 1e5), True, "gust length (depth, L) or duration (time, t*)"),
    "gust_start": ((-1e5, 1e5), False, "where the gust begins: depth z1 (L) or time t*"),
    "gust_heading_deg": ((-360.0, 360.0), False, "direction of the gust air, from x1 to y1"),
    "gust_elevation_deg": ((-90.0, 90.0), False, "gust air's angle above the horizontal"),
    "turbulence_intensity": ((0.0, 1.0), False, "RMS gust speed sigma, in V0"),
    "turbulence_scale": ((0.0, 1e6), True, "scale length of the isotropic turbulence, in L"),
    "turbulence_seed": ((0.0, 2.0**32 - 1), False, "noise seed (an integer)"),
    # at most parajax._wind.turbulence.T_AIR, the span the seeded air is defined on
    "turbulence_time": ((0.0, 65536.0), True, "time in turbulence before settling, t*"),
    # the least step is parajax._wind.turbulence.MIN_TURBULENCE_DT (a test checks)
    "turbulence_dt": ((1e-4, 1.0), False, "SDE step, t*"),
    "turbulence_step": ((0.01, 10.0), False, "the fast path's air grid, t*"),
}
#: defaults of the wind parameters that have one
WIND_DEFAULTS = {
    "gust_length": 10.0,
    "gust_start": 0.0,
    "gust_heading_deg": 0.0,
    "gust_elevation_deg": 0.0,
    "turbulence_scale": 30.0,
    "turbulence_seed": 0.0,
    "turbulence_time": 200.0,
    "turbulence_dt": 0.1,
    "turbulence_step": 0.5,
}
ALONG = ("depth", "time")
#: how a case crosses its turbulence (`parajax._wind.study.TURBULENCE_PATHS`);
#: a sweep's default is the SDE path, which stores made before the fast
#: path recorded implicitly
PATHS = ("sde", "fast")


def check_wind_value(name: str, value) -> str | None:
    """A one-line reason why `value` is not allowed for `name`, or None."""
    (lo, hi), lo_open, _ = WIND_KEYS[name]
    v = np.asarray(value, dtype=float)
    ok = np.isfinite(v) & (v <= hi) & ((v > lo) if lo_open else (v >= lo))
    if name == "turbulence_seed":
        ok &= v == np.round(v)
    if not np.all(ok):
        bad = v[~ok].flat[0]
        lb = "(" if lo_open else "["
        kind = "an integer " if name == "turbulence_seed" else ""
        return f"must be {kind}in {lb}{lo:g}, {hi:g}], got {bad:g}"
    return None


def parse_wind_table(table: Mapping, err, number) -> dict:
    """The canonical [wind] table: numbers checked against `WIND_KEYS`, and
    `gust_along` one of "depth" or "time". `err(key, message)` builds the
    spec's error and `number(where, value)` reads a number."""
    out = {}
    for key, val in table.items():
        where = f"wind.{key}"
        if key == "gust_along":
            if val not in ALONG:
                raise err(where, f'must be "depth" or "time", got {val!r}')
            out[key] = val
            continue
        if key == "turbulence_path":
            if val not in PATHS:
                raise err(where, f'must be "sde" or "fast", got {val!r}')
            out[key] = val
            continue
        if key not in WIND_KEYS:
            from .._toml import suggest

            keys = [*WIND_KEYS, "gust_along", "turbulence_path"]
            raise err(where, "unknown key" + suggest(str(key), keys))
        v = number(where, val)
        reason = check_wind_value(key, v)
        if reason:
            raise err(where, reason)
        out[key] = v
    if "turbulence_time" in out or "turbulence_dt" in out:
        from .._wind.turbulence import MAX_TURBULENCE_STEPS

        t, dt = (out.get(k, WIND_DEFAULTS[k]) for k in ("turbulence_time", "turbulence_dt"))
        if t / dt > MAX_TURBULENCE_STEPS:
            key = "wind.turbulence_dt" if "turbulence_dt" in out else "wind.turbulence_time"
            raise err(
                key,
                f"wind.turbulence_time / wind.turbulence_dt = {t:g} / {dt:g} is "
                f"{math.ceil(t / dt)} steps per case; the limit is {MAX_TURBULENCE_STEPS}: "
                f"raise turbulence_dt to at least {t / MAX_TURBULENCE_STEPS:.3g} or lower "
                "turbulence_time",
            )
    return dict(sorted(out.items()))


def has_wind(names) -> tuple[bool, bool]:
    """(a gust, turbulence) among the given parameter names: a gust is set
    by its amplitude, turbulence by its intensity."""
    names = set(names)
    return "gust_amplitude" in names, "turbulence_intensity" in names


def build_case_wind(wind_table: Mapping, params: Mapping, n: int):
    """(gust or None, turbulence or None, options) for a batch of `n` cases:
    the fixed [wind] values with the swept ones in `params` (1-D arrays)."""
    import jax.numpy as jnp

    from .._wind.models import Gust
    from .._wind.turbulence import DrydenTurbulence

    strings = ("gust_along", "turbulence_path")
    vals = {**WIND_DEFAULTS, **{k: v for k, v in wind_table.items() if k not in strings}}
    vals.update({k: v for k, v in params.items() if k in WIND_KEYS})
    for k, v in vals.items():
        reason = check_wind_value(k, v)
        if reason:
            raise ValueError(f"{k} {reason}")
    gusty, turbulent = has_wind(list(wind_table) + list(params))

    def get(name):
        return jnp.broadcast_to(jnp.asarray(vals[name], dtype=float), (n,))

    gust = None
    if gusty:
        h = get("gust_heading_deg") * (math.pi / 180.0)
        e = get("gust_elevation_deg") * (math.pi / 180.0)
        direction = jnp.stack([jnp.cos(h) * jnp.cos(e), jnp.sin(h) * jnp.cos(e), -jnp.sin(e)], -1)
        gust = Gust(
            get("gust_amplitude"),
            get("gust_length"),
            get("gust_start"),
            direction,
            along=wind_table.get("gust_along", "depth"),
        )
    turb = None
    if turbulent:
        seed = jnp.asarray(np.broadcast_to(np.asarray(vals["turbulence_seed"]), (n,)), jnp.uint32)
        turb = DrydenTurbulence.isotropic(
            get("turbulence_intensity"), get("turbulence_scale"), seed=seed
        )
    # fixed values only: the spec refuses them as sweep dimensions
    opts = {k: float(vals[k]) for k in ("turbulence_time", "turbulence_dt", "turbulence_step")}
    opts["turbulence_path"] = wind_table.get("turbulence_path", "sde")
    return gust, turb, opts


def wind_start(system, y0, gust, turb, opts):
    """The state each case starts its still-air settling from: `y0` without
    turbulence; with it, the state at the end of `turbulence_time` (a case
    that tumbled or diverged in the turbulence comes back non-finite)."""
    from .._wind.study import turbulent_end

    if turb is None:
        return y0
    return turbulent_end(
        system, y0, opts["turbulence_time"], turb, wind=gust, path=opts["turbulence_path"],
        dt=opts["turbulence_dt"], step=opts["turbulence_step"],
    )  # fmt: skip
