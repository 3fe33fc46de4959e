"""Exploring the box: a dense vmapped grid (`grid_search`) and a weighted-sum
Pareto front (`pareto_front`), one compiled call each.

See docs/design.md, "Gradient optimum against a dense grid" and "Pareto front".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._limits import check_grid_size
from ._objectives import (
    AbstractObjective,
    DescentSpeed,
    Margin,
    PitchThreshold,
    Weighted,
    has_threshold,
    objective_from_spec,
    split_objective,
)
from ._problem import Problem
from ._solve import default_optimizer, solve_starts, unit_starts


@dataclasses.dataclass(frozen=True)
class GridResult:
    """Objective and constraints on a dense grid over the box.

    Attributes:
        variables: the problem's two variables (x, y); variable: the first.
        x, y: 1-D grid axes of the two variables, in their units (by default
            x is L in m or D0/L, y the porosity).
        L: line length along the x axis, m (the fixed L where it is not varied).
        porosity: porosity along the y axis (the fixed one where it is not varied).
        objective: score, shape (len(x), len(y)); NaN where undefined.
        V0: descent speed on the grid, m/s.
        constraints: normalised g_j on the grid, shape (n_con, nx, ny).
        feasible_mask: all g_j <= 0 and objective finite.
        feasible: whether any grid point is feasible; violated: names if not.
        best_x, best_y, best_L, best_porosity, best_objective: best feasible
            grid point.
        spacing: grid spacing (dx, dy).
    """

    variable: str
    x: np.ndarray
    L: np.ndarray
    porosity: np.ndarray
    objective: np.ndarray
    V0: np.ndarray
    constraints: np.ndarray
    constraint_names: tuple[str, ...]
    feasible_mask: np.ndarray
    feasible: bool
    violated: tuple[str, ...]
    best_x: float
    best_L: float
    best_porosity: float
    best_objective: float
    spacing: tuple[float, float]
    variables: tuple[str, str]
    y: np.ndarray
    best_y: float


_GRID_CHUNK = 8192


@eqx.filter_jit
def _grid_eval(problem, objective, X, LAM):
    def one(x, lam):
        ev = problem.evaluate(x, lam)
        return objective.score(ev), ev.V0, problem.constraints(ev)

    return jax.vmap(one)(X, LAM)


def grid_search(
    problem: Problem,
    objective: Any = "margin",
    n: int | tuple[int, int] = 201,
    *,
    progress: bool = False,
) -> GridResult:
    """Evaluate the objective on an n x n grid over the box (vmapped, in
    fixed-size chunks of 8192 points: one compilation for any n).

    A `PitchThreshold` term is evaluated by one batched `find_threshold`
    over all n^2 grid points (saturated at its max_deg where no threshold
    exists): some 40-60 trajectory solves of t1 = 600 per point, so keep n
    small (5-11) for such objectives.

    Arguments:
        problem: the `Problem`.
        objective: as for `optimize`.
        n: points per axis (int, or (n_x, n_y)); >= 2 each.
        progress: show a tqdm bar (on stderr) over the chunks of points.

    Returns:
        `GridResult`, with the best feasible grid point.
    """
    objective = objective_from_spec(objective)
    nx, nl = (n, n) if isinstance(n, int | np.integer) else (int(n[0]), int(n[1]))
    check_grid_size(nx, nl)
    xs = np.linspace(*problem.x_bounds, nx)
    ls = np.linspace(*problem.y_bounds, nl)
    X, LAM = np.meshgrid(xs, ls, indexing="ij")
    # fixed-size chunks: one compilation for every grid size, bounded memory
    flat_x, flat_l = X.ravel(), LAM.ravel()
    n_pts = flat_x.size
    pad = (-n_pts) % _GRID_CHUNK
    flat_x = np.concatenate([flat_x, np.full(pad, flat_x[0])])
    flat_l = np.concatenate([flat_l, np.full(pad, flat_l[0])])
    host = has_threshold(objective)
    smooth = split_objective(objective)[0] if host else objective
    from tqdm.auto import tqdm

    parts = []
    with tqdm(total=n_pts, desc="grid", unit="point", disable=not progress) as bar:
        for i in range(0, flat_x.size, _GRID_CHUNK):
            xi = jnp.asarray(flat_x[i : i + _GRID_CHUNK])
            li = jnp.asarray(flat_l[i : i + _GRID_CHUNK])
            parts.append(jax.block_until_ready(_grid_eval(problem, smooth, xi, li)))
            bar.update(min(_GRID_CHUNK, n_pts - i))
    score, V0, g = (np.concatenate([np.asarray(pt[k]) for pt in parts])[:n_pts] for k in range(3))
    if host:
        # threshold terms: one batched find_threshold over all grid points
        # (about 40-60 trajectory solves per point: keep n small)
        from .._threshold import find_threshold

        systems = jax.vmap(problem.system)(jnp.asarray(X.ravel()), jnp.asarray(LAM.ravel()))
        for _, t, wk in split_objective(objective)[1]:
            r = find_threshold(systems, t.direction, "pitch", **t.threshold_options())
            thr = np.asarray(r.threshold_deg, dtype=float).reshape(-1)
            score = score + wk * np.where(np.isfinite(thr), thr, float(t.max_deg))
    score = np.asarray(score).reshape(nx, nl)
    V0 = np.asarray(V0).reshape(nx, nl)
    g = np.moveaxis(np.asarray(g).reshape(nx, nl, -1), -1, 0)
    mask = np.isfinite(score) & np.all(g <= 0.0, axis=0)
    names = problem.constraint_names
    if mask.any():
        idx = np.unravel_index(np.argmax(np.where(mask, score, -np.inf)), score.shape)
        bx, bl, bo = float(xs[idx[0]]), float(ls[idx[1]]), float(score[idx])
        violated: tuple[str, ...] = ()
    else:
        bx = bl = bo = float("nan")
        violated = tuple(nm for nm, gj in zip(names, g) if not (gj <= 0).any())
        if not violated:
            violated = names or ("objective_defined",)
    L = np.asarray(problem.line_length(xs))
    return GridResult(
        variable=problem.variable,
        variables=problem.variables,
        x=xs,
        y=ls,
        L=L,
        porosity=np.asarray(problem.porosity_of(ls)),
        objective=score,
        V0=V0,
        constraints=g,
        constraint_names=names,
        feasible_mask=mask,
        feasible=bool(mask.any()),
        violated=violated,
        best_x=bx,
        best_L=float(problem.line_length(bx)) if math.isfinite(bx) else float("nan"),
        best_porosity=float(problem.porosity_of(bl)) if math.isfinite(bl) else float("nan"),
        best_y=bl,
        best_objective=bo,
        spacing=(float(xs[1] - xs[0]), float(ls[1] - ls[0])),
    )


# ---------------------------------------------------------------------------
# Pareto front by a vmap over weights
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ParetoFront:
    """Weighted-sum Pareto front between two (or more) objectives.

    Attributes:
        weights: (n, n_terms) weights used.
        names: term names; values: (n, n_terms) term values at each optimum.
        L, porosity, V0: the optima; feasible: per weight.
    """

    names: tuple[str, ...]
    weights: np.ndarray
    values: np.ndarray
    L: np.ndarray
    porosity: np.ndarray
    V0: np.ndarray
    feasible: np.ndarray


@eqx.filter_jit
def _term_grid(problem, objectives, X, LAM):
    def one(x, lam):
        ev = problem.evaluate(x, lam)
        return jnp.stack([t.value(ev) for t in objectives])

    return jax.vmap(one)(X, LAM)


def pareto_front(
    problem: Problem,
    objectives: Sequence[AbstractObjective] | None = None,
    *,
    n: int = 11,
    scales: Sequence[float] | None = None,
    starts: int = 4,
    seed: int = 0,
    steps: int = 1000,
    learning_rate: float = 0.05,
    penalty: float = 100.0,
    outer: int = 10,
    ctol: float = 1e-6,
) -> ParetoFront:
    """Trace a weighted-sum Pareto front, one vmapped call over the weights.

    The default pair is `Margin()` against `DescentSpeed()`. For weight
    w in [0, 1] the score w s_1/scale_1 + (1 - w) s_2/scale_2 is maximised
    (with `starts` starts per weight, all in the same vmapped call). A
    weighted sum finds only the convex part of a front; points on a
    non-convex stretch are skipped over.

    Arguments:
        objectives: two objectives (default margin and descent speed).
        n: number of weights.
        scales: typical magnitude of each objective (default: its range
            over a 41 x 41 grid of the box), so the weights mean something.
    """
    if objectives is None:
        objectives = (Margin(), DescentSpeed())
    objectives = tuple(objectives)
    if any(isinstance(t, PitchThreshold) for t in objectives):
        raise ValueError(
            "pareto_front does not support PitchThreshold (it runs one jitted vmapped "
            "optimisation over the weights); call optimize once per weight instead"
        )
    if len(objectives) != 2:
        raise ValueError(f"pareto_front needs exactly two objectives, got {len(objectives)}")
    if scales is None:
        xs = np.linspace(*problem.x_bounds, 41)
        ls = np.linspace(*problem.y_bounds, 41)
        X, LAM = np.meshgrid(xs, ls, indexing="ij")
        vals = np.asarray(
            _term_grid(problem, objectives, jnp.asarray(X.ravel()), jnp.asarray(LAM.ravel()))
        )
        scales = []
        for v in vals.T:
            v = v[np.isfinite(v)]
            span = float(v.max() - v.min()) if v.size else 1.0
            scales.append(span if span > 0 else 1.0)
    scales = np.asarray(scales, dtype=float)
    w = np.linspace(0.0, 1.0, n)
    W = np.stack([w, 1.0 - w], axis=-1) / scales
    optimizer = default_optimizer(int(steps), float(learning_rate))
    u0 = unit_starts(problem, starts, seed)

    @eqx.filter_jit
    def run(W):
        def for_weight(wk):
            obj = Weighted(objectives, wk)
            u, score, g, viol, pgn, *_ = solve_starts(
                problem, obj, u0, optimizer, int(steps), int(outer), float(penalty)
            )
            ok = jnp.isfinite(score) & (viol <= ctol)
            b = jnp.argmax(jnp.where(ok, score, -jnp.inf))
            x, lam = problem.from_unit(u[b])
            ev = problem.evaluate(x, lam)
            vals = jnp.stack([t.value(ev) for t in objectives])
            return vals, ev.L, ev.porosity, ev.V0, ok[b]

        return jax.vmap(for_weight)(W)

    vals, L, lam, V0, ok = (np.asarray(a) for a in run(jnp.asarray(W)))
    return ParetoFront(
        names=tuple(t.name for t in objectives),
        weights=np.stack([w, 1.0 - w], axis=-1),
        values=vals,
        L=L,
        porosity=lam,
        V0=V0,
        feasible=ok,
    )
