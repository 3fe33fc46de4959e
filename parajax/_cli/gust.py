"""`parajax gust`: fractions of flights that end in coning or in a sustained
pitching oscillation after Dryden turbulence, against its intensity."""

from __future__ import annotations

import math
import os
import sys

from .common import CLIError, add_system_args, emit_json, note, system_from_args

MAX_FLIGHTS = 1_000_000
MAX_INTENSITIES = 1000
#: the smallest --dt and the most filter steps of one flight (as
#: parajax._wind.turbulence's MIN_TURBULENCE_DT and MAX_TURBULENCE_STEPS; a
#: test checks they agree, so --help loads no JAX)
MIN_DT = 1e-4
MAX_STEPS = 2**22
#: the longest --t-turb: the span the seeded air is defined on (T_AIR)
T_AIR = 65536.0


def register(sub) -> None:
    p = sub.add_parser(
        "gust",
        help="fractions of coning and pitching oscillation after Dryden turbulence, "
        "against its intensity",
    )
    add_system_args(p)
    p.add_argument(
        "--intensities",
        default="0,0.02,0.04,0.06,0.08,0.1,0.12",
        help="comma-separated RMS gust speeds sigma/V0, each in [0, 1]",
    )
    p.add_argument("--flights", type=int, default=1000, help="seeded flights per intensity")
    p.add_argument(
        "--scale", type=float, default=30.0, help="scale length of the isotropic turbulence, in L"
    )
    p.add_argument("--t-turb", type=float, default=200.0, help="time in turbulence, t*")
    p.add_argument(
        "--path",
        choices=("fast", "sde"),
        default="fast",
        help="fast: the air sampled on a grid of --step and flown by the ensemble lanes; "
        "sde: the SDE at the step --dt (the same statistics, other air per seed)",
    )
    p.add_argument("--step", type=float, default=0.5, help="the fast path's air grid, t*")
    p.add_argument("--dt", type=float, default=0.1, help="the SDE path's step, t*")
    p.add_argument("--seed", type=int, default=0, help="first noise seed")
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="write study.csv (one row per finished intensity; a rerun resumes from it), "
        "study.json and study.png there",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--progress",
        action="store_true",
        help="show a progress bar on stderr (the default when stderr is a terminal)",
    )
    p.set_defaults(func=run)


def _system_name(args) -> str:
    """The system as the command line named it: its config file or its
    preset, with any --set changes."""
    name = os.path.basename(args.config) if getattr(args, "config", None) else args.preset
    sets = getattr(args, "set", None) or []
    return " ".join([str(name), *sets])


def _intensities(text: str) -> list[float]:
    items = text.split(",")
    for n, x in enumerate(items, start=1):
        if not x.strip():
            raise CLIError(
                f"--intensities must be comma-separated numbers, got {text!r} "
                f"(item {n} of {len(items)} is empty)"
            )
    try:
        vals = [float(x) for x in items]
    except ValueError:
        raise CLIError(f"--intensities must be comma-separated numbers, got {text!r}") from None
    if not 1 <= len(vals) <= MAX_INTENSITIES:
        raise CLIError(f"--intensities must list 1 to {MAX_INTENSITIES} numbers")
    for v in vals:
        if not (math.isfinite(v) and 0.0 <= v <= 1.0):
            raise CLIError(f"--intensities: each must be in [0, 1], got {v:g}")
    if len(set(vals)) != len(vals):
        raise CLIError("--intensities: each intensity may appear only once")
    return vals


def run(args) -> int:
    sigmas = _intensities(args.intensities)
    if not 1 <= args.flights <= MAX_FLIGHTS:
        raise CLIError(f"--flights must be an integer in [1, {MAX_FLIGHTS}], got {args.flights}")
    for name, v, hi in (("--scale", args.scale, 1e6), ("--t-turb", args.t_turb, T_AIR)):
        if not (math.isfinite(v) and 0.0 < v <= hi):
            raise CLIError(f"{name} must be in (0, {hi:g}], got {v:g}")
    if not (math.isfinite(args.dt) and MIN_DT <= args.dt <= min(1.0, args.t_turb)):
        raise CLIError(
            f"--dt must be in [{MIN_DT:g}, {min(1.0, args.t_turb):g}] t*, got {args.dt:g}"
        )
    if args.t_turb / args.dt > MAX_STEPS:
        raise CLIError(
            f"--dt {args.dt:g} over --t-turb {args.t_turb:g} is "
            f"{math.ceil(args.t_turb / args.dt)} filter steps per flight; the limit is "
            f"{MAX_STEPS}: raise --dt to at least {args.t_turb / MAX_STEPS:.3g} or lower --t-turb"
        )
    if not (math.isfinite(args.step) and 0.01 <= args.step <= min(10.0, args.t_turb)):
        raise CLIError(
            f"--step must be in [0.01, {min(10.0, args.t_turb):g}] t*, got {args.step:g}"
        )
    if not 0 <= args.seed < 2**31:
        raise CLIError(f"--seed must be an integer in [0, 2^31), got {args.seed}")
    csv_path = None
    if args.out is not None:
        if args.out == "" or (os.path.exists(args.out) and not os.path.isdir(args.out)):
            raise CLIError(f"--out must be a directory, got {args.out!r}")
        try:
            os.makedirs(args.out, exist_ok=True)
        except OSError as exc:
            raise CLIError(f"cannot create --out {args.out}: {exc.strerror}") from None
        csv_path = os.path.join(args.out, "study.csv")

    from .._wind.study import plot_turbulence_study, turbulence_study

    system = system_from_args(args)
    if system.batch_shape != ():
        raise CLIError("gust takes one system, not a batch")
    # a progress bar on a terminal, or wherever it is asked for
    progress = bool(args.progress or sys.stderr.isatty())
    note(f"{len(sigmas)} intensities x {args.flights} flights", show=args.progress or None)
    try:
        study = turbulence_study(
            system,
            sigmas,
            args.flights,
            scale=args.scale,
            t_turb=args.t_turb,
            dt=args.dt,
            seed=args.seed,
            csv_path=csv_path,
            progress=progress,
            path=args.path,
            step=args.step,
        )
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    out = {"settings": study.settings, "rows": study.rows()}
    if args.out is not None:
        import json

        try:
            with open(os.path.join(args.out, "study.json"), "w") as fh:
                json.dump(out, fh, indent=1)
            out["figure"] = plot_turbulence_study(
                study, os.path.join(args.out, "study.png"), system_name=_system_name(args)
            )
        except OSError as exc:
            raise CLIError(f"cannot write to --out {args.out}: {exc.strerror}") from None
    if args.json:
        emit_json(out)
        return 0
    print(
        f"{'sigma/V0':>9} {'n':>7} {'coning':>22} {'pitching osc.':>22} {'glide':>8} {'other':>6}"
    )
    for r in out["rows"]:
        other = r["n"] - r["coning"] - r["pitching_oscillation"] - r["glide"]
        cone = f"{r['coning_fraction']:.3f} [{r['coning_low']:.3f}, {r['coning_high']:.3f}]"
        osc = (
            f"{r['pitching_oscillation_fraction']:.3f} "
            f"[{r['pitching_oscillation_low']:.3f}, {r['pitching_oscillation_high']:.3f}]"
        )
        print(
            f"{r['intensity']:>9.3f} {r['n']:>7d} {cone:>22} {osc:>22} {r['glide']:>8d} {other:>6d}"
        )
    print("fractions with 95 % Wilson intervals")
    return 0
