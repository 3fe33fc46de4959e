"""One chunk of a dispersion run: the members' draws, winds and release
disturbances, flown by `descend_batch` and turned into landing points
(docs/dispersion.md, "The method").

`fly_chunk` is a plain function of the spec's JSON, so that a Dask worker
can fly a chunk: only the client writes the store.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import zlib

import numpy as np

from .._wind.descent_batch import UNITS as MEMBER_UNITS
from .._wind.descent_batch import descend_batch
from .spec import MEMBER_KEYS, DispersionSpec, load_dispersion

__all__ = ["UNITS", "Plan", "plan", "fly_chunk", "fly_indexed", "forward_throw", "layer_draws",
           "member_levels", "members_of", "member_winds", "rotate"]  # fmt: skip

#: the per-member variables of the dataset and their units
UNITS = {
    **MEMBER_UNITS,
    "east": "m",
    "north": "m",
    "latitude": "deg",
    "longitude": "deg",
    "x1": "m",
    "y1": "m",
    "heading_deg": "deg",
    "release_east": "m",
    "release_north": "m",
    "throw_east": "m",
    "throw_north": "m",
}
# the flown displacement is x1, y1 in the dataset
for _k in ("x", "y"):
    UNITS.pop(_k)


def rotate(x1, y1, heading_deg):
    """(east, north) of a displacement (x1, y1) along earth axes whose x1
    points at the azimuth `heading_deg` (clockwise from north) and y1 90 deg
    clockwise of it; heading 0 is `geo.east_north`."""
    psi = np.radians(heading_deg)
    s, c = np.sin(psi), np.cos(psi)
    return x1 * s + y1 * c, x1 * c - y1 * s


def _profile_levels(spec: DispersionSpec):
    """(altitudes, east, north) of the spec's wind at its levels (m, m/s), or
    None for still air; a uniform wind is two levels spanning the descent.
    With a layer uncertainty the wind is resampled on a grid of at most a
    quarter of its correlation length (and 100 m) over the descent, the
    profile's own levels kept."""
    w = spec.data["wind"]
    h0 = spec.data["release"]["altitude"]
    h1 = spec.data["release"]["ground_altitude"]
    prof = spec.profile
    layered = w.get("layer_std", 0.0) > 0
    if len(spec.profiles) > 1:
        # an ensemble: every profile on the union of their levels, (K, levels)
        alt = np.unique(np.concatenate([q.altitude for q in spec.profiles]))
        e = np.stack([np.interp(alt, q.altitude, q.east) for q in spec.profiles])
        n = np.stack([np.interp(alt, q.altitude, q.north) for q in spec.profiles])
    elif prof is not None:
        alt, e, n = prof.altitude, prof.east, prof.north
    elif "speed" in w:
        d = math.radians(w["direction_deg"])
        alt = np.array([h1, h0])
        e, n = np.full(2, -w["speed"] * math.sin(d)), np.full(2, -w["speed"] * math.cos(d))
    elif layered:
        alt, e, n = np.array([h1, h0]), np.zeros(2), np.zeros(2)
    else:
        return None
    if layered:
        dh = min(w["layer_correlation"] / 4.0, 100.0)
        grid = np.linspace(h1, h0, max(2, math.ceil((h0 - h1) / dh) + 1))
        new = np.union1d(alt[(alt > h1) & (alt < h0)], grid)
        at = lambda v: np.apply_along_axis(lambda r: np.interp(new, alt, r), -1, v)  # noqa: E731
        e, n, alt = at(e), at(n), new
    return alt, e * w["speed_scale"], n * w["speed_scale"]


def members_of(levels, profile, idx):
    """The levels of the members `idx`: an ensemble's rows (K, levels) taken
    by each member's profile index `profile`; a single wind as it is."""
    alt, e, n = levels
    if np.ndim(e) == 1:
        return levels
    rows = profile[idx].astype(np.int64)
    return alt, e[rows], n[rows]


def layer_draws(spec: DispersionSpec, altitudes) -> tuple[np.ndarray, np.ndarray] | None:
    """(east, north) of every member's wind error at the levels, (samples,
    levels) m/s, or None without ``wind.layer_std``: Gaussian, of standard
    deviation layer_std in each component, correlated in altitude as
    exp(-|h - h'| / layer_correlation), reproducible from the seed."""
    w = spec.data["wind"]
    sd = w.get("layer_std", 0.0)
    if not sd > 0:
        return None
    h = np.asarray(altitudes, dtype=float)
    C = np.exp(-np.abs(h[:, None] - h[None, :]) / w["layer_correlation"])
    # the factor of C (eigen: C may be near-singular on a fine grid)
    lam, V = np.linalg.eigh(C)
    F = V * np.sqrt(np.clip(lam, 0.0, None))
    rng = np.random.default_rng([spec.seed, zlib.crc32(b"wind layers")])
    z = rng.standard_normal((2, spec.samples, h.size))
    return sd * z[0] @ F.T, sd * z[1] @ F.T


def member_levels(levels, draws, n, layers=None):
    """(east, north) of each of n members' wind at the spec's levels, (n,
    levels) m/s: the spec's wind (the members' own rows of an ensemble's,
    `members_of`) scaled, turned and shifted by its draws,
    plus its layer errors (`layer_draws`, rows of these members) where given."""
    alt, e, n_ = levels
    one = np.ones(n)
    scale = draws.get("wind_scale", one)[:, None]
    turn = np.radians(draws.get("wind_direction_deg", 0.0 * one))[:, None]
    # the spec's levels (levels,) or each member's own profile (n, levels)
    e = np.broadcast_to(e, (n, np.size(alt))) * scale
    n_ = np.broadcast_to(n_, (n, np.size(alt))) * scale
    # turning the vector clockwise by `turn` turns its from-direction so too
    e, n_ = e * np.cos(turn) + n_ * np.sin(turn), -e * np.sin(turn) + n_ * np.cos(turn)
    e = e + draws.get("wind_east", 0.0 * one)[:, None]
    n_ = n_ + draws.get("wind_north", 0.0 * one)[:, None]
    if layers is not None:
        e, n_ = e + layers[0], n_ + layers[1]
    return e, n_


def member_winds(levels, draws, heading_deg, altitude0, n, layers=None):
    """The `TableWind` (SI) of each of n members, batched: `member_levels`
    in its earth axes (x1 at its heading)."""
    from .._wind.models import TableWind

    alt = levels[0]
    e, n_ = member_levels(levels, draws, n, layers)
    psi = np.radians(heading_deg)[:, None]
    x1 = e * np.sin(psi) + n_ * np.cos(psi)
    y1 = e * np.cos(psi) - n_ * np.sin(psi)
    heights = np.broadcast_to(alt, x1.shape)
    return TableWind(heights, x1, y1, np.full(n, float(altitude0)))


#: the dataset's variables that are not `DescentBatch` fields
_NOT_FLOWN = ("x1", "y1", "heading_deg", "release_east", "release_north", "throw_east",
              "throw_north")  # fmt: skip


def forward_throw(p, sl) -> tuple[np.ndarray, np.ndarray]:
    """(east, north) of the forward throw of members `sl`, m: the carrier's
    airspeed along each member's heading plus the member's wind at the
    release altitude, for the forward travel time (0 without one)."""
    rel = p.spec.data["release"]
    t, U = rel["forward_travel_time"], rel["airspeed"]
    psi = np.radians(p.heading[sl])
    e, n = U * np.sin(psi), U * np.cos(psi)
    if p.levels is not None:
        lay = None if p.layers is None else (p.layers[0][sl], p.layers[1][sl])
        levels = members_of(p.levels, p.draws.get("wind_profile"), sl)
        we, wn = member_levels(levels, {k: v[sl] for k, v in p.draws.items()}, len(psi), lay)
        # the weights of linear interpolation at the release altitude, one per level
        alt = p.levels[0]
        eye = np.eye(len(alt))
        w = np.array([np.interp(rel["altitude"], alt, eye[i]) for i in range(len(alt))])
        e, n = e + we @ w, n + wn @ w
    return e * t, n * t


@dataclasses.dataclass(frozen=True)
class Plan:
    """Everything a chunk needs, drawn once for the whole run.

    Attributes:
        spec: the `DispersionSpec`.
        physical: the config's `System.from_physical` arguments.
        levels: the wind's (altitudes, east, north), or None in still air.
        atmosphere: `descend`'s atmosphere (None: the 1976 standard).
        draws: name -> the values of every member.
        members: the draws that are members' physical parameters.
        heading, pitch, lateral, release_east, release_north: per member
            (deg, rad, rad, m, m).
        layers: every member's wind errors at the levels (`layer_draws`),
            or None.
        V0: every member's glide speed at the release altitude, m/s.
    """

    spec: DispersionSpec
    physical: dict
    levels: tuple | None
    atmosphere: object
    draws: dict
    members: dict
    heading: np.ndarray
    pitch: np.ndarray
    lateral: np.ndarray
    release_east: np.ndarray
    release_north: np.ndarray
    layers: tuple | None = None
    V0: np.ndarray | None = None


def plan(spec) -> Plan:
    """The `Plan` of a spec (a path, a dict or a `DispersionSpec`)."""
    spec = load_dispersion(spec)
    N = spec.samples
    draws = spec.draw()
    if len(spec.profiles) > 1:
        # member i flies profile i of the ensemble, cycling through it
        draws["wind_profile"] = (np.arange(N) % len(spec.profiles)).astype(float)
    zero = np.zeros(N)
    rel = spec.data["release"]
    levels = _profile_levels(spec)
    physical = spec.physical()
    members = {k: draws[k] for k in MEMBER_KEYS if k in draws}
    return Plan(
        spec=spec,
        physical=physical,
        levels=levels,
        layers=None if levels is None else layer_draws(spec, levels[0]),
        atmosphere=spec.atmosphere(),
        draws=draws,
        members=members,
        V0=_glide_speeds(spec, physical, members),
        heading=rel["heading_deg"] + draws.get("heading_deg", zero),
        pitch=np.radians(draws.get("pitch_deg", zero)),
        lateral=np.radians(draws.get("lateral_deg", zero)),
        release_east=draws.get("release_east", zero),
        release_north=draws.get("release_north", zero),
    )


def _glide_speeds(spec, physical, members) -> np.ndarray:
    """Every member's glide speed at the release altitude, m/s (None where
    the members are refused: `run_options` says why)."""
    from .._atmosphere import density_jnp
    from .._wind.descent import physical_of
    from .._wind.descent_batch import member_params

    try:
        params, _ = member_params(physical, members, spec.samples)
        phys, C_T0 = physical_of(params)
    except ValueError:
        return None
    atmosphere = spec.atmosphere()
    atmosphere = density_jnp if atmosphere is None else atmosphere
    rho = atmosphere(spec.data["release"]["altitude"])
    return np.broadcast_to(np.asarray(phys.glide_speed(rho, C_T0)), (spec.samples,)).copy()


@functools.lru_cache(maxsize=4)
def _plan_of_json(spec_json: str) -> Plan:
    return plan(DispersionSpec.from_json(spec_json))


def fly_chunk(p, c: int, max_time: float, save_every: float) -> dict:
    """The members of chunk c, flown: name -> array (the variables of `UNITS`
    and ``draw_NAME``), landing points in m east and north of the release.

    Arguments:
        p: a `Plan`, or the spec's JSON (`DispersionSpec.to_json`).
        c: the chunk's index.
        max_time, save_every: the run's options, s (the same for all chunks,
            so a member's descent does not depend on its chunk).
    """
    from .geo import to_latlon

    if isinstance(p, str):
        p = _plan_of_json(p)
    spec = p.spec
    N, size = spec.samples, spec.chunk_size
    rel = spec.data["release"]
    h0, h1 = rel["altitude"], rel["ground_altitude"]
    sl = slice(c * size, min(N, (c + 1) * size))
    n = sl.stop - sl.start
    # every chunk full (the last padded with its last member), so that one
    # compiled solve serves them all
    idx = np.minimum(np.arange(sl.start, sl.start + size), N - 1)
    wind = None
    if p.levels is not None:
        lay = None if p.layers is None else (p.layers[0][idx], p.layers[1][idx])
        levels = members_of(p.levels, p.draws.get("wind_profile"), idx)
        wind = member_winds(
            levels, {k: v[idx] for k, v in p.draws.items()}, p.heading[idx], h0, size, lay
        )
    from .turbulence import member_turbulence

    turb = member_turbulence(
        spec.data.get("turbulence", {}), spec.seed, idx,
        p.draws.get("turbulence_scale", np.ones(N))[idx], p.V0[idx], max_time,
    )  # fmt: skip
    if turb is not None:
        from .._wind.models import CombinedWind

        wind = turb if wind is None else CombinedWind(wind, turb)
    b = descend_batch(
        p.physical,
        h0,
        to_altitude=h1,
        members={k: v[idx] for k, v in p.members.items()},
        n=size,
        pitch=p.pitch[idx],
        lateral=p.lateral[idx],
        wind=wind,
        max_time=max_time,
        save_every=save_every,
        atmosphere=p.atmosphere,
        chunk_size=size,
        progress=False,
    )
    x1, y1 = b.x[:n], b.y[:n]
    e, nn = rotate(x1, y1, p.heading[sl])
    throw_e, throw_n = forward_throw(p, sl)
    east = e + p.release_east[sl] + throw_e
    north = nn + p.release_north[sl] + throw_n
    lat, lon = to_latlon(rel["latitude"], rel["longitude"], east, north)
    data = {"east": east, "north": north, "latitude": lat, "longitude": lon}
    for k in UNITS:
        if k not in data and k not in _NOT_FLOWN:
            data[k] = np.asarray(getattr(b, k))[:n]
    data.update(x1=x1, y1=y1, heading_deg=p.heading[sl])
    data.update(release_east=p.release_east[sl], release_north=p.release_north[sl])
    data.update(throw_east=throw_e, throw_north=throw_n)
    for k, v in p.draws.items():
        data[f"draw_{k}"] = v[sl]
    return data


def fly_indexed(spec_json: str, c: int, *, max_time: float, save_every: float) -> dict:
    """`fly_chunk` of the spec's JSON with the chunk's index beside its rows
    (``chunk_index``): what a Dask worker returns."""
    out = fly_chunk(spec_json, c, max_time, save_every)
    out["chunk_index"] = c
    return out
