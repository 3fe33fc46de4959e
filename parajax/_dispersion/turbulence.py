"""Turbulence in a dispersion: each member's isotropic Dryden air, sampled
on a time grid by the fast path's sampler and added to its wind
(docs/dispersion.md, "Turbulence").

The air is written in SI (m/s, m, s): the shaping filters are linear in
their units, so `turbulence_series` of a `DrydenTurbulence` whose
intensity is in m/s, scale in m and airspeed in m/s gives the wind in m/s
on a grid in s, which `descend` reads as any SI wind. The canopy crosses
the field at its glide speed (Taylor's hypothesis), the member's V0 at
the release altitude. Member i's air comes from its own counter-based
stream, keyed by the spec's seed and i, so it is the same whatever the
chunking.
"""

from __future__ import annotations

import zlib

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["member_seeds", "member_turbulence"]


def member_seeds(seed: int, members: ArrayLike) -> np.ndarray:
    """The 32-bit turbulence seeds of the members `members` of a run."""
    base = zlib.crc32(np.int64(seed).tobytes() + b"turbulence")
    idx = np.asarray(members, dtype=np.uint64)
    # a 64-bit mix of the member's index with the run's key (splitmix64's finaliser)
    with np.errstate(over="ignore"):
        z = idx + np.uint64(base) * np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z & np.uint64(0xFFFFFFFF)).astype(np.uint32)


def member_turbulence(table: dict, seed: int, members, factor, V0, max_time: float):
    """The `TimeSeriesWind` (SI) of the members `members` (indices in the
    run), batched, or None without a ``[turbulence]``.

    Arguments:
        table: the spec's canonical ``[turbulence]`` (intensity m/s, scale m,
            step s), or an empty dict.
        seed: the spec's seed.
        members: the members' indices (their seeds follow from them).
        factor: each member's factor on the intensity (`random.turbulence_scale`).
        V0: each member's glide speed at release, m/s (the crossing speed).
        max_time: the longest flight, s (the air covers it).
    """
    if not table or not table["intensity"] > 0:
        return None
    from .._wind.turbulence import DrydenTurbulence
    from .._wind.turbulence_fast import turbulence_series

    members = np.asarray(members)
    sigma = table["intensity"] * np.asarray(factor, dtype=float)
    turb = DrydenTurbulence.isotropic(
        sigma, np.full(members.shape, table["scale"]),
        seed=member_seeds(seed, members), airspeed=np.asarray(V0, dtype=float),
    )  # fmt: skip
    return turbulence_series(turb, float(max_time) + 2 * table["step"], step=table["step"])
