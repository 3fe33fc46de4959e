"""`parajax reproduce`: the main job (figures, tables and the reproduction report)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser(
        "reproduce", help="regenerate the paper's figures and tables and a comparison report"
    )
    p.add_argument("--out", default="parajax-out", help="output folder (default: parajax-out)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from .._reproduce import reproduce

    data = reproduce(args.out, progress=not args.no_progress)
    print(
        f"parajax reproduce: {len(data['files'])} files in {data['meta']['elapsed_s']:.0f} s "
        f"-> {args.out}/report.md\n{data['summary']}"
    )
    return 0
