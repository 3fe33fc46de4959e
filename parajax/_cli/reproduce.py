"""`parajax reproduce`: the main job (figures, tables and the reproduction report)."""

from __future__ import annotations

import os

from .common import CLIError, note


def register(sub) -> None:
    p = sub.add_parser(
        "reproduce", help="regenerate the paper's figures and tables and a comparison report"
    )
    p.add_argument("--out", default="parajax-out", metavar="DIR", help="output folder")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=run)


def check_out_dir(out: str) -> None:
    """Create the output folder, or refuse it in one line, before any work."""
    if out == "":
        raise CLIError("--out: empty path")
    if os.path.exists(out) and not os.path.isdir(out):
        raise CLIError(f"--out {out!r} exists and is not a directory")
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as exc:
        raise CLIError(f"--out {out!r}: cannot create it: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise CLIError(f"--out {out!r} is not writable")


def run(args) -> int:
    check_out_dir(args.out)
    note(
        "parajax reproduce: loading the solvers; each step compiles its solve once",
        show=False if args.no_progress else None,
    )
    from .._paper.reproduce import reproduce

    data = reproduce(args.out, progress=not args.no_progress)
    print(
        f"parajax reproduce: {len(data['files'])} files in {data['meta']['elapsed_s']:.0f} s "
        f"-> {args.out}/report.md\n{data['summary']}"
    )
    return 0
