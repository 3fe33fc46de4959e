"""The lane kernel: Tsit5 with diffrax's PIDController rule (constants from
`parajax._solve`) on W lanes of a (12, W) state, every lane stepping
independently inside one vectorised while loop (benchmarks/README.md)."""

from __future__ import annotations

import functools

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from .._solve import (
    ERROR_ORDER,
    FACTOR_MAX,
    FACTOR_MIN,
    SAFETY,
    Result,
    alpha_out_of_range,
    diverged,
    initial_step,
)
from .._state import N_STATE
from .vector_fields import make_vf

__all__ = ["integrate_lanes"]

_RUNNING = -1

# Tsit5 tableau (Tsitouras 2011), taken from diffrax so both paths use the
# very same coefficients.
_TAB = diffrax.Tsit5.tableau
_A = [np.asarray(a, dtype=float) for a in _TAB.a_lower]
_B = np.asarray(_TAB.b_sol, dtype=float)
_E = np.asarray(_TAB.b_error, dtype=float)
_SAFETY, _FMIN, _FMAX, _ERR_ORDER = SAFETY, FACTOR_MIN, FACTOR_MAX, ERROR_ORDER


def _events(y, system):
    """(alpha out of range, diverged) per lane after an accepted step."""
    return alpha_out_of_range(y, system), diverged(y)


def _wsum(c, K):
    # A (7,) x (7, 12, W) contraction; measured 20x faster on CPU than the
    # same sum written elementwise with traced coefficients.
    return jnp.tensordot(c, K, axes=1)


def integrate_lanes(system, y0, ts, t0, t1, rtol, atol, dt0, max_steps, *, axes, fast, final_only):
    """Integrate W lanes; y0 (12, W); ts (S,) strictly increasing, in [t0, t1].

    Returns (out (S, 12, W), code (W,), nsteps (W,), t_stop (W,)), t_stop
    being the time each lane reached (its last accepted step)."""
    dtype = y0.dtype
    W = y0.shape[1]
    S = ts.shape[0]
    vf = make_vf(system, axes, fast)
    # Python-float coefficients: weak-typed, so they keep the state's dtype.
    A = [[float(x) for x in a] for a in _A]
    B_arr = jnp.asarray(np.append(_B[:6], 0.0), dtype)
    E_arr = jnp.asarray(_E, dtype)

    t = jnp.full((W,), t0, dtype)
    f0 = vf(y0)
    out = jnp.full((S, N_STATE, W), jnp.inf, dtype)
    # a save time equal to t0 is the initial state
    j = jnp.where(ts[0] <= t0, 1, 0) * jnp.ones((W,), jnp.int32)
    out = out.at[0].set(jnp.where(ts[0] <= t0, y0, out[0]))
    if dt0 is None:
        dt = initial_step(vf, y0, f0, rtol, atol).astype(dtype)
    else:
        dt = jnp.full((W,), dt0, dtype)
    # As diffrax's Event, the stopping conditions are tested at t0 too: such a
    # member takes no step; like in `simulate`, a save time at t0 still holds
    # its (finite) initial state. A non-finite vector field at y0 (a zero
    # quaternion) is divergence, as in `simulate`.
    alpha0_hit, div0_hit = _events(y0, system)
    div0_hit = div0_hit | ~jnp.all(jnp.isfinite(f0), axis=0)
    code = jnp.where(
        div0_hit, Result.diverged, jnp.where(alpha0_hit, Result.left_alpha_range, _RUNNING)
    ).astype(jnp.int32)
    y0_finite = jnp.all(jnp.isfinite(y0), axis=0)
    out = out.at[0].set(jnp.where(((code == _RUNNING) | y0_finite)[None], out[0], jnp.inf))
    nsteps = jnp.zeros((W,), jnp.int32)
    lanes = jnp.arange(W)

    def cond(c):
        return jnp.any(c[5] == _RUNNING)

    def body(c):
        t, dt, y, f, j, code, nsteps, out = c
        run = code == _RUNNING
        target = jnp.where(j < S, ts[jnp.minimum(j, S - 1)], t1)
        clip = t + dt >= target
        h = jnp.where(run, jnp.where(clip, target - t, dt), 0.0)
        # Stages in a loop: the vector field is traced once, which keeps the
        # compiled program (and its compile time) small. Stage m's sum is
        # written out with its m nonzero coefficients, chosen by lax.switch:
        # it reads only the stages it needs (a dense tensordot reads all 7).
        K = jnp.zeros((7,) + y.shape, dtype).at[0].set(f)

        def _row(mm, K):
            return sum(A[mm - 1][jj] * K[jj] for jj in range(mm) if A[mm - 1][jj] != 0)

        branches = [functools.partial(_row, mm) for mm in range(1, 7)]

        def stage(m, K):
            yi = y + h * jax.lax.switch(m - 1, branches, K)
            return K.at[m].set(vf(yi))

        K = jax.lax.fori_loop(1, 7, stage, K)
        # Tsit5 is FSAL: the last stage is evaluated at the new state.
        y1 = y + h * _wsum(B_arr, K)
        yerr = h * _wsum(E_arr, K)
        k_last = K[6]
        finite = jnp.all(jnp.isfinite(y1), axis=0)
        ysafe = jnp.where(finite, y1, y)
        sc = atol + rtol * jnp.maximum(jnp.abs(y), jnp.abs(ysafe))
        err = jnp.sqrt(jnp.mean((yerr / sc) ** 2, axis=0))
        # a non-finite error (a NaN stage from a finite y1) is a rejection
        # that shrinks the step, like a non-finite candidate
        finite = finite & jnp.isfinite(err)
        err = jnp.where(finite, err, jnp.inf)
        keep = (err < 1.0) & run
        # err^(-1/5) as exp(-log(err)/5): XLA's exp is vectorised, pow is a
        # scalar libm call (benchmarks/README.md).
        inv_root = jnp.where(err > 0, jnp.exp(jnp.log(err) * (-1.0 / _ERR_ORDER)), jnp.inf)
        factor = jnp.clip(
            _SAFETY * inv_root,
            jnp.where(keep, 1.0, _FMIN),
            jnp.where(keep, _FMAX, _SAFETY),
        )
        # an unclipped step's size is the controller's base; a clipped step
        # that was accepted keeps the controller's proposal for dt.
        dt_new = jnp.where(keep & clip, jnp.maximum(dt, h * factor), h * factor)
        dt_new = jnp.where(run & jnp.isfinite(dt_new), dt_new, dt)
        t_new = jnp.where(keep, jnp.where(clip, target, t + h), t)
        y_new = jnp.where(keep, y1, y)
        f_new = jnp.where(keep, k_last, f)
        nsteps = nsteps + run.astype(jnp.int32)
        saved = keep & clip & (j < S)
        if not final_only:
            out = out.at[jnp.where(saved, j, S), :, lanes].set(y1.T, mode="drop")
        j = j + saved.astype(jnp.int32)
        alpha_hit, div_hit = _events(y_new, system)
        done_t = keep & (t_new >= t1)
        new_code = jnp.where(
            keep & div_hit,
            Result.diverged,
            jnp.where(
                keep & alpha_hit,
                Result.left_alpha_range,
                jnp.where(done_t, Result.success, _RUNNING),
            ),
        )
        # a non-finite candidate whose step keeps being rejected is divergence
        new_code = jnp.where(run & ~finite & (dt_new < 1e-12), Result.diverged, new_code)
        new_code = jnp.where(
            (new_code == _RUNNING) & (nsteps >= max_steps), Result.max_steps, new_code
        )
        code = jnp.where(run, new_code, code).astype(jnp.int32)
        return t_new, dt_new, y_new, f_new, j, code, nsteps, out

    c = (t, dt, y0, f0, j, code, nsteps, out)
    c = jax.lax.while_loop(cond, body, c)
    out, code, nsteps, t_stop = c[7], c[5], c[6], c[0]
    if final_only:
        # the one save time is t1: the final state of every lane that got there
        out = jnp.where((code == Result.success)[None, None], c[2][None], jnp.inf)
    return out, code, nsteps, t_stop
