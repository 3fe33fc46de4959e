"""The smooth transition functional F_T(s) and the compiled solves of the
threshold search: final-motion classification, F_T with its forward-mode
derivatives, and the padding of batches to power-of-two size classes
(docs/sweeps.md, "Threshold search")."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .checks import MODES


def disturbed_state(system, s, d):
    """The initial state of the disturbance s * d (d over pitch, lateral, p, q)."""
    from .._state import disturb

    return disturb(system, s * d[0], s * d[1], p=s * d[2], q=s * d[3])


def functional_one(system, s, d, T, mode_code, n_late, rtol, atol, max_steps):
    """F_T(s) = log(mean over t* in [3T/4, T] of E(y(t*; s))) for one member.

    E = q^2 in pitch mode (decays to 0 in a glide, stays O(0.01) in a pitching
    oscillation); E = 1 - cos(beta) in coning mode (beta of Eq. 33, a small
    constant after a lateral disturbance of the neutrally stable glide,
    Eq. 30, and 1 - cos 38.7 deg in the basic system's coning).
    """
    import diffrax

    from .._dynamics import vector_field
    from .._solve import controller, events

    ts = jnp.linspace(0.75 * T, T, n_late)
    y0 = disturbed_state(system, s, d)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        diffrax.Tsit5(),
        0.0,
        T,
        0.01,
        y0,
        args=system,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=controller(rtol, atol),
        event=events(),  # the stopping events of `simulate`
        adjoint=diffrax.ForwardMode(),  # forward-mode tangents: d/ds is one JVP
        max_steps=max_steps,
        throw=False,
    )
    ys = sol.ys
    if mode_code == MODES["pitch"]:
        e = ys[:, 4] ** 2
    else:
        qn = ys[:, 5:9] / jnp.linalg.norm(ys[:, 5:9], axis=-1, keepdims=True)
        e = 2.0 * (qn[:, 1] ** 2 + qn[:, 2] ** 2)  # 1 - cos(beta)
    # +1e-300 keeps log finite for an exactly undisturbed member
    return jnp.log(jnp.mean(e) + 1e-300)


def functional_jvp_batch(system, s, d, dd, T, mode_code, n_late, rtol, atol, max_steps):
    """(F_T, dF_T/ds, dF_T/dd . dd) per member of a flat batch, each from
    forward-mode solves (the last is 0 where ``dd`` is None)."""

    def one(sys, s1, d1, dd1):
        def f(s_, d_):
            return functional_one(sys, s_, d_, T, mode_code, n_late, rtol, atol, max_steps)

        val, ds_ = jax.jvp(lambda x: f(x, d1), (s1,), (1.0,))
        if dd1 is None:
            return val, ds_, 0.0 * val
        _, dd_ = jax.jvp(lambda y: f(s1, y), (d1,), (dd1,))
        return val, ds_, dd_

    if dd is None:
        return jax.vmap(lambda a, b, c: one(a, b, c, None))(system, s, d)
    return jax.vmap(one)(system, s, d, dd)


def functional_jacobian_batch(
    system, s, d, D, T, mode_code, n_late, rtol, atol, max_steps, wrt_system
):
    """(F_T, dF_T/ds, dF_T/dsystem, dF_T/dd . D) per member of a flat batch,
    from one forward-mode solve each carrying all the tangents.

    Arguments:
        system, s, d, T: flat batch (n,) of systems, magnitudes, unit
            directions (n, 4) and horizons.
        D: (n, 4, k) direction tangents: the last output is the derivative
            along each of the k columns (k = 0: none).
        wrt_system: whether to carry one tangent per scalar parameter of the
            System (the third output is None otherwise).
    """

    def one(sys, s1, d1, D1, T1):
        arrays, static = eqx.partition(sys, eqx.is_inexact_array)

        def f(s_, arr, c):
            v = functional_one(
                eqx.combine(arr, static),
                s_,
                d1 + D1 @ c,
                T1,
                mode_code,
                n_late,
                rtol,
                atol,
                max_steps,
            )
            return v, v

        c0 = jnp.zeros(D1.shape[-1], dtype=D1.dtype)
        argnums = (0, 1, 2) if wrt_system else (0, 2)
        jac, val = jax.jacfwd(f, argnums=argnums, has_aux=True)(s1, arrays, c0)
        if wrt_system:
            ds, dth, dc = jac
        else:
            (ds, dc), dth = jac, None
        return val, ds, dth, dc

    return jax.vmap(one)(system, s, d, D, T)


def padded(fn):
    """Call `fn` on batches padded to the next power of two (>= 2), repeating
    the last member, and cut the outputs back: the search calls its solves
    with many batch sizes (scan, probes, Newton steps, members still
    running), and padding bounds the compilations to one per size class.
    Members never interact, so padding does not change any result."""

    def pad(x, n, m):
        if not eqx.is_array(x) and not isinstance(x, np.ndarray):
            return x
        x = jnp.asarray(x)
        if x.ndim == 0 or x.shape[0] != n or m == n:
            return x
        return jnp.concatenate([x, jnp.repeat(x[-1:], m - n, axis=0)], axis=0)

    @functools.wraps(fn)
    def wrapped(system, s, d, *rest):
        n = int(np.shape(s)[0])
        m = max(2, 1 << (n - 1).bit_length())
        system_p = jax.tree_util.tree_map(lambda x: pad(x, n, m), system)
        rest = tuple(pad(r, n, m) if isinstance(r, (np.ndarray, jax.Array)) else r for r in rest)
        out = fn(system_p, pad(s, n, m), pad(d, n, m), *rest)
        return jax.tree_util.tree_map(lambda y: y[:n], out)

    return wrapped


def _classify_diffrax(system, s, d, t1, n_late, rtol, atol, max_steps):
    """Final motion codes at t1 of a flat batch on the vmapped diffrax path."""
    from .._classify import classify
    from .._simulate import simulate

    ts = jnp.linspace(0.75 * t1, t1, n_late)
    y0 = jax.vmap(disturbed_state)(system, s, d)
    traj = simulate(system, y0, t1, ts=ts, rtol=rtol, atol=atol, max_steps=max_steps)
    return classify(traj, late_fraction=1.0).motion


@dataclasses.dataclass(frozen=True)
class ThresholdSolvers:
    """The compiled solves of the threshold search, each taking a flat batch
    (system, s, d, ...) padded to a power-of-two size class.

    classify: (system, s, d, t1, n_late, rtol, atol, max_steps, max_t1=None)
        -> final motion codes at t1 (extended up to max_t1 while unsettled).
    functional_jvp: `functional_jvp_batch`.
    functional_jacobian: `functional_jacobian_batch`.
    """

    classify: Callable
    functional_jvp: Callable
    functional_jacobian: Callable


def make_solvers(fast: bool = True) -> ThresholdSolvers:
    """Fresh compiled solves (each padded size class compiles once per set).

    Arguments:
        fast: run the classification solves (bracket scan, verification
            probes, bisection fallback), which need no derivatives, on
            `simulate_ensemble` (same Tsit5 steps and interpolated save
            times as diffrax); False: on the vmapped diffrax
            path. Measured in benchmarks/README.md ("Thresholds").
    """
    from .._classify import classify, simulate_until_settled
    from .._ensemble import simulate_ensemble

    y0_flat = eqx.filter_jit(jax.vmap(disturbed_state))

    def settled(system, s, d, t1, n_late, rtol, atol, max_steps, max_t1):
        # each member's run extended (horizon doubled, at most max_t1) while
        # its motion is unsettled
        y0 = y0_flat(system, jnp.asarray(s), jnp.asarray(d))
        run = simulate_until_settled(
            system,
            y0,
            t1,
            max_t1=max_t1,
            late_fraction=0.25,  # the window [0.75 t1, t1] of the unextended path
            n_late=n_late,
            rtol=rtol,
            atol=atol,
            max_steps=max_steps,
            devices=1 if int(np.shape(s)[0]) <= 64 else None,
        )
        return run.summary.motion

    if fast:
        classify_jit = jax.jit(classify, static_argnames=("late_fraction",))

        def at_t1(system, s, d, t1, n_late, rtol, atol, max_steps):
            n = int(np.shape(s)[0])
            ts = np.linspace(0.75 * t1, t1, n_late)
            y0 = y0_flat(system, jnp.asarray(s), jnp.asarray(d))
            # a small batch on one device: 64 lanes instead of 64 per device
            traj = simulate_ensemble(
                system,
                y0,
                t1,
                ts=ts,
                rtol=rtol,
                atol=atol,
                max_steps=max_steps,
                devices=1 if n <= 64 else None,
            )
            return classify_jit(traj, late_fraction=1.0).motion

    else:
        at_t1 = eqx.filter_jit(_classify_diffrax)

    def classify_flat(system, s, d, t1, n_late, rtol, atol, max_steps, max_t1=None):
        """Final motion codes at t1 (extended up to max_t1 while unsettled)."""
        if max_t1 is not None and max_t1 > t1:
            return settled(system, s, d, t1, n_late, rtol, atol, max_steps, max_t1)
        return at_t1(system, s, d, t1, n_late, rtol, atol, max_steps)

    return ThresholdSolvers(
        classify=padded(classify_flat),
        functional_jvp=padded(eqx.filter_jit(functional_jvp_batch)),
        functional_jacobian=padded(eqx.filter_jit(functional_jacobian_batch)),
    )


@functools.cache
def default_solvers() -> ThresholdSolvers:
    """The library's solves (fast classification), compiled on first use."""
    return make_solvers(fast=True)


def flat_system(system, n):
    """A System broadcast to batch shape (n,) (batch axes merged)."""
    from .._batch import flatten_batch

    return flatten_batch(system, (n,))


def repeat_system(sys_flat, k):
    """Each member repeated k times (member-major): (n,) -> (n*k,)."""
    arrays, static = eqx.partition(sys_flat, eqx.is_array)
    rep = jax.tree_util.tree_map(lambda x: jnp.repeat(x, k, axis=0), arrays)
    return eqx.combine(rep, static)


def take_members(sys_flat, idx):
    """Members `idx` of a flat (n,) system batch."""
    arrays, static = eqx.partition(sys_flat, eqx.is_array)
    return eqx.combine(jax.tree_util.tree_map(lambda x: x[idx], arrays), static)
