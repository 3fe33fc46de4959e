"""Classification of the final motion of a trajectory.

The motions of the paper's large-disturbance studies are:

* ``glide``: back to the steady glide of Eq. 10 (at +alpha0, or at -alpha0,
  i.e. gliding the other way, reported by ``glide_sign``);
* ``pitching_oscillation``: a persisting large-angle oscillation (Figs. 6-7);
* ``coning``: steady vertical coning, beta and alpha constant, the axis
  rotating about the vertical at gamma-dot (Figs. 8-9, Eqs. 33-38);
* ``tumbling``: the canopy left the aero model's valid alpha range, or the
  state diverged;
* ``failed``: the solver gave up (step budget, step-size failure).

Everything is read over the *late window*, the last `late_fraction` of the
time each member reached. All reductions are masked `jnp` operations, so
`classify` is jittable and works on any batch shape.
"""

from __future__ import annotations

import enum
import math

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from ._simulate import Result, Trajectory

__all__ = ["Motion", "MotionSummary", "classify"]


class Motion(enum.IntEnum):
    """Final-motion class of a trajectory: the `motion` code that `classify` returns."""

    glide = 0
    pitching_oscillation = 1
    coning = 2
    tumbling = 3
    failed = 4


class MotionSummary(eqx.Module):
    """Per-member final-motion class and its measures (angles in radians).

    Fields:
        motion: `Motion` code.
        glide_sign: +1 (glide at +alpha0), -1 (at -alpha0: gliding the other
            way along body x), 0 when not a glide.
        pitch_amplitude: (max - min)/2 of theta over the late window.
        lateral_amplitude: (max - min)/2 of phi over the late window.
        coning_angle: late mean of beta (Eq. 33).
        coning_angle_range: late max - min of beta.
        coning_rate: late mean of gamma-dot, the azimuth rate of the
            symmetry axis about the vertical (signed; the sense of rotation
            depends on the disturbance).
        alpha_min, alpha_max: late range of the canopy angle of attack
            (Eq. 8, alpha >= 0).
        result: the trajectory's `Result` code.
    """

    motion: Int[Array, "..."]
    glide_sign: Int[Array, "..."]
    pitch_amplitude: Float[Array, "..."]
    lateral_amplitude: Float[Array, "..."]
    coning_angle: Float[Array, "..."]
    coning_angle_range: Float[Array, "..."]
    coning_rate: Float[Array, "..."]
    alpha_min: Float[Array, "..."]
    alpha_max: Float[Array, "..."]
    result: Int[Array, "..."]


def _axis_azimuth_rate(traj: Trajectory):
    """Instantaneous gamma-dot: d/dt of the azimuth of the body z axis."""
    qn = traj.quat / jnp.linalg.norm(traj.quat, axis=-1, keepdims=True)
    q0, q1, q2, q3 = qn[..., 0], qn[..., 1], qn[..., 2], qn[..., 3]
    # e = R[:, 2], the symmetry axis in earth axes; de/dt = R (q, -p, 0).
    ex = 2 * (q1 * q3 + q0 * q2)
    ey = 2 * (q2 * q3 - q0 * q1)
    R00 = 1 - 2 * (q2**2 + q3**2)
    R01 = 2 * (q1 * q2 - q0 * q3)
    R10 = 2 * (q1 * q2 + q0 * q3)
    R11 = 1 - 2 * (q1**2 + q3**2)
    p, q = traj.p, traj.q
    dex = R00 * q - R01 * p
    dey = R10 * q - R11 * p
    h2 = ex**2 + ey**2
    safe = h2 > 1e-12
    return jnp.where(safe, (ex * dey - ey * dex) / jnp.where(safe, h2, 1.0), 0.0)


# Jitted: run eagerly, the ~60 small array operations below would each be
# compiled on first use for every new batch shape (several seconds of CPU,
# e.g. on every CLI call); one compiled function is cheaper and, unlike the
# eager pieces, lands in the persistent compilation cache.
@eqx.filter_jit
def classify(
    traj: Trajectory,
    *,
    late_fraction: float = 0.25,
    glide_tol: float = math.radians(2.0),
    steady_tol: float = math.radians(0.5),
) -> MotionSummary:
    """Classify the final motion of every member of `traj`.

    Arguments:
        traj: output of `simulate`.
        late_fraction: fraction of each member's reached time span that forms
            the late window.
        glide_tol: a glide has beta and |alpha - alpha0| below this over the
            whole late window (default 2 deg).
        steady_tol: coning has beta and alpha constant to within this
            (max - min, default 0.5 deg), with beta > glide_tol.
    """
    ts = traj.ts
    t0 = ts[0]
    t_end = traj.t_end[..., None]
    window = traj.valid & (ts >= t_end - late_fraction * (t_end - t0))

    def wmax(x):
        return jnp.max(jnp.where(window, x, -jnp.inf), axis=-1)

    def wmin(x):
        return jnp.min(jnp.where(window, x, jnp.inf), axis=-1)

    def wmean(x):
        cnt = jnp.maximum(jnp.sum(window, axis=-1), 1)
        return jnp.sum(jnp.where(window, x, 0.0), axis=-1) / cnt

    theta, phi = traj.theta, traj.phi
    beta = traj.coning_angle
    alpha = traj.alpha
    a0 = jnp.asarray(traj.system.aero.alpha0)
    a0 = jnp.broadcast_to(a0, traj.result.shape)

    a_min, a_max = wmin(alpha), wmax(alpha)
    b_min, b_max = wmin(beta), wmax(beta)
    gdot = wmean(_axis_azimuth_rate(traj))

    is_glide = (b_max < glide_tol) & (jnp.maximum(a_max - a0, a0 - a_min) < glide_tol)
    is_cone = (
        (b_min > glide_tol)
        & (b_max - b_min < steady_tol)
        & (a_max - a_min < steady_tol)
        & (jnp.abs(gdot) > 1e-4)
    )
    motion = jnp.where(
        is_glide, Motion.glide, jnp.where(is_cone, Motion.coning, Motion.pitching_oscillation)
    )
    res = traj.result
    motion = jnp.where(
        (res == Result.left_alpha_range) | (res == Result.diverged), Motion.tumbling, motion
    )
    motion = jnp.where((res == Result.max_steps) | (res == Result.failed), Motion.failed, motion)
    u_mean = wmean(traj.u)
    glide_sign = jnp.where(motion == Motion.glide, jnp.where(u_mean >= 0, 1, -1), 0)

    nan_if_empty = jnp.any(window, axis=-1)

    def clean(x):
        return jnp.where(nan_if_empty, x, jnp.nan)

    return MotionSummary(
        motion=motion.astype(jnp.int32),
        glide_sign=glide_sign.astype(jnp.int32),
        pitch_amplitude=clean(0.5 * (wmax(theta) - wmin(theta))),
        lateral_amplitude=clean(0.5 * (wmax(phi) - wmin(phi))),
        coning_angle=clean(wmean(beta)),
        coning_angle_range=clean(b_max - b_min),
        coning_rate=clean(gdot),
        alpha_min=clean(a_min),
        alpha_max=clean(a_max),
        result=res,
    )
