"""`optimize` and its `DesignResult`: the best feasible design from several starts.

Smooth objectives run in the jitted scan of `_solve`; objectives with a
`PitchThreshold` term in the host-level loop of `_host`. See docs/design.md,
"Constraints: projection for the box, augmented Lagrangian for V0".
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import ArrayLike

from ._host import optimize_host
from ._limits import check_optimizer_size
from ._objectives import as_weighted, has_threshold, objective_from_spec
from ._problem import Evaluation, Problem
from ._solve import default_optimizer, solve_batch, unit_starts
from ._variables import VARIABLES


class InfeasibleDesignError(ValueError):
    """No design in the box meets the constraints; the message names them."""


@dataclasses.dataclass(frozen=True)
class DesignResult:
    """Result of `optimize`.

    Attributes:
        feasible: whether the returned point meets every constraint (to ctol).
        violated: names of the violated constraints ("V0_max", ...) when not.
        message: one line saying what happened.
        L, porosity, slenderness, V0: the optimum (best feasible start).
        variables: the problem's two variables at the optimum, by name:
            {name: {"value", "unit", "key", "bounds"}} ("key": the config key
            it varies, None for D0/L; "unit": "m", "kg", ..., "fraction" for
            the porosity, "1" for D0/L).
        objective: its objective value (the maximised score).
        values: per-objective-term values at the optimum {name: value}.
        constraints: {name: {"value", "bound", "satisfied", "text"}}.
        converged: projected-gradient and constraint tolerances met.
        history: {"L", "porosity", "x", "y", "objective", "violation"} along
            the best start's path (step 0 = the start; x, y: the two variables).
        starts: per-start arrays {"L0", "porosity0", "x0", "y0", "L",
            "porosity", "x", "y", "objective", "violation", "converged",
            "feasible"}, and the paths "path_L", "path_porosity", "path_x",
            "path_y".
        best: index of the chosen start; steps: optimiser steps per start.
        evaluation: the `Evaluation` at the optimum.
        start: the starting design of the chosen start {"L", "porosity",
            "slenderness", "V0", "objective", "feasible"}, and the value of
            each other variable by name (objective: its score there;
            feasible: whether it meets the V0 bounds).
        warnings: one line per decision variable of the optimum that sits
            at a bound of the box (`bound_warnings`).
    """

    feasible: bool
    violated: tuple[str, ...]
    message: str
    L: float
    porosity: float
    slenderness: float
    V0: float
    objective: float
    values: dict[str, float]
    constraints: dict[str, dict[str, Any]]
    converged: bool
    history: dict[str, np.ndarray]
    starts: dict[str, np.ndarray]
    best: int
    steps: int
    projected_gradient: float
    evaluation: Evaluation = dataclasses.field(repr=False)
    start: dict[str, float] = dataclasses.field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    variables: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no history arrays)."""
        return {
            "feasible": self.feasible,
            "violated": list(self.violated),
            "message": self.message,
            "L": self.L,
            "porosity": self.porosity,
            "slenderness": self.slenderness,
            "variables": self.variables,
            "objective": self.objective,
            "values": self.values,
            "V0": self.V0,
            "constraints": self.constraints,
            "converged": self.converged,
            "projected_gradient": self.projected_gradient,
            "starts": int(len(self.starts["L"])),
            "starts_converged": int(np.sum(self.starts["converged"])),
            "steps": self.steps,
            "start": self.start,
            "warnings": list(self.warnings),
        }


def optimize(
    problem: Problem,
    objective: Any = "margin",
    *,
    starts: int | ArrayLike | None = None,
    seed: int = 0,
    steps: int | None = None,
    learning_rate: float = 0.05,
    optimizer: optax.GradientTransformation | None = None,
    penalty: float = 100.0,
    outer: int = 10,
    gtol: float = 1e-4,
    ctol: float = 1e-6,
    on_infeasible: str = "raise",
    progress: bool = True,
) -> DesignResult:
    """Maximise an objective over the problem's two variables (by default
    L or D0/L, and porosity) within the constraints.

    Arguments:
        problem: the `Problem`.
        objective: an `AbstractObjective`, a name ("margin",
            "conservative_margin", "coning_angle", "descent_speed") or a
            mapping {name: weight}. "min" objectives are negated, so the
            combined score is always maximised.
        starts: number of starting points (a Latin-hypercube sample of the
            box drawn from `seed`; 1 = the box centre), or an (n, 2) array of
            (x, y) points of the two variables. All starts run in one vmapped call; the best
            feasible end point is returned. Default 8 (4 with a
            `PitchThreshold` term).
        steps: optimiser steps per start. Default 1000 (30 with a
            `PitchThreshold` term).
        learning_rate: initial step of the default optimiser (unit
            coordinates), ignored when `optimizer` is given.
        optimizer: any optax `GradientTransformation` (it minimises the
            augmented Lagrangian in unit coordinates). Default: Adam with a
            geometric decay from `learning_rate` to 1e-4 of it over `steps`.
        penalty: augmented-Lagrangian parameter rho for the V0 constraints.
        outer: number of multiplier updates spread over the steps.
        gtol: convergence tolerance on the infinity norm of the projected
            gradient of the augmented Lagrangian (score units per unit box).
        ctol: feasibility tolerance on the normalised constraints
            (relative violation of a V0 bound).
        on_infeasible: "raise" (default) raises `InfeasibleDesignError`
            naming the violated constraint; "return" returns a result with
            ``feasible=False`` and ``violated`` set (L, porosity are then the
            least-violating point found, not an optimum).
        progress: show a tqdm progress bar (host-level loop only).

    Returns:
        `DesignResult`.

    Constraints: the box by projection, V0 bounds by augmented Lagrangian
    (docs/design.md, "Constraints").

    Objectives with a `PitchThreshold` term cannot run inside the jitted,
    vmapped scan: `optimize` then runs a host-level loop (`optimize_host`)
    with the same projection, augmented Lagrangian and optax optimiser.
    Each step computes the thresholds of all starts in one batched,
    warm-started threshold search (typically 15-20 trajectory solves of
    t1 = 600 per start, a full 40-60 solve scan on the first step or when
    the warm bracket fails) plus one forward-mode solve for the implicit-
    function gradient, and chains it to (L, porosity) by `jax.vjp` through
    `Problem.evaluate`. Each start returns its best feasible iterate (not
    necessarily the last: the threshold is only piecewise smooth and the
    multipliers have few steps to settle). Each step costs about 2 s per
    start on two CPU cores (the default 30 steps x 4 starts: a few minutes), against
    milliseconds for the smooth objectives. The default optimiser there
    decays the step to 1e-2 (not 1e-4) of `learning_rate` over the fewer
    steps.
    """
    if not (penalty > 0 and math.isfinite(penalty)):
        raise ValueError(f"penalty must be a positive number, got {penalty}")
    objective = objective_from_spec(objective)
    host = has_threshold(objective)
    if steps is None:
        steps = 30 if host else 1000
    if starts is None:
        starts = 4 if host else 8
    if on_infeasible not in ("raise", "return"):
        raise ValueError(f"on_infeasible must be 'raise' or 'return', got {on_infeasible!r}")
    if int(steps) < 1 or int(outer) < 1:
        raise ValueError(f"steps and outer must be >= 1, got steps={steps}, outer={outer}")
    if isinstance(starts, int | np.integer):
        n_starts = int(starts)
    else:  # an (n, 2) array; its shape is checked by unit_starts
        n_starts = int(np.shape(starts)[0]) if np.ndim(starts) == 2 else 1
    check_optimizer_size(max(n_starts, 1), int(steps), int(outer), int(seed))
    if optimizer is None:
        optimizer = default_optimizer(int(steps), float(learning_rate), 1e-2 if host else 1e-4)
    u0 = unit_starts(problem, starts, seed)
    known: dict[str, np.ndarray] = {}
    if host:
        u, score, g, viol, pgn, path, scores, viols, known = optimize_host(
            problem,
            objective,
            u0,
            optimizer,
            int(steps),
            int(outer),
            float(penalty),
            float(ctol),
            progress,
        )
    else:
        u, score, g, viol, pgn, path, scores, viols = solve_batch(
            problem, objective, u0, optimizer, int(steps), int(outer), float(penalty)
        )
    u, score, g, viol, pgn = (np.asarray(a) for a in (u, score, g, viol, pgn))
    path, scores, viols = np.asarray(path), np.asarray(scores), np.asarray(viols)
    finite = np.isfinite(score) & np.all(np.isfinite(u), axis=-1)
    feas = finite & (viol <= ctol)
    conv = feas & (pgn <= gtol)
    x_all, lam_all = (np.asarray(a) for a in problem.from_unit(jnp.asarray(u)))
    L_all = np.asarray(problem.line_length(x_all))
    x0, lam0 = (np.asarray(a) for a in problem.from_unit(u0))
    px, plam = (np.asarray(a) for a in problem.from_unit(jnp.asarray(path)))
    starts_info = {
        "L0": np.asarray(problem.line_length(x0)),
        "porosity0": np.asarray(problem.porosity_of(lam0)),
        "x0": x0,
        "y0": lam0,
        "L": L_all,
        "porosity": np.asarray(problem.porosity_of(lam_all)),
        "x": x_all,
        "y": lam_all,
        "objective": score,
        "violation": viol,
        "projected_gradient": pgn,
        "converged": conv,
        "feasible": feas,
        "path_L": np.asarray(problem.line_length(px)),
        "path_porosity": np.asarray(problem.porosity_of(plam)),
        "path_x": px,
        "path_y": plam,
    }
    names = problem.constraint_names
    if feas.any():
        best = int(np.argmax(np.where(feas, score, -np.inf)))
        violated: tuple[str, ...] = ()
    elif finite.any():
        best = int(np.argmin(np.where(finite, viol, np.inf)))
        violated = tuple(n for n, gv in zip(names, g[best]) if not gv <= ctol)
    else:  # no start ended where the objective is defined (e.g. no coning solution)
        best = 0
        violated = ("objective_defined",)
    ev = problem.evaluate(x_all[best], lam_all[best])
    xs, lams = problem.from_unit(jnp.asarray(path[best]))
    history = {
        "L": np.asarray(problem.line_length(xs)),
        "porosity": np.asarray(problem.porosity_of(lams)),
        "x": np.asarray(xs),
        "y": np.asarray(lams),
        "objective": scores[best],
        "violation": viols[best],
    }
    best_xy = _values(problem, ev, (x_all[best], lam_all[best]))
    constraints = _constraint_report(problem, ev, best_xy, ctol)
    values = _term_values(objective, ev, {k: float(v[best]) for k, v in known.items()})
    if violated:
        parts = [_violation_text(problem, n, ev) for n in violated]
        message = (
            f"infeasible: no ({', '.join(_SHORT.get(n, n) for n in problem.variables)}) "
            "in the box meets "
            + "; ".join(parts)
            + f" (closest point found: {_point_text(problem, ev, best_xy)}, "
            f"V0 = {float(ev.V0):.4g} m/s)"
        )
        if host:
            message += (
                f" [host-level loop, {int(steps)} steps: the V0 multipliers may not have "
                "settled; try more steps or a feasible start]"
            )
        if on_infeasible == "raise":
            raise InfeasibleDesignError(message)
        objective_value = float("nan")
    else:
        objective_value = float(score[best])
        message = (
            "converged"
            if conv[best]
            else f"not converged: projected gradient {pgn[best]:.2e} > gtol {gtol:g}"
        )
    ev0 = problem.evaluate(x0[best], lam0[best])
    start = {
        "L": float(ev0.L),
        "porosity": float(ev0.porosity),
        "slenderness": float(ev0.slenderness),
        "V0": float(ev0.V0),
        "objective": float(scores[best][0]),
        "feasible": bool(viols[best][0] <= ctol),
    }
    for name, v in zip(problem.variables, (x0[best], lam0[best])):
        if name not in ("line_length", "slenderness", "porosity"):
            start[name] = float(v)
    return DesignResult(
        start=start,
        warnings=bound_warnings(problem, *best_xy),
        variables={
            name: {
                "value": v,
                "unit": VARIABLES[name].unit_text,
                "key": VARIABLES[name].key,
                "bounds": list(problem.bounds(name)),
            }
            for name, v in zip(problem.variables, best_xy)
        },
        feasible=not violated,
        violated=violated,
        message=message,
        L=float(ev.L),
        porosity=float(ev.porosity),
        slenderness=float(ev.slenderness),
        V0=float(ev.V0),
        objective=objective_value,
        values=values,
        constraints=constraints,
        converged=bool(conv[best]),
        history=history,
        starts=starts_info,
        best=best,
        steps=int(steps),
        projected_gradient=float(pgn[best]),
        evaluation=ev,
    )


def bound_warnings(problem, x: float, y: float, *, rtol: float = 1e-6) -> tuple[str, ...]:
    """A line for each decision variable at a bound of the box (within rtol
    of its span): the optimum there is the box's, not the objective's. With
    `FixedCoefficients` the porosity changes only the apparent mass (B_m,
    B_i of Eqs. 25-26), which the line says."""
    from ._porosity import FixedCoefficients

    out = []
    for name, val in zip(problem.variables, (x, y)):
        lo, hi = problem.bounds(name)
        u = VARIABLES[name].unit
        u = f" {u}" if u else ""
        tol = rtol * max(hi - lo, 1e-300)
        side = "lower" if abs(val - lo) <= tol else "upper" if abs(val - hi) <= tol else None
        if side is None or hi == lo:
            continue
        bound = lo if side == "lower" else hi
        solid = name == "porosity" and side == "lower" and bound == 0.0
        line = (
            f"warning: the optimum's {name} = {val:.6g}{u} sits at its {side} bound "
            f"{bound:g}{u}: the box, not a stationary point of the objective, stops it there"
            + ("; 0 is a solid canopy, the physical limit" if solid else "; widen the bound")
        )
        if name == "porosity" and isinstance(problem.aero, FixedCoefficients):
            line += (
                " (with fixed aero coefficients porosity changes only the apparent mass,"
                " B_m and B_i of Eqs. 25-26: "
                + (
                    "the config's aero coefficients are fixed in porosity"
                    if problem.chain == "physical"
                    else "give [aero.porosity_table] for its effect on the forces"
                )
                + ")"
            )
        out.append(line)
    return tuple(out)


#: the short names of the variables in messages (D0/L: the point's L)
_SHORT = {"line_length": "L", "slenderness": "L"}


def _values(problem, ev, xy) -> tuple[float, float]:
    """The two variables at the evaluated point `ev` of decision values `xy`
    (L, D0/L and porosity as the evaluation has them)."""
    from_ev = {"line_length": ev.L, "slenderness": ev.slenderness, "porosity": ev.porosity}
    return tuple(float(from_ev.get(n, v)) for n, v in zip(problem.variables, xy))


def _point_text(problem, ev, xy) -> str:
    """The design point in words: "L = 12.5 m, porosity = 0.1"."""
    parts = []
    for name, v in zip(problem.variables, xy):
        if name == "slenderness":
            name, v = "line_length", float(ev.L)
        unit = VARIABLES[name].unit
        parts.append(f"{_SHORT.get(name, name)} = {v:.4g}" + (f" {unit}" if unit else ""))
    return ", ".join(parts)


def _violation_text(problem, name, ev):
    if name == "objective_defined":
        return "the objective's own validity (it is undefined, e.g. no coning solution)"
    return f"{problem.constraint_text(name)} (constraint {name!r})"


def _constraint_report(problem, ev, xy, ctol):
    out: dict[str, dict[str, Any]] = {}
    g = np.asarray(problem.constraints(ev))
    V0 = float(ev.V0)
    for name, gv in zip(problem.constraint_names, g):
        bound = problem.V0_bounds[0] if name == "V0_min" else problem.V0_bounds[1]
        out[name] = {
            "value": V0,
            "bound": bound,
            "satisfied": bool(gv <= ctol),
            "text": problem.constraint_text(name),
        }
    for name, val in zip(problem.variables, xy):
        lo, hi = problem.bounds(name)
        unit = VARIABLES[name].unit
        out[name] = {
            "value": val,
            "bound": [lo, hi],
            "unit": VARIABLES[name].unit_text,
            "satisfied": bool(lo - 1e-12 <= val <= hi + 1e-12),
            "text": f"{lo:g} <= {name} <= {hi:g}" + (f" {unit}" if unit else ""),
        }
    return out


def _term_values(objective, ev, known=None) -> dict[str, float]:
    """Per-term values at `ev`; `known` maps term keys to values already
    computed (the thresholds of the host loop, so they are not searched again)."""
    w = as_weighted(objective)
    known = known or {}
    out = {}
    for k, t in enumerate(w.terms):
        out[t.name] = known[k] if k in known else float(t.value(ev))
    out.setdefault("descent_speed", float(ev.V0))
    return out
