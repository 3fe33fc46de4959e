"""`parajax design SPEC.toml`: optimise line length and porosity (parajax.design).

The spec (TOML, SI units):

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

import math
import os
import sys

import tomllib

from .._files import InputFileError, parse_toml, read_input_text
from .common import CLIError, emit_json

_TABLES = {
    "canopy": {"mass", "diameter"},
    "payload": {"mass"},
    "lines": {"mass_per_length"},
    "atmosphere": {"density", "g"},
    "design": {"line_length", "slenderness", "porosity"},
    "constraints": {"V0_min", "V0_max"},
    "aero": {"C_T0", "alpha0_deg", "C_Na", "C_Ta", "porosity_table"},
    "objective": None,  # names checked against OBJECTIVES
    "optimizer": {"name", "learning_rate", "steps", "starts", "seed", "penalty", "outer"},
}
_TOP = {"name", "description"}
_OPTIMIZERS = ("adam", "sgd", "adabelief")


def register(sub) -> None:
    p = sub.add_parser(
        "design",
        help="optimise line length and porosity for glide stability (parajax.design)",
        description="Gradient-based design of line length L and porosity; see docs/design.md.",
    )
    p.add_argument("spec", help="design spec (TOML); see examples/design_margin.toml")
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


def _show(v) -> str:
    """repr of a spec value for a message, cut to 40 characters."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 10**20:
        return f"an integer of {len(str(abs(v)))} digits"
    try:
        s = repr(v)
    except (RecursionError, ValueError):
        s = f"a {type(v).__name__}"
    return s if len(s) <= 40 else s[:37] + "..."


def _num(spec_path, key, v, *, lo=None, lo_open=False, allow_int=True):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CLIError(f"{spec_path}: key '{key}': expected a number, got {_show(v)}")
    try:
        v = float(v)
    except OverflowError:  # an integer beyond the float range
        raise CLIError(f"{spec_path}: key '{key}': must be finite, got {_show(v)}") from None
    if not math.isfinite(v):
        raise CLIError(f"{spec_path}: key '{key}': must be finite, got {v}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        rel = ">" if lo_open else ">="
        raise CLIError(f"{spec_path}: key '{key}': must be {rel} {lo:g}, got {v:g}")
    return v


def _pair(spec_path, key, v):
    if not isinstance(v, list) or len(v) != 2:
        raise CLIError(f"{spec_path}: key '{key}': expected [min, max], got {_show(v)}")
    return tuple(_num(spec_path, key, x) for x in v)


def _numlist(spec_path, key, v):
    if not isinstance(v, list) or len(v) < 2:
        raise CLIError(f"{spec_path}: key '{key}': expected a list of >= 2 numbers, got {_show(v)}")
    return [_num(spec_path, key, x) for x in v]


def load_spec(path: str):
    """Parse a design spec into (Problem, objective, optimizer options)."""
    import numpy as np

    from .. import design as d
    from .._aero import PolynomialAero

    try:
        # a regular file under the size cap, checked before reading
        doc = parse_toml(read_input_text(path, what="design spec"), path=path, what="design spec")
    except InputFileError as exc:
        raise CLIError(str(exc)) from None
    except tomllib.TOMLDecodeError as exc:
        raise CLIError(f"{path}: TOML syntax error: {exc}") from None
    for key, val in doc.items():
        if key in _TOP:
            continue
        if key not in _TABLES:
            raise CLIError(f"{path}: unknown table '{key}'; allowed: {', '.join(sorted(_TABLES))}")
        if not isinstance(val, dict):
            raise CLIError(f"{path}: '{key}' must be a table")
        allowed = _TABLES[key]
        if allowed is not None:
            for sub in val:
                if sub not in allowed:
                    raise CLIError(
                        f"{path}: key '{key}.{sub}': unknown key; allowed: "
                        + ", ".join(sorted(allowed))
                    )
    for need in ("canopy", "payload", "design"):
        if need not in doc:
            raise CLIError(f"{path}: missing table [{need}]")
    canopy, payload = doc["canopy"], doc["payload"]
    for tname, tab, key in (
        ("canopy", canopy, "mass"),
        ("canopy", canopy, "diameter"),
        ("payload", payload, "mass"),
    ):
        if key not in tab:
            raise CLIError(f"{path}: key '{tname}.{key}': missing required key")
    design = doc["design"]
    kw = {
        "canopy_mass": _num(path, "canopy.mass", canopy["mass"], lo=0.0),
        "diameter": _num(path, "canopy.diameter", canopy["diameter"], lo=0.0, lo_open=True),
        "payload_mass": _num(path, "payload.mass", payload["mass"], lo=0.0, lo_open=True),
    }
    lines = doc.get("lines", {})
    if "mass_per_length" in lines:
        kw["line_mass_per_length"] = _num(
            path, "lines.mass_per_length", lines["mass_per_length"], lo=0.0
        )
    atm = doc.get("atmosphere", {})
    if "density" in atm:
        kw["density"] = _num(path, "atmosphere.density", atm["density"], lo=0.0, lo_open=True)
    if "g" in atm:
        kw["g"] = _num(path, "atmosphere.g", atm["g"], lo=0.0, lo_open=True)
    if ("line_length" in design) == ("slenderness" in design):
        raise CLIError(
            f"{path}: table [design]: give exactly one of line_length = [min, max] (m) or "
            "slenderness = [min, max] (D0/L)"
        )
    for key in ("line_length", "slenderness"):
        if key in design:
            kw[key] = _pair(path, f"design.{key}", design[key])
    if "porosity" in design:
        kw["porosity"] = _pair(path, "design.porosity", design["porosity"])
    cons = doc.get("constraints", {})
    for key in ("V0_min", "V0_max"):
        if key in cons:
            kw[key] = _num(path, f"constraints.{key}", cons[key], lo=0.0, lo_open=True)
    aero = doc.get("aero", {})
    if "porosity_table" in aero:
        extra = set(aero) - {"porosity_table"}
        if extra:
            raise CLIError(
                f"{path}: key 'aero.{sorted(extra)[0]}': give either fixed coefficients or "
                "[aero.porosity_table], not both"
            )
        tab = aero["porosity_table"]
        if not isinstance(tab, dict):
            raise CLIError(f"{path}: 'aero.porosity_table' must be a table, got {_show(tab)}")
        cols = ("porosity", "C_T0", "alpha0_deg", "C_Na", "C_Ta")
        for c in tab:
            if c not in cols:
                raise CLIError(
                    f"{path}: key 'aero.porosity_table.{c}': unknown key; allowed: "
                    + ", ".join(cols)
                )
        vals = {}
        for c in cols:
            if c not in tab:
                raise CLIError(f"{path}: key 'aero.porosity_table.{c}': missing required key")
            vals[c] = _numlist(path, f"aero.porosity_table.{c}", tab[c])
        try:
            model = d.PorosityTable(
                vals["porosity"],
                vals["C_T0"],
                np.radians(vals["alpha0_deg"]),
                vals["C_Na"],
                vals["C_Ta"],
            )
        except ValueError as exc:
            msg = str(exc).splitlines()[0]
            raise CLIError(f"{path}: table [aero.porosity_table]: {msg}") from None
    else:
        C_T0 = _num(path, "aero.C_T0", aero.get("C_T0", 0.7), lo=0.0, lo_open=True)
        a0 = _num(path, "aero.alpha0_deg", aero.get("alpha0_deg", 25.0))
        if not 0.0 < a0 < 90.0:
            raise CLIError(f"{path}: key 'aero.alpha0_deg': must be in (0, 90), got {a0:g}")
        C_Na = _num(path, "aero.C_Na", aero.get("C_Na", 0.552))
        C_Ta = _num(path, "aero.C_Ta", aero.get("C_Ta", -0.1))
        try:
            model = d.FixedCoefficients(C_T0, PolynomialAero(math.radians(a0), C_Na, C_Ta))
        except ValueError as exc:
            raise CLIError(f"{path}: table [aero]: {str(exc).splitlines()[0]}") from None
    kw["aero"] = model
    try:
        problem = d.Problem(**kw)
    except ValueError as exc:
        raise CLIError(f"{path}: {str(exc).splitlines()[0]}") from None
    obj_spec = doc.get("objective", {"margin": 1.0})
    for name in obj_spec:
        if name not in d.OBJECTIVES and name != "pitch_threshold":
            raise CLIError(
                f"{path}: key 'objective.{name}': unknown objective; allowed: "
                + ", ".join(d.OBJECTIVES)
            )
    try:
        objective = d.objective_from_spec(obj_spec)
    except ValueError as exc:
        raise CLIError(f"{path}: table [objective]: {str(exc).splitlines()[0]}") from None
    opt = doc.get("optimizer", {})
    options = {}
    for key, lo, hi in (
        ("steps", 1, d.MAX_STEPS),
        ("starts", 1, d.MAX_STARTS),
        ("seed", 0, d.MAX_SEED),
        ("outer", 1, d.MAX_STEPS),
    ):
        if key in opt:
            v = opt[key]
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise CLIError(
                    f"{path}: key 'optimizer.{key}': expected an integer in [{lo}, {hi}], "
                    f"got {_show(v)}"
                )
            options[key] = int(v)
    for key in ("learning_rate", "penalty"):
        if key in opt:
            options[key] = _num(path, f"optimizer.{key}", opt[key], lo=0.0, lo_open=True)
    name = opt.get("name", "adam")
    if not isinstance(name, str) or name not in _OPTIMIZERS:
        raise CLIError(
            f"{path}: key 'optimizer.name': must be one of {', '.join(_OPTIMIZERS)}, "
            f"got {_show(name)}"
        )
    # the same defaults as `optimize`: 30 steps decaying to 1e-2 with a
    # PitchThreshold term (host loop), else 1000 steps decaying to 1e-4
    host = d._has_threshold(objective)
    steps = options.get("steps", 30 if host else 1000)
    # sizes from the spec, refused before anything is allocated
    try:
        d.check_optimizer_size(
            options.get("starts", 4 if host else 8),
            steps,
            options.get("outer", 10),
            options.get("seed", 0),
        )
    except ValueError as exc:
        raise CLIError(f"{path}: table [optimizer]: {exc}") from None
    if name != "adam":
        import optax

        lr = options.get("learning_rate", 0.05)
        sched = optax.exponential_decay(
            lr, transition_steps=steps, decay_rate=1e-2 if host else 1e-4
        )
        options["optimizer"] = getattr(optax, name)(sched)
    return problem, objective, options


def run(args) -> int:
    from .. import design as d

    if args.grid:
        if args.grid < 2:
            raise CLIError(f"--grid must be >= 2, got {args.grid}")
        try:
            d.check_grid_size(args.grid, args.grid)
        except ValueError as exc:
            raise CLIError(f"--grid {args.grid}: {exc}") from None
    problem, objective, options = load_spec(args.spec)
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

        ax = d.plot_contour(problem, objective, res)
        ax.set_title(os.path.basename(args.spec))
        ax.figure.tight_layout()
        ax.figure.savefig(args.plot, dpi=120)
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
