"""`parajax design SPEC.toml`: optimise two design variables, by default line
length and porosity (parajax.design).

The spec (TOML, SI units; read by `parajax.design.load_spec`):

    [canopy]      mass (kg, without lines), diameter (D0, m)
    [payload]     mass (kg)
    [lines]       mass_per_length (kg/m, all lines together; default 0)
    [atmosphere]  density (kg/m^3, default 1.225), g (m/s^2, default 9.80665)
    [design]      line_length = [min, max] (m)  or  slenderness = [min, max] (D0/L)
                  porosity = [min, max] (fraction, default [0, 0.4])
                  with system = "CONFIG.toml": any two of the config keys
                  "lines.length", "canopy.porosity", "payload.mass",
                  "canopy.mass", "canopy.diameter", "atmosphere.altitude",
                  "atmosphere.density" = [min, max] (the config's units)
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
        help="optimise line length and porosity (or two other config keys) for glide "
        "stability (parajax.design)",
        description="Gradient-based design of line length L and porosity, or of any two "
        "physical config keys; see docs/design.md.",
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
    p.add_argument(
        "--no-progress", action="store_true", help="hide the progress bars (shown on a terminal)"
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from tqdm.auto import tqdm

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
    show = sys.stderr.isatty() and not args.no_progress
    stages = 1 + bool(args.grid) + bool(args.plot)
    with tqdm(total=stages, desc="design", unit="stage", disable=not show) as bar:
        n_starts = options.get("starts", "default")
        bar.set_postfix_str(f"optimize: {n_starts} starts (the first run compiles)")
        res = d.optimize(problem, objective, on_infeasible="return", progress=show, **options)
        bar.update(1)
        out = {
            "spec": os.path.abspath(args.spec),
            "objective_expression": objective.describe(),
            **res.to_dict(),
            "L_bounds": list(problem.L_bounds),
            "porosity_bounds": list(problem.porosity_bounds),
            "porosity_unit": "fraction (geometric porosity: open area / canopy area)",
            "units": {n: v["unit"] for n, v in res.variables.items()},
            "time_unit_s": res.L / res.V0 if res.V0 > 0 else None,
        }
        if args.grid:
            bar.set_postfix_str(f"grid {args.grid} x {args.grid}")
            gr = d.grid_search(problem, objective, args.grid, progress=show)
            out["grid"] = {
                "n": args.grid,
                "feasible": gr.feasible,
                "L": gr.best_L,
                "porosity": gr.best_porosity,
                "objective": gr.best_objective,
                "spacing": list(gr.spacing),
                "V0": _grid_V0(gr),
                "variables": {
                    name: {"value": best, "unit": res.variables[name]["unit"], "spacing": step}
                    for name, best, step in zip(gr.variables, (gr.best_x, gr.best_y), gr.spacing)
                },
            }
            bar.update(1)
        if args.plot:
            bar.set_postfix_str("plot")
            out["plot"] = _plot(d, problem, objective, res, args)
            bar.update(1)
    if args.json:
        emit_json(out)
    else:
        if not res.feasible:
            print(res.message, file=sys.stderr)
        _print_text(out, problem)
    return 0 if res.feasible else 1


def _grid_V0(gr):
    """V0 at the grid's best point (None where no point is feasible)."""
    import numpy as np

    if not gr.feasible:
        return None
    i = int(np.argmin(np.abs(gr.x - gr.best_x)))
    j = int(np.argmin(np.abs(gr.y - gr.best_y)))
    return float(gr.V0[i, j])


def _plot(d, problem, objective, res, args) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._figures import save_figure, style

    with style():
        ax = d.plot_contour(problem, objective, res)
        save_figure(ax.figure, args.plot)
    plt.close(ax.figure)
    return args.plot


def _print_text(out, problem) -> None:
    """The optimum beside the starting design (and the grid's best point),
    each quantity with its unit, the V0 constraints, and a warning for each
    variable at a bound."""

    def cell(v, fmt=".5g"):
        if v is None or (isinstance(v, float) and v != v):
            return "-"
        return format(v, fmt) if isinstance(v, float) else str(v)

    grid = out.get("grid")
    start = out["start"]
    cols = ["start", "optimum"] + ([f"grid {grid['n']}x{grid['n']}"] if grid else []) + ["bounds"]
    L_lo, L_hi = out["L_bounds"]
    p_lo, p_hi = out["porosity_bounds"]
    x_lo, x_hi = problem.x_bounds
    varied = set(problem.variables)
    L_varied = bool(varied & {"line_length", "slenderness"})
    rows = [
        ("L (m)", start["L"], out["L"], grid and grid["L"],
         f"[{L_lo:.4g}, {L_hi:.4g}]" if L_varied else "fixed"),
        ("D0/L", start["slenderness"], out["slenderness"], None,
         f"[{x_lo:.4g}, {x_hi:.4g}]" if problem.variable == "slenderness" else ""),
        ("porosity (fraction)", start["porosity"], out["porosity"], grid and grid["porosity"],
         f"[{p_lo:g}, {p_hi:g}]" if "porosity" in varied else "fixed"),
    ]  # fmt: skip
    for name, var in out["variables"].items():
        if name in ("line_length", "slenderness", "porosity"):
            continue
        lo, hi = var["bounds"]
        g = grid and grid["variables"][name]["value"]
        rows.append((f"{name} ({var['unit']})", start[name], var["value"], g,
                     f"[{lo:.4g}, {hi:.4g}]"))  # fmt: skip
    rows += [
        ("V0 (m/s)", start["V0"], out["V0"], grid and grid["V0"], _v0_bounds(problem)),
        ("objective", start["objective"], out["objective"], grid and grid["objective"], ""),
        ("meets V0 bounds", start["feasible"], out["feasible"], grid and grid["feasible"], ""),
    ]  # fmt: skip
    print(f"objective: maximise {out['objective_expression']}")
    print(f"{'':>20}  " + "  ".join(f"{c:>12}" for c in cols))
    for name, *vals, bounds in rows:
        body = [cell(v) for v in vals[:2]] + ([cell(vals[2])] if grid else [])
        print(f"{name:>20}  " + "  ".join(f"{v:>12}" for v in body) + f"  {bounds:>12}")
    print(f"{'converged':>20}: {out['converged']} ({out['message']})")
    print(f"{'start':>20}: the start that led to the optimum ({out['starts']} starts)")
    for name, c in out["constraints"].items():
        if name.startswith("V0"):
            print(f"{name:>20}: {c['text']}: {'ok' if c['satisfied'] else 'VIOLATED'}")
    for line in out["warnings"]:
        print(line)


def _v0_bounds(problem) -> str:
    lo, hi = problem.V0_bounds
    return f"[{lo:g}, {hi:g}]"
