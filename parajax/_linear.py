"""Small-disturbance stability of the glide point (Eqs. 10-30).

Two independent routes to every stability number:

* `linearize(system)`: the Jacobian of the nonlinear `vector_field` at the
  glide state, by `jax.jacfwd`, and its eigenvalues;
* closed forms derived by hand from Eqs. 5 linearised about Eq. 10: the
  quartic of Eq. 18 (`quartic_coefficients`), its Routh-Hurwitz margin
  (Eq. 22, `routh_margin`), the stability boundary C_Na(min) (Eq. 24,
  `cna_min`), the conservative cubic (Eq. 28) and its boundary (Eq. 29,
  `cna_min_conservative`), and the lateral period (Eq. 30).

The printed E-constants (Eq. 20) and K-constants (Eq. 23) carry two misprints
(E3 and K2); the forms used here are re-derived, and docs/errata.md records
both errata with the derivation and numbers. The tests check every closed form
against the autodiff Jacobian.

All closed forms are elementwise in the System's leaves, so they broadcast
over any batch shape, jit, vmap and differentiate (`jax.grad(cna_min)`).

Linearisation coordinates: the nonlinear state carries a unit quaternion.
`linearize` works in the Euler-angle chart (psi, theta, phi) of Eq. 2: the
vector field is composed with the exact chart change (Euler -> quaternion
going in, the time derivative of quaternion -> Euler coming out, by
`jax.jvp`), and that reduced field is differentiated. At the glide point the
chart is regular (theta = phi = 0) and dq1 = phi/2, dq2 = theta/2,
dq3 = psi/2 to first order; the redundant quaternion direction drops out.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex, Float

from ._aero import AbstractGlidePointAero
from ._batch import flatten_batch, tree_batch_shape, unflatten_batch
from ._dynamics import vector_field
from ._state import euler_to_quat, quat_to_euler
from ._system import System

__all__ = [
    "Linearization",
    "linearize",
    "e_constants",
    "k_constants",
    "quartic_coefficients",
    "quartic_roots",
    "cubic_coefficients",
    "cubic_roots",
    "routh_margin",
    "cna_min",
    "cna_min_conservative",
    "lateral_period",
    "sensitivities",
]

# ---------------------------------------------------------------------------
# Closed forms
# ---------------------------------------------------------------------------


def _params(system: System):
    a = system.aero
    return (
        system.k,
        system.i,
        1.0 + system.r_c,
        system.r_ch,
        system.C_T0,
        a.alpha0,
        a.C_Ta,
    )


def e_constants(system: System) -> tuple[Array, ...]:
    """E1...E7 of Eq. 20 (re-derived), so that C_n = E_(2n-1) C_Na + E_(2n).

    With R = 1 + r_c, c = cos(alpha0), s = sin(alpha0):

        E1 = c (k + i R^2) / (2 k i R^2)
        E2 = (2 C_T0 c - C_Ta s) / (2k)
        E3 = [C_T0 (k + i R^2) + k^2 R] / (2 k^2 i R^2)      (printed: C_T0 k^2 R)
        E4 = C_T0 r_ch / (2 i R)
        E5 = C_T0 c (3 + r_ch) / (4 k i R)
        E6 = C_T0 r_ch (2 C_T0 c - C_Ta s) / (4 k i R)   (= E2 E4 exactly)
        E7 = C_T0^2 (1 + r_ch) / (4 k^2 i R)

    None depends on C_Na: they are the slopes and intercepts of the C_n
    against C_Na (Eq. 19). The printed E3 puts C_T0 on the k^2 R term; the
    determinant of Eqs. 13-15 gives k^2 R alone (docs/errata.md, erratum 1).
    """
    k, i, R, r_ch, C_T0, a0, C_Ta = _params(system)
    c, s = jnp.cos(a0), jnp.sin(a0)
    iR2 = i * R**2
    E1 = c * (k + iR2) / (2.0 * k * iR2)
    E2 = (2.0 * C_T0 * c - C_Ta * s) / (2.0 * k)
    E3 = (C_T0 * (k + iR2) + k**2 * R) / (2.0 * k**2 * iR2)
    E4 = C_T0 * r_ch / (2.0 * i * R)
    E5 = C_T0 * c * (3.0 + r_ch) / (4.0 * k * i * R)
    E6 = C_T0 * r_ch * (2.0 * C_T0 * c - C_Ta * s) / (4.0 * k * i * R)
    E7 = C_T0**2 * (1.0 + r_ch) / (4.0 * k**2 * i * R)
    return E1, E2, E3, E4, E5, E6, E7


def quartic_coefficients(system: System) -> Float[Array, "... 4"]:
    """(C1, C2, C3, C4) of the longitudinal quartic, Eq. 18.

    lambda^4 + C1 lambda^3 + C2 lambda^2 + C3 lambda + C4 = 0 is the
    determinant of Eqs. 13-15 (states u', w', theta'); its roots are the
    eigenvalues of the longitudinal block of the Jacobian (u, w, q, theta).
    C_n = E_(2n-1) C_Na + E_(2n) (Eq. 19, E-constants from `e_constants`,
    E8 = 0), with the system's own C_Na, C_Ta and alpha0.

    Returns an array of shape batch_shape + (4,).
    """
    E1, E2, E3, E4, E5, E6, E7 = e_constants(system)
    a = system.aero.C_Na
    C = jnp.broadcast_arrays(E1 * a + E2, E3 * a + E4, E5 * a + E6, E7 * a)
    return jnp.stack(C, axis=-1)


def _roots(monic_tail: Array) -> Array:
    """Roots of lambda^n + c1 lambda^(n-1) + ... + cn (last axis), by the
    eigenvalues of the companion matrix; sorted by descending real part."""
    n = monic_tail.shape[-1]
    comp = jnp.zeros(monic_tail.shape[:-1] + (n, n), dtype=monic_tail.dtype)
    comp = comp.at[..., 0, :].set(-monic_tail)
    comp = comp.at[..., jnp.arange(1, n), jnp.arange(n - 1)].set(1.0)
    return _sort_eigs(jnp.linalg.eigvals(comp))


def _sort_eigs(lam: Array) -> Array:
    # Descending real part, then descending imaginary part, so conjugate pairs
    # come out (+im, -im) and sorting is deterministic.
    order = jnp.lexsort((-lam.imag, -lam.real), axis=-1)
    return jnp.take_along_axis(lam, order, axis=-1)


def quartic_roots(system: System) -> Complex[Array, "... 4"]:
    """The four roots of Eq. 18, sorted by descending real part."""
    return _roots(quartic_coefficients(system))


def cubic_coefficients(system: System) -> Float[Array, "... 3"]:
    """(C1, C2, C3) of the conservative cubic, Eq. 28.

    With C_Ta = 0 *and* alpha0 = 0 the w' equation of Eq. 14 decouples
    (root lambda = -C_T0/k) and the determinant of the remaining (u', theta')
    pair is the cubic

        C1 = (C_Na/2) (1/k + 1/(i (1 + r_c)^2))
        C2 = (C_Na + C_T0 r_ch) / (2 i (1 + r_c))
        C3 = C_Na C_T0 (1 + r_ch) / (4 k i (1 + r_c))

    independent of alpha0 and C_Ta (the system's alpha0 and C_Ta are ignored:
    this is the paper's simplified theory, not the system's exact quartic).
    Returns batch_shape + (3,).
    """
    k, i, R, r_ch, C_T0, _, _ = _params(system)
    a = system.aero.C_Na
    C1 = 0.5 * a * (1.0 / k + 1.0 / (i * R**2))
    C2 = (a + C_T0 * r_ch) / (2.0 * i * R)
    C3 = a * C_T0 * (1.0 + r_ch) / (4.0 * k * i * R)
    return jnp.stack(jnp.broadcast_arrays(C1, C2, C3), axis=-1)


def cubic_roots(system: System) -> Complex[Array, "... 3"]:
    """The three roots of Eq. 28, sorted by descending real part."""
    return _roots(cubic_coefficients(system))


def routh_margin(system: System) -> Float[Array, "..."]:
    """Left side of Eq. 22: H = C3 (C1 C2 - C3) - C1^2 C4.

    For C_Na > 0 with C1, C3 > 0 (true whenever 2 C_T0 cos(alpha0) >
    C_Ta sin(alpha0), i.e. for every measured canopy), the glide is
    longitudinally stable if and only if H > 0. H is the Hurwitz determinant
    Delta_3 of the quartic; it vanishes exactly where a complex pair of roots
    crosses the imaginary axis. Not normalised (its units are those of
    lambda^6); compare its sign, or use `cna_min` for a margin in C_Na.
    """
    C = quartic_coefficients(system)
    C1, C2, C3, C4 = C[..., 0], C[..., 1], C[..., 2], C[..., 3]
    return C3 * (C1 * C2 - C3) - C1**2 * C4


def k_constants(system: System) -> tuple[Array, Array, Array]:
    """K1, K2, K3 of Eq. 23 (re-derived): H = C_Na (K1 C_Na^2 + K2 C_Na + K3).

        K1 = E1 (E3 E5 - E1 E7)
        K2 = E5 (E2 E3 + E1 E4 - E5) + E1 (E3 E6 - 2 E2 E7)   (printed: - E1 E4)
        K3 = E2 (E4 E5 + E3 E6 - E2 E7) + E6 (E1 E4 - 2 E5)

    Expanding Eq. 22 gives a cubic in C_Na whose constant term E6 (E2 E4 - E6)
    vanishes identically (E6 = E2 E4), so one factor C_Na comes out and the
    rest is the quadratic of Eq. 23 (docs/errata.md, erratum 2 for K2).
    """
    E1, E2, E3, E4, E5, E6, E7 = e_constants(system)
    K1 = E1 * (E3 * E5 - E1 * E7)
    K2 = E5 * (E2 * E3 + E1 * E4 - E5) + E1 * (E3 * E6 - 2.0 * E2 * E7)
    K3 = E2 * (E4 * E5 + E3 * E6 - E2 * E7) + E6 * (E1 * E4 - 2.0 * E5)
    return K1, K2, K3


def _safe_sqrt(x):
    # sqrt(max(x, 0)) with a finite value and gradient where x <= 0 (the
    # branch is discarded there anyway): one where, then the smallest normal
    # float under the root. Not a double-where, whose two predicates XLA may
    # evaluate from differently rounded recomputations of x (see
    # `canopy_kinematics`).
    return jnp.sqrt(jnp.where(x > 0, x, 0.0) + jnp.finfo(jnp.result_type(x)).tiny)


def cna_min(system: System) -> Float[Array, "..."]:
    """Minimum normal-force slope C_Na for a stable glide (Eqs. 21-24).

    Uses the system's own C_Ta, alpha0, k, i, r_c, r_ch, C_T0; its C_Na is
    ignored (the E- and K-constants do not depend on it). The glide is
    longitudinally stable if and only if C_Na > cna_min(system).

    The quartic is Hurwitz-stable iff C1, C3, C4 > 0 and H > 0 (Eq. 22; then
    C1 C2 > C3 and C2 > 0 follow). With H = C_Na Q(C_Na),
    Q = K1 C_Na^2 + K2 C_Na + K3 (Eq. 23), each condition is a lower bound on
    C_Na:

    * C4 = E7 C_Na > 0: C_Na > 0 (static stability; E7 > 0);
    * Q > 0: C_Na > r+ = -K2/(2K1) + sqrt(K2^2/(4K1^2) - K3/K1), Eq. 24.
      K1 > 0 for every valid System (E3 E5 / (E1 E7) > (3 + r_ch)/(1 + r_ch)
      > 1), so the quadratic opens upward and Eq. 24's "+" root is the upper
      one, the boundary. If the discriminant is negative, Q > 0 for all C_Na
      and this bound is dropped.
    * C1 > 0 and C3 > 0: C_Na > -E2/E1 and C_Na > -E6/E5. Both bounds are
      negative (inactive) unless C_Ta > 2 C_T0 cot(alpha0), far outside the
      measured range 0 >= C_Ta >= -0.4; they are kept so that the result is
      exact for every valid System.

    Hence cna_min = max(0, r+, -E2/E1, -E6/E5) >= 0. A value of 0 means every
    statically stable canopy (C_Na > 0) glides stably. Differentiable
    everywhere except where two bounds tie.
    """
    E1, E2, E3, E4, E5, E6, E7 = e_constants(system)
    K1, K2, K3 = k_constants(system)
    disc = K2**2 - 4.0 * K1 * K3
    r_plus = (-K2 + _safe_sqrt(disc)) / (2.0 * K1)
    r_plus = jnp.where(disc > 0, r_plus, 0.0)
    out = jnp.maximum(r_plus, 0.0)
    out = jnp.maximum(out, -E2 / E1)
    out = jnp.maximum(out, -E6 / E5)
    return out


def cna_min_conservative(system: System) -> Float[Array, "..."]:
    """Conservative stability boundary, Eq. 29 (Routh condition C1 C2 = C3 of Eq. 28):

        C_Na(min) = C_T0 [i (1 + r_c)^2 - k r_ch] / [i (1 + r_c)^2 + k]

    (the printed Eq. 29 has a stray bracket; this is the form the cubic
    gives). It is the exact quartic boundary `cna_min` of any system with
    C_Ta = 0, whatever its alpha0 (tested), and for C_Ta < 0 it lies above
    it. Clipped at 0 like `cna_min` (negative when k r_ch > i (1 + r_c)^2:
    every C_Na > 0 is then stable).
    """
    k, i, R, r_ch, C_T0, _, _ = _params(system)
    iR2 = i * R**2
    return jnp.maximum(C_T0 * (iR2 - k * r_ch) / (iR2 + k), 0.0)


def lateral_frequency(system: System) -> Float[Array, "..."]:
    """omega of the lateral pendulum mode, Eq. 30: omega^2 = C_T0 r_ch / (2 i (1 + r_c))."""
    k, i, R, r_ch, C_T0, _, _ = _params(system)
    return jnp.sqrt(C_T0 * r_ch / (2.0 * i * R))


def lateral_period(system: System) -> Float[Array, "..."]:
    """Period T* = 2 pi / omega of the neutral lateral oscillation (Eq. 30).

    +inf when r_ch = 0 (no pendulum restoring moment: the roots are all zero).
    """
    w = lateral_frequency(system)
    return jnp.where(w > 0, 2.0 * jnp.pi / jnp.where(w > 0, w, 1.0), jnp.inf)


#: parameters of `sensitivities`, in order
SENSITIVITY_PARAMS = ("k", "i", "r_c", "r_ch", "C_T0", "alpha0", "C_Ta")


def sensitivities(system: System, fn=None) -> dict[str, Array]:
    """d fn(system) / d parameter for k, i, r_c, r_ch, C_T0, alpha0 (per
    radian) and C_Ta, by one reverse-mode `jax.grad`.

    `fn` defaults to `cna_min`. Works on a batched System through `jax.vmap`
    (each value then has the batch shape). alpha0 and C_Ta are included only
    for aero models that hold them as fields (`PolynomialAero`,
    `LinearAero`); for a `TabulatedAero` they are properties of the table and
    are left out of the mapping.
    """
    fn = cna_min if fn is None else fn
    aero = system.aero
    has_aero = isinstance(aero, AbstractGlidePointAero)
    names = SENSITIVITY_PARAMS if has_aero else SENSITIVITY_PARAMS[:5]
    leaves = [system.k, system.i, system.r_c, system.r_ch, system.C_T0]
    if has_aero:
        leaves += [aero.alpha0, aero.C_Ta, aero.C_Na]
    shape = tree_batch_shape(system)
    params = tuple(jnp.broadcast_to(x, shape) for x in leaves)

    def f(params, aero):
        s = System(*params[:5], aero)
        if has_aero:
            s = s.replace(alpha0=params[5], C_Ta=params[6], C_Na=params[7])
        return fn(s)

    g = jax.grad(f)
    if shape:
        flat = tuple(x.reshape(-1) for x in params)
        aero_flat = flatten_batch(aero, shape) if not has_aero else None
        grads = jax.vmap(g, in_axes=(0, 0 if aero_flat is not None else None))(
            flat, aero_flat if aero_flat is not None else aero
        )
        grads = tuple(x.reshape(shape) for x in grads)
    else:
        grads = g(params, aero)
    return dict(zip(names, grads[: len(names)]))


# ---------------------------------------------------------------------------
# Autodiff linearisation
# ---------------------------------------------------------------------------

# Reduced (Euler-chart) state: u v w p q psi theta phi x y z
#: indices of the longitudinal (u, w, q, theta) and lateral (v, p, phi) states
LONGITUDINAL = (0, 2, 4, 6)
LATERAL = (1, 3, 7)


def _embed(x):
    quat = euler_to_quat(x[5], x[6], x[7])
    return jnp.concatenate([x[:5], quat, x[8:]])


def _reduced_field(x, system):
    """Eqs. 5 and 2-3 in the Euler chart: exactly the quaternion field
    pulled back through euler -> quaternion."""
    y = _embed(x)
    dy = vector_field(0.0, y, system)
    quat, dquat = y[5:9], dy[5:9]
    _, deul = jax.jvp(lambda qq: jnp.stack(quat_to_euler(qq)), (quat,), (dquat,))
    return jnp.concatenate([dy[:5], deul, dy[9:]])


def _glide_reduced(system):
    a0 = system.aero.alpha0
    z = jnp.zeros_like(a0)
    return jnp.stack([jnp.sin(a0), z, jnp.cos(a0), z, z, z, z, z, z, z, z])


def _dominant(lam):
    """Least-damped root (largest real part; +imaginary member of a pair)."""
    j = jnp.argmax(lam.real + 1e-12 * jnp.sign(lam.imag))
    d = lam[j]
    om = jnp.abs(d.imag)
    period = jnp.where(om > 0, 2.0 * jnp.pi / jnp.where(om > 0, om, 1.0), jnp.inf)
    return d, period, -d.real


class Linearization(eqx.Module):
    """The glide point linearised by autodiff (from `linearize`).

    Fields (leading batch axes as the System's):
        jacobian_full: (12, 12) Jacobian of `vector_field` at `glide_state`,
            in the quaternion state (has extra zero modes from the redundant
            quaternion direction and the neutral psi and position).
        jacobian: (11, 11) Jacobian in the Euler chart, state order
            (u, v, w, p, q, psi, theta, phi, x, y, z).
        longitudinal: (4, 4) block for (u, w, q, theta), Eqs. 13-15.
        lateral: (3, 3) block for (v, p, phi), Eqs. 16-17.
        coupling: largest |entry| of the blocks coupling the two (zero to
            rounding: the decoupling the paper states after Eq. 17).
        longitudinal_eigenvalues: 4 eigenvalues, descending real part.
        lateral_eigenvalues: 3 eigenvalues, descending real part.
        dominant: the least-damped longitudinal eigenvalue.
        dominant_period: 2 pi / |Im(dominant)| (T* in units of L/V0; inf if real).
        dominant_damping: -Re(dominant): disturbances scale as
            exp(-dominant_damping t*) (negative = growing).
        lateral_period: 2 pi / max |Im| of the lateral eigenvalues (Eq. 30).
        stable: all longitudinal eigenvalues have negative real part.
    """

    jacobian_full: Float[Array, "... 12 12"]
    jacobian: Float[Array, "... 11 11"]
    longitudinal: Float[Array, "... 4 4"]
    lateral: Float[Array, "... 3 3"]
    coupling: Float[Array, "..."]
    longitudinal_eigenvalues: Complex[Array, "... 4"]
    lateral_eigenvalues: Complex[Array, "... 3"]
    dominant: Complex[Array, "..."]
    dominant_period: Float[Array, "..."]
    dominant_damping: Float[Array, "..."]
    lateral_period: Float[Array, "..."]
    stable: Array


def _linearize_one(system: System) -> Linearization:
    from ._state import glide_state

    y0 = glide_state(system)
    jac_full = jax.jacfwd(lambda y: vector_field(0.0, y, system))(y0)
    x0 = _glide_reduced(system)
    jac = jax.jacfwd(lambda x: _reduced_field(x, system))(x0)
    lon = jnp.asarray(LONGITUDINAL)
    lat = jnp.asarray(LATERAL)
    A_lon = jac[lon][:, lon]
    A_lat = jac[lat][:, lat]
    coupling = jnp.maximum(jnp.max(jnp.abs(jac[lon][:, lat])), jnp.max(jnp.abs(jac[lat][:, lon])))
    lam_lon = _sort_eigs(jnp.linalg.eigvals(A_lon))
    lam_lat = _sort_eigs(jnp.linalg.eigvals(A_lat))
    dom, period, damping = _dominant(lam_lon)
    om = jnp.max(jnp.abs(lam_lat.imag))
    lat_period = jnp.where(om > 0, 2.0 * jnp.pi / jnp.where(om > 0, om, 1.0), jnp.inf)
    return Linearization(
        jacobian_full=jac_full,
        jacobian=jac,
        longitudinal=A_lon,
        lateral=A_lat,
        coupling=coupling,
        longitudinal_eigenvalues=lam_lon,
        lateral_eigenvalues=lam_lat,
        dominant=dom,
        dominant_period=period,
        dominant_damping=damping,
        lateral_period=lat_period,
        stable=jnp.all(lam_lon.real < 0),
    )


def linearize(system: System) -> Linearization:
    """Linearise the nonlinear model about its glide point (Eq. 10) by autodiff.

    Arguments:
        system: a System, possibly batched (any leading batch shape).

    Returns:
        A `Linearization` whose fields carry the system's batch shape.

    The Jacobian is `jax.jacfwd` of `vector_field` (no closed form is used),
    so it checks the hand-derived quartic (Eq. 18) independently. Batches are
    one `jax.vmap`. Jittable and differentiable (eigenvalue derivatives
    exist away from repeated roots).

    Example:
        >>> lin = parajax.linearize(parajax.presets.white_wolf())
        >>> float(lin.dominant_period)  # about 13.0
    """
    shape = tree_batch_shape(system)
    if shape == ():
        return _linearize_jit(system)
    flat = flatten_batch(system, shape)
    out = _linearize_vmap(flat)
    return unflatten_batch(out, shape)


# Compiled once per shape: op-by-op dispatch of jacfwd is ~100x slower.
_linearize_jit = eqx.filter_jit(_linearize_one)
_linearize_vmap = eqx.filter_jit(jax.vmap(_linearize_one))
