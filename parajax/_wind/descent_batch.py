"""Many descents at once: one vmapped solve of `descend`'s equations over
members that differ in their physical parameters, release disturbance and
wind (docs/wind.md, "Many descents at once").

Each member is the descent `descend` flies (the same vector field, events,
controller and first step, in its own units V0, L of the release
altitude); the members share the release and target altitudes, the
atmosphere, the save times in s and the solver's options. They run in
chunks of a fixed size (the last one padded), so one compiled solve serves
every chunk and a batch of any size. Only what a Monte Carlo study keeps is
returned per member: where and when it landed, how fast, and how far it
swung on the way.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._atmosphere import density_jnp
from .._batch import flatten_batch, tree_batch_shape
from .._envelope import peak
from .._state import POS, disturb
from .models import AbstractWind

__all__ = ["DescentBatch", "descend_batch", "MEMBER_KEYS"]

#: the physical parameters that may differ from member to member
MEMBER_KEYS = ("canopy_mass", "payload_mass", "diameter", "line_length", "C_T0", "V0", "B_m", "B_i",
               "C_Na", "C_Ta")  # fmt: skip
#: the members' keys that are coefficients of a polynomial aero model (Eq. 32)
AERO_KEYS = ("C_Na", "C_Ta")

#: the units of `DescentBatch`'s per-member fields
UNITS = {
    "x": "m",
    "y": "m",
    "time_to_ground": "s",
    "impact_speed": "m/s",
    "descent_speed": "m/s",
    "max_swing_deg": "deg",
    "rms_swing_deg": "deg",
    "final_swing_deg": "deg",
    "landed": "1",
    "result": "1",
    "num_steps": "1",
    "V0": "m/s",
    "L": "m",
    "pitch": "rad",
    "lateral": "rad",
    "landing_class": "1",
    "coning": "1",
    "coning_angle_deg": "deg",
    "coning_rate_rev_s": "rev/s",
}

#: members per compiled solve
DEFAULT_CHUNK = 128


@dataclasses.dataclass(frozen=True)
class DescentBatch:
    """Per-member results of `descend_batch` (NumPy arrays of shape (n,)).

    Attributes:
        x, y: landing point of the system centroid over the ground, m from
            the release point along the earth axes x1, y1 (`Descent.x`, `.y`
            at the last entry; where it did not land, at the end of the solve).
        time_to_ground: s from release to the target altitude (NaN where
            the member did not land).
        impact_speed: speed of the system centroid over the ground at the
            last entry, m/s.
        descent_speed: its vertical part (rate of descent), m/s.
        max_swing_deg, rms_swing_deg: the largest and the time-weighted RMS
            tilt of the canopy axis from the vertical over the descent, deg
            (`Swing.max_deg`, `Swing.rms_deg`).
        final_swing_deg: the tilt at the last entry, deg.
        landed: whether the member reached the target altitude.
        result: the `Result` code of its solve.
        num_steps: its solver steps.
        V0: its glide speed at the release altitude, m/s.
        L: its line length, m.
        pitch, lateral: its release disturbance, rad.
        landing_class: the `Motion` code of the last quarter of its descent
            (`Swing.landing_class`), -1 where that quarter cannot be
            classified (`Swing.reason`: too short for its slowest periods,
            or too coarsely saved).
        coning: whether the motion at landing is steady coning.
        coning_angle_deg, coning_rate_rev_s: the cone's half-angle and its
            rate about the vertical when coning, else NaN.
        altitude0, to_altitude: release and target altitudes, m.
    """

    x: np.ndarray
    y: np.ndarray
    time_to_ground: np.ndarray
    impact_speed: np.ndarray
    descent_speed: np.ndarray
    max_swing_deg: np.ndarray
    rms_swing_deg: np.ndarray
    final_swing_deg: np.ndarray
    landed: np.ndarray
    result: np.ndarray
    num_steps: np.ndarray
    V0: np.ndarray
    L: np.ndarray
    pitch: np.ndarray
    lateral: np.ndarray
    landing_class: np.ndarray
    coning: np.ndarray
    coning_angle_deg: np.ndarray
    coning_rate_rev_s: np.ndarray
    altitude0: float
    to_altitude: float

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def to_dataset(self):
        """The members as an xarray Dataset (dimension ``member``), each
        variable with its ``units``."""
        import xarray as xr

        data = {
            k: xr.Variable(("member",), getattr(self, k), attrs={"units": u})
            for k, u in UNITS.items()
        }
        return xr.Dataset(
            data, attrs={"altitude0_m": self.altitude0, "to_altitude_m": self.to_altitude}
        )


def member_params(config, members: Mapping, n: int | None):
    """The config's physical parameters with the members' values, and the
    batch size."""
    from .descent import physical_params

    params = physical_params(config)
    unknown = sorted(set(members) - set(MEMBER_KEYS))
    if unknown:
        raise ValueError(
            f"members: {unknown} cannot differ between members; allowed: {list(MEMBER_KEYS)}"
        )
    if set(members) & {"canopy_mass", "payload_mass", "diameter"} and not set(members) & {
        "V0",
        "C_T0",
    }:
        # the canopy's weight coefficient stays the config's: a heavier
        # member falls faster (a config that gives V0 fixes C_T0 through it)
        from .._system import System

        params["C_T0"] = float(System.from_physical(**params).C_T0)
        params["V0"] = None
    shapes = {}
    for k, v in members.items():
        a = np.asarray(v, dtype=float)
        if a.ndim != 1:
            raise ValueError(f"members[{k!r}] must be a 1-d array (a value per member)")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"members[{k!r}] must be finite")
        shapes[k] = a.shape[0]
        if k in AERO_KEYS:
            continue
        params[k] = a
        # a member's V0 and C_T0 replace each other, as in a config
        other = {"V0": "C_T0", "C_T0": "V0"}.get(k)
        if other is not None and other not in members:
            params[other] = None
    sizes = set(shapes.values()) | ({n} if n is not None else set())
    if len(sizes) > 1:
        raise ValueError(f"members: every array must have n = {n} values, got {shapes}")
    aero_members = {k: members[k] for k in AERO_KEYS if k in members}
    if aero_members:
        from .._aero import PolynomialAero

        aero = params.get("aero")
        if not isinstance(aero, PolynomialAero):
            raise ValueError(
                f"members: {sorted(aero_members)} are coefficients of the polynomial aero "
                f"model (Eq. 32); the config's aero is {type(aero).__name__}"
            )
        coef = {k: getattr(aero, k) for k in ("alpha0", "C_Na", "C_Ta")}
        coef.update({k: np.asarray(v, dtype=float) for k, v in aero_members.items()})
        params["aero"] = PolynomialAero(**coef, alpha_range=aero.alpha_range)
    size = sizes.pop() if sizes else None
    return params, size


def _broadcast_physical(phys, N):
    """`phys` with every leaf broadcast to N members (the aero model's
    table rows kept as its core axes)."""
    scalars = {
        f.name: jnp.broadcast_to(jnp.asarray(getattr(phys, f.name), float), (N,))
        for f in dataclasses.fields(phys)
        if f.name != "aero"
    }
    return type(phys)(**scalars, aero=flatten_batch(phys.aero, (N,)))


def _distinct_members(system, N):
    """(index, System) of each distinct member of a System batched to N (or
    broadcast from one)."""
    shape = tree_batch_shape(system)
    if not shape:
        return [(0, system)]
    flat = flatten_batch(system, (N,))
    arrays = [
        np.asarray(x).reshape(N, -1)
        for x in jax.tree_util.tree_leaves(eqx.filter(flat, eqx.is_array))
    ]
    _, first = np.unique(np.concatenate(arrays, axis=1), axis=0, return_index=True)
    return [
        (int(i), jax.tree.map(lambda x, i=i: x[i] if eqx.is_array(x) else x, flat))
        for i in sorted(first)
    ]


def _progress(progress, total):
    """A tqdm bar over `total` chunks (None when off or on one chunk)."""
    import sys

    on = sys.stderr.isatty() if progress is None else bool(progress)
    if not on or total < 2:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="descents", unit="chunk")


def _swing(t, beta, valid):
    """Max (refined, as `Swing.max_deg`), time-weighted RMS and last tilt of
    one member's saved entries, the unreached ones (valid False) moved last."""
    order = jnp.argsort(~valid, stable=True)
    t, beta, valid = t[order], beta[order], valid[order]
    top = peak(t, beta, valid, valid)
    both = valid[1:] & valid[:-1]
    dt = jnp.where(both, t[1:] - t[:-1], 0.0)
    area = jnp.sum(dt * 0.5 * (beta[1:] ** 2 + beta[:-1] ** 2))
    last = jnp.sum(valid) - 1
    duration = t[last] - t[0]
    rms = jnp.where(
        duration > 0,
        jnp.sqrt(jnp.maximum(area / jnp.where(duration > 0, duration, 1.0), 0.0)),
        jnp.abs(beta[0]),
    )
    return top, rms, beta[last]


def _member(phys, C_T0, y0, ts, t1, wind, h0, h1, rho_ref, atmosphere, rtol, atol, max_steps):
    """One member's descent reduced to what `DescentBatch` keeps."""
    from .descent import SIWind, solve_descent

    V0 = phys.glide_speed(rho_ref, C_T0)
    L = phys.line_length
    wind_d = None if wind is None else SIWind(wind, V0, L)
    out, reached, t_end, code, landed, nsteps = solve_descent(
        phys, C_T0, h0, h1, rho_ref, wind_d, atmosphere, y0, ts, t1, rtol, atol, max_steps
    )
    top, rms, final = _swing(out["time"], out["coning_angle"], reached)
    t_scale = L / V0
    # the ground velocity at the end: the position rates of the vector field
    y_end = out["state"][-1]
    from .descent import descent_field

    dy = descent_field(t_end, y_end, (phys, C_T0, h0, rho_ref, wind_d, atmosphere))
    v_ground = dy[POS] * V0
    # the class at landing: `classify` on the last quarter of the descent,
    # in the air of the last entry, as `descent_swing` takes it
    from .._classify import classify
    from .._simulate import Trajectory
    from .swing import LATE_FRACTION

    order = jnp.argsort(~reached, stable=True)  # reached entries first, in time
    rho_last = out["density"][-1]
    traj = Trajectory(
        ts=out["t_star"][order],
        state=out["state"][order],
        result=code,
        t_end=t_end,
        num_steps=nsteps,
        system=phys.system(rho_last, C_T0),
    )
    motion = classify(traj, late_fraction=LATE_FRACTION)
    return dict(
        motion=motion.motion,
        coning_angle=motion.coning_angle,
        coning_rate=motion.coning_rate,
        rho_last=rho_last,
        n_reached=jnp.sum(reached),
        duration=t_end * L / V0,
        x=out["x"][-1],
        y=out["y"][-1],
        time_to_ground=jnp.where(landed, t_end * t_scale, jnp.nan),
        impact_speed=jnp.linalg.norm(v_ground),
        descent_speed=v_ground[2],
        max_swing_deg=top,
        rms_swing_deg=rms,
        final_swing_deg=final,
        landed=landed,
        result=code,
        num_steps=nsteps,
        V0=V0,
        L=L,
    )


def _chunk_solve(phys, C_T0, y0, ts, t1, wind, h0, h1, rho_ref, atmosphere, rtol, atol, max_steps):
    def one(phys, C_T0, y0, ts, t1, wind):
        return _member(
            phys, C_T0, y0, ts, t1, wind, h0, h1, rho_ref, atmosphere, rtol, atol, max_steps
        )

    return jax.vmap(one)(phys, C_T0, y0, ts, t1, wind)


def _compiled(fn):
    """`fn` under `eqx.filter_jit`: on a CPU with `descent.CPU_COMPILER_OPTIONS`
    (the same numbers to rounding, compiled in about two thirds of the time)."""
    from .descent import CPU_COMPILER_OPTIONS

    cpu = eqx.filter_jit(fn, compiler_options=CPU_COMPILER_OPTIONS)
    other = eqx.filter_jit(fn)
    return lambda *args: (cpu if jax.default_backend() == "cpu" else other)(*args)


_chunk = _compiled(_chunk_solve)


@eqx.filter_jit
def _end_periods(phys, C_T0, rho):
    """(slowest, fastest) linear period of each member's System at the
    density `rho`, in s (NaN where it has none): `time_scales` per member."""
    from .._linear import lateral_period, quartic_roots

    sys_end = jax.vmap(lambda p, c, d: p.system(d, c))(phys, C_T0, rho)
    V_end = jax.vmap(lambda p, c, d: p.glide_speed(d, c))(phys, C_T0, rho)
    to_s = phys.line_length / V_end
    im = jnp.abs(quartic_roots(sys_end).imag)
    osc = jnp.where(im > 1e-12, 2.0 * jnp.pi / jnp.where(im > 1e-12, im, 1.0), jnp.nan)
    lat = lateral_period(sys_end)
    lat = jnp.where(jnp.isfinite(lat), lat, jnp.nan)
    slowest = jnp.fmax(jnp.nanmax(osc, axis=-1), lat) * to_s
    fastest = jnp.fmin(jnp.nanmin(osc, axis=-1), lat) * to_s
    return slowest, fastest


def _landing(r: dict, phys, C_T0, spacing: float) -> dict:
    """A chunk's results with the class at landing in place of `classify`'s
    raw fields: the checks of `descent_swing` (enough saved points, a last
    quarter of two slowest periods, a save interval of an eighth of the
    fastest), on each member's System at its last entry's density."""
    from .._classify import Motion
    from .swing import LATE_FRACTION, MIN_PERIODS, MIN_SAMPLES_PER_PERIOD

    r = dict(r)
    slowest, fastest = (np.asarray(x) for x in _end_periods(phys, C_T0, r.pop("rho_last")))
    span = LATE_FRACTION * np.asarray(r.pop("duration"))
    ok = np.asarray(r.pop("n_reached")) >= 16
    ok &= ~(np.isfinite(slowest) & (span < MIN_PERIODS * slowest))
    ok &= ~(np.isfinite(fastest) & (spacing > fastest / MIN_SAMPLES_PER_PERIOD))
    motion = np.asarray(r.pop("motion"))
    angle, rate = np.asarray(r.pop("coning_angle")), np.asarray(r.pop("coning_rate"))
    coning = ok & (motion == int(Motion.coning))
    r["landing_class"] = np.where(ok, motion, -1).astype(np.int8)
    r["coning"] = coning
    r["coning_angle_deg"] = np.where(coning, np.degrees(angle), np.nan)
    per_s = np.asarray(r["V0"]) / np.asarray(r["L"])
    r["coning_rate_rev_s"] = np.where(coning, np.abs(rate) * per_s / (2.0 * math.pi), np.nan)
    return r


def descend_batch(
    config: str | os.PathLike | Mapping,
    altitude0: float,
    *,
    n: int | None = None,
    members: Mapping[str, ArrayLike | Sequence[float]] | None = None,
    pitch: ArrayLike | Sequence[float] = 0.0,
    lateral: ArrayLike | Sequence[float] = 0.0,
    wind: AbstractWind | None = None,
    to_altitude: float = 0.0,
    max_time: float | None = None,
    save_every: float | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 200_000,
    atmosphere: Callable | None = None,
    chunk_size: int = DEFAULT_CHUNK,
    progress: bool | None = None,
) -> DescentBatch:
    """Descents of many members of one config at once (`descend` for each,
    in one vmapped solve per chunk).

    Arguments:
        config: as `descend`'s: a TOML config in physical units or a mapping
            of `System.from_physical`'s arguments.
        altitude0, to_altitude: release and target altitudes, m (shared).
        n: the number of members, where nothing else gives it.
        members: per-member physical parameters, each a 1-d array of n
            values, for the keys `MEMBER_KEYS` (a member's `V0` replaces the
            config's `C_T0` and the other way round, as in a config; members
            that differ in mass or diameter alone keep the config's C_T0, so
            that their V0 follows).
        pitch, lateral: release disturbances (rad), scalars or (n,) arrays.
        wind: a wind in SI as `descend`'s; its leaves may carry a leading
            batch axis of n (one wind per member), as `simulate_ensemble`'s.
        max_time: the longest flight, s. Default: `descend`'s, for the
            slowest member.
        save_every: the interval at which the swing is sampled, s. Default:
            `descend`'s, for the member with the fastest linear period.
        rtol, atol, max_steps: the solver's, as `descend`'s.
        atmosphere: as `descend`'s (default the 1976 standard atmosphere).
        chunk_size: members per compiled solve (the last chunk is padded).
        progress: a progress bar over the chunks (default: on a terminal).

    Returns:
        a `DescentBatch` (one entry per member).

    Each member takes the steps that `descend` takes for it with the same
    `max_time` and `save_every` (`tests/test_descent_batch.py`). In a
    `TableWind` of many levels the kinks of the table make the step
    sequence sensitive to rounding, which the batched and the single solve
    do differently: there the landings agree to the solver's accuracy
    (a few 1e-7 relative) rather than bit for bit.

    Example:
        >>> b = parajax.descend_batch("parajax/examples/personnel.toml", 1000.0,
        ...                          pitch=np.radians(np.linspace(0, 20, 64)))
        >>> b.x, b.time_to_ground
    """
    from .descent import (
        check_options,
        default_max_time,
        default_save_every,
        physical_of,
        release_air,
        save_times,
    )

    pitch_a = np.asarray(pitch, dtype=float)
    lateral_a = np.asarray(lateral, dtype=float)
    for name, a in (("pitch", pitch_a), ("lateral", lateral_a)):
        if a.ndim > 1:
            raise ValueError(f"{name} must be a scalar or a 1-d array (a value per member)")
        if a.size and not np.all(np.isfinite(a) & (np.abs(a) <= math.pi)):
            raise ValueError(f"{name} must be in [-pi, pi] rad, got values outside it")
    h0, h1 = check_options(
        altitude0, to_altitude, 0.0, 0.0, save_every, max_time, rtol, atol, max_steps, wind
    )
    if int(chunk_size) < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size}")
    atmosphere = density_jnp if atmosphere is None else atmosphere
    params, size = member_params(config, dict(members or {}), n)
    sizes = {size} - {None}
    for name, a in (("pitch", pitch_a), ("lateral", lateral_a)):
        if a.ndim == 1:
            sizes.add(a.shape[0])
    wind_shape = tree_batch_shape(wind) if wind is not None else ()
    if len(wind_shape) > 1:
        raise ValueError(f"wind: at most one batch axis (a wind per member), got {wind_shape}")
    sizes |= set(wind_shape)
    if len(sizes) > 1:
        raise ValueError(
            "members, pitch, lateral and wind must agree on the number of members,"
            f" got {sorted(sizes)}"
        )
    if not sizes:
        raise ValueError("give n (the number of members) or a value per member")
    N = int(sizes.pop())
    if N < 1:
        raise ValueError(f"n must be at least 1, got {N}")

    phys, C_T0 = physical_of(params)
    rho_ref, rho_end = release_air(atmosphere, h0, h1)
    system0 = phys.system(rho_ref, C_T0)
    V0 = np.broadcast_to(np.asarray(phys.glide_speed(rho_ref, C_T0)), (N,))
    L = np.broadcast_to(np.asarray(phys.line_length), (N,))
    t_scale = L / V0
    if max_time is None:
        max_time = default_max_time(V0, system0.alpha0, rho_ref, rho_end, h0, h1)
    if save_every is None:
        save_every = min(
            default_save_every(sys_i, float(t_scale[i]), max_time)
            for i, sys_i in _distinct_members(system0, N)
        )
    times = save_times(max_time, save_every)

    # every member's inputs as (N, ...) arrays
    f = lambda v: jnp.asarray(v, dtype=float)  # noqa: E731
    phys_b = _broadcast_physical(phys, N)
    C_T0_b = jnp.broadcast_to(C_T0, (N,))
    y0 = jnp.broadcast_to(disturb(system0, f(pitch_a), f(lateral_a)), (N, 12))
    ts = f(times[None, :] / t_scale[:, None])
    t1 = f(max_time / t_scale)
    wind_b = None if wind is None else flatten_batch(wind, (N,))

    # fixed-size chunks, the last padded with copies of its first member
    size_c = min(int(chunk_size), N)
    starts = range(0, N, size_c)
    results = []
    bar = _progress(progress, len(starts))
    for s in starts:
        idx = np.minimum(np.arange(s, s + size_c), N - 1)
        take = lambda tree, idx=idx: jax.tree.map(lambda x: x[idx], tree)  # noqa: E731
        r = _chunk(
            take(phys_b), C_T0_b[idx], y0[idx], ts[idx], t1[idx],
            None if wind_b is None else take(wind_b),
            f(h0), f(h1), rho_ref, atmosphere, f(rtol), f(atol), int(max_steps),
        )  # fmt: skip
        r = _landing(r, take(phys_b), C_T0_b[idx], float(np.max(np.diff(times))))
        keep = min(size_c, N - s)
        results.append({k: np.asarray(v)[:keep] for k, v in r.items()})
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    cat = {k: np.concatenate([r[k] for r in results]) for k in results[0]}
    return DescentBatch(
        **cat,
        pitch=np.broadcast_to(pitch_a, (N,)).copy(),
        lateral=np.broadcast_to(lateral_a, (N,)).copy(),
        altitude0=h0,
        to_altitude=h1,
    )
