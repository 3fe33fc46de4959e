"""`parajax sweep SPEC.toml --out STORE`: run a sweep into a Zarr store."""

from __future__ import annotations

import os

from ._cli_common import CLIError, emit_json


def register(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a grid/random sweep of systems and disturbances into a Zarr store",
        description="Run the sweep described by SPEC.toml (see docs/sweeps.md) chunk by "
        "chunk into the Zarr store --out. A killed run continues with --resume; a "
        "finished store is left as it is.",
    )
    p.add_argument("spec", metavar="SPEC.toml", help="sweep spec (TOML)")
    p.add_argument("--out", required=True, metavar="STORE", help="Zarr store directory")
    p.add_argument("--resume", action="store_true", help="continue an unfinished store")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: one per core for 8+ chunks; 1 = in-process)",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--scheduler", default=None, metavar="ADDR", help="Dask scheduler tcp://HOST:PORT"
    )
    g.add_argument(
        "--dask-workers",
        type=int,
        default=None,
        metavar="N",
        help="start a Dask LocalCluster of N workers",
    )
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--plot", default=None, metavar="PNG", help="also write the basin figure here")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=run)


def run(args) -> int:
    from ._basin import class_fractions, plot_basin
    from ._sweep import load_spec, sweep

    if args.dask_workers is not None and args.dask_workers < 1:
        raise CLIError(f"--dask-workers must be >= 1, got {args.dask_workers}")
    if args.workers is not None and args.workers < 1:
        raise CLIError(f"--workers must be >= 1, got {args.workers}")
    if not os.path.isfile(args.spec):
        raise CLIError(f"spec file {args.spec!r} does not exist")
    spec = load_spec(args.spec)
    ds = sweep(
        spec,
        args.out,
        resume=args.resume,
        workers=args.workers,
        scheduler=args.scheduler,
        dask_workers=args.dask_workers,
        progress=not args.no_progress,
    )
    fr = class_fractions(ds)
    summary = {
        "store": args.out,
        "n_cases": spec.n_cases,
        "chunks_done": int(ds.chunk_done.sum()),
        "n_chunks": spec.n_chunks,
        "fractions": {str(m): float(f) for m, f in zip(fr.motion.values, fr.fraction.values)},
    }
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        fig = plot_basin(ds)
        fig.savefig(args.plot, dpi=120)
        summary["plot"] = args.plot
    if args.json:
        emit_json(summary)
    else:
        print(f"{args.out}: {summary['chunks_done']}/{spec.n_chunks} chunks, {spec.n_cases} cases")
        for m in fr.motion.values:
            row = fr.sel(motion=m)
            print(
                f"  {str(m):>22}: {int(row['count']):8d}  {float(row.fraction):.4f} "
                f"[{float(row.lower):.4f}, {float(row.upper):.4f}]"
            )
    return 0
