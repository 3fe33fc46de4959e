"""`plot_contour`: the objective over the two design variables (by default L
and porosity) with constraints and optimiser paths.

See docs/design.md, "Worked example" for the figure.
"""

from __future__ import annotations

import textwrap
from typing import Any

import numpy as np

from ._explore import GridResult, grid_search
from ._objectives import Weighted, objective_from_spec
from ._optimize import DesignResult
from ._problem import Problem
from ._variables import VARIABLES


def plot_contour(
    problem: Problem,
    objective: Any = "margin",
    result: DesignResult | None = None,
    *,
    grid: GridResult | None = None,
    n: int = 121,
    ax=None,
    levels: int = 20,
    all_paths: bool = True,
    title: str | None = None,
):
    """Contour plot of the objective over the problem's two variables (by
    default L and porosity; D0/L is drawn as L), each axis labelled with its
    unit.

    Shows filled contours of the score, the infeasible region hatched, each
    V0 constraint boundary as a labelled line, the optimiser paths of every
    start (thin) and of the best start (thick), the optimum (star) and the
    best grid point (cross).

    Arguments:
        problem, objective: as for `optimize`.
        result: a `DesignResult` whose paths to draw (optional).
        grid: a precomputed `GridResult` (otherwise `grid_search(..., n)`).
        ax: matplotlib axes (default: a new figure).
        title: the axes title (default: the payload, canopy and constraints
            of `problem`, then the objective).

    The markers (starts, end points, optimum, grid best) are not clipped at
    the axes: an optimum on a bound of the box is drawn whole.

    The legend sits under the axes (the filled contours leave no free place
    inside, and the colour bar takes the right); save the figure with
    `parajax._figures.save_figure` (or ``bbox_inches="tight"``) to keep it.

    Returns:
        the matplotlib Axes.
    """
    import matplotlib.pyplot as plt

    from .._figures import LABELS, place_legend

    objective = objective_from_spec(objective)
    if grid is None:
        grid = grid_search(problem, objective, n)
    own = ax is None
    if own:
        _, ax = plt.subplots(figsize=(6.4, 4.6))
    # D0/L is drawn as L, as the line length itself
    on_L = problem.variable in ("line_length", "slenderness")
    xk = "L" if on_L else "x"
    x_name, y_name = problem.variables
    xs = grid.L if on_L else grid.x
    ys = grid.y
    X, LAM = np.meshgrid(xs, ys, indexing="ij")
    Z = np.ma.masked_invalid(grid.objective)
    cs = ax.contourf(X, LAM, Z, levels=levels, cmap="viridis")
    ax.figure.colorbar(cs, ax=ax, label=_objective_label(objective))
    if not grid.feasible_mask.all():
        ax.contourf(
            X,
            LAM,
            (~grid.feasible_mask).astype(float),
            levels=[0.5, 1.5],
            colors="none",
            hatches=["///"],
        )
    for name, gj in zip(grid.constraint_names, grid.constraints):
        if np.nanmin(gj) < 0 < np.nanmax(gj):
            c = ax.contour(X, LAM, gj, levels=[0.0], colors="red", linewidths=1.5)
            ax.clabel(c, fmt={0.0: problem.constraint_text(name)}, fontsize=8)
    if result is not None:
        h = result.history
        if all_paths:
            for k in range(result.starts["path_" + xk].shape[0]):
                if k != result.best:
                    ax.plot(
                        result.starts["path_" + xk][k],
                        result.starts["path_y"][k],
                        color="white",
                        lw=0.7,
                        alpha=0.6,
                    )
        ax.plot(h[xk], h["y"], color="white", lw=2.0, label="optimiser path")
        ax.plot(h[xk][0], h["y"][0], "o", color="white", ms=6, **_MARK)
        if all_paths:
            ax.plot(
                result.starts[xk + "0"],
                result.starts["y0"],
                "o",
                color="white",
                mec="0.2",
                mew=0.5,
                ms=4,
                label="starts",
                **_MARK,
            )
        ends = np.column_stack([result.starts[xk], result.starts["y"]])
        opt_x = result.L if on_L else result.variables[x_name]["value"]
        opt_y = result.variables[y_name]["value"]
        # end points under the optimum's star would be a legend key with
        # nothing to point at: they are counted in the optimum's entry instead
        span = np.array([np.ptp(xs), np.ptp(ys)])
        at_opt = (
            np.all(np.abs(ends - [opt_x, opt_y]) <= 0.01 * span, axis=1)
            if result.feasible
            else np.zeros(len(ends), bool)
        )
        if all_paths and (~at_opt).any():
            ax.plot(
                ends[~at_opt, 0],
                ends[~at_opt, 1],
                "o",
                color="orange",
                mec="k",
                mew=0.5,
                ms=4,
                label="start end points",
                **_MARK,
            )
        if result.feasible:
            n_at = int(at_opt.sum())
            ends_here = f"; {n_at} of {len(ends)} starts end here" if all_paths and n_at else ""
            ax.plot(
                opt_x,
                opt_y,
                "*",
                color="gold",
                mec="k",
                ms=16,
                label=f"optimum ({result.objective:.4g}{ends_here})",
                **_MARK,
            )
    if grid.feasible:
        ax.plot(
            grid.best_L if on_L else grid.best_x,
            grid.best_y,
            "x",
            color="red",
            ms=10,
            mew=2,
            label=f"grid best ({grid.best_objective:.4g})",
            **_MARK,
        )
    ax.grid(False)
    ax.set_xlabel(LABELS["L"] if on_L else VARIABLES[x_name].label)
    ax.set_ylabel(LABELS["porosity"] if y_name == "porosity" else VARIABLES[y_name].label)
    ax.set_xlim(xs.min(), xs.max())
    ax.set_ylim(ys.min(), ys.max())
    lines = [_problem_text(problem), "objective: " + _objective_label(objective)]
    if not grid.feasible_mask.all():
        lines.append("hatched: infeasible; red lines: constraint boundaries")
    text = "\n".join(textwrap.fill(t, 78, subsequent_indent="  ") for t in lines)
    # an optimum on the upper bound is drawn whole (unclipped): the title
    # keeps clear of the star's upper half
    ax.set_title(title if title is not None else text, fontsize=9, pad=11)
    if own:
        ax.figure.tight_layout()
    # the paths and starts are drawn white (to show on the colour map): a dark
    # legend frame keeps their keys visible
    place_legend(ax, outside="below", fontsize=8, facecolor="0.4", labelcolor="white")
    return ax


#: the variables in words, for the title (D0/L is the line length's design)
_WORDS = {"slenderness": "line length", "line_length": "line length"}

#: markers drawn whole over the axes edge, above the paths
_MARK = {"clip_on": False, "zorder": 4}


def _problem_text(problem: Problem) -> str:
    """The design in words: the variables, payload, canopy and the descent-speed bounds."""
    words = [_WORDS.get(n, n.replace("_", " ")) for n in problem.variables]
    varied = set(problem.variables)
    payload = (
        "a payload" if "payload_mass" in varied else f"a {float(problem.payload_mass):g} kg payload"
    )
    canopy = "a canopy" if "diameter" in varied else f"a {float(problem.diameter):g} m canopy"
    text = f"{words[0].capitalize()} and {words[1]} of {payload} under {canopy}"
    bounds = [problem.constraint_text(n) for n in problem.constraint_names]
    return text + (", " + ", ".join(bounds) if bounds else "")


def _objective_label(objective) -> str:
    from .._figures import MINUS

    if isinstance(objective, Weighted):
        if len(objective.terms) == 1 and float(objective.weights[0]) == 1.0:
            t = objective.terms[0]
            return (MINUS if t.sense == "min" else "") + t.name + (f" ({t.unit})" if t.unit else "")
        return "score = " + objective.describe().replace("(-", "(" + MINUS)
    return objective.name
