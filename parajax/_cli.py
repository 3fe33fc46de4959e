"""Command-line entry point: `parajax <command> ...`.

This module only parses and dispatches. Each command lives in its own
`_cli_<name>.py` module exposing `register(subparsers)`, which adds its
parser and sets `func` to a callable taking the parsed args and returning
an exit code.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ._cli_cache import enable_compilation_cache
from ._cli_common import CLIError
from ._files import one_line

# command name -> module implementing it (one line per command).
COMMANDS = {
    "simulate": "parajax._cli_simulate",
    "sweep": "parajax._cli_sweep",
    "threshold": "parajax._cli_threshold",
    "init": "parajax._cli_init",
    "animate": "parajax._cli_animate",
    "reproduce": "parajax._cli_reproduce",
    "design": "parajax._cli_design",
    "stability": "parajax._cli_stability",
    "charts": "parajax._cli_stability",
    "coning": "parajax._cli_coning",
}


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (exit code 2).

    argparse's own `error` prints the whole usage block first; every other
    input error of the CLI is one line, and so is this one (`--help` still
    shows the usage). Subparsers inherit the class.
    """

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="parajax",
        description="Parachute dynamic stability (White & Wolf 1968) in JAX.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, modname in COMMANDS.items():
        importlib.import_module(modname).register(sub)
    parser.commands = sub.choices  # command name -> its parser
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # reported by the command's own parser, which names the command
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    enable_compilation_cache()  # no-op when parajax/__init__ already did it
    try:
        code = args.func(args)
    except CLIError as exc:
        print(f"parajax {args.command}: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except ValueError as exc:  # validation errors from the library: one line, exit 2
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"parajax {args.command}: error: {one_line(msg)}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output path that cannot be written, a full disk
        where = f"{exc.filename}: " if exc.filename else ""
        msg = one_line(f"{where}{exc.strerror or exc}")
        print(f"parajax {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"parajax {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
