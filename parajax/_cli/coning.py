"""`parajax coning`: the exact coning solution (Eqs. 35-38) of one system."""

from __future__ import annotations

import math

from .common import CLIError, add_system_args, emit_json, system_from_args

# Caps on the scan of Eq. 35 (one residual per grid point, one bisection per
# root kept): far above what any aero curve needs, far below what exhausts memory.
MAX_N_GRID = 100_000
MAX_ROOTS = 64


def register(sub) -> None:
    p = sub.add_parser(
        "coning", help="solve Eq. 35 for the steady coning angle, rate and descent speed"
    )
    add_system_args(p)
    p.add_argument(
        "--n-grid", type=int, default=256, help="sign-change scan points on (alpha0, 90 deg)"
    )
    p.add_argument("--max-roots", type=int, default=4, help="roots of Eq. 35 to keep")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--fig11", default=None, metavar="PNG", help="also write Fig. 11 to this path")
    p.set_defaults(func=run)


def run(args) -> int:
    from .._coning import coning
    from .._paper.coning import plot_fig11

    if not 8 <= args.n_grid <= MAX_N_GRID:
        raise CLIError(f"--n-grid must be an integer in [8, {MAX_N_GRID}], got {args.n_grid}")
    if not 1 <= args.max_roots <= MAX_ROOTS:
        raise CLIError(f"--max-roots must be an integer in [1, {MAX_ROOTS}], got {args.max_roots}")
    system = system_from_args(args)
    if system.batch_shape != ():
        raise CLIError("coning on the command line takes one system, not a batch")
    sol = coning(system, n_grid=args.n_grid, max_roots=args.max_roots)
    mask = [bool(m) for m in sol.root_mask]
    roots = [math.degrees(float(r)) for r, m in zip(sol.roots, mask) if m]
    valid = bool(sol.valid)

    def num(x):
        return float(x) if valid else None

    out = {
        "valid": valid,
        "beta_deg": math.degrees(float(sol.beta)) if valid else None,
        "Vc": num(sol.Vc),
        "gamma_dot": num(sol.gamma_dot),
        "omega": num(sol.omega),
        "sigma_deg": math.degrees(float(sol.sigma)) if valid else None,
        "u0": num(sol.u0),
        "p0": num(sol.p0),
        "a": float(sol.a),
        "b": float(sol.b),
        "roots_deg": roots,
        "n_roots": int(sol.n_roots),
        "root_index": int(sol.index),
    }
    if args.fig11:
        try:
            out["fig11"] = plot_fig11(args.fig11)
        except OSError as exc:
            raise CLIError(f"cannot write --fig11 {args.fig11}: {exc.strerror}") from None
    if args.json:
        emit_json(out)
    else:
        for k, v in out.items():
            print(f"{k:>12}: {v:.6g}" if isinstance(v, float) else f"{k:>12}: {v}")
        if not valid:
            print("no coning solution: Eq. 35 has no physical root in (alpha0, 90 deg)")
    return 0
