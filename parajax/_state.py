"""State layout, attitude conversions, the glide state and disturbances.

State vector (12 components, all dimensionless, Eq. 4):

    index  name  meaning
    0-2    u v w   body-axis velocity of the system centroid / V0
    3-4    p q     body-axis roll/pitch rates * L / V0 (no spin about the
                   symmetry axis, assumption 3)
    5-8    quat    attitude quaternion (scalar first), body -> earth
    9-11   x y z   earth-axis position of the system centroid / L
                   (x1, y1, z1 of Eq. 3; z1 points down)

Attitude is integrated as a quaternion rather than the Euler angles of
Eq. 2, whose d(phi)/dt and d(psi)/dt carry tan(theta) and sec(theta) and blow
up at theta = +-90 deg (a tumbling canopy passes through vertical). The
quaternion follows exactly the same rotation (omega_body = (P, Q, 0)); Euler
angles (psi, theta, phi), in the order of the paper (psi about z1, theta
about y2, phi about x3), are derived from it for output.

Sign convention (body axes, Fig. 1): z is the canopy symmetry axis pointing
from canopy to payload (down in the glide), x lies in the glide plane,
pointing the way the system glides. theta > 0 pitches the x axis up,
phi > 0 rolls the y axis down.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._equations import jax_equations
from ._system import System
from ._validate import check_finite

N_STATE = 12
U, V, W, P, Q = 0, 1, 2, 3, 4
QUAT = slice(5, 9)
POS = slice(9, 12)

__all__ = [
    "N_STATE",
    "glide_state",
    "disturb",
    "euler_to_quat",
    "quat_to_euler",
    "quat_to_dcm",
]


def euler_to_quat(psi: ArrayLike, theta: ArrayLike, phi: ArrayLike) -> Float[Array, "... 4"]:
    """Quaternion (scalar first) of the rotation Rz(psi) Ry(theta) Rx(phi)."""
    psi, theta, phi = (jnp.asarray(a, dtype=float) for a in (psi, theta, phi))
    cy, sy = jnp.cos(psi / 2), jnp.sin(psi / 2)
    cp, sp = jnp.cos(theta / 2), jnp.sin(theta / 2)
    cr, sr = jnp.cos(phi / 2), jnp.sin(phi / 2)
    q0 = cr * cp * cy + sr * sp * sy
    q1 = sr * cp * cy - cr * sp * sy
    q2 = cr * sp * cy + sr * cp * sy
    q3 = cr * cp * sy - sr * sp * cy
    return jnp.stack(jnp.broadcast_arrays(q0, q1, q2, q3), axis=-1)


def quat_to_dcm(quat: Float[ArrayLike, "... 4"]) -> Float[Array, "... 3 3"]:
    """Body -> earth rotation matrix R (v_earth = R v_body) of a (normalised) quaternion."""
    q = quat / jnp.linalg.norm(quat, axis=-1, keepdims=True)
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = jnp.stack(
        [
            jnp.stack(
                [1 - 2 * (q2**2 + q3**2), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
                -1,
            ),
            jnp.stack(
                [2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1**2 + q3**2), 2 * (q2 * q3 - q0 * q1)],
                -1,
            ),
            jnp.stack(
                [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1**2 + q2**2)],
                -1,
            ),
        ],
        -2,
    )
    return r


def quat_to_euler(quat: Float[ArrayLike, "... 4"]):
    """(psi, theta, phi) of a quaternion, theta in [-pi/2, pi/2]."""
    q = quat / jnp.linalg.norm(quat, axis=-1, keepdims=True)
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    s = jnp.clip(2 * (q0 * q2 - q3 * q1), -1.0, 1.0)
    theta = jnp.arcsin(s)
    phi = jnp.arctan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1**2 + q2**2))
    psi = jnp.arctan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2**2 + q3**2))
    return psi, theta, phi


def glide_state(system: System) -> Float[Array, "... 12"]:
    """The steady glide of Eq. 10: u = sin(alpha0), w = cos(alpha0), all else 0.

    Broadcasts over the system's batch shape. Raises ValueError for a
    concrete non-finite alpha0 (a traced one is data).
    """
    check_finite("glide_state: alpha0", system.aero.alpha0)
    a0 = jnp.broadcast_to(system.aero.alpha0, system.batch_shape)
    z = jnp.zeros_like(a0)
    one = jnp.ones_like(a0)
    return jnp.stack([jnp.sin(a0), z, jnp.cos(a0), z, z, one, z, z, z, z, z, z], axis=-1)


def disturb(
    system: System,
    pitch: ArrayLike = 0.0,
    lateral: ArrayLike = 0.0,
    *,
    p: ArrayLike = 0.0,
    q: ArrayLike = 0.0,
    psi: ArrayLike = 0.0,
) -> Float[Array, "... 12"]:
    """A glide disturbed in attitude (and optionally in rate).

    The attitude is set to theta = `pitch`, phi = `lateral`, psi = `psi`
    (radians) while the earth-axis velocity of the system centroid stays the
    glide velocity (sin alpha0, 0, cos alpha0): the body-axis velocities are
    that vector resolved in the new body axes. Rates default to zero.

    Sign convention: in the glide plane the canopy angle of attack becomes
    alpha = alpha0 - pitch at t* = 0. So a positive pitch (+20 deg on the
    basic system, alpha0 = 25 deg) swings the axis towards the velocity and
    drops alpha to 5 deg, onto the unstable hump of C_N between 0 and alpha0;
    a negative pitch (-20 deg) raises alpha to 45 deg, on the restoring side.
    A lateral displacement phi tilts the axis out of the glide plane.

    Arguments broadcast against each other and against the system's batch
    shape. Returns the (..., 12) state. Any angle and rate is accepted (a
    pitch or lateral beyond the aero model's alpha range starts outside it:
    `simulate` then stops at t* = 0 with `Result.left_alpha_range`).

    Raises ValueError naming the argument for a concrete non-finite value;
    traced values (under jit, vmap, grad) are data and are not checked.
    """
    pitch, lateral, p, q, psi = (jnp.asarray(a, dtype=float) for a in (pitch, lateral, p, q, psi))
    for name, x in (("pitch", pitch), ("lateral", lateral), ("p", p), ("q", q), ("psi", psi)):
        check_finite(f"disturb: {name}", x)
    check_finite("disturb: alpha0", system.aero.alpha0)
    shape = jnp.broadcast_shapes(
        system.batch_shape, pitch.shape, lateral.shape, p.shape, q.shape, psi.shape
    )
    a0 = jnp.broadcast_to(system.aero.alpha0, shape)
    quat = euler_to_quat(
        jnp.broadcast_to(psi, shape),
        jnp.broadcast_to(pitch, shape),
        jnp.broadcast_to(lateral, shape),
    )
    R = quat_to_dcm(quat)
    v_earth = jnp.stack([jnp.sin(a0), jnp.zeros_like(a0), jnp.cos(a0)], -1)
    # body velocity = R^T v_earth
    v_body = jnp.einsum("...ji,...j->...i", R, v_earth)
    p = jnp.broadcast_to(p, shape)
    q = jnp.broadcast_to(q, shape)
    zeros3 = jnp.zeros(shape + (3,))
    return jnp.concatenate([v_body, p[..., None], q[..., None], quat, zeros3], axis=-1)


def canopy_kinematics(y: Float[ArrayLike, "... 12"], r_c: ArrayLike):
    """Canopy-centroid velocity quantities (Eqs. 8-9).

    Returns (u_c, v_c, w, Vc, alpha), where u_c = u - q/(1+r_c) and
    v_c = v + p/(1+r_c) are the cross-flow components.
    """
    y = jnp.asarray(y)
    s = 1.0 / (1.0 + jnp.asarray(r_c))
    w = y[..., W]
    eq = jax_equations()
    u_c, v_c, _, _, Vc, alpha = eq.canopy(y[..., U], y[..., V], w, y[..., P], y[..., Q], s)
    return u_c, v_c, w, Vc, alpha
