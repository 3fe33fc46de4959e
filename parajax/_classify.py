"""Classification of the final motion of a trajectory.

The motions of the paper's large-disturbance studies, each recognised by a
test of its own over the *late window* (the last `late_fraction` of the time
each member reached):

* ``glide``: decayed to the steady glide of Eq. 10: beta and |alpha - alpha0|
  below ``glide_tol`` (at +alpha0, or at -alpha0, i.e. gliding the other way,
  reported by ``glide_sign``);
* ``pitching_oscillation``: a sustained planar oscillation of theta (Figs.
  6-7): pitch amplitude above ``pitch_floor``, the same in both halves of the
  window, phi amplitude below ``glide_tol`` and beta no larger than the pitch
  swing itself;
* ``coning``: steady vertical coning (Figs. 8-9, Eqs. 33-38): beta, alpha
  and gamma-dot constant, beta above ``glide_tol``, the axis rotating about
  the vertical;
* ``tumbling``: the canopy left the aero model's valid alpha range, or the
  state diverged;
* ``failed``: the solver gave up (step budget, step-size failure);
* ``unsettled``: the run ended before the motion met any of the tests above
  (a glide still decaying, a coning or an oscillation still building up).
  Its measures are reported as for any other class; `simulate_until_settled`
  extends such runs.

All reductions are masked `jnp` operations, so `classify` is jittable and
works on any batch shape. The codes are stable: stored sweeps keep their
meaning (``unsettled`` was appended after ``failed``).
"""

from __future__ import annotations

import enum
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from ._simulate import Trajectory
from ._solve import Result

__all__ = ["Motion", "MotionSummary", "classify", "simulate_until_settled", "SettledRun"]


class Motion(enum.IntEnum):
    """Final-motion class of a trajectory: the `motion` code that `classify` returns."""

    glide = 0
    pitching_oscillation = 1
    coning = 2
    tumbling = 3
    failed = 4
    unsettled = 5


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
        pitch_amplitude_ratio: pitch amplitude over the second half of the
            late window divided by that over the first half (1 for a
            sustained oscillation; below 1 while decaying, above while
            growing).
        coning_rate_range: late max - min of gamma-dot.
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
    pitch_amplitude_ratio: Float[Array, "..."]
    coning_rate_range: Float[Array, "..."]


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
    pitch_floor: float = math.radians(2.0),
    sustain_tol: float = 0.1,
) -> MotionSummary:
    """Classify the final motion of every member of `traj`.

    Arguments:
        traj: output of `simulate` or `simulate_ensemble`.
        late_fraction: fraction of each member's reached time span that forms
            the late window.
        glide_tol: a glide has beta and |alpha - alpha0| below this over the
            whole late window (default 2 deg); a pitching oscillation has its
            phi amplitude below it (planar).
        steady_tol: coning has beta and alpha constant to within this
            (max - min, default 0.5 deg), with beta > glide_tol, and gamma-dot
            constant to within `sustain_tol` of its mean.
        pitch_floor: smallest pitch amplitude of a pitching oscillation
            (default 2 deg).
        sustain_tol: a pitching oscillation has the same amplitude in both
            halves of the late window to within this fraction (default 10 %).

    Returns:
        a `MotionSummary`; a member that meets no test is `Motion.unsettled`.
    """
    ts = traj.ts
    t0 = ts[0]
    t_end = traj.t_end[..., None]
    t_lo = t_end - late_fraction * (t_end - t0)
    window = traj.valid & (ts >= t_lo)
    t_mid = 0.5 * (t_lo + t_end)
    first = window & (ts < t_mid)
    second = window & (ts >= t_mid)

    def wmax(x, w=window):
        return jnp.max(jnp.where(w, x, -jnp.inf), axis=-1)

    def wmin(x, w=window):
        return jnp.min(jnp.where(w, x, jnp.inf), axis=-1)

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
    gd = _axis_azimuth_rate(traj)
    gdot = wmean(gd)
    gdot_range = wmax(gd) - wmin(gd)
    pitch_amp = 0.5 * (wmax(theta) - wmin(theta))
    lat_amp = 0.5 * (wmax(phi) - wmin(phi))
    amp1 = 0.5 * (wmax(theta, first) - wmin(theta, first))
    amp2 = 0.5 * (wmax(theta, second) - wmin(theta, second))
    # amp1 > 0 whenever the window holds two distinct samples; a tiny floor
    # keeps the ratio finite for an exactly steady theta
    ratio = amp2 / jnp.maximum(amp1, 1e-300)

    is_glide = (b_max < glide_tol) & (jnp.maximum(a_max - a0, a0 - a_min) < glide_tol)
    is_cone = (
        (b_min > glide_tol)
        & (b_max - b_min < steady_tol)
        & (a_max - a_min < steady_tol)
        & (jnp.abs(gdot) > 1e-4)
        & (gdot_range <= sustain_tol * jnp.abs(gdot))
    )
    is_pitch = (
        (pitch_amp > pitch_floor)
        & (jnp.abs(ratio - 1.0) <= sustain_tol)
        & (lat_amp < glide_tol)
        & (b_max <= pitch_amp + glide_tol)
    )
    # the tests are mutually exclusive (beta < glide_tol in a glide, beta
    # steady in coning, beta swinging with theta in a pitching oscillation);
    # the order only fixes which name a borderline member gets
    motion = jnp.full(traj.result.shape, Motion.unsettled)
    motion = jnp.where(is_pitch, Motion.pitching_oscillation, motion)
    motion = jnp.where(is_cone, Motion.coning, motion)
    motion = jnp.where(is_glide, Motion.glide, motion)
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
        pitch_amplitude=clean(pitch_amp),
        lateral_amplitude=clean(lat_amp),
        coning_angle=clean(wmean(beta)),
        coning_angle_range=clean(b_max - b_min),
        coning_rate=clean(gdot),
        alpha_min=clean(a_min),
        alpha_max=clean(a_max),
        result=res,
        pitch_amplitude_ratio=clean(ratio),
        coning_rate_range=clean(gdot_range),
    )


class SettledRun(eqx.Module):
    """Result of `simulate_until_settled` (arrays over the broadcast batch shape).

    Fields:
        summary: the `MotionSummary` read over each member's last late window.
        t_settled: the horizon t* at which each member was first classified
            as something other than `Motion.unsettled`; NaN where it was
            still unsettled at `max_t1`.
        t1: the horizon of each member's last run (t_settled, or max_t1).
        t_end: the time each member reached in its last run (t1, or less
            where the solve stopped early: tumbling, failed).
        late_ts: (..., n_late) save times of each member's last late window.
        late_state: (..., n_late, 12) raw states at those times (+inf after
            a member stopped early).
        num_steps: solver steps over all the runs of each member.
    """

    summary: MotionSummary
    t_settled: Float[Array, "..."]
    t1: Float[Array, "..."]
    t_end: Float[Array, "..."]
    late_ts: Float[Array, "... n"]
    late_state: Float[Array, "... n 12"]
    num_steps: Int[Array, "..."]


def _take(tree, idx):
    arrays, static = eqx.partition(tree, eqx.is_array)
    return eqx.combine(jax.tree_util.tree_map(lambda x: x[idx], arrays), static)


def simulate_until_settled(
    system,
    y0,
    t1: float,
    *,
    max_t1: float,
    late_fraction: float = 0.25,
    n_late: int = 121,
    growth: float = 2.0,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 200_000,
    devices: int | None = None,
    **classify_kwargs,
) -> SettledRun:
    """Integrate to `t1`, classify, and extend the members still `unsettled`.

    Every member is integrated to `t1` (on `simulate_ensemble`, saving only
    the late window [(1 - late_fraction) t1, t1]) and classified. The members
    whose motion meets no test are continued from their final state to
    `growth` times the horizon (at most `max_t1`) and classified again over
    the new late window, until every member has settled or reached `max_t1`.
    Only the unsettled members are integrated again, in one batch per
    extension. The system is autonomous, so continuing from the state at t*
    gives the same trajectory as a single longer run.

    Arguments:
        system, y0: as `simulate` (batch axes broadcast together).
        t1: first horizon t*.
        max_t1: largest horizon (>= t1).
        late_fraction, n_late: the late window and its number of save times.
        growth: horizon factor per extension (> 1).
        rtol, atol, max_steps, devices: as `simulate_ensemble` (max_steps per
            run).
        classify_kwargs: glide_tol, steady_tol, pitch_floor, sustain_tol of
            `classify`.

    Returns:
        a `SettledRun` with the batch shape of the broadcast inputs.

    Example:
        >>> run = simulate_until_settled(system, y0, 600.0, max_t1=4800.0)
        >>> Motion(int(run.summary.motion)), float(run.t_settled)
    """
    from ._batch import flatten_batch, tree_batch_shape, unflatten_batch
    from ._ensemble import simulate_ensemble

    t1 = float(t1)
    max_t1 = float(max_t1)
    if not (math.isfinite(t1) and t1 > 0):
        raise ValueError(f"t1 must be a positive number, got {t1}")
    if not (math.isfinite(max_t1) and max_t1 >= t1):
        raise ValueError(f"max_t1 must be a number >= t1 = {t1:g}, got {max_t1}")
    if not (0.0 < late_fraction <= 1.0):
        raise ValueError(f"late_fraction must be in (0, 1], got {late_fraction}")
    if not (math.isfinite(growth) and growth > 1.0):
        raise ValueError(f"growth must be a number > 1, got {growth}")
    if int(n_late) < 4:
        raise ValueError(f"n_late must be >= 4, got {n_late}")
    y0 = jnp.asarray(y0, dtype=float)
    shape = tuple(np.broadcast_shapes(tree_batch_shape(system), y0.shape[:-1]))
    n = int(np.prod(shape)) if shape else 1
    sys_flat = flatten_batch(system, (n,))
    y_flat = np.asarray(jnp.broadcast_to(y0, shape + (y0.shape[-1],)).reshape(n, -1))

    def run(idx, t_start, y_start, horizon):
        ts = np.linspace(horizon * (1.0 - late_fraction), horizon, int(n_late))
        traj = simulate_ensemble(
            _take(sys_flat, idx),
            y_start,
            horizon,
            t0=t_start,
            ts=ts,
            rtol=rtol,
            atol=atol,
            max_steps=max_steps,
            devices=devices,
        )
        summ = classify(traj, late_fraction=1.0, **classify_kwargs)
        return traj, summ

    idx = np.arange(n)
    horizon = t1
    traj, summ = run(idx, 0.0, y_flat, horizon)
    fields = {k: np.array(v) for k, v in vars(summ).items()}
    late_ts = np.tile(np.asarray(traj.ts), (n, 1))
    late_state = np.array(traj.state)
    num_steps = np.array(traj.num_steps)
    t_end = np.array(traj.t_end)
    horizons = np.full(n, horizon)
    while horizon < max_t1:
        todo = np.flatnonzero(fields["motion"] == Motion.unsettled)
        if todo.size == 0:
            break
        new = min(growth * horizon, max_t1)
        if new * (1.0 - late_fraction) >= horizon:
            # the new late window starts after the old horizon: continue
            # from the last saved state (ts[-1] == horizon)
            t_start, y_start = horizon, late_state[todo, -1, :]
        else:
            t_start, y_start = 0.0, y_flat[todo]
            num_steps[todo] = 0
        traj, summ = run(todo, t_start, y_start, new)
        for k, v in vars(summ).items():
            fields[k][todo] = np.asarray(v)
        late_ts[todo] = np.asarray(traj.ts)
        late_state[todo] = np.asarray(traj.state)
        num_steps[todo] += np.asarray(traj.num_steps)
        t_end[todo] = np.asarray(traj.t_end)
        horizons[todo] = new
        horizon = new
    settled = fields["motion"] != Motion.unsettled
    t_settled = np.where(settled, horizons, np.nan)
    out = SettledRun(
        summary=MotionSummary(**{k: jnp.asarray(v) for k, v in fields.items()}),
        t_settled=jnp.asarray(t_settled),
        t1=jnp.asarray(horizons),
        t_end=jnp.asarray(t_end),
        late_ts=jnp.asarray(late_ts),
        late_state=jnp.asarray(late_state),
        num_steps=jnp.asarray(num_steps),
    )
    return unflatten_batch(out, shape)
