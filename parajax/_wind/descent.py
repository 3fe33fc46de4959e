"""A real descent through the 1976 U.S. Standard Atmosphere, with SI output.

`descend` integrates the dimensionless model of Eqs. 5 at the density of
each instant: the groups k, i, r_c, r_ch of Eq. 6 are rebuilt from the
physical parameters at rho(h), and the weight terms carry rho_ref/rho,
while the units (V0, L, t* = V0 t/L) stay those of the release altitude.
It stops at the target altitude with a root-found event. The derivation,
what it neglects and its checks are in docs/wind.md ("Descent through the
atmosphere").
"""

from __future__ import annotations

import math
import os
import types
from collections.abc import Callable, Mapping

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from .._atmosphere import ALTITUDE_RANGE, density_jnp
from .._dynamics import vector_field
from .._solve import Result, alpha_out_of_range, controller, diverged, from_diffrax
from .._state import POS, QUAT, canopy_kinematics, disturb, quat_to_euler
from .._system import System
from .._validate import check_range
from .models import AbstractWind
from .swing import Swing, descent_swing

__all__ = ["Descent", "SIWind", "descend", "plot_descent", "wind_si"]

#: most save times of one descent (the histories are held in memory)
MAX_SAVES = 1_000_000

_PHYSICAL_KEYS = (
    "canopy_mass",
    "payload_mass",
    "diameter",
    "line_length",
    "density",
    "g",
    "V0",
    "C_T0",
    "B_m",
    "B_i",
    "porosity",
    "aero",
)


class SIWind(AbstractWind):
    """A wind written in SI units, seen by the dimensionless model.

    `wind` is any wind model whose numbers are in SI: its velocity in m/s at
    an earth position in m (x1, y1, z1 from the release point, z1 down) and
    a time in s (a `PowerLawWind` with speed in m/s and h_ref, altitude0 in
    m; a `Gust` with length and start in m, or in s when along = "time").
    The dimensionless wind is W*(x*, t*) = W(L x*, L t*/V0) / V0.

    Fields:
        wind: the wind in SI.
        V0: the speed unit, m/s (> 0).
        L: the length unit, m (> 0).
    """

    wind: AbstractWind
    V0: Float[Array, "..."]
    L: Float[Array, "..."]

    def __init__(self, wind: AbstractWind, V0: ArrayLike, L: ArrayLike):
        if not isinstance(wind, AbstractWind):
            raise ValueError(f"wind must be a wind model (PowerLawWind, ...), got {type(wind)}")
        self.wind = wind
        self.V0 = jnp.asarray(V0, dtype=float)
        self.L = jnp.asarray(L, dtype=float)

    def __check_init__(self):
        check_range("V0", self.V0, 0.0, math.inf, lo_open=True, hi_open=True, unit=" m/s")
        check_range("L", self.L, 0.0, math.inf, lo_open=True, hi_open=True, unit=" m")

    def velocity(self, x, t):
        return self.wind.velocity(x * self.L, t * self.L / self.V0) / self.V0


def wind_si(wind: AbstractWind, V0: ArrayLike, L: ArrayLike) -> SIWind:
    """The dimensionless form of a wind given in SI (m/s, m, s), for the
    units V0 (m/s) and L (m): `SIWind(wind, V0, L)`. `descend` applies it
    itself (with its own V0 and L), so a descent takes its wind in SI.

    Example:
        >>> w = parajax.PowerLawWind(speed=5.0, h_ref=10.0, exponent=1 / 7, altitude0=3000.0)
        >>> parajax.wind_si(w, V0=6.5, L=9.0)  # the same wind in V0 and L
    """
    return SIWind(wind, V0, L)


class _Physical(eqx.Module):
    """The physical parameters that do not change along a descent (SI)."""

    canopy_mass: Array
    payload_mass: Array
    diameter: Array
    line_length: Array
    g: Array
    B_m: Array
    B_i: Array
    aero: object

    def system(self, density, C_T0) -> System:
        """The System (Eq. 6) at air density `density`, weight coefficient C_T0."""
        return System.from_physical(
            canopy_mass=self.canopy_mass,
            payload_mass=self.payload_mass,
            diameter=self.diameter,
            line_length=self.line_length,
            density=density,
            g=self.g,
            C_T0=C_T0,
            B_m=self.B_m,
            B_i=self.B_i,
            aero=self.aero,
        )

    def glide_speed(self, density, C_T0):
        """V0 = sqrt(W / (1/2 rho C_T0 A)), m/s (Eq. 6)."""
        W = (self.canopy_mass + self.payload_mass) * self.g
        A = jnp.pi * self.diameter**2 / 4.0
        return jnp.sqrt(W / (0.5 * density * C_T0 * A))


class Descent(eqx.Module):
    """A descent through the atmosphere, in SI units (`descend`).

    The histories have one entry per save time reached and a last entry at
    the end of the solve (at `to_altitude` when `landed`).

    Fields:
        time: s since release.
        altitude: geometric altitude of the system centroid, m.
        airspeed: speed of the canopy centroid relative to the air, m/s
            (V_c of Eq. 9 times V0).
        descent_speed: rate of descent -dh/dt of the system centroid over
            the ground, m/s.
        theta, phi, psi: Euler angles of Eq. 2, deg.
        alpha: canopy angle of attack (Eq. 8), deg.
        coning_angle: beta of Eq. 33, the angle of the symmetry axis from
            the vertical, deg.
        x, y: drift of the system centroid over the ground (earth axes x1,
            y1 from the release point), m.
        density: air density at the system centroid, kg/m^3.
        state: the raw dimensionless states (n, 12) (layout of
            `parajax._state`), in the units V0, L of the release altitude.
        state_si: the same states in SI: u, v, w in m/s, p, q in rad/s, the
            quaternion, x1, y1, z1 in m.
        t_star: the dimensionless times t* = V0 t / L of the entries.
        time_to_ground: s from release to `to_altitude` (NaN when not `landed`).
        landed: whether the descent reached `to_altitude` within `max_time`.
        result: the `Result` code of the solve (success when it landed or
            reached `max_time`; left_alpha_range, diverged, max_steps or
            failed as for `simulate`).
        num_steps: solver steps taken.
        V0: glide speed at the release altitude, m/s (the speed unit).
        L: line length, m (the length unit).
        density0: air density at the release altitude, kg/m^3.
        altitude0, to_altitude: release and target altitudes, m.
        system: the System at the release altitude (density0, V0).
        swing: the `Swing` of the descent: the max and RMS tilt of the
            canopy axis from the vertical, the class at landing and, when it
            cones, the cone's angle and rate (docs/wind.md, "The swing
            during a descent").
        name: the config's ``name`` ("" when it has none).
    """

    time: Float[Array, " n"]
    altitude: Float[Array, " n"]
    airspeed: Float[Array, " n"]
    descent_speed: Float[Array, " n"]
    theta: Float[Array, " n"]
    phi: Float[Array, " n"]
    psi: Float[Array, " n"]
    alpha: Float[Array, " n"]
    coning_angle: Float[Array, " n"]
    x: Float[Array, " n"]
    y: Float[Array, " n"]
    density: Float[Array, " n"]
    state: Float[Array, "n 12"]
    state_si: Float[Array, "n 12"]
    t_star: Float[Array, " n"]
    time_to_ground: Float[Array, ""]
    landed: Bool[Array, ""]
    result: Int[Array, ""]
    num_steps: Int[Array, ""]
    V0: Float[Array, ""]
    L: Float[Array, ""]
    density0: Float[Array, ""]
    altitude0: Float[Array, ""]
    to_altitude: Float[Array, ""]
    system: System
    swing: Swing
    name: str = eqx.field(static=True)


def descent_field(t, y, args):
    """d y / d t* at the density of the current altitude (docs/wind.md)."""
    phys, C_T0, h0, rho_ref, wind, atmosphere = args
    rho = atmosphere(h0 - y[POS.start + 2] * phys.line_length)
    return vector_field(t, y, phys.system(rho, C_T0), wind, weight=rho_ref / rho)


#: XLA options of the compiled descent on a CPU: XLA's classic loop emitters
#: instead of its newer fusion emitters compile the solve in about half the
#: time and run it no slower; the numbers agree to rounding (bit for bit in
#: still air; benchmarks/README.md, "descend_first_call.py")
CPU_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def solve_descent(phys, C_T0, h0, h1, rho_ref, wind, atmosphere, y0, ts, t1, rtol, atol, max_steps):
    """The descent's solve and its SI histories, compiled (arrays traced,
    everything else static, as `eqx.filter_jit`); on a CPU with
    `CPU_COMPILER_OPTIONS`. Inside another trace (`descend_batch`) it is
    part of the caller's computation, compiled with the caller's options."""
    args = (phys, C_T0, h0, h1, rho_ref, wind, atmosphere, y0, ts, t1, rtol, atol, max_steps)
    traced = any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(args))
    top = not traced and jax.default_backend() == "cpu"
    return (_solve_cpu if top else _solve_default)(
        phys, C_T0, h0, h1, rho_ref, wind, atmosphere, y0, ts, t1, rtol, atol, max_steps
    )


def _solve(phys, C_T0, h0, h1, rho_ref, wind, atmosphere, y0, ts, t1, rtol, atol, max_steps):
    args = (phys, C_T0, h0, rho_ref, wind, atmosphere)
    L = phys.line_length
    # The solve contract's events (alpha range, divergence; booleans, checked
    # at each step's end) plus the target altitude, a real-valued condition
    # whose zero the root finder locates inside the step.
    event = diffrax.Event(
        (
            lambda t, y, args, **kw: alpha_out_of_range(
                y, phys.system(atmosphere(h0 - y[POS.start + 2] * L), C_T0)
            ),
            lambda t, y, args, **kw: diverged(y),
            lambda t, y, args, **kw: h0 - y[POS.start + 2] * L - h1,
        ),
        root_finder=optx.Newton(rtol=1e-12, atol=1e-12),
    )
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(descent_field),
        diffrax.Tsit5(),
        0.0,
        t1,
        0.01,  # the first step of `simulate`, in t*
        y0,
        args=args,
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)]),
        stepsize_controller=controller(rtol, atol),
        event=event,
        max_steps=max_steps,
        throw=False,
    )
    alpha_hit, div_hit, ground_hit = sol.event_mask
    code = from_diffrax(sol.result, alpha_hit, div_hit)
    landed = (sol.result == diffrax.RESULTS.event_occurred) & ground_hit & ~alpha_hit & ~div_hit
    code = jnp.where(landed, Result.success, code).astype(jnp.int32)
    ys, ys_end = sol.ys
    t_end = sol.ts[1][-1]
    # the saved entries, then the end of the solve; the derived histories of
    # all of them here, in the one compiled solve (unreached entries are
    # replaced by the initial state and dropped by the caller)
    state = jnp.concatenate([ys, ys_end[-1:]], axis=0)
    t_star = jnp.concatenate([ts, t_end[None]])
    reached = jnp.all(jnp.isfinite(state), axis=1) & (t_star <= t_end)
    reached = reached.at[-1].set(jnp.all(jnp.isfinite(state[-1])))
    state = jnp.where(reached[:, None], state, y0)
    out = _derived(phys, C_T0, h0, rho_ref, wind, atmosphere, state, t_star)
    return out, reached, t_end, code, landed, sol.stats["num_steps"]


_solve_cpu = eqx.filter_jit(_solve, compiler_options=CPU_COMPILER_OPTIONS)
_solve_default = eqx.filter_jit(_solve)


def _derived(phys, C_T0, h0, rho_ref, wind, atmosphere, state, t_star):
    """The SI histories of the states `state` at times `t_star` (in V0, L)."""
    L = phys.line_length
    V0 = phys.glide_speed(rho_ref, C_T0)
    altitude = h0 - state[:, POS.start + 2] * L
    rho = atmosphere(altitude)

    def climb(t, y, r):
        # only the vertical rate, indexed inside the vmapped function so that
        # the rest of the vector field is never traced into the batch
        return vector_field(t, y, phys.system(r, C_T0), wind, weight=rho_ref / r)[POS.start + 2]

    dz = jax.vmap(climb)(t_star, state, rho)
    r_c = jax.vmap(lambda r: phys.system(r, C_T0).r_c)(rho)
    _, _, _, Vc, alpha = canopy_kinematics(state, r_c)
    psi, theta, phi = quat_to_euler(state[:, QUAT])
    qn = state[:, QUAT] / jnp.linalg.norm(state[:, QUAT], axis=-1, keepdims=True)
    beta = jnp.arccos(jnp.clip(1 - 2 * (qn[:, 1] ** 2 + qn[:, 2] ** 2), -1.0, 1.0))
    scale = jnp.concatenate([jnp.full(3, V0), jnp.full(2, V0 / L), jnp.ones(4), jnp.full(3, L)])
    deg = 180.0 / jnp.pi
    return dict(
        time=t_star * L / V0,
        altitude=altitude,
        airspeed=Vc * V0,
        descent_speed=dz * V0,
        theta=theta * deg,
        phi=phi * deg,
        psi=psi * deg,
        alpha=alpha * deg,
        coning_angle=beta * deg,
        x=state[:, POS.start] * L,
        y=state[:, POS.start + 1] * L,
        density=rho,
        state=state,
        state_si=state * scale,
        t_star=t_star,
    )


def physical_params(config) -> dict:
    from .._config import read_physical

    if isinstance(config, (str, os.PathLike)):
        return read_physical(config)
    if not isinstance(config, Mapping):
        raise ValueError(
            "config must be the path of a TOML config in physical units or a mapping of "
            f"System.from_physical's arguments, got {type(config).__name__}"
        )
    unknown = sorted(set(config) - set(_PHYSICAL_KEYS))
    if unknown:
        raise ValueError(
            f"unknown physical parameter(s) {unknown}; allowed: {list(_PHYSICAL_KEYS)}"
        )
    params = dict(config)
    System.from_physical(**params)  # checks every value, with its name and range
    return params


def _check_altitude(name, value):
    lo, hi = ALTITUDE_RANGE
    try:
        z = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [{lo:g}, {hi:g}] m, got {value!r}") from None
    if not (math.isfinite(z) and lo <= z <= hi):
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}] m, got {z:g}")
    return z


def check_options(
    altitude0, to_altitude, pitch, lateral, save_every, max_time, rtol, atol, max_steps, wind
):
    """The release and target altitudes (m), after checking every option of
    `descend` with its name and range."""
    h0 = _check_altitude("altitude0", altitude0)
    h1 = _check_altitude("to_altitude", to_altitude)
    if h1 >= h0:
        raise ValueError(f"to_altitude must be below altitude0 = {h0:g} m, got {h1:g}")
    for name, val in (("pitch", pitch), ("lateral", lateral)):
        check_range(name, val, -math.pi, math.pi, unit=" rad")
    if save_every is not None:
        check_range("save_every", save_every, 0.0, math.inf, lo_open=True, hi_open=True, unit=" s")
    if max_time is not None:
        check_range("max_time", max_time, 0.0, math.inf, lo_open=True, hi_open=True, unit=" s")
    if not (0 < rtol < 1 and 0 < atol < 1):
        raise ValueError(f"rtol and atol must be in (0, 1), got rtol={rtol}, atol={atol}")
    if max_steps is None or int(max_steps) < 1:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps}")
    if wind is not None and not isinstance(wind, AbstractWind):
        raise ValueError(f"wind must be a wind model (PowerLawWind, ...), got {type(wind)}")
    return h0, h1


def physical_of(params) -> tuple[_Physical, Array]:
    """The `_Physical` of checked physical parameters and their C_T0 (each
    an array: a batch where the parameters are arrays)."""
    C_T0 = jnp.asarray(System.from_physical(**params).C_T0, dtype=float)
    B_m, B_i = params.get("B_m"), params.get("B_i")
    if B_m is None or B_i is None:
        from .._system import apparent_mass

        bm, bi = apparent_mass(params.get("porosity") or 0.0)
        B_m = bm if B_m is None else B_m
        B_i = bi if B_i is None else B_i
    f = lambda v: jnp.asarray(v, dtype=float)  # noqa: E731
    phys = _Physical(
        f(params["canopy_mass"]),
        f(params["payload_mass"]),
        f(params["diameter"]),
        f(params["line_length"]),
        f(params.get("g", 9.80665)),
        f(B_m),
        f(B_i),
        params["aero"],
    )
    return phys, C_T0


def release_air(atmosphere, h0, h1):
    """The density at the release altitude (an array) and at the target (a
    float), kg/m^3, each checked positive."""
    rho_ref = jnp.asarray(atmosphere(jnp.asarray(h0)), dtype=float)
    rho_end = float(atmosphere(jnp.asarray(h1)))
    for name, rho in (("altitude0", float(rho_ref)), ("to_altitude", rho_end)):
        if not (math.isfinite(rho) and rho > 0):
            raise ValueError(f"atmosphere: the density at {name} must be > 0 kg/m^3, got {rho:g}")
    return rho_ref, rho_end


def default_max_time(V0, alpha0, rho_ref, rho_end, h0, h1) -> float:
    """Four times the steady glide's time to the target at the slowest speed
    on the way, s (the longest of a batch's members)."""
    v_slow = np.asarray(V0, float) * math.sqrt(float(rho_ref) / max(rho_end, float(rho_ref)))
    return float(np.max(4.0 * (h0 - h1) / (v_slow * np.cos(np.asarray(alpha0, float)))))


def save_times(max_time, save_every):
    """The save times 0, save_every, ... below max_time (s), at most MAX_SAVES."""
    if max_time / save_every > MAX_SAVES:
        # name both: a caller may have given either (the CLI gives max_time only)
        raise ValueError(
            f"max_time / save_every = {max_time:g} s / {save_every:g} s is over the limit of "
            f"{MAX_SAVES} saved points: max_time must be at most {MAX_SAVES * save_every:g} s, "
            f"or save_every at least {max_time / MAX_SAVES:g} s"
        )
    return np.arange(0.0, max_time, save_every)


def descend(
    config: str | os.PathLike | Mapping,
    altitude0: float,
    *,
    to_altitude: float = 0.0,
    wind: AbstractWind | None = None,
    pitch: float = 0.0,
    lateral: float = 0.0,
    max_time: float | None = None,
    save_every: float | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 200_000,
    atmosphere: Callable[[Array], Array] | None = None,
) -> Descent:
    """Release a parachute system at `altitude0` and let it descend through
    the standard atmosphere to `to_altitude` (docs/wind.md, "Descent through
    the atmosphere").

    Arguments:
        config: the path of a TOML config in physical units (docs/config.md),
            or a mapping of `System.from_physical`'s keyword arguments. Its
            density (or altitude) and V0 (or C_T0) fix the weight coefficient
            C_T0 = C_T(alpha0) of the canopy; the descent then starts at the
            density of `altitude0`.
        altitude0: release altitude of the system centroid, m (geometric,
            in the atmosphere's range [-5000, 86000]).
        to_altitude: the descent stops there, m (below `altitude0`, in the
            same range; default the ground at 0).
        wind: a wind in SI (m/s at positions in m from the release point and
            times in s, z1 down; e.g. `PowerLawWind(speed=5.0, h_ref=10.0,
            exponent=1/7, altitude0=altitude0)`); converted with `wind_si`.
            None: still air.
        pitch, lateral: the release disturbance of `disturb` (theta and phi,
            radians), with the glide velocity at the release altitude.
        max_time: the longest flight integrated, s (> 0). Default: four times
            the time of the steady glide at the slowest speed on the way.
        save_every: interval of the saved histories, s (> 0). Default:
            1 s, or 1/16 of the system's fastest linear period (Eqs. 18, 30)
            where that is shorter, so that the swing's peaks are resolved
            (never so fine that `max_time` needs more than `MAX_SAVES`
            points).
        rtol: the solver's relative tolerance (Tsit5 with the PID controller
            of `simulate`, first step 0.01 t*).
        atol: the solver's absolute tolerance.
        max_steps: the solver's step budget.
        atmosphere: the density (kg/m^3) as a traceable function of geometric
            altitude (m); default the 1976 U.S. Standard Atmosphere
            (`parajax._atmosphere.density_jnp`). A constant function gives the
            dimensionless model of `simulate` at that density.

    Returns:
        a `Descent` with SI histories and the time to ground.

    Raises ValueError naming the argument for a bad config, an altitude
    outside the atmosphere's range, `to_altitude >= altitude0`, or a bad
    time, tolerance or disturbance. A solve that tumbles out of the aero
    model's range, diverges or runs out of steps is not an error: its
    `result` says so and `landed` is False.

    Example:
        >>> d = parajax.descend("parajax/examples/personnel.toml", 3000.0, pitch=0.05)
        >>> float(d.time_to_ground), float(d.descent_speed[-1])
    """
    h0, h1 = check_options(
        altitude0, to_altitude, pitch, lateral, save_every, max_time, rtol, atol, max_steps, wind
    )
    atmosphere = density_jnp if atmosphere is None else atmosphere
    phys, C_T0 = physical_of(physical_params(config))
    if phys.canopy_mass.ndim or phys.payload_mass.ndim or C_T0.ndim:
        raise ValueError("descend integrates one system: give scalar physical parameters")
    rho_ref, rho_end = release_air(atmosphere, h0, h1)
    system0 = phys.system(rho_ref, C_T0)
    V0 = phys.glide_speed(rho_ref, C_T0)
    L = phys.line_length
    if max_time is None:
        max_time = default_max_time(V0, system0.alpha0, rho_ref, rho_end, h0, h1)
    t_scale = float(L / V0)  # seconds per unit t*
    if save_every is None:
        save_every = default_save_every(system0, t_scale, max_time)
    times = save_times(max_time, save_every)
    f = lambda v: jnp.asarray(v, dtype=float)  # noqa: E731
    y0 = disturb(system0, pitch, lateral)
    wind_d = None if wind is None else SIWind(wind, V0, L)
    out, reached, t_end, code, landed, nsteps = solve_descent(
        phys,
        C_T0,
        f(h0),
        f(h1),
        rho_ref,
        wind_d,
        atmosphere,
        y0,
        f(times / t_scale),
        f(max_time / t_scale),
        f(rtol),
        f(atol),
        int(max_steps),
    )
    # the reached entries picked on the host (an eager gather would be
    # compiled for every history's shape)
    keep = np.asarray(reached)
    host = {k: np.asarray(v)[keep] for k, v in out.items()}
    out = {k: jnp.asarray(v) for k, v in host.items()}
    landed = jnp.asarray(landed)
    # the system at the last entry's density: the groups (and periods) of
    # the air the class at landing is taken in
    rho_last = host["density"][-1]
    fields = dict(
        **out,
        time_to_ground=jnp.asarray(float(t_end) * t_scale if bool(landed) else math.nan),
        landed=landed,
        result=jnp.asarray(code),
        num_steps=jnp.asarray(nsteps),
        V0=jnp.asarray(V0),
        L=L,
        density0=rho_ref,
        altitude0=f(h0),
        to_altitude=f(h1),
        system=system0,
    )
    swing = descent_swing(
        types.SimpleNamespace(**fields),
        phys.system(rho_last, C_T0),
        float(phys.glide_speed(rho_last, C_T0)),
    )
    return Descent(**fields, swing=swing, name=_config_name(config))


def default_save_every(system, t_scale, max_time) -> float:
    """1 s, or 1/16 of the fastest linear period in s where that is shorter,
    and no finer than `max_time` over `MAX_SAVES` points."""
    from .._horizon import SAMPLES_PER_PERIOD, time_scales

    fast = time_scales(system).fastest_period * t_scale
    dt = fast / SAMPLES_PER_PERIOD if math.isfinite(fast) and fast > 0 else 1.0
    return min(1.0, max(dt, max_time / MAX_SAVES))


def _config_name(config) -> str:
    """The ``name`` of a TOML config ("" for a mapping or a file without one)."""
    if not isinstance(config, (str, os.PathLike)):
        return ""
    from .._config import ConfigError
    from .._toml import read_toml

    _, data = read_toml(os.fspath(config), what="config file", error=ConfigError)
    name = data.get("name", "")
    return name if isinstance(name, str) else ""


# the output functions live beside (descent_out), re-exported here
from .descent_out import plot_descent as plot_descent  # noqa: E402
from .descent_out import summary as summary  # noqa: E402
from .descent_out import write_descent as write_descent  # noqa: E402
