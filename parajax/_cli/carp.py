"""`parajax carp SPEC --out DIR`: the release point that puts the mean
landing of a dispersion spec on its target (docs/dispersion.md, "The
release point")."""

from __future__ import annotations

from .common import emit_json, note
from .dispersion import precheck


def register(sub) -> None:
    p = sub.add_parser(
        "carp",
        help="the release point (CARP) that puts the mean landing on the target",
        description="Find the release point of the dispersion spec SPEC (which must have a "
        "[target]) that puts its members' mean landing point on the target, fly a check "
        "dispersion from it, and print the miss distance and the descents it took. Each "
        "dispersion is a run directory under --out, so a rerun resumes.",
    )
    p.add_argument("spec", metavar="SPEC", help="dispersion spec (TOML) with a [target]")
    p.add_argument("--out", required=True, metavar="DIR", help="directory of the runs")
    p.add_argument(
        "--heading",
        action="store_true",
        help="also choose the release heading, so that the carrier flies over the target",
    )
    p.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run, precheck=_precheck)


def _precheck(args) -> None:
    args.workers, args.scheduler = None, None
    precheck(args)


def run(args) -> int:
    from .._dispersion.carp import find_release

    note("parajax carp: solving (the first run compiles the solver, later runs reuse it)")
    c = find_release(
        args.spec, args.out, heading=args.heading, progress=False if args.no_progress else None
    )
    if args.json:
        emit_json(c.summary())
    else:
        print(c.describe())
    return 0
