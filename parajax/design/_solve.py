"""The jitted optimiser: projected optax steps with an augmented Lagrangian for V0.

All starts run in one vmapped `jax.lax.scan`, in unit coordinates u in
[0, 1]^2 clipped after every step. See docs/design.md, "Constraints:
projection for the box, augmented Lagrangian for V0".
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._problem import Problem


@functools.lru_cache(maxsize=32)
def default_optimizer(
    steps: int, learning_rate: float, decay: float = 1e-4
) -> optax.GradientTransformation:
    """Adam with the step decaying geometrically from `learning_rate` to `decay` of it."""
    # Adam in unit coordinates (the box is [0, 1]^2, so one learning rate
    # suits both variables whatever their units); the step size decays
    # geometrically to 1e-4 of its start so the last iterates settle to
    # well below any plotting or grid resolution.
    sched = optax.exponential_decay(learning_rate, transition_steps=steps, decay_rate=decay)
    return optax.adam(sched)


def _lagrangian(problem, objective, rho):
    def f(u, mu, scales):
        x, lam = problem.from_unit(u)
        ev = problem.evaluate(x, lam)
        score = objective.score(ev)
        g = problem.constraints(ev)
        # scaled objective and constraints: O(1) gradients in unit coordinates
        gs = g / scales[1:]
        pen = jnp.sum(jnp.maximum(0.0, mu + rho * gs) ** 2 - mu**2) / (2.0 * rho)
        viol = jnp.max(jnp.maximum(g, 0.0), initial=0.0)
        return -score / scales[0] + pen, (score, g, gs, viol)

    return f


def _raw(problem, objective):
    def f(u):
        x, lam = problem.from_unit(u)
        ev = problem.evaluate(x, lam)
        return jnp.concatenate([objective.score(ev)[None], problem.constraints(ev)])

    return f


def gradient_scales(problem: Problem, objective, u0: jnp.ndarray) -> jnp.ndarray:
    """Typical gradient size (infinity norm in unit coordinates) of the score
    and of each constraint at the starts (median over starts).

    Only an order of magnitude is needed, so central differences with a step
    of 1e-3 of the box are used: they reuse the primal graph, which keeps the
    compilation small (a forward-mode Jacobian would add a third copy of the
    physics to the compiled optimiser).
    """
    h = 1e-3
    offsets = jnp.array([[h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h]])
    # points stay inside the box so the interpolation tables are not left
    pts = jnp.clip(u0[:, None, :], h, 1.0 - h) + offsets[None]  # (n, 4, 2)
    vals = jax.vmap(jax.vmap(_raw(problem, objective)))(pts)  # (n, 4, 1 + n_con)
    d_x = (vals[:, 0] - vals[:, 1]) / (2 * h)
    d_l = (vals[:, 2] - vals[:, 3]) / (2 * h)
    mag = jnp.nanmedian(jnp.maximum(jnp.abs(d_x), jnp.abs(d_l)), axis=0)
    s_f = jnp.where(jnp.isfinite(mag[0]) & (mag[0] > 0), mag[0], 1.0)
    # a constraint whose value hardly changes over the box (fixed
    # coefficients: V0 does not depend on porosity) keeps a floor, so it is
    # not blown up by a division by ~0
    s_g = jnp.where(jnp.isfinite(mag[1:]), jnp.maximum(mag[1:], 1e-2), 1.0)
    return jnp.concatenate([s_f[None], s_g])


def _solve_one(problem, objective, u0, optimizer, steps, outer, rho, scales):
    """One projected augmented-Lagrangian run from u0 (unit coordinates)."""
    lag = _lagrangian(problem, objective, rho)
    vg = jax.value_and_grad(lag, has_aux=True)
    n_con = len(problem.constraint_names)
    inner = max(steps // outer, 1)

    def step(carry, k):
        u, state, mu = carry
        (_, (score, g, gs, viol)), grad = vg(u, mu, scales)
        # projected gradient of the (scaled) augmented Lagrangian at u
        pg = jnp.max(jnp.abs(u - jnp.clip(u - grad, 0.0, 1.0)))
        updates, state = optimizer.update(grad, state, u)
        u_new = jnp.clip(optax.apply_updates(u, updates), 0.0, 1.0)
        # multiplier update at the end of each inner block
        upd = (k + 1) % inner == 0
        mu = jnp.where(upd, jnp.maximum(0.0, mu + rho * gs), mu)
        return (u_new, state, mu), (u, score, g, viol, pg)

    mu0 = jnp.zeros((n_con,))
    carry = (u0, optimizer.init(u0), mu0)
    # steps + 1 evaluations: the last one only records the final point (its
    # update is discarded), so the physics is compiled once, not twice
    _, (path, scores, gs_, viols, pgs) = jax.lax.scan(step, carry, jnp.arange(steps + 1))
    return path[-1], scores[-1], gs_[-1], viols[-1], pgs[-1], path, scores, viols


def unit_starts(problem: Problem, starts, seed: int) -> jnp.ndarray:
    """Start points in unit coordinates, (n, 2): a Latin hypercube of `starts`
    points drawn from `seed` (1 = the box centre), or the given (n, 2) points
    (x, y) of the problem's two variables."""
    if isinstance(starts, int | np.integer):
        if starts < 1:
            raise ValueError(f"starts must be >= 1, got {starts}")
        if starts == 1:
            return jnp.full((1, 2), 0.5)
        # Latin hypercube: each start in its own 1/n stratum of each axis, so
        # even a few starts cover both ends of both variables (local optima
        # sit at opposite porosity bounds in some problems).
        kp, kq, ku = jax.random.split(jax.random.PRNGKey(seed), 3)
        strata = jnp.stack(
            [jax.random.permutation(kp, starts), jax.random.permutation(kq, starts)], axis=-1
        )
        jitter = jax.random.uniform(ku, (starts, 2), minval=0.1, maxval=0.9)
        return (strata + jitter) / starts
    arr = np.asarray(starts, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(
            "starts must be an int or an array of shape (n, 2) of (x, y) points, got "
            f"shape {arr.shape}"
        )
    lo = np.array([problem.x_bounds[0], problem.y_bounds[0]])
    hi = np.array([problem.x_bounds[1], problem.y_bounds[1]])
    if ((arr < lo - 1e-12) | (arr > hi + 1e-12)).any():
        x_name, y_name = problem.variables
        raise ValueError(
            f"starts must lie in the box {x_name} in [{lo[0]:g}, {hi[0]:g}], "
            f"{y_name} in [{lo[1]:g}, {hi[1]:g}]"
        )
    return problem.to_unit(arr[:, 0], arr[:, 1])


def solve_starts(problem, objective, u0, optimizer, steps, outer, rho):
    """All starts in one vmap, with common scales from the starts."""
    scales = gradient_scales(problem, objective, u0)
    return jax.vmap(
        lambda u: _solve_one(problem, objective, u, optimizer, steps, outer, rho, scales)
    )(u0)


#: `solve_starts` compiled: one compilation per problem structure and objective
solve_batch = eqx.filter_jit(solve_starts)
