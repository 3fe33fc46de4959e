"""The exact solution for steady vertical coning (Eqs. 33-38).

Derivation (summarised; the full version and the errata are in docs/coning.md)
-------------------------------------------------------------------------------
In steady coning the symmetry axis e3 keeps a constant angle beta to the
vertical and its azimuth gamma turns at the constant rate gamma-dot. With no
spin about e3 (assumption 3) the body angular velocity is the part of
gamma-dot * z1 normal to e3: (p, q) = gamma-dot * (g_x, g_y), where
g = (-sin theta, cos theta sin phi, cos theta cos phi) is the vertical in body
axes. Writing G = g_x + i g_y (|G| = sin beta), the kinematics give
dG/dt* = i gamma-dot cos(beta) G, so every body-axis component turns at
omega = gamma-dot cos(beta) (Eq. 38). The canopy falls straight down, so its
velocity is Vc* g: alpha = beta, u_c + i v_c = Vc* G, w = Vc* cos(beta), and the
centroid velocity is u + i v = (Vc* - i s gamma-dot) G with s = 1/(1 + r_c).
That is Eq. 34 with

    u0 = sin(beta) sqrt(Vc*^2 + s^2 gamma-dot^2),   p0 = gamma-dot sin(beta),
    tan(sigma) = gamma-dot / ((1 + r_c) Vc*).

Substituting into Eqs. 5 leaves three real equations (the others are
identities). With X = C_N Vc*^2 / sin(beta):

    dp, dq:  2 i (1 + r_c) gamma-dot^2 cos(beta) = X + C_T0 r_ch
    du, dv:  2 k gamma-dot^2 cos(beta) / (1 + r_c) = C_T0 - X
    dw:      gamma-dot^2 = (1 + r_c)/(2k) (C_T Vc*^2 - C_T0 cos beta) csc^2 beta  (Eq. 37)

The first two fix X = C_T0 / b with b = (i(1+r_c)^2 + k)/(i(1+r_c)^2 - k r_ch),
i.e. Eq. 36, and the third then reduces to Eq. 35,

    C_T(beta)/C_N(beta) = a tan(beta) + b cot(beta),  a = b - 1 = k(1 + r_ch)/(i(1+r_c)^2 - k r_ch).

The printed a and b of Eq. 35 agree with these only when k = i (true of the
paper's Eq. 31 system, where both give a = 0.99, b = 1.99); see docs/coning.md.

Numerics
--------
Eq. 35 is solved in the pole-free form (multiplied by D sin cos / N_b, with
D = i(1+r_c)^2 - k r_ch and N_b = i(1+r_c)^2 + k)

    g(beta) = [D C_T sin(beta) cos(beta) - C_N (k(1+r_ch) sin^2 beta + N_b cos^2 beta)] / N_b,

on the open interval (alpha0, 90 deg) intersected with the aero model's
`alpha_range`. A fixed grid of `n_grid` points is scanned for sign changes,
the first `max_roots` brackets are refined by bisection to machine precision,
and the returned root carries an implicit-function-theorem derivative
(d beta = -g_theta d theta / g_beta, a `jax.custom_jvp`): no iteration is
differentiated.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ._batch import flatten_batch, tree_batch_shape, unflatten_batch
from ._state import N_STATE
from ._system import System

__all__ = [
    "ConingSolution",
    "coning",
    "coning_state",
    "ConingStability",
    "coning_stability",
    "coning_coefficients",
    "printed_coefficients",
    "plot_fig11",
    "paper_comparison",
    "sand_table2",
    "standard_atmosphere_density",
]

# Bisection steps per bracket. A bracket is at most (90 deg - alpha0)/(n_grid - 1)
# wide (< 0.02 rad for the default grid); 64 halvings take it below 1e-20 rad,
# i.e. to adjacent floating-point numbers. A fixed count keeps the cost of a
# vmapped batch predictable (no member waits on another's while_loop).
_BISECT_STEPS = 64


class ConingSolution(eqx.Module):
    """Steady vertical coning of a (batch of) system(s) (Eqs. 34-38).

    Fields (each of the system's batch shape unless stated):
        a, b: the system constants of Eq. 35 (as derived, a = b - 1; see the
            module docstring). +-inf when i(1+r_c)^2 = k r_ch.
        beta: coning angle = canopy angle of attack, radians.
        Vc: canopy descent speed Vc* (Eq. 36).
        gamma_dot: coning rate d(gamma)/dt* (Eq. 37), the positive root; the
            mirror-image orbit has -gamma_dot (see `coning_state`).
        omega: frequency of the body-axis oscillation, gamma_dot cos(beta) (Eq. 38).
        sigma: phase of p, q against u, v in Eq. 34,
            tan(sigma) = gamma_dot/((1 + r_c) Vc*) (Eq. 38 with its sign corrected).
        u0, p0: amplitudes of Eq. 34.
        valid: a physical coning solution exists (a root of Eq. 35 in
            (alpha0, 90 deg) with Vc*^2 > 0 and gamma_dot^2 > 0). Where it is
            False, beta, Vc, gamma_dot, omega, sigma, u0 and p0 are NaN; they
            are never NaN where it is True.
        roots: (..., max_roots) every root of Eq. 35 found, ascending, in
            radians, NaN-padded.
        root_mask: (..., max_roots) True for the entries of `roots` that hold a root.
        root_physical: (..., max_roots) True for roots with Vc*^2 > 0 and
            gamma_dot^2 > 0.
        n_roots: number of sign changes found on the grid (may exceed
            max_roots; then `roots` holds the lowest max_roots of them).
        index: position in `roots` of the returned root (-1 if not valid).
        r_c: the systems' r_c (needed to place the orbit in space).

    Which root is returned: the lowest physical root above alpha0. For the
    paper's polynomial curves (Eq. 32) Eq. 35 has exactly one root, so the
    choice only matters for other curves. The lowest root is the first
    crossing of C_T/C_N through a tan(beta) + b cot(beta) going up from the
    glide point (where C_T/C_N is infinite), the one the paper's graphical
    construction (Fig. 11) reads off; the others are kept in `roots`.
    Whether a given root is dynamically stable is not decided here;
    simulate from `coning_state` to find out.
    """

    a: Float[Array, "..."]
    b: Float[Array, "..."]
    beta: Float[Array, "..."]
    Vc: Float[Array, "..."]
    gamma_dot: Float[Array, "..."]
    omega: Float[Array, "..."]
    sigma: Float[Array, "..."]
    u0: Float[Array, "..."]
    p0: Float[Array, "..."]
    valid: Bool[Array, "..."]
    roots: Float[Array, "... r"]
    root_mask: Bool[Array, "... r"]
    root_physical: Bool[Array, "... r"]
    n_roots: Int[Array, "..."]
    index: Int[Array, "..."]
    r_c: Float[Array, "..."]


# ---------------------------------------------------------------------------
# Eq. 35 and its root
# ---------------------------------------------------------------------------


def coning_coefficients(system: System) -> tuple[Array, Array]:
    """(a, b) of Eq. 35 as derived from Eqs. 5 (not as printed).

    b = (i(1+r_c)^2 + k) / (i(1+r_c)^2 - k r_ch),  a = b - 1 = k(1 + r_ch)/(i(1+r_c)^2 - k r_ch).
    """
    I2 = system.i * (1.0 + system.r_c) ** 2
    D = I2 - system.k * system.r_ch
    return system.k * (1.0 + system.r_ch) / D, (I2 + system.k) / D


def printed_coefficients(system: System) -> tuple[Array, Array]:
    """(a, b) exactly as printed under Eq. 35 (kept for the errata comparison).

    b = [(1+r_c)^2 + 1]/[(1+r_c)^2 - r_ch],  a = [1 + r_ch b k/i]/(1+r_c)^2.
    They equal `coning_coefficients` only when k = i.
    """
    R2 = (1.0 + system.r_c) ** 2
    b = (R2 + 1.0) / (R2 - system.r_ch)
    a = (1.0 + system.r_ch * b * system.k / system.i) / R2
    return a, b


def _residual(beta, system: System):
    """g(beta): Eq. 35 times D sin(beta) cos(beta) / N_b (no poles)."""
    k, i, r_c, r_ch, C_T0 = system.k, system.i, system.r_c, system.r_ch, system.C_T0
    I2 = i * (1.0 + r_c) ** 2
    D = I2 - k * r_ch
    Nb = I2 + k
    Na = k * (1.0 + r_ch)
    s, c = jnp.sin(beta), jnp.cos(beta)
    C_N = system.aero.C_N(beta)
    C_T = C_T0 + system.aero.delta_C_T(beta)
    return (D * C_T * s * c - C_N * (Na * s**2 + Nb * c**2)) / Nb


def _bisect(system, lo, hi):
    glo = _residual(lo, system)

    def body(_, st):
        lo, hi, glo = st
        mid = 0.5 * (lo + hi)
        gm = _residual(mid, system)
        same = (gm > 0) == (glo > 0)
        return (
            jnp.where(same, mid, lo),
            jnp.where(same, hi, mid),
            jnp.where(same, gm, glo),
        )

    lo, hi, _ = jax.lax.fori_loop(0, _BISECT_STEPS, body, (lo, hi, glo))
    return 0.5 * (lo + hi)


@jax.custom_jvp
def _root(system, lo, hi):
    """The root of g in the bracket [lo, hi] (g(lo), g(hi) of opposite sign)."""
    return _bisect(system, lo, hi)


@_root.defjvp
def _root_jvp(primals, tangents):
    # Implicit function theorem: g(beta(theta), theta) = 0 gives
    # d beta = -(dg/dtheta . d theta) / (dg/dbeta). The bracket does not move
    # the root, so its tangents are ignored.
    system, lo, hi = primals
    dsystem = tangents[0]
    beta = _root(system, lo, hi)
    g_beta = jax.grad(_residual)(beta, system)
    _, g_dot = jax.jvp(lambda s: _residual(beta, s), (system,), (dsystem,))
    ok = g_beta != 0
    return beta, jnp.where(ok, -g_dot / jnp.where(ok, g_beta, 1.0), 0.0)


def _coning_one(system: System, n_grid: int, max_roots: int):
    """Coning solution of one member (scalar leaves)."""
    aero = system.aero
    k, r_c, C_T0 = system.k, system.r_c, system.C_T0
    a, b = coning_coefficients(system)
    lo_rng, hi_rng = aero.alpha_range
    lo = jnp.maximum(aero.alpha0, lo_rng)
    hi = jnp.minimum(jnp.pi / 2, hi_rng)
    # Scan on a grid that excludes the end points themselves: beta = alpha0
    # (C_N = 0) and beta = 90 deg (w = 0) are never coning states.
    frac = jnp.linspace(0.0, 1.0, n_grid)
    grid = jax.lax.stop_gradient(lo + (hi - lo) * frac)
    g = jax.vmap(_residual, in_axes=(0, None))(grid, system)
    pos = g > 0
    change = (pos[:-1] != pos[1:]) & jnp.isfinite(g[:-1]) & jnp.isfinite(g[1:])
    n_roots = jnp.sum(change).astype(jnp.int32)
    (idx,) = jnp.nonzero(change, size=max_roots, fill_value=0)
    mask = jnp.arange(max_roots) < n_roots
    roots = jax.vmap(_root, in_axes=(None, 0, 0))(system, grid[idx], grid[idx + 1])

    # Eq. 36 and Eq. 37 at every root. Which roots are physical is a
    # decision, not a differentiable value: it is made without gradients,
    # because an unphysical root may give an infinite Vc*^2 (C_N = 0 there)
    # whose zero cotangent would still multiply to NaN.
    rb = jnp.where(mask, roots, 0.5 * (lo + hi))

    I2 = system.i * (1.0 + r_c) ** 2
    D = I2 - k * system.r_ch
    Nb = I2 + k  # > 0; Vc*^2 = C_T0 sin(beta)/(b C_N) with 1/b = D/Nb: no pole at D = 0

    def eqs36_37(beta, C_N):
        sb, cb = jnp.sin(beta), jnp.cos(beta)
        C_T = C_T0 + aero.delta_C_T(beta)
        Vc2 = C_T0 * sb * D / (Nb * C_N)
        gd2 = (1.0 + r_c) / (2.0 * k) * (C_T * Vc2 - C_T0 * cb) / sb**2
        return Vc2, gd2

    Vc2_all, gd2_all = jax.lax.stop_gradient(eqs36_37(rb, aero.C_N(rb)))
    physical = mask & (Vc2_all > 0) & (gd2_all > 0) & jnp.isfinite(Vc2_all) & jnp.isfinite(gd2_all)
    valid = jnp.any(physical)
    index = jnp.where(valid, jnp.argmax(physical), -1).astype(jnp.int32)
    j = jnp.maximum(index, 0)

    # The values (and their gradients) at the chosen root only. Where no root
    # is physical, C_N is replaced by 1 before the division and the results by
    # placeholders, so values and gradients stay finite (the gradients are
    # zero there; the returned fields are NaN, as documented).
    beta = rb[j]
    Vc2, gd2 = eqs36_37(beta, jnp.where(valid, aero.C_N(beta), 1.0))
    Vc = jnp.sqrt(jnp.where(valid, Vc2, 1.0))
    gamma_dot = jnp.sqrt(jnp.where(valid, gd2, 1.0))
    s = 1.0 / (1.0 + r_c)
    omega = gamma_dot * jnp.cos(beta)
    sigma = jnp.arctan2(s * gamma_dot, Vc)
    u0 = jnp.sin(beta) * jnp.sqrt(Vc**2 + (s * gamma_dot) ** 2)
    p0 = gamma_dot * jnp.sin(beta)

    def nan_unless_valid(x):
        return jnp.where(valid, x, jnp.nan)

    return ConingSolution(
        a=a,
        b=b,
        beta=nan_unless_valid(beta),
        Vc=nan_unless_valid(Vc),
        gamma_dot=nan_unless_valid(gamma_dot),
        omega=nan_unless_valid(omega),
        sigma=nan_unless_valid(sigma),
        u0=nan_unless_valid(u0),
        p0=nan_unless_valid(p0),
        valid=valid,
        roots=jnp.where(mask, roots, jnp.nan),
        root_mask=mask,
        root_physical=physical,
        n_roots=n_roots,
        index=index,
        r_c=r_c,
    )


@eqx.filter_jit
def _coning_flat(system, n_grid, max_roots):
    return jax.vmap(lambda s: _coning_one(s, n_grid, max_roots))(system)


def coning(system: System, *, n_grid: int = 256, max_roots: int = 4) -> ConingSolution:
    """Solve for steady vertical coning (Eqs. 35-38) for every member of `system`.

    Arguments:
        system: a System with any aero model; leaves may carry batch axes.
        n_grid: points of the sign-change scan of Eq. 35 on (alpha0, 90 deg)
            (static, >= 8). Two roots closer together than one grid cell
            ((90 deg - alpha0)/(n_grid - 1), 0.25 deg for the paper's
            system) cancel in the scan and are not seen; raise n_grid for
            curves with such near-double roots.
        max_roots: how many roots to refine and keep (static, >= 1).

    Returns:
        a `ConingSolution` of the system's batch shape. Jittable, vmappable,
        and differentiable (beta, Vc, gamma_dot, ... with respect to every
        system leaf) through the implicit function theorem. Members with
        `valid = False` have NaN values and zero gradients.

    Example:
        >>> sol = parajax.coning(parajax.presets.white_wolf())
        >>> float(jnp.degrees(sol.beta))  # 38.69
    """
    if not isinstance(system, System):
        raise ValueError(f"coning expects a System, got {type(system).__name__}")
    if not isinstance(n_grid, (int, np.integer)) or n_grid < 8:
        raise ValueError(f"n_grid must be an integer >= 8, got {n_grid!r}")
    if not isinstance(max_roots, (int, np.integer)) or max_roots < 1:
        raise ValueError(f"max_roots must be an integer >= 1, got {max_roots!r}")
    shape = tree_batch_shape(system)
    flat = flatten_batch(system, shape)
    sol = _coning_flat(flat, int(n_grid), int(max_roots))
    return unflatten_batch(sol, shape)


# ---------------------------------------------------------------------------
# The orbit as a state
# ---------------------------------------------------------------------------


def _qmul(a, b):
    a0, a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    b0, b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return jnp.stack(
        [
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ],
        axis=-1,
    )


def _qaxis(angle, axis):
    z = jnp.zeros_like(angle)
    h = 0.5 * angle
    comps = [jnp.cos(h), z, z, z]
    comps[axis] = jnp.sin(h)
    return jnp.stack(comps, axis=-1)


def coning_state(
    solution: ConingSolution,
    t: ArrayLike = 0.0,
    *,
    sense: int = 1,
    gamma0: ArrayLike = 0.0,
) -> Float[Array, "... 12"]:
    """The 12-component state on the coning orbit at time t* (Eq. 34 with Eq. 33).

    Body axes: u + i v = u0 e^{i omega t}, w = Vc* cos(beta),
    p + i q = p0 e^{i(omega t + sigma)} (Eq. 34). Attitude: the symmetry axis
    at angle beta to the vertical, its azimuth gamma = gamma0 + gamma_dot t,
    with no spin about it, i.e. body -> earth
    R = Rz(gamma) Ry(beta) Rz(pi - sigma - omega t); its Euler angles satisfy
    Eq. 33 (cos beta = cos theta cos phi and the azimuth relation).
    Position: the canopy falls along the z1 axis (x1 = y1 = 0) at Vc*, so the
    centroid sits 1/(1 + r_c) further along the axis, on a helix of radius
    sin(beta)/(1 + r_c).

    Arguments:
        solution: from `coning`; its batch shape broadcasts against t.
        t: time t* on the orbit.
        sense: +1 for gamma_dot > 0 (the axis turns positively about z1,
            which points down), -1 for the mirror-image orbit
            (gamma_dot, omega, sigma, p0 all change sign).
        gamma0: azimuth of the axis at t* = 0, radians.

    Returns:
        states of shape broadcast(batch, t.shape) + (12,), ready for `simulate`;
        NaN where `solution.valid` is False.
    """
    if sense not in (1, -1):
        raise ValueError(f"sense must be +1 or -1, got {sense!r}")
    t = jnp.asarray(t, dtype=float)
    sol = solution
    gd = sense * sol.gamma_dot
    om = sense * sol.omega
    sig = sense * sol.sigma
    p0 = sense * sol.p0
    beta, Vc, u0, r_c = sol.beta, sol.Vc, sol.u0, sol.r_c
    shape = jnp.broadcast_shapes(jnp.shape(beta), t.shape)
    beta, Vc, u0, r_c, gd, om, sig, p0, t = (
        jnp.broadcast_to(x, shape) for x in (beta, Vc, u0, r_c, gd, om, sig, p0, t)
    )
    gamma0 = jnp.broadcast_to(jnp.asarray(gamma0, dtype=float), shape)
    ph = om * t
    u = u0 * jnp.cos(ph)
    v = u0 * jnp.sin(ph)
    w = Vc * jnp.cos(beta)
    p = p0 * jnp.cos(ph + sig)
    q = p0 * jnp.sin(ph + sig)
    gamma = gamma0 + gd * t
    quat = _qmul(
        _qmul(_qaxis(gamma, 3), _qaxis(beta, 2)),
        _qaxis(jnp.pi - sig - ph, 3),
    )
    s = 1.0 / (1.0 + r_c)
    x = s * jnp.sin(beta) * jnp.cos(gamma)
    y = s * jnp.sin(beta) * jnp.sin(gamma)
    z = Vc * t + s * jnp.cos(beta)
    out = jnp.concatenate([jnp.stack([u, v, w, p, q], -1), quat, jnp.stack([x, y, z], -1)], axis=-1)
    assert out.shape[-1] == N_STATE
    return out


# ---------------------------------------------------------------------------
# Linear stability of the orbit
# ---------------------------------------------------------------------------


class ConingStability(eqx.Module):
    """Linear stability of a coning orbit (see `coning_stability`).

    Fields:
        eigenvalues: (..., 6) complex eigenvalues of the orbit's linearisation
            in the co-rotating frame, with the two neutral directions of the
            symmetry (orbit phase and |g|) removed. Sorted by real part, the
            largest last.
        max_real: the largest real part: the slowest decay rate (< 0) or the
            growth rate (> 0) of a small disturbance of the orbit.
        stable: max_real < 0, False where the solution is not valid.
    """

    eigenvalues: Array
    max_real: Float[Array, "..."]
    stable: Bool[Array, "..."]


def _reduced_field(x, system):
    """d/dt* of (u, v, w, p, q, g) with g the vertical in body axes (Eqs. 5, 2)."""
    from ._dynamics import vector_field
    from ._state import euler_to_quat

    gx, gy, gz = x[5], x[6], x[7]
    # any attitude with this vertical: Eqs. 5 depend on attitude only via g
    theta = jnp.arctan2(-gx, jnp.sqrt(gy**2 + gz**2))
    phi = jnp.arctan2(gy, gz)
    y = jnp.concatenate([x[:5], euler_to_quat(0.0, theta, phi), jnp.zeros(3)])
    d5 = vector_field(0.0, y, system)[:5]
    # a fixed earth vector seen from the body: dg/dt* = g x (p, q, 0)
    dg = jnp.cross(x[5:], jnp.stack([x[3], x[4], jnp.zeros_like(x[3])]))
    return jnp.concatenate([d5, dg])


def _rotate90(x):
    # generator of a rotation about the body z axis acting on (u,v), (p,q), (g_x,g_y)
    return jnp.stack([-x[1], x[0], 0.0 * x[2], -x[4], x[3], -x[6], x[5], 0.0 * x[7]])


def _stability_one(system, sol):
    from ._state import quat_to_dcm

    valid = sol.valid
    safe = jax.tree_util.tree_map(
        lambda v: jnp.where(valid, v, 0.5) if jnp.issubdtype(v.dtype, jnp.floating) else v, sol
    )
    y = coning_state(safe, 0.0)
    g = quat_to_dcm(y[5:9])[2, :]
    x = jnp.concatenate([y[:5], g])
    # In the frame turning with the body-axis oscillation (omega about body z)
    # the orbit is an equilibrium of F(x) = f(x) - omega * J x.
    A = jax.jacfwd(lambda z: _reduced_field(z, system) - safe.omega * _rotate90(z))(x)
    # Two exact null directions: the orbit phase (J x) and the length of g
    # (the dynamics see only g/|g|). The other eigenvalues are those of the
    # map induced on the quotient, Q^T A Q with Q an orthonormal complement.
    null = jnp.stack([jnp.concatenate([jnp.zeros(5), g]), _rotate90(x)], axis=1)
    Qfull, _ = jnp.linalg.qr(jnp.concatenate([null, jnp.eye(8)], axis=1))
    Q = Qfull[:, 2:8]
    ev = jnp.linalg.eigvals(Q.T @ A @ Q)
    ev = ev[jnp.argsort(ev.real)]
    max_real = jnp.where(valid, ev.real[-1], jnp.nan)
    return ConingStability(
        eigenvalues=jnp.where(valid, ev, jnp.nan), max_real=max_real, stable=valid & (max_real < 0)
    )


@eqx.filter_jit
def _stability_flat(system, sol):
    return jax.vmap(_stability_one)(system, sol)


def coning_stability(system: System, solution: ConingSolution) -> ConingStability:
    """Linear stability of the coning orbit of `solution` (the one `coning` returned).

    The reduced state (u, v, w, p, q, g), g the vertical in body axes, obeys
    Eqs. 5 and dg/dt* = g x (p, q, 0). In a frame turning at omega about the
    body z axis the orbit of Eq. 34 is an equilibrium; the eigenvalues of its
    Jacobian (an autodiff Jacobian of `vector_field`, the neutral phase and
    |g| directions removed) decide stability. The orbit analysed is the
    gamma_dot > 0 one; its mirror image is the same motion reflected.

    Arguments:
        system: the system(s) passed to `coning`.
        solution: its result.

    Returns:
        a `ConingStability` of the batch shape. (On CUDA, JAX computes
        `jnp.linalg.eigvals` with cuSOLVER's geev, which needs cusolver >=
        11.7.1; not run here, as no GPU was lent to this project.)
    """
    if not isinstance(solution, ConingSolution):
        raise ValueError(f"solution must be a ConingSolution, got {type(solution).__name__}")
    shape = tuple(np.broadcast_shapes(tree_batch_shape(system), solution.valid.shape))
    flat_sys = flatten_batch(system, shape)
    n = int(np.prod(shape)) if shape else 1
    flat_sol = jax.tree_util.tree_map(
        lambda x: jnp.broadcast_to(x, shape + x.shape[solution.valid.ndim :]).reshape(
            (n,) + x.shape[solution.valid.ndim :]
        ),
        solution,
    )
    return unflatten_batch(_stability_flat(flat_sys, flat_sol), shape)


# ---------------------------------------------------------------------------
# Standard atmosphere (for the dimensional SAND coning rate)
# ---------------------------------------------------------------------------

# U.S. Standard Atmosphere 1976, geopotential layers up to 84.852 km:
# (base geopotential height m, lapse rate K/m).
_US76_LAYERS = (
    (0.0, -0.0065),
    (11000.0, 0.0),
    (20000.0, 0.0010),
    (32000.0, 0.0028),
    (47000.0, 0.0),
    (51000.0, -0.0028),
    (71000.0, -0.0020),
    (84852.0, None),
)
_US76_G0 = 9.80665
_US76_R = 8.31432 / 0.0289644  # J/(kg K), the 1976 standard's R*/M0
_US76_R0 = 6356766.0  # m, effective Earth radius for geopotential height


def standard_atmosphere_density(altitude_m: float) -> float:
    """Air density (kg/m^3) of the U.S. Standard Atmosphere 1976, 0-86 km.

    Geometric altitude is converted to geopotential height, then the layer
    temperatures and hydrostatic pressures are integrated from sea level
    (288.15 K, 101325 Pa). Plain floats (this feeds only the dimensional
    SAND table, not the differentiable core).
    """
    z = float(altitude_m)
    if not (0.0 <= z <= 86000.0):
        raise ValueError(f"altitude must be in [0, 86000] m, got {z:g}")
    h = _US76_R0 * z / (_US76_R0 + z)
    T, P = 288.15, 101325.0
    for (hb, lapse), (htop, _) in zip(_US76_LAYERS[:-1], _US76_LAYERS[1:]):
        top = min(h, htop)
        dh = top - hb
        if lapse == 0.0:
            P = P * math.exp(-_US76_G0 * dh / (_US76_R * T))
        else:
            Tn = T + lapse * dh
            P = P * (Tn / T) ** (-_US76_G0 / (_US76_R * lapse))
            T = Tn
        if h <= htop:
            break
    return P / (_US76_R * T)


# ---------------------------------------------------------------------------
# Reproduction: paper comparison, Table 2, Fig. 11
# ---------------------------------------------------------------------------

#: Printed values of the paper for the basic system (Eq. 31): coning text
#: after Figs. 8-9 and the text under Eq. 35.
PAPER_ETA31 = {
    0.552: {"a": 0.99, "b": 1.99, "beta_deg": 38.7, "Vc": 1.038, "gamma_dot": 0.493},
    0.152: {"a": 0.99, "b": 1.99, "beta_deg": 58.6, "gamma_dot": 0.606},
}

#: Table 2 of the paper (SAND coning): beta deg, gamma-dot, theoretical and observed rps.
PAPER_TABLE2 = {
    180600: {"beta_deg": 39.3, "gamma_dot": 0.0352, "rps": 0.105, "observed_rps": 0.10},
    143300: {"beta_deg": 39.0, "gamma_dot": 0.0702, "rps": 0.110, "observed_rps": 0.12},
    121800: {"beta_deg": 38.5, "gamma_dot": 0.114, "rps": 0.115, "observed_rps": 0.22},
}


CONING_SECTION = "coning (Eqs. 33-38)"


def _eq37(system: System, beta: float) -> float:
    """gamma-dot from Eqs. 36-37 at a given beta (e.g. the paper's printed
    one): Vc^2 = C_T0 sin(beta)/(b C_N), then Eq. 37."""
    _, b = coning_coefficients(system)
    C_N = float(system.aero.C_N(jnp.asarray(beta)))
    C_T = float(system.C_T0) + float(system.aero.delta_C_T(jnp.asarray(beta)))
    C_T0, k, r_c = float(system.C_T0), float(system.k), float(system.r_c)
    Vc2 = C_T0 * math.sin(beta) / (float(b) * C_N)
    gd2 = (1.0 + r_c) / (2.0 * k) * (C_T * Vc2 - C_T0 * math.cos(beta)) / math.sin(beta) ** 2
    return math.sqrt(gd2)


def paper_comparison() -> list[dict]:
    """The paper's printed coning numbers for Eq. 31 beside parajax's.

    Returns report rows (`parajax._verdict.report_row`), graded by the one
    verdict function of the report. a and b do not depend on C_Na, so they
    are listed once.
    """
    from . import presets
    from ._verdict import report_row

    sim = "the simulated run of Fig. {fig} settles on the same value (to 1e-4, tested)"
    rows = []
    base = presets.white_wolf(C_Na=0.552)
    sol = coning(base)
    pa, pb = (float(x) for x in printed_coefficients(base))
    for key, value, printed, name, note in (
        (
            "a",
            float(sol.a),
            "0.99",
            "coefficient a of Eq. 35 (basic system, any C_Nα)",
            f"a = b − 1 as derived; the printed formula gives {pa:.4f} too, since k = i here",
        ),
        (
            "b",
            float(sol.b),
            "1.99",
            "coefficient b of Eq. 35 (basic system, any C_Nα)",
            f"the printed formula gives {pb:.4f} too, since k = i here",
        ),
    ):
        rows.append(report_row(CONING_SECTION, name, printed, value, "1", note))
    for C_Na, fig in ((0.552, 8), (0.152, 9)):
        system = presets.white_wolf(C_Na=C_Na)
        sol = coning(system)
        printed = PAPER_ETA31[C_Na]
        beta = math.degrees(float(sol.beta))
        gd = float(sol.gamma_dot)
        gd_at_paper_beta = _eq37(system, math.radians(float(printed["beta_deg"])))
        label = f"C_Nα = {C_Na}"
        beta_note = "root of Eq. 35; " + sim.format(fig=fig)
        if C_Na == 0.152:
            beta_note += (
                ". Likely reason: the paper solved Eq. 35 graphically (its Fig. 11) and read "
                "the crossing about 0.25° low"
            )
        rows.append(
            report_row(
                CONING_SECTION,
                f"coning angle β, {label}",
                str(printed["beta_deg"]),
                beta,
                "deg",
                beta_note,
            )
        )
        if "Vc" in printed:
            rows.append(
                report_row(
                    CONING_SECTION,
                    f"canopy speed V_c* in coning, {label}",
                    str(printed["Vc"]),
                    float(sol.Vc),
                    "1",
                    "Eq. 36",
                )
            )
        rows.append(
            report_row(
                CONING_SECTION,
                f"coning rate γ̇, {label}",
                str(printed["gamma_dot"]),
                gd,
                "1",
                f"Eq. 37; {sim.format(fig=fig)}. Likely reason: arithmetic of the paper's "
                f"Eq. 37, since with the paper's own β = {printed['beta_deg']}° Eq. 37 gives "
                f"{gd_at_paper_beta:.4f}, so rounding β does not explain it",
            )
        )
    return rows


def _sand_dimensional(altitude_ft: float, system: System) -> dict:
    """V0 and L of the SAND system at one altitude (see docs/coning.md).

    Data the paper gives: D0 = 50.5 ft, payload 700 lb, Table 1, C_T0.
    Assumptions: U.S. Standard Atmosphere 1976 density at the altitude; the
    reference area is the nominal area pi D0^2/4; the total mass follows from
    r_c: m = m_c + m_p + m_ch = m_p (1 + r_c), and the weight-bearing mass
    m_c + m_p = m/(1 + r_ch). Then L = m/(rho A k) (Eq. 6) and
    V0 = sqrt(2 (m_c + m_p) g/(rho A C_T0)) (Eq. 6).
    """
    ft = 0.3048
    lb = 0.45359237
    g = 9.80665
    rho = standard_atmosphere_density(altitude_ft * ft)
    A = math.pi * (50.5 * ft) ** 2 / 4.0
    m_p = 700.0 * lb
    k, r_c, r_ch, C_T0 = (float(x) for x in (system.k, system.r_c, system.r_ch, system.C_T0))
    m = m_p * (1.0 + r_c)
    L = m / (rho * A * k)
    V0 = math.sqrt(2.0 * m / (1.0 + r_ch) * g / (rho * A * C_T0))
    return {"rho": rho, "L_ft": L / ft, "V0_ft_s": V0 / ft, "V0_over_L": V0 / L}


def _eq35_root_numpy(system: System, a: float, b: float) -> float:
    """The largest root above alpha0 of C_T/C_N = a tan(beta) + b cot(beta)
    (Eq. 35) for given a, b (e.g. the printed ones), by a grid and
    bisection in float64; NaN if there is none."""
    a0 = float(system.alpha0)
    grid = np.linspace(a0 + 1e-4, math.pi / 2 - 1e-4, 2001)

    def f(x):
        x = np.asarray(x, dtype=float)
        CN = np.asarray(system.aero.C_N(jnp.asarray(x)))
        CT = float(system.C_T0) + np.asarray(system.aero.delta_C_T(jnp.asarray(x)))
        return CT / CN - a * np.tan(x) - b / np.tan(x)

    v = f(grid)
    idx = np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)
    if idx.size == 0:
        return float("nan")
    lo, hi = grid[idx[-1]], grid[idx[-1] + 1]
    flo = float(f(lo))
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        fm = float(f(mid))
        if np.sign(fm) == np.sign(flo):
            lo, flo = mid, fm
        else:
            hi = mid
    return 0.5 * (lo + hi)


def sand_table2(C_Ta: float | None = None, **aero_overrides) -> list[dict]:
    """Reproduce Table 2 (SAND coning) beside the paper's values.

    Arguments:
        C_Ta: tangent-force slope for the SAND presets (default: the presets'
            documented default, `parajax.presets.SAND_C_TA`).
        aero_overrides: C_T0, alpha0_deg, C_Na overrides passed to `presets.sand`.

    Returns one dict per altitude with the paper's beta, gamma-dot and rates,
    parajax's beta, gamma-dot, Vc*, the dimensional rate (rev/s), the derived
    rho, L, V0, V0/L, and two curve-independent checks: the gamma-dot that
    Eq. 37 gives at the *paper's* beta with the derived a/b and with the
    printed a/b (at a root of Eq. 35, gamma-dot^2 = (1 + r_c) C_T0 (a/b)/(2k cos beta)),
    the rate that the printed a/b give at the paper's beta, and the beta that
    Eq. 35 gives with the printed a/b and the presets' curves.
    """
    from . import presets

    rows = []
    for alt, paper in PAPER_TABLE2.items():
        kw = dict(aero_overrides)
        if C_Ta is not None:
            kw["C_Ta"] = C_Ta
        system = presets.sand(alt, **kw)
        sol = coning(system)
        dim = _sand_dimensional(alt, system)
        k, r_c, C_T0 = float(system.k), float(system.r_c), float(system.C_T0)
        a, b = (float(x) for x in coning_coefficients(system))
        pa, pb = (float(x) for x in printed_coefficients(system))
        cosb = math.cos(math.radians(paper["beta_deg"]))

        # gamma-dot^2 = (1 + r_c) C_T0 (a/b)/(2k cos beta) at a root of Eq. 35
        gd_scale = (1.0 + r_c) * C_T0 / (2.0 * k * cosb)

        gd = float(sol.gamma_dot)
        beta_pr = _eq35_root_numpy(system, pa, pb)
        gd_pr_paper = math.sqrt(gd_scale * pa / pb)
        rows.append(
            {
                "altitude_ft": alt,
                "beta_printed_deg": math.degrees(beta_pr),
                "rps_at_paper_beta_printed": gd_pr_paper * dim["V0_over_L"] / (2.0 * math.pi),
                "paper_beta_deg": paper["beta_deg"],
                "beta_deg": math.degrees(float(sol.beta)),
                "paper_gamma_dot": paper["gamma_dot"],
                "gamma_dot": gd,
                "Vc": float(sol.Vc),
                "paper_rps": paper["rps"],
                "rps": gd * dim["V0_over_L"] / (2.0 * math.pi),
                "observed_rps": paper["observed_rps"],
                "paper_implied_V0_over_L": 2.0 * math.pi * paper["rps"] / paper["gamma_dot"],
                "a": a,
                "b": b,
                "a_printed": pa,
                "b_printed": pb,
                "gamma_dot_at_paper_beta_derived": math.sqrt(gd_scale * a / b),
                "gamma_dot_at_paper_beta_printed": math.sqrt(gd_scale * pa / pb),
                "valid": bool(sol.valid),
                **dim,
            }
        )
    return rows


def fig11_figure(*, n: int = 400):
    """Fig. 11 (graphical solution of Eq. 35) as a matplotlib Figure.

    Curves: C_T/C_N against beta for the basic system with C_Na = 0.552 (A)
    and 0.152 (B), and the right-hand side a tan(beta) + b cot(beta) (the
    same for both, a and b as derived); the roots from `coning` are marked,
    beside the paper's printed coning angles (`PAPER_ETA31`).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import presets
    from ._figures import COLORS, LABELS, PAPER_STYLE, mark_value, place_legend

    fig, ax = plt.subplots(figsize=(6.3, 4.2))
    rhs_done = False
    for label, C_Na, color in (
        ("A", 0.552, COLORS["stable_system"]),
        ("B", 0.152, COLORS["unstable_system"]),
    ):
        system = presets.white_wolf(C_Na=C_Na)
        a0 = float(system.alpha0)
        betas = np.linspace(a0 + 1e-3, math.pi / 2 - 1e-3, n)
        CN = np.asarray(system.aero.C_N(jnp.asarray(betas)))
        CT = float(system.C_T0) + np.asarray(system.aero.delta_C_T(jnp.asarray(betas)))
        ax.plot(
            np.degrees(betas),
            CT / CN,
            color=color,
            label=f"{label}: $C_T/C_N$, $C_{{N\\alpha}}$ = {C_Na}",
        )
        a, b = (float(x) for x in coning_coefficients(system))
        if not rhs_done:
            ax.plot(
                np.degrees(betas),
                a * np.tan(betas) + b / np.tan(betas),
                color="k",
                label=rf"$a\,\tan\beta + b\,\cot\beta$ (a = {a:.2f}, b = {b:.2f})",
            )
            rhs_done = True
        sol = coning(system)
        bd = math.degrees(float(sol.beta))
        y = a * math.tan(float(sol.beta)) + b / math.tan(float(sol.beta))
        ax.plot([bd], [y], "o", color=color, ms=5, label=f"{label}: parajax root {bd:.2f}°")
        printed = PAPER_ETA31.get(C_Na, {}).get("beta_deg")
        if printed is not None:
            mark_value(
                ax,
                printed,
                color=PAPER_STYLE["color"],
                axis="x",
                ls=PAPER_STYLE["ls"],
                lw=PAPER_STYLE["lw"],
                text=f"{label}: paper {printed:g}°",
            )
    ax.plot([], [], **PAPER_STYLE, label="coning angles printed in the paper")
    ax.set_xlim(20, 90)
    ax.set_ylim(0, 12)
    ax.set_xlabel(LABELS["beta"])
    ax.set_ylabel(LABELS["CT_over_CN"])
    ax.set_title(
        "Fig. 11: graphical solution of Eq. 35 for the coning angle\n"
        "(basic system, Eq. 31; a root is where the curves cross)",
        pad=14,
    )
    fig.tight_layout()
    place_legend(ax)
    return fig


def plot_fig11(path: str, *, n: int = 400) -> str:
    """Write Fig. 11 (`fig11_figure`) as a PNG with an SVG twin; returns the PNG path."""
    import matplotlib.pyplot as plt

    from ._figures import save_figure, style

    with style():
        fig = fig11_figure(n=n)
        save_figure(fig, path)
    plt.close(fig)
    return path
