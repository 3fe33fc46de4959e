"""Continuous turbulence with the Dryden spectra, and flights through it.

The turbulence is the output of linear shaping filters driven by a seeded
Brownian motion (diffrax's `VirtualBrownianTree`), so a flight through it is
an SDE solve: the same seed gives the same air, and the solve stays
differentiable. The derivation of the filters and the checks of their
spectrum are in docs/wind.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from .._batch import AbstractBatched, flatten_batch, tree_batch_shape, unflatten_batch
from .._dynamics import apparent_mass_drive, vector_field
from .._simulate import Trajectory
from .._solve import Result, alpha_out_of_range, diverged, from_diffrax
from .._state import N_STATE, QUAT, quat_to_dcm
from .._system import System
from .._validate import check_range
from .models import AbstractWind, CombinedWind

__all__ = [
    "DrydenTurbulence",
    "TurbulentFlight",
    "dryden_psd",
    "sample_turbulence",
    "simulate_turbulence",
    "MIN_TURBULENCE_DT",
    "MAX_TURBULENCE_STEPS",
    "check_turbulence_step",
]

N_FILTER = 5  # filter states: z1 (first order), x1 and y1 (second order each)


def _f(x: ArrayLike | Sequence[ArrayLike]) -> Array:
    return jnp.asarray(x, dtype=float)


def dryden_psd(omega, sigma, scale, airspeed, form: str):
    """One-sided Dryden power spectral density in angular frequency omega
    (rad per unit time), normalised so that its integral over [0, inf) is
    sigma^2, in the forms of MIL-F-8785C (section 3.7.2):

        longitudinal: sigma^2 2 L/(pi V) / (1 + (L omega/V)^2)
        transverse:   sigma^2 L/(pi V) (1 + 3 (L omega/V)^2) / (1 + (L omega/V)^2)^2

    Their correlation functions over the separation r = V tau are
    exp(-r/L) and (1 - r/(2 L)) exp(-r/L). MIL-HDBK-1797 writes the
    transverse form with 2 L in place of L; with the forms here, isotropic
    turbulence has equal scales (`DrydenTurbulence.isotropic`).
    """
    x = scale * omega / airspeed
    if form == "longitudinal":
        return sigma**2 * 2.0 * scale / (math.pi * airspeed) / (1.0 + x**2)
    if form == "transverse":
        return sigma**2 * scale / (math.pi * airspeed) * (1.0 + 3.0 * x**2) / (1.0 + x**2) ** 2
    raise ValueError(f'form must be "longitudinal" or "transverse", got {form!r}')


class DrydenTurbulence(AbstractBatched):
    """Dryden turbulence in earth axes, frozen in the air and crossed by the
    descending canopy at `airspeed` (Taylor's hypothesis).

    The descent path is vertical, so the vertical component z1 has the
    longitudinal (first-order) Dryden spectrum and the horizontal x1, y1
    components the transverse (second-order) one (`dryden_psd`), each with
    its own intensity and scale length. In the dimensionless units of the
    model:

    Fields:
        intensity: RMS gust speeds (sigma_x1, sigma_y1, sigma_z1), in V0 (>= 0).
        scale: scale lengths (L_x1, L_y1, L_z1), in L (> 0).
        airspeed: the speed at which the canopy crosses the field, in V0 (> 0;
            1 is the glide speed).
        seed: the noise seed (an integer); the same seed gives the same air.

    `DrydenTurbulence.isotropic(sigma, scale, seed)` gives isotropic
    turbulence (equal intensities and equal scales, as MIL-F-8785C above
    2000 ft); `DrydenTurbulence.low_altitude(...)` the standard's model
    below 1000 ft.
    """

    intensity: Float[Array, "... 3"]
    scale: Float[Array, "... 3"]
    airspeed: Float[Array, "..."]
    seed: Int[Array, "..."]

    def __init__(self, intensity, scale, seed=0, airspeed=1.0):
        self.intensity = _f(intensity)
        self.scale = _f(scale)
        self.airspeed = _f(airspeed)
        self.seed = jnp.asarray(seed, dtype=jnp.uint32)

    def __check_init__(self):
        for name in ("intensity", "scale"):
            a = getattr(self, name)
            if a.ndim < 1 or a.shape[-1] != 3:
                raise ValueError(
                    f"{name} must have a last axis of length 3 (x1, y1, z1), got {a.shape}"
                )
        check_range("intensity", self.intensity, 0.0, math.inf, hi_open=True)
        check_range("scale", self.scale, 0.0, math.inf, lo_open=True, hi_open=True)
        check_range("airspeed", self.airspeed, 0.0, math.inf, lo_open=True, hi_open=True)

    @classmethod
    def isotropic(cls, sigma, scale, seed=0, airspeed=1.0) -> DrydenTurbulence:
        """Isotropic Dryden turbulence: the same intensity `sigma` and the same
        scale length `scale` in all three components, as in MIL-F-8785C
        (section 3.7.2) above 2000 ft, where L_u = L_v = L_w = 1750 ft.

        With the standard's spectral forms (`dryden_psd`), written with the
        one scale L (x = L omega / V),

            longitudinal (z1):   sigma^2 2 L/(pi V) / (1 + x^2)
            transverse (x1, y1): sigma^2 L/(pi V) (1 + 3 x^2) / (1 + x^2)^2,

        the correlation functions over a separation r = V tau along the path
        are f(r) = exp(-r/L) (longitudinal) and
        g(r) = (1 - r/(2 L)) exp(-r/L) (transverse). They satisfy the
        isotropy relation g = f + (r/2) df/dr, which holds only with equal
        scales in these forms. (MIL-HDBK-1797 writes the transverse form
        with 2 L_v, and its isotropic relation is then L_u = 2 L_v; that
        factor 2 does not belong to the forms used here.)

        Arguments:
            sigma: RMS gust speed of each component, in V0 (>= 0).
            scale: scale length of each component, in L (> 0).
            seed, airspeed: as for `DrydenTurbulence`.
        """
        sigma = _f(sigma)
        scale = _f(scale)
        ones = jnp.ones(jnp.broadcast_shapes(sigma.shape, scale.shape) + (3,))
        return cls(sigma[..., None] * ones, scale[..., None] * ones, seed, airspeed)

    @classmethod
    def low_altitude(cls, altitude, wind20, V0, L, seed=0) -> DrydenTurbulence:
        """The low-altitude Dryden model of MIL-F-8785C (section 3.7.2.3,
        heights of 10 to 1000 ft), in SI in and dimensionless out.

        The standard gives, with h in ft, the vertical scale L_w = h and the
        horizontal ones L_u = L_v = h / (0.177 + 0.000823 h)^1.2, the vertical
        intensity sigma_w = 0.1 W20 and the horizontal ones
        sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4, where W20 is
        the wind speed at 20 ft (about 7.7, 15 and 23 m/s for light, moderate
        and severe turbulence). The standard states its forms for a
        horizontal flight path: u along the path takes the longitudinal
        form with L_u, v and w across it the transverse form with L_v and
        L_w. The longitudinal and transverse forms with the same scale are
        an isotropic pair (`isotropic`). Here the path is vertical, so the
        roles change: the horizontal components x1, y1 are across the
        path and take the transverse form with the horizontal scale
        L_u = L_v (and intensity sigma_u = sigma_v), and the vertical z1 is
        along it and takes the longitudinal form with L_w (and sigma_w).
        Each component keeps its own scale and intensity, so the two
        horizontal components are alike, and at 1000 ft, where
        L_u = L_v = L_w = 1000 ft and sigma_u = sigma_w, the model is
        `isotropic` there (docs/wind.md). This mapping onto the vertical
        path is parajax's convention, not part of the standard.

        Arguments:
            altitude: height above ground, m (3.048 to 304.8, i.e. 10 to 1000 ft).
            wind20: wind speed at 20 ft (6.1 m), m/s (>= 0).
            V0, L: the glide speed (m/s) and line length (m) that make the
                result dimensionless.
            seed: the noise seed.
        """
        check_range("altitude", altitude, 3.048, 304.8, unit=" m")
        check_range("wind20", wind20, 0.0, 100.0, unit=" m/s")
        check_range("V0", V0, 0.0, math.inf, lo_open=True, hi_open=True, unit=" m/s")
        check_range("L", L, 0.0, math.inf, lo_open=True, hi_open=True, unit=" m")
        ft = 0.3048
        h = _f(altitude) / ft
        c = 0.177 + 0.000823 * h
        L_w = h * ft
        L_uv = h / c**1.2 * ft
        s_w = 0.1 * _f(wind20)
        s_uv = s_w / c**0.4
        sigma = jnp.stack(jnp.broadcast_arrays(s_uv, s_uv, s_w), -1) / V0
        scale = jnp.stack(jnp.broadcast_arrays(L_uv, L_uv, L_w), -1) / L
        return cls(sigma, scale, seed)

    def core_ndims(self):
        return [1, 1, 0, 0]

    def filters(self):
        """(F, G, H) of the shaping filters for one member: filter states xi
        with d(xi) = F xi dt + G dB (B a 3-d standard Brownian motion) and the
        wind W = H xi (earth axes, V0). Gains from the variance integrals in
        docs/wind.md, so that each component's variance is sigma^2."""
        sx, sy, sz = self.intensity[0], self.intensity[1], self.intensity[2]
        ax, ay, az = (self.airspeed / self.scale[j] for j in range(3))
        z = jnp.zeros(())
        # state order: [z1 | x1, x1' | y1, y1']
        F = jnp.array(
            [
                [-az, z, z, z, z],
                [z, z, 1.0 + z, z, z],
                [z, -(ax**2), -2.0 * ax, z, z],
                [z, z, z, z, 1.0 + z],
                [z, z, z, -(ay**2), -2.0 * ay],
            ]
        )
        G = jnp.zeros((N_FILTER, 3)).at[0, 2].set(1.0).at[2, 0].set(1.0).at[4, 1].set(1.0)
        # first order: W = sigma sqrt(2 a) xi; second order: W = K a (a x + sqrt(3) x')
        # with K = sigma sqrt(L/V) = sigma / sqrt(a)
        kx, ky = sx * jnp.sqrt(ax), sy * jnp.sqrt(ay)
        H = jnp.array(
            [
                [z, kx * ax, kx * math.sqrt(3.0), z, z],
                [z, z, z, ky * ay, ky * math.sqrt(3.0)],
                [sz * jnp.sqrt(2.0 * az), z, z, z, z],
            ]
        )
        return F, G, H

    def stationary_state(self, key) -> Float[Array, " 5"]:
        """A draw of the filter states from their stationary distribution, so
        that the air is already turbulent at t0."""
        F, G, _ = self.filters()
        # Lyapunov: F P + P F^T + G G^T = 0, solved as a linear system
        n = N_FILTER
        eye = jnp.eye(n)
        M = jnp.kron(eye, F) + jnp.kron(F, eye)
        P = jnp.linalg.solve(M, -(G @ G.T).reshape(-1)).reshape(n, n)
        P = 0.5 * (P + P.T)
        Lc = jnp.linalg.cholesky(P + 1e-300 * eye)
        return Lc @ jax.random.normal(key, (n,), dtype=F.dtype)


class _LocalUniform(AbstractWind):
    """A spatially uniform wind known at one instant by its value and rate:
    W(t) = wind + rate (t - t_ref). It hands the turbulence's value and drift
    to `vector_field`'s air terms, which need only W and its first
    derivatives at the current time."""

    wind: Float[Array, " 3"]
    rate: Float[Array, " 3"]
    t_ref: Float[Array, ""]

    def velocity(self, x, t):
        return self.wind + self.rate * (t - self.t_ref) + 0.0 * x


class TurbulentFlight(eqx.Module):
    """A flight through turbulence: the `Trajectory` of the canopy and the
    turbulent wind (earth axes, V0) it met at the save times, shape (..., n, 3)."""

    trajectory: Trajectory
    turbulence_wind: Float[Array, "... n 3"]


#: the Brownian path of every seed lives on [0, T_AIR] at resolution AIR_TOL
#: (in t*), whatever the solve's span and step: the air is a function of the
#: seed alone, so a finer step or a longer flight meets the same air.
T_AIR = 65536.0
AIR_TOL = 2.0**-10


NOISES = ("tree", "steps")

#: the smallest fixed SDE step, t*: below it a flight of any useful length
#: would not finish (and the Brownian path is resolved only to AIR_TOL anyway)
MIN_TURBULENCE_DT = 1e-4
#: the most fixed steps of one flight through turbulence: 2**22 steps is about
#: 4 x 10^5 t* at the default dt = 0.1, beyond the span the air is defined on
MAX_TURBULENCE_STEPS = 2**22


def check_turbulence_step(dt, span, *, dt_name: str = "dt", span_name: str = "t1 - t0") -> None:
    """Refuse a fixed step `dt` below `MIN_TURBULENCE_DT`, or one that would take
    more than `MAX_TURBULENCE_STEPS` steps over `span`; the message names the
    options as the caller's user gave them (`dt_name`, `span_name`)."""
    dt, span = float(dt), float(span)
    if not (math.isfinite(dt) and dt >= MIN_TURBULENCE_DT):
        raise ValueError(f"{dt_name} must be >= {MIN_TURBULENCE_DT:g} t*, got {dt:g}")
    if math.isfinite(span) and span / dt > MAX_TURBULENCE_STEPS:
        raise ValueError(
            f"{dt_name} = {dt:g} over {span_name} = {span:g} is {math.ceil(span / dt)} steps; "
            f"the limit is {MAX_TURBULENCE_STEPS} steps per flight: raise {dt_name} to at "
            f"least {span / MAX_TURBULENCE_STEPS:.3g} or shorten {span_name}"
        )


def _air(turb: DrydenTurbulence, stationary, noise):
    """The seeded air of one member: its filters, its Brownian path and its
    initial filter states, and the adjoint the path allows. Everything random
    comes from `turb.seed`, so a flight and `sample_turbulence` see the same
    air. "tree": diffrax's VirtualBrownianTree on [0, T_AIR], the same air
    whatever the step; "steps": diffrax's UnsafeBrownianPath, one draw per
    step (about 50x cheaper; the air then depends on the step too, and only
    forward-mode derivatives are available)."""
    k_path, k_start = jax.random.split(jax.random.key(turb.seed))
    if noise == "tree":
        bm = diffrax.VirtualBrownianTree(0.0, T_AIR, tol=AIR_TOL, shape=(3,), key=k_path)
        adjoint = diffrax.RecursiveCheckpointAdjoint()
    else:
        bm = diffrax.UnsafeBrownianPath(shape=(3,), key=k_path)
        adjoint = diffrax.ForwardMode()
    xi0 = turb.stationary_state(k_start) if stationary else jnp.zeros(N_FILTER)
    return turb.filters(), bm, xi0, adjoint


def _heun(terms, t0, t1, dt, y0, ts, adjoint, max_steps, event=None):
    """The one integration rule of every turbulent solve: Heun's method at the
    fixed step `dt` from t0, so a flight and the sampled air take the very
    same steps through the same noise."""
    return diffrax.diffeqsolve(
        terms,
        diffrax.Heun(),
        t0,
        t1,
        dt,
        y0,
        saveat=diffrax.SaveAt(ts=ts),
        event=event,
        adjoint=adjoint,
        max_steps=max_steps,
        throw=event is None,
    )


def _solve_one(sys, wind, turb, y0, ts, t0, t1, dt, max_steps, opts):
    (F, G, H), bm, xi0, adjoint = _air(turb, *opts)
    Y0 = jnp.concatenate([y0, xi0])
    m_frac, mom = apparent_mass_drive(sys)
    B_earth = H @ G  # wind increment per dB, earth axes (3, 3)

    def drift(t, Y, args):
        y, xi = Y[:N_STATE], Y[N_STATE:]
        local = _LocalUniform(H @ xi, H @ (F @ xi), jnp.asarray(t, Y.dtype))
        total = local if wind is None else CombinedWind(wind, local)
        return jnp.concatenate([vector_field(t, y, sys, total), F @ xi])

    def diffusion(t, Y, args):
        # the white-noise part of the air's acceleration, dW = ... + H G dB,
        # enters Eqs. W5-W6 as A (apparent-mass drive) and as Wdot
        R = quat_to_dcm(Y[QUAT])
        Bb = R.T @ B_earth
        rows = jnp.concatenate(
            [
                (m_frac - 1.0) * Bb,
                mom * jnp.stack([Bb[1], -Bb[0]]),
                jnp.zeros((N_STATE - 5, 3), Y.dtype),
                G,
            ]
        )
        return rows

    terms = diffrax.MultiTerm(diffrax.ODETerm(drift), diffrax.ControlTerm(diffusion, bm))
    event = diffrax.Event(
        (
            lambda t, Y, args, **kw: alpha_out_of_range(Y[:N_STATE], sys),
            lambda t, Y, args, **kw: diverged(Y[:N_STATE]),
        )
    )
    sol = _heun(terms, t0, t1, dt, Y0, ts, adjoint, max_steps, event=event)
    alpha_hit, div_hit = sol.event_mask
    code = from_diffrax(sol.result, alpha_hit, div_hit).astype(jnp.int32)
    ys = jnp.where(jnp.isfinite(sol.ys), sol.ys, jnp.inf)
    W = jax.vmap(lambda Y: H @ Y[N_STATE:])(ys)
    W = jnp.where(jnp.isfinite(W), W, jnp.inf)
    t_end = jnp.where(
        code == Result.success, t1, jnp.max(jnp.where(jnp.isfinite(ys[:, 0]), ts, t0))
    )
    return ys[:, :N_STATE], W, code, t_end, sol.stats["num_steps"]


def _check_noise(noise) -> str:
    if noise not in NOISES:
        raise ValueError(f'noise must be "tree" or "steps", got {noise!r}')
    return noise


def _budget(t0, t1, dt) -> int:
    """Fixed steps over [t0, t1], rounded up to a power of two (at least
    4096), so that runs with nearby spans or steps share one compilation."""
    n = int(math.ceil((t1 - t0) / dt)) + 8
    return max(4096, 1 << (n - 1).bit_length())


def _times(t0, t1, dt):
    # traced, so that a new span or step does not recompile
    f = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
    return jnp.asarray(t0, f), jnp.asarray(t1, f), jnp.asarray(dt, f)


def _check_times(t0, t1, dt, ts):
    t0, t1 = float(t0), float(t1)
    if not (0.0 <= t0 < T_AIR):
        raise ValueError(f"t0 must be in [0, {T_AIR:g}) for turbulence, got {t0}")
    if not (t0 < t1 <= T_AIR):
        raise ValueError(f"t1 must be in (t0, {T_AIR:g}] = ({t0:g}, {T_AIR:g}], got {t1}")
    dt = float(dt)
    if not (math.isfinite(dt) and 0.0 < dt <= t1 - t0):
        raise ValueError(f"dt must be in (0, t1 - t0] = (0, {t1 - t0:g}], got {dt}")
    check_turbulence_step(dt, t1 - t0)
    if ts is None:
        ts = np.linspace(t0, t1, min(2001, int((t1 - t0) / 0.5) + 1))
    ts = np.asarray(ts, dtype=float)
    if ts.ndim != 1 or ts.size == 0 or np.any(np.diff(ts) <= 0) or ts[0] < t0 or ts[-1] > t1:
        raise ValueError(f"ts must be strictly increasing times in [t0, t1] = [{t0:g}, {t1:g}]")
    return t0, t1, dt, ts


@eqx.filter_jit
def _solve_flat(sys, wind, turb, y0, ts, t0, t1, dt, max_steps, opts):
    def one(s, w, tb, y):
        return _solve_one(s, w, tb, y, ts, t0, t1, dt, max_steps, opts)

    return jax.vmap(one)(sys, wind, turb, y0)


def simulate_turbulence(
    system: System,
    y0: Float[ArrayLike, "... 12"],
    t1: float,
    turbulence: DrydenTurbulence,
    *,
    wind: AbstractWind | None = None,
    ts: Float[ArrayLike, " n"] | Sequence[float] | None = None,
    t0: float = 0.0,
    dt: float = 0.05,
    stationary: bool = True,
    noise: str = "tree",
    max_steps: int | None = None,
) -> TurbulentFlight:
    """Fly through Dryden turbulence (on top of an optional mean `wind`).

    The canopy's equations are those of `simulate` in moving air
    (docs/wind.md); the turbulence adds five filter states driven by a
    3-d Brownian motion, so this is an SDE solved with diffrax's Heun
    method at the fixed step `dt` (the noise enters only the velocity,
    rate and filter equations, through coefficients that depend on the
    attitude alone, so the Ito and Stratonovich readings agree).

    Arguments:
        system, y0, t1, ts, t0: as `simulate`.
        turbulence: a `DrydenTurbulence` (its fields, the seed included, may
            carry batch axes: a batch of seeds is a Monte Carlo of air).
        wind: an optional deterministic wind added to the turbulence.
        dt: the fixed step in t* (> 0; resolve the shortest filter time
            scale, scale/airspeed, by several steps).
        stationary: start the filters from their stationary distribution
            (True) or from calm air (False).
        noise: "tree" (default): the air depends on the seed alone, and
            reverse-mode gradients (`jax.grad`) are available; "steps": one
            noise draw per step, about 50x cheaper, for Monte Carlo studies
            (the air then also depends on `dt`; forward-mode derivatives only).
        max_steps: step budget (default: enough for [t0, t1] at `dt`).

    Returns:
        a `TurbulentFlight`: the `Trajectory` and the turbulent wind met.
    """
    if not isinstance(turbulence, DrydenTurbulence):
        raise ValueError(f"turbulence must be a DrydenTurbulence, got {type(turbulence)}")
    if wind is not None and not isinstance(wind, AbstractWind):
        raise ValueError(f"wind must be a wind model (UniformWind, Gust, ...), got {type(wind)}")
    t0, t1, dt, ts = _check_times(t0, t1, dt, ts)
    max_steps = _budget(t0, t1, dt) if max_steps is None else int(max_steps)
    if max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    y0 = jnp.asarray(y0, dtype=float)
    if y0.shape[-1:] != (N_STATE,):
        raise ValueError(f"y0 must have a last axis of length {N_STATE}, got {y0.shape}")
    shape = tuple(
        np.broadcast_shapes(
            tree_batch_shape(system),
            tree_batch_shape(wind),
            tree_batch_shape(turbulence),
            y0.shape[:-1],
        )
    )
    n = int(np.prod(shape)) if shape else 1
    sys_f = flatten_batch(system, shape)
    wind_f = None if wind is None else flatten_batch(wind, shape)
    turb_f = flatten_batch(turbulence, shape)
    y_f = jnp.broadcast_to(y0, shape + (N_STATE,)).reshape(n, N_STATE)
    ys, W, code, t_end, nsteps = _solve_flat(
        sys_f,
        wind_f,
        turb_f,
        y_f,
        jnp.asarray(ts),
        *_times(t0, t1, dt),
        max_steps,
        (bool(stationary), _check_noise(noise)),
    )
    traj = Trajectory(
        jnp.asarray(ts),
        ys.reshape(shape + ys.shape[1:]),
        code.reshape(shape),
        t_end.reshape(shape),
        nsteps.reshape(shape),
        unflatten_batch(sys_f, shape),
    )
    return TurbulentFlight(traj, W.reshape(shape + W.shape[1:]))


@eqx.filter_jit
def _sample_flat(turb, ts, t0, t1, dt, max_steps, opts):
    def one(tb):
        (F, G, H), bm, xi0, adjoint = _air(tb, *opts)
        terms = diffrax.MultiTerm(
            diffrax.ODETerm(lambda t, xi, a: F @ xi),
            diffrax.ControlTerm(lambda t, xi, a: G, bm),
        )
        sol = _heun(terms, t0, t1, dt, xi0, ts, adjoint, max_steps)
        return sol.ys @ H.T

    return jax.vmap(one)(turb)


def sample_turbulence(
    turbulence: DrydenTurbulence,
    t1: float,
    *,
    ts: Float[ArrayLike, " n"] | Sequence[float] | None = None,
    t0: float = 0.0,
    dt: float = 0.05,
    stationary: bool = True,
    noise: str = "tree",
) -> Float[Array, "... n 3"]:
    """The turbulent wind (x1, y1, z1, in V0) at the save times `ts`: the
    filters alone, driven by the same seeded noise as `simulate_turbulence`
    with the same `dt` and `noise`, so it is the air a flight meets."""
    t0, t1, dt, ts = _check_times(t0, t1, dt, ts)
    shape = tree_batch_shape(turbulence)
    W = _sample_flat(
        flatten_batch(turbulence, shape),
        jnp.asarray(ts),
        *_times(t0, t1, dt),
        _budget(t0, t1, dt),
        (bool(stationary), _check_noise(noise)),
    )
    return W.reshape(tuple(shape) + W.shape[1:])
