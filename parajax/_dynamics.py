"""The equations of motion: Eqs. 5 with the kinematics of Eqs. 2-3.

`vector_field(t, y, system)` is pure and jittable, for one member (y of
shape (12,), scalar system leaves); batches go through `jax.vmap` (see
`simulate`).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

from ._state import QUAT, P, Q, U, V, W, canopy_kinematics
from ._system import System

__all__ = ["vector_field"]


def vector_field(t, y: Float[Array, " 12"], system: System) -> Float[Array, " 12"]:
    """d y / d t* for the five-degree-of-freedom model.

    Dynamics (Eqs. 5, dimensionless time t* = V0 t / L):

        du/dt* = -F_x/(2k) - C_T0/(2k) sin(theta) - q w
        dv/dt* = -F_y/(2k) + C_T0/(2k) cos(theta) sin(phi) + p w
        dw/dt* = -C_T Vc^2/(2k) + C_T0/(2k) cos(theta) cos(phi) - p v + q u
        dp/dt* = -F_y/(2i(1+r_c)) - C_T0 r_ch/(2i(1+r_c)) cos(theta) sin(phi)
        dq/dt* = +F_x/(2i(1+r_c)) - C_T0 r_ch/(2i(1+r_c)) sin(theta)

    with F_(x,y) = C_N Vc^2 (u_c, v_c)/sqrt(Vc^2 - w^2) = (C_N/sin alpha) Vc (u_c, v_c).
    The gravity direction (-sin theta, cos theta sin phi, cos theta cos phi)
    is the third row of the body->earth rotation, read off the quaternion,
    so no Euler angle (and no tan theta) is ever formed.

    Kinematics: d(quat)/dt* = 1/2 quat (x) (0, p, q, 0) (Eq. 2 without its
    theta = 90 deg singularity) and d(x1, y1, z1)/dt* = R (u, v, w) (Eq. 3).
    """
    aero = system.aero
    k, i, r_c, r_ch, C_T0 = system.k, system.i, system.r_c, system.r_ch, system.C_T0
    u, v, w, p, q = y[U], y[V], y[W], y[P], y[Q]
    quat = y[QUAT]
    # Normalising here makes the dynamics independent of any drift in |quat|.
    q0, q1, q2, q3 = quat / jnp.sqrt(jnp.sum(quat**2))

    # Gravity direction in body axes = earth z1 resolved in body axes.
    gx = 2.0 * (q1 * q3 - q0 * q2)  # -sin(theta)
    gy = 2.0 * (q2 * q3 + q0 * q1)  # cos(theta) sin(phi)
    gz = 1.0 - 2.0 * (q1**2 + q2**2)  # cos(theta) cos(phi)

    u_c, v_c, _, Vc, alpha = canopy_kinematics(y, r_c)
    g = aero.cn_over_sin(alpha)
    F_x = g * Vc * u_c
    F_y = g * Vc * v_c
    C_T = C_T0 + aero.delta_C_T(alpha)

    two_k = 2.0 * k
    two_i = 2.0 * i * (1.0 + r_c)
    grav = C_T0 / two_k
    pend = C_T0 * r_ch / two_i

    du = -F_x / two_k + grav * gx - q * w
    dv = -F_y / two_k + grav * gy + p * w
    dw = -C_T * Vc**2 / two_k + grav * gz - p * v + q * u
    dp = -F_y / two_i - pend * gy
    dq = F_x / two_i + pend * gx

    # Quaternion kinematics, omega_body = (p, q, 0).
    dq0 = 0.5 * (-q1 * p - q2 * q)
    dq1 = 0.5 * (q0 * p - q3 * q)
    dq2 = 0.5 * (q0 * q + q3 * p)
    dq3 = 0.5 * (q1 * q - q2 * p)

    # Earth-axis position rates (Eq. 3): R (u, v, w).
    dx = (1 - 2 * (q2**2 + q3**2)) * u + 2 * (q1 * q2 - q0 * q3) * v + 2 * (q1 * q3 + q0 * q2) * w
    dy = 2 * (q1 * q2 + q0 * q3) * u + (1 - 2 * (q1**2 + q3**2)) * v + 2 * (q2 * q3 - q0 * q1) * w
    dz = gx * u + gy * v + gz * w
    return jnp.stack([du, dv, dw, dp, dq, dq0, dq1, dq2, dq3, dx, dy, dz])
