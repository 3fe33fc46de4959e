"""`parajax init [PATH]`: write a commented example config file."""

from __future__ import annotations

import os
import stat

from .common import CLIError, emit_json


def register(sub) -> None:
    p = sub.add_parser(
        "init",
        help="write a commented example system config (TOML, physical units)",
        description="Write a commented example config in physical units (schema: "
        "docs/config.md). Use it with `--config PATH` on any command.",
    )
    p.add_argument("path", nargs="?", default="parachute.toml", help="file to write")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from .._config import EXAMPLE_CONFIG, load_config

    path = args.path
    if os.path.isdir(path):
        raise CLIError(f"{path} is a directory; give a file name such as {path}/parachute.toml")
    if os.path.exists(path) and not args.force:
        raise CLIError(f"{path} exists; use --force to overwrite it")
    if os.path.exists(path) and not stat.S_ISREG(os.stat(path).st_mode):
        # a FIFO would block the write forever, a device would swallow it
        raise CLIError(f"{path} exists and is not a regular file; --force overwrites files only")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise CLIError(f"directory {parent} does not exist")
    try:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(EXAMPLE_CONFIG)
    except OSError as exc:
        raise CLIError(f"cannot write {path}: {exc.strerror}") from None
    system = load_config(path)  # the example must load; a failure here is a bug
    groups = {name: float(getattr(system, name)) for name in ("k", "i", "r_c", "r_ch", "C_T0")}
    if args.json:
        emit_json({"path": path, **groups})
    else:
        print(f"wrote {path}")
        print("  " + ", ".join(f"{k} = {v:.4g}" for k, v in groups.items()))
        print(f"  try: parajax simulate --config {path} --lateral 40")
    return 0
