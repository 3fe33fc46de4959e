"""Vector fields on a structure-of-arrays state (12, lanes): the library's
`vector_field` vmapped over lanes, and a constant-folded one for
`PolynomialAero` (measured in benchmarks/README.md)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .._aero import PolynomialAero
from .._atan import atan2_nonneg
from .._dynamics import vector_field

__all__ = ["generic_vf", "make_vf", "poly_vf"]


def generic_vf(system, axes):
    """Any System/aero: the library's `vector_field`, vmapped over lanes."""
    f = jax.vmap(vector_field, in_axes=(None, 1, axes), out_axes=1)
    return lambda y: f(0.0, y, system)


def poly_vf(system):
    """Eqs. 5 (quaternion attitude, as `vector_field`) specialised to the
    polynomial curves of Eq. 32, with every per-system constant folded once
    and the trig of alpha reduced to one arctan2: sin(alpha) = c/Vc where
    c = sqrt(u_c^2 + v_c^2), so C_N/sin(alpha) = C_Na (alpha/alpha0 - 1) alpha Vc / c.
    Same equations, fewer operations; checked against `vector_field` in
    tests/test_ensemble.py."""
    aero = system.aero
    k, i, r_c, r_ch, C_T0 = system.k, system.i, system.r_c, system.r_ch, system.C_T0
    a0, C_Na, C_Ta = aero.alpha0, aero.C_Na, aero.C_Ta
    inv2k = 0.5 / k
    inv2i = 0.5 / (i * (1.0 + r_c))
    grav = C_T0 * inv2k
    pend = C_T0 * r_ch * inv2i
    s = 1.0 / (1.0 + r_c)
    inv_a0 = 1.0 / a0
    ct_a = 0.5 * C_Ta * a0  # delta_C_T = ct_a ((alpha/alpha0)^2 - 1)

    def f(y):
        u, v, w, p, q, e0, e1, e2, e3 = (y[j] for j in range(9))
        # 1/sqrt rather than rsqrt: faster on CPU (benchmarks/README.md)
        nrm = 1.0 / jnp.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
        q0, q1, q2, q3 = e0 * nrm, e1 * nrm, e2 * nrm, e3 * nrm
        gx = 2.0 * (q1 * q3 - q0 * q2)
        gy = 2.0 * (q2 * q3 + q0 * q1)
        gz = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
        u_c = u - q * s
        v_c = v + p * s
        c2 = u_c * u_c + v_c * v_c
        # branch-free |cross-flow| (see `canopy_kinematics`: a double-where
        # here is unsafe under XLA's recomputation inside fused kernels)
        c = jnp.sqrt(c2 + jnp.finfo(jnp.result_type(c2)).tiny)
        V2 = w * w + c2
        alpha = atan2_nonneg(c, w)
        x = alpha * inv_a0
        # (C_N/sin alpha) Vc = C_Na (x - 1) (alpha/c) Vc^2. As c -> 0 (w > 0),
        # alpha/c -> 1/w, which the tiny c above reproduces; the value there
        # matters little anyway, since the cross-flow (u_c, v_c) that
        # multiplies it is zero.
        a_over_c = alpha / c
        gV = C_Na * (x - 1.0) * a_over_c * V2
        F_x = gV * u_c
        F_y = gV * v_c
        C_T = C_T0 + ct_a * (x * x - 1.0)
        du = -F_x * inv2k + grav * gx - q * w
        dv = -F_y * inv2k + grav * gy + p * w
        dw = -C_T * V2 * inv2k + grav * gz - p * v + q * u
        dp = -F_y * inv2i - pend * gy
        dq = F_x * inv2i + pend * gx
        dq0 = 0.5 * (-q1 * p - q2 * q)
        dq1 = 0.5 * (q0 * p - q3 * q)
        dq2 = 0.5 * (q0 * q + q3 * p)
        dq3 = 0.5 * (q1 * q - q2 * p)
        dx = (
            (1 - 2 * (q2 * q2 + q3 * q3)) * u
            + 2 * (q1 * q2 - q0 * q3) * v
            + 2 * (q1 * q3 + q0 * q2) * w
        )
        dy = (
            2 * (q1 * q2 + q0 * q3) * u
            + (1 - 2 * (q1 * q1 + q3 * q3)) * v
            + 2 * (q2 * q3 - q0 * q1) * w
        )
        dz = gx * u + gy * v + gz * w
        return jnp.stack([du, dv, dw, dp, dq, dq0, dq1, dq2, dq3, dx, dy, dz])

    return f


def make_vf(system, axes, fast):
    if fast and type(system.aero) is PolynomialAero:
        return poly_vf(system)
    return generic_vf(system, axes)
