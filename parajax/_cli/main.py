"""Command-line entry point: `parajax <command> ...`.

This module only parses and dispatches. Each command lives in its own module
of this package exposing `register(subparsers)`, which adds its parser and sets
`func` to a callable taking the parsed args and returning an exit code. The
command modules import nothing heavy at the top, so `--help` answers at once;
JAX and the solvers load only when a command runs.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from .._files import one_line
from .._version import __version__
from .common import PRESET_NAMES, CLIError

# command name -> module implementing it (one line per command).
COMMANDS = {
    "simulate": "parajax._cli.simulate",
    "sweep": "parajax._cli.sweep",
    "threshold": "parajax._cli.threshold",
    "init": "parajax._cli.init",
    "examples": "parajax._cli.examples",
    "animate": "parajax._cli.animate",
    "reproduce": "parajax._cli.reproduce",
    "design": "parajax._cli.design",
    "stability": "parajax._cli.stability",
    "charts": "parajax._cli.stability",
    "coning": "parajax._cli.coning",
    "gust": "parajax._cli.gust",
    "descend": "parajax._cli.descend",
    "dispersion": "parajax._cli.dispersion",
    "carp": "parajax._cli.carp",
}


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help that shows each option's default, unless the help text names it already.

    Flags (default False) and options without a default (None) show none.
    """

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if default is None or default is False or default == [] or default is argparse.SUPPRESS:
            return text
        if "default" in text:
            return text
        if not action.option_strings and action.nargs not in (argparse.OPTIONAL, "*"):
            return text
        return text + " (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (exit code 2).

    argparse's own `error` prints the whole usage block first; every other
    input error of the CLI is one line, and so is this one (`--help` still
    shows the usage). Subparsers inherit the class and the help formatter.
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


DESCRIPTION = f"""\
Parachute dynamic stability (White & Wolf 1968) in JAX.

Start with `parajax examples` (example specs and configs to copy) or
`parajax init` (a commented system config). Every command takes --help.
Systems: --config FILE, or --preset NAME, one of
  {", ".join(PRESET_NAMES)}.
Pitch sign: the velocity stays the glide velocity, so alpha = alpha0 - pitch
at t* = 0 (a negative pitch raises the angle of attack)."""


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="parajax",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--version", action="version", version=f"parajax {__version__}", help="print the version"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for modname in dict.fromkeys(COMMANDS.values()):
        importlib.import_module(modname).register(sub)
    parser.commands = sub.choices  # command name -> its parser
    return parser


def _prepare_runtime() -> None:
    """What the command sets up before the library loads, in this order.

    equinox's runtime checks compile to host callbacks, and JAX never writes a
    computation with host callbacks to its persistent compilation cache, so
    every CLI call would recompile the solve. With EQX_ON_ERROR=nan the checks
    become NaN-fills instead; the solves run with throw=False and report
    failures as per-member result codes, so nothing is lost. equinox reads the
    variable when it is first imported: where it is loaded already (`main`
    called from Python), the caller's setting stands. Library users keep
    equinox's default (raise).

    The persistent compilation cache and float64 must be configured before JAX
    compiles anything at all.
    """
    if "equinox" not in sys.modules:
        os.environ.setdefault("EQX_ON_ERROR", "nan")
    from .._x64 import enable_x64
    from .cache import enable_compilation_cache

    enable_x64()
    enable_compilation_cache()


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # reported by the command's own parser, which names the command
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        # refusals that need no JAX come before it loads (seconds): a command
        # may set `precheck` beside `func`
        precheck = getattr(args, "precheck", None)
        if precheck is not None:
            precheck(args)
        _prepare_runtime()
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
