"""`parajax dispersion SPEC --out DIR`: a Monte Carlo dispersion of descents
(docs/dispersion.md): landing ellipses, GIS files, a figure and a summary."""

from __future__ import annotations

import os

from .common import CLIError, emit_json, note


def register(sub) -> None:
    p = sub.add_parser(
        "dispersion",
        help="Monte Carlo descents through a wind: where they land and how they swing",
        description="Fly the members of the dispersion spec SPEC (see docs/dispersion.md) "
        "chunk by chunk into the directory --out, then write the landing ellipses, "
        "GeoJSON and KML, a figure and a summary. A rerun on the same --out skips the "
        "chunks already done (the spec must be the same).",
    )
    p.add_argument("spec", metavar="SPEC", help="dispersion spec (TOML)")
    p.add_argument("--out", required=True, metavar="DIR", help="directory of the run")
    _common_options(p)
    p.set_defaults(func=run, precheck=precheck)


def _common_options(p) -> None:
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument(
        "--scheduler",
        metavar="ADDR",
        help='fly the chunks on Dask: "local" for a LocalCluster of --workers processes, '
        "or a scheduler's address tcp://HOST:PORT (default: in this process)",
    )
    p.add_argument(
        "--workers", type=int, metavar="N", help="processes of the LocalCluster (default 2)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")


def precheck(args) -> None:
    """Refusals that need no JAX: the spec's file and TOML, the --out path."""
    # (parajax._dispersion loads equinox, which must wait for _prepare_runtime)
    from .._toml import TomlKeyError, read_toml

    if not os.path.lexists(args.spec):
        raise CLIError(f"{args.spec}: dispersion spec does not exist")
    read_toml(args.spec, what="dispersion spec", error=TomlKeyError)
    if args.out == "":
        raise CLIError("--out: empty path")
    if os.path.lexists(args.out) and not os.path.isdir(args.out):
        raise CLIError(f"--out {args.out!r} exists and is not a directory")
    if args.workers is not None and args.workers < 1:
        raise CLIError(f"--workers must be a positive integer, got {args.workers}")
    if args.workers is not None and args.scheduler != "local":
        raise CLIError("--workers sizes a LocalCluster: give it with --scheduler local")
    if args.scheduler is not None and args.scheduler != "local" and "://" not in args.scheduler:
        raise CLIError(
            f'--scheduler {args.scheduler!r}: expected "local" or an address such as tcp://HOST:PORT'
        )


def run(args) -> int:
    from .._dispersion.run import run_dispersion

    note("parajax dispersion: solving (the first run compiles the solver, later runs reuse it)")
    r = run_dispersion(
        args.spec,
        args.out,
        progress=False if args.no_progress else None,
        scheduler=args.scheduler,
        workers=args.workers,
    )
    if args.json:
        emit_json(r.summary())
    else:
        print(r.describe())
    return 0
