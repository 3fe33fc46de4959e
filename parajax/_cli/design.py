"""`parajax design SPEC.toml`: optimise line length and porosity (parajax.design).

The spec (TOML, SI units; read by `parajax.design.load_spec`):

    [canopy]      mass (kg, without lines), diameter (D0, m)
    [payload]     mass (kg)
    [lines]       mass_per_length (kg/m, all lines together; default 0)
    [atmosphere]  density (kg/m^3, default 1.225), g (m/s^2, default 9.80665)
    [design]      line_length = [min, max] (m)  or  slenderness = [min, max] (D0/L)
                  porosity = [min, max] (fraction, default [0, 0.4])
    [constraints] V0_min, V0_max (m/s, optional)
    [aero]        C_T0, alpha0_deg, C_Na, C_Ta           (fixed coefficients)
       or  [aero.porosity_table] porosity, C_T0, alpha0_deg, C_Na, C_Ta (lists)
    [objective]   name = weight, e.g. margin = 1.0 (see parajax.design.OBJECTIVES)
    [optimizer]   name ("adam", "sgd", "adabelief"), learning_rate, steps,
                  starts, seed, penalty, outer

The spec must be a regular file of at most 4 MiB (checked before reading);
starts, steps, outer, seed and --grid are capped (parajax.design.MAX_STARTS
and the others; docs/design.md, "Limits") before anything is allocated.

Exit codes: 0 = optimum found (converged or not: see "converged"),
1 = infeasible (the JSON names the violated constraints), 2 = bad spec.
"""

from __future__ import annotations

import os
import sys

from .common import CLIError, emit_json


def register(sub) -> None:
    p = sub.add_parser(
        "design",
        help="optimise line length and porosity for glide stability (parajax.design)",
        description="Gradient-based design of line length L and porosity; see docs/design.md.",
    )
    p.add_argument("spec", help="design spec (TOML); see `parajax examples design_margin`")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--plot",
        default=None,
        metavar="PNG",
        help="write the contour plot with the optimiser path here",
    )
    p.add_argument(
        "--grid",
        type=int,
        default=0,
        metavar="N",
        help="also run an N x N grid search and report its best point",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import design as d

    if args.grid:
        if args.grid < 2:
            raise CLIError(f"--grid must be >= 2, got {args.grid}")
        try:
            d.check_grid_size(args.grid, args.grid)
        except ValueError as exc:
            raise CLIError(f"--grid {args.grid}: {exc}") from None
    try:
        problem, objective, options = d.load_spec(args.spec)
    except d.DesignSpecError as exc:
        raise CLIError(str(exc)) from None
    res = d.optimize(problem, objective, on_infeasible="return", **options)
    out = {
        "spec": os.path.abspath(args.spec),
        "objective_expression": objective.describe(),
        **res.to_dict(),
        "L_bounds": list(problem.L_bounds),
        "porosity_bounds": list(problem.porosity_bounds),
    }
    if args.grid:
        gr = d.grid_search(problem, objective, args.grid)
        out["grid"] = {
            "n": args.grid,
            "feasible": gr.feasible,
            "L": gr.best_L,
            "porosity": gr.best_porosity,
            "objective": gr.best_objective,
            "spacing": list(gr.spacing),
        }
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .._figures import save_figure, style

        with style():
            ax = d.plot_contour(problem, objective, res)
            ax.set_title(f"{os.path.basename(args.spec)}: {ax.get_title(loc='left')}", fontsize=9)
            save_figure(ax.figure, args.plot)
        plt.close(ax.figure)
        out["plot"] = args.plot
    if args.json:
        emit_json(out)
    else:
        if not res.feasible:
            print(res.message, file=sys.stderr)
        for key in ("feasible", "converged", "L", "slenderness", "porosity", "objective", "V0"):
            v = out[key]
            print(f"{key:>12}: {v:.6g}" if isinstance(v, float) else f"{key:>12}: {v}")
        for name, c in res.constraints.items():
            print(f"{name:>12}: {c['text']}: {'ok' if c['satisfied'] else 'VIOLATED'}")
    return 0 if res.feasible else 1
