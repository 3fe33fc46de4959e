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
        11.7.1.)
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
