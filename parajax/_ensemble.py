"""Fast batched integration of large ensembles.

`simulate_ensemble` has the semantics and return type of `simulate` (one
independent adaptive solve per member, result codes, +inf after a member
stopped) but runs a purpose-built integrator instead of a vmapped
`diffrax.diffeqsolve`:

* Tsit5 (the tableau is read from `diffrax.Tsit5`) with the step-size rule of
  `diffrax.PIDController`'s defaults (an I controller: safety 0.9, error order
  5, factor clipped to [0.2, 10] and never above 0.9 after a rejection, and
  never below 1 after an acceptance; RMS norm of the error scaled by
  atol + rtol max(|y0|, |y1|)), so the step sequence is the one `simulate`
  takes to within roundoff;
* the state is laid out "structure of arrays", (12, lanes), so every
  arithmetic op of a stage is one contiguous vector op over the lanes;
* save times are hit exactly by shortening the step that would cross them
  (no dense interpolation); saving only t1 costs nothing extra;
* the same two stopping events as `simulate` (alpha leaves the aero model's
  range; non-finite or runaway state) are checked after every accepted step;
* a vectorised while loop steps as long as its slowest lane, so the batch is
  cut into chunks, ordered by disturbance size so that members of similar
  cost share a chunk, and each chunk is padded to a power-of-two bucket:
  one compiled function serves every batch size and memory stays bounded
  by the chunk, not the ensemble;
* with several JAX devices (GPUs, or host CPU devices created with
  XLA_FLAGS=--xla_force_host_platform_device_count=2) a chunk is split over
  them with `shard_map`; every device runs its own loop;
* for `PolynomialAero`, a constant-folded vector field whose arctan2 is a
  vectorisable polynomial (XLA's CPU arctan2 is a scalar libm call), and
  stage sums that touch only the stages they need;
* an optional float32 mode (`dtype=jnp.float32`).

Measured speed and accuracy: see benchmarks/README.md.
"""

from __future__ import annotations

import functools
import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from ._aero import PolynomialAero
from ._atan import atan2_nonneg as _atan2_nonneg
from ._batch import core_ndims, tree_batch_shape, unflatten_batch
from ._dynamics import vector_field
from ._simulate import Trajectory
from ._solve import (
    ERROR_ORDER,
    FACTOR_MAX,
    FACTOR_MIN,
    SAFETY,
    Result,
    alpha_out_of_range,
    check_solve_args,
    diverged,
    initial_step,
)
from ._state import N_STATE, QUAT
from ._system import System

__all__ = ["simulate_ensemble", "bucket_size"]

_RUNNING = -1
_UNROLL = False  # unrolled stages: measured slower and 2x the compile time
_MIN_BUCKET = 64
# Kernel variants kept switchable for the A/B measurements in
# benchmarks/README.md ("Techniques, measured"); the defaults are the faster.
_STAGE_SUM = "switch"  # "dot": one (7,) x (7, 12, W) tensordot per stage
_POW_EXPLOG = True  # False: err ** (-1/5) through pow
_CPU_CHUNK = 256  # lanes per device
_ACCEL_CHUNK = 65536

# Tsit5 tableau (Tsitouras 2011), taken from diffrax so both paths use the
# very same coefficients.
_TAB = diffrax.Tsit5.tableau
_A = [np.asarray(a, dtype=float) for a in _TAB.a_lower]
_B = np.asarray(_TAB.b_sol, dtype=float)
_E = np.asarray(_TAB.b_error, dtype=float)
_C = np.asarray(_TAB.c, dtype=float)
# PIDController defaults (I controller) and the error order diffrax uses for
# Tsit5 on an ODE, read from diffrax in `_solve`.
_SAFETY, _FMIN, _FMAX, _ERR_ORDER = SAFETY, FACTOR_MIN, FACTOR_MAX, ERROR_ORDER


def bucket_size(m: int, n_devices: int = 1, chunk_size: int = 4096) -> int:
    """Padded lane count used for a chunk of `m` members.

    The smallest power of two >= m (at least 64 per device), times the device
    count, capped at `chunk_size` rounded up the same way. Every batch size
    therefore reuses one of log2(chunk_size/64) + 1 compiled functions.
    """
    per = max(_MIN_BUCKET, int(2 ** math.ceil(math.log2(max(1, -(-m // n_devices))))))
    cap = max(_MIN_BUCKET, int(2 ** math.ceil(math.log2(max(1, -(-chunk_size // n_devices))))))
    return min(per, cap) * n_devices


# ---------------------------------------------------------------------------
# Vector fields on a (12, lanes) state
# ---------------------------------------------------------------------------


def _generic_vf(system, axes):
    """Any System/aero: the library's `vector_field`, vmapped over lanes."""
    f = jax.vmap(vector_field, in_axes=(None, 1, axes), out_axes=1)
    return lambda y: f(0.0, y, system)


def _poly_vf(system):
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
        # 1/sqrt: rsqrt measured 3.3 ns per element on this CPU, sqrt + divide 2.3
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
        alpha = _atan2_nonneg(c, w)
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


def _make_vf(system, axes, fast):
    if fast and type(system.aero) is PolynomialAero:
        return _poly_vf(system)
    return _generic_vf(system, axes)


# ---------------------------------------------------------------------------
# The kernel: one chunk of lanes, state (12, W)
# ---------------------------------------------------------------------------


def _events(y, system):
    """(alpha out of range, diverged) per lane after an accepted step."""
    return alpha_out_of_range(y, system), diverged(y)


def _wsum(c, K):
    # A (7,) x (7, 12, W) contraction; measured 20x faster on CPU than the
    # same sum written elementwise with traced coefficients.
    return jnp.tensordot(c, K, axes=1)


def _kernel(system, y0, ts, t0, t1, rtol, atol, dt0, max_steps, *, axes, fast, final_only):
    """Integrate W lanes; y0 (12, W); ts (S,) strictly increasing, in [t0, t1].

    Returns (out (S, 12, W), code (W,), nsteps (W,), t_stop (W,)), t_stop
    being the time each lane reached (its last accepted step)."""
    dtype = y0.dtype
    W = y0.shape[1]
    S = ts.shape[0]
    vf = _make_vf(system, axes, fast)
    # Python-float coefficients: weak-typed, so they keep the state's dtype.
    A = [[float(x) for x in a] for a in _A]
    B = [float(x) for x in _B]
    E = [float(x) for x in _E]
    A_pad = np.zeros((7, 7))
    for m, a in enumerate(_A):
        A_pad[m + 1, : a.shape[0]] = a
    A_pad = jnp.asarray(A_pad, dtype)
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
        if _UNROLL:
            ks = [f]
            for a in A:
                yi = y + h * sum(a[m] * ks[m] for m in range(len(ks)) if a[m] != 0)
                ks.append(vf(yi))
            # Tsit5 is FSAL: the last stage is evaluated at the new state.
            y1 = y + h * sum(B[m] * ks[m] for m in range(6))
            yerr = h * sum(E[m] * ks[m] for m in range(7))
            k_last = ks[6]
        else:
            # Stages in a loop: the vector field is traced once, which keeps
            # the compiled program (and its compile time) small.
            K = jnp.zeros((7,) + y.shape, dtype).at[0].set(f)

            if _STAGE_SUM == "switch":
                # Stage m's sum written out with its m nonzero coefficients,
                # chosen by lax.switch: reads only the stages it needs (the
                # dense tensordot reads all 7). Measured 6% less time per
                # lane-iteration (benchmarks/README.md).
                def _row(mm, K):
                    return sum(A[mm - 1][jj] * K[jj] for jj in range(mm) if A[mm - 1][jj] != 0)

                branches = [functools.partial(_row, mm) for mm in range(1, 7)]

                def stage(m, K):
                    yi = y + h * jax.lax.switch(m - 1, branches, K)
                    return K.at[m].set(vf(yi))
            else:

                def stage(m, K):
                    yi = y + h * _wsum(A_pad[m], K)
                    return K.at[m].set(vf(yi))

            K = jax.lax.fori_loop(1, 7, stage, K)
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
        if _POW_EXPLOG:
            # err^(-1/5) as exp(-log(err)/5): XLA's exp is vectorised, pow is a
            # scalar libm call (measured 15 ns per element against 8 ns here).
            inv_root = jnp.where(err > 0, jnp.exp(jnp.log(err) * (-1.0 / _ERR_ORDER)), jnp.inf)
        else:
            inv = jnp.where(err > 0, 1.0 / err, jnp.inf)
            inv_root = inv ** (1.0 / _ERR_ORDER)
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


@functools.lru_cache(maxsize=None)
def _compiled(ndev, axes_def, fast, final_only, static):
    """jit-compiled kernel, optionally shard_mapped over `ndev` devices."""
    axes = jax.tree_util.tree_unflatten(axes_def[0], axes_def[1])

    def run(dyn, y0, ts, t0, t1, rtol, atol, dt0, max_steps):
        system = eqx.combine(dyn, static)
        return _kernel(
            system,
            y0,
            ts,
            t0,
            t1,
            rtol,
            atol,
            dt0,
            max_steps,
            axes=axes,
            fast=fast,
            final_only=final_only,
        )

    if ndev == 1:
        return jax.jit(run, static_argnums=(7,))
    mesh = Mesh(np.array(jax.devices()[:ndev]), ("b",))
    Pb, Pn = PartitionSpec("b"), PartitionSpec()

    def sys_spec(ax):
        return Pb if ax == 0 else Pn

    dyn_specs = jax.tree_util.tree_map(sys_spec, axes)

    def sharded(dyn, y0, ts, t0, t1, rtol, atol, dt0, max_steps):
        body = jax.shard_map(
            lambda d, y, s, a, b, r, at, ms: run(d, y, s, a, b, r, at, dt0, ms),
            mesh=mesh,
            in_specs=(dyn_specs, PartitionSpec(None, "b"), Pn, Pn, Pn, Pn, Pn, Pn),
            out_specs=(PartitionSpec(None, None, "b"), Pb, Pb, Pb),
            check_vma=False,
        )
        return body(dyn, y0, ts, t0, t1, rtol, atol, max_steps)

    return jax.jit(sharded, static_argnums=(7,))


# ---------------------------------------------------------------------------
# Public entry point
# ---------------------------------------------------------------------------


def _disturbance_size(y):
    """Proxy of a member's cost: how far its attitude and rates sit from a
    vertical, rate-free glide (1 - |quat0| and |p|, |q|)."""
    q = y[:, QUAT]
    with np.errstate(invalid="ignore", divide="ignore"):  # a zero or NaN quaternion
        tilt = 1.0 - np.abs(q[:, 0]) / np.linalg.norm(q, axis=1)
    size = tilt + np.abs(y[:, 3]) + np.abs(y[:, 4])
    return np.where(np.isfinite(size), size, np.inf)  # such members stop at t0: sort last


def simulate_ensemble(
    system: System,
    y0,
    t1: float,
    *,
    ts=None,
    t0: float = 0.0,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    dt0: float | None = 0.01,
    max_steps: int = 200_000,
    chunk_size: int | None = None,
    sort: bool = True,
    devices: int | None = None,
    dtype=None,
    fast_vector_field: bool = True,
) -> Trajectory:
    """Integrate Eqs. 5 for a large batch, fast; same semantics as `simulate`.

    Arguments (as `simulate`): system, y0 (..., 12), t1, ts, t0, rtol, atol,
    dt0, max_steps. Tsit5 with the PID controller's default rule is the solver.
    Performance options:
        chunk_size: lanes integrated together (per call of the compiled
            kernel). Bounds memory (about 1.2 kB + 96 B per save time per lane)
            and the lockstep waste of an adaptive vectorised loop. Default:
            256 per device on a CPU (a chunk's stage buffers then stay in
            cache; measured fastest, see benchmarks/README.md), 65536 per
            device on an accelerator.
        sort: order members by disturbance size before chunking, so that
            members needing similar step counts share a chunk.
        devices: number of JAX devices to split each chunk over (default:
            all local devices of the default backend).
        dtype: jnp.float32 for single precision (faster on GPUs; its accuracy
            loss is measured in benchmarks/README.md), default float64.
        fast_vector_field: use the constant-folded vector field for
            `PolynomialAero` systems (any other aero model uses `vector_field`).

    Returns:
        a `Trajectory` of batch shape broadcast(system.batch_shape, y0.shape[:-1]),
        in the input order. `ts` is what was asked for (default: every 0.5
        time units, as `simulate`); `state` is +inf after a member stopped.
    """
    t0, t1, y0, ts = check_solve_args(t0, t1, y0, ts, rtol, atol, max_steps, dt0)
    y0 = np.asarray(y0)
    ts = np.asarray(ts)
    if chunk_size is not None and chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size}")
    dtype = jnp.dtype(jnp.float64 if dtype is None else dtype)
    if dtype not in (jnp.dtype(jnp.float64), jnp.dtype(jnp.float32)):
        raise ValueError(f"dtype must be float32 or float64, got {dtype}")
    ts_u, ts_inv = np.unique(ts, return_inverse=True)

    ndev_all = len(jax.devices())
    ndev = ndev_all if devices is None else int(devices)
    if not 1 <= ndev <= ndev_all:
        raise ValueError(f"devices must be in [1, {ndev_all}], got {devices}")

    if chunk_size is None:
        cpu = jax.devices()[0].platform == "cpu"
        chunk_size = (_CPU_CHUNK if cpu else _ACCEL_CHUNK) * ndev
    chunk_size = int(chunk_size)
    shape = tuple(np.broadcast_shapes(tree_batch_shape(system), y0.shape[:-1]))
    n = int(np.prod(shape)) if shape else 1
    y_flat = np.broadcast_to(y0, shape + (N_STATE,)).reshape(n, N_STATE)

    # System leaves: those with batch axes are broadcast to (n, *core); the
    # rest stay shared (not broadcast, not vmapped).
    dyn, static = eqx.partition(system, eqx.is_array)
    leaves, treedef = jax.tree_util.tree_flatten(dyn)
    cores = jax.tree_util.tree_leaves(core_ndims(system))
    if len(cores) != len(leaves):
        cores = [0] * len(leaves)
    flat_leaves, axes_leaves = [], []
    for x, c in zip(leaves, cores):
        x = np.asarray(x)
        core = x.shape[x.ndim - c :]
        if x.ndim - c > 0 and n > 0:
            flat_leaves.append(np.broadcast_to(x, shape + core).reshape((n,) + core))
            axes_leaves.append(0)
        else:
            flat_leaves.append(x)
            axes_leaves.append(None)

    order = np.argsort(_disturbance_size(y_flat), kind="stable") if sort else np.arange(n)
    S = ts_u.shape[0]
    out_state = np.empty((n, S, N_STATE), dtype=np.float64)
    out_code = np.empty((n,), np.int32)
    out_steps = np.empty((n,), np.int32)
    out_tstop = np.empty((n,), np.float64)
    final_only = S == 1 and ts_u[0] == t1
    fn = _compiled(
        ndev, (treedef, tuple(axes_leaves)), bool(fast_vector_field), bool(final_only), static
    )
    ts_d = jnp.asarray(ts_u, dtype)
    args = (
        ts_d,
        jnp.asarray(t0, dtype),
        jnp.asarray(t1, dtype),
        jnp.asarray(rtol, dtype),
        jnp.asarray(atol, dtype),
        None if dt0 is None else float(dt0),
        jnp.asarray(int(max_steps), jnp.int32),
    )
    pending = []

    def collect():
        idx, m, res = pending.pop(0)
        o, c, s, ts_ = (np.asarray(r) for r in res)
        out_state[idx] = np.transpose(o[:, :, :m], (2, 0, 1))
        out_code[idx] = c[:m]
        out_steps[idx] = s[:m]
        out_tstop[idx] = ts_[:m]

    for start in range(0, n, chunk_size):
        idx = order[start : start + chunk_size]
        m = idx.shape[0]
        W = bucket_size(m, ndev, chunk_size)
        pad = np.concatenate([idx, np.full(W - m, idx[-1])])  # pad with a copy
        yc = jnp.asarray(y_flat[pad].T, dtype)
        dc = [
            jnp.asarray(x[pad] if ax == 0 else x, dtype) for x, ax in zip(flat_leaves, axes_leaves)
        ]
        dc = jax.tree_util.tree_unflatten(treedef, dc)
        pending.append((idx, m, fn(dc, yc, *args)))
        if len(pending) > 1:  # keep one chunk in flight while the next is dispatched
            collect()
    while pending:
        collect()

    ts_out = jnp.asarray(ts)
    state = out_state[:, ts_inv]
    # as `simulate`: t1 on success, else the time the member stopped
    t_end = np.where(out_code == Result.success, t1, out_tstop)
    sys_b = unflatten_batch(
        eqx.combine(
            jax.tree_util.tree_unflatten(
                treedef,
                [
                    jnp.asarray(x) if ax == 0 else jnp.broadcast_to(jnp.asarray(x), (n,) + x.shape)
                    for x, ax in zip(flat_leaves, axes_leaves)
                ],
            ),
            static,
        ),
        shape,
    )
    return Trajectory(
        ts_out,
        jnp.asarray(state.reshape(shape + state.shape[1:])),
        jnp.asarray(out_code.reshape(shape)),
        jnp.asarray(t_end.reshape(shape)),
        jnp.asarray(out_steps.reshape(shape)),
        sys_b,
    )
