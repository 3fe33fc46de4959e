"""docs/cli.md, the command-line reference, written from the argparse parsers.

``python -m parajax._cli.reference > docs/cli.md`` regenerates the page:
each command's purpose and usage come from its parser, every flag with its
help text and default, and an example command from `EXAMPLES`.
tests/test_cli_reference.py checks that the page names every command and
every flag the parsers define.
"""

from __future__ import annotations

import argparse
import sys

#: one example per command (run from a directory where the files exist)
EXAMPLES = {
    "simulate": "parajax simulate --preset white-wolf --lateral 40 --t1 400 --out run",
    "sweep": "parajax examples basin\nparajax sweep basin.toml --out basin.zarr --plot basin.png",
    "threshold": "parajax examples cargo\n"
    "parajax threshold --config cargo.toml --mode coning --json",
    "init": "parajax init canopy.toml --canopy flat_circular --diameter 8.5 --payload-mass 100",
    "examples": "parajax examples\nparajax examples design_margin --to .",
    "animate": "parajax animate --preset white-wolf --lateral 40 --t1 200 --out coning.gif",
    "reproduce": "parajax reproduce --out parajax-out",
    "design": "parajax examples design_margin\n"
    "parajax design design_margin.toml --grid 41 --plot design.png",
    "stability": "parajax stability --preset white-wolf --json",
    "charts": "parajax charts --out charts",
    "coning": "parajax coning --preset white-wolf --fig11 fig11.png",
    "gust": "parajax gust --preset white-wolf --intensities 0.05,0.1 --flights 4 --out gust",
    "descend": "parajax examples cargo\nparajax descend cargo.toml --from 2000 --json",
    "dispersion": "parajax examples personnel_dispersion\n"
    "parajax dispersion personnel_dispersion.toml --out drop",
    "carp": "parajax examples personnel_dispersion\n"
    "parajax carp personnel_dispersion.toml --out release",
}

HEADER = """\
# Command-line reference

Each section below is written from the command's own parser, so it says
what `parajax COMMAND --help` says, with an example; `parajax --help` lists
the commands and `parajax --version` prints the version. Angles on
the command line are in degrees and times are the dimensionless
[t\\*](index.md#t-star) unless a flag says otherwise (`descend` works in
metres and seconds). Bad input ends the command with one line on stderr
that names the flag and exit status 2.

<!-- Written by `python -m parajax._cli.reference > docs/cli.md` from the
argparse parsers; tests/test_cli_reference.py checks that every command and
flag is here. -->
"""


def _subparsers(parser: argparse.ArgumentParser):
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))


def _flag(action: argparse.Action) -> str:
    names = ", ".join(f"`{o}`" for o in action.option_strings) or f"`{action.dest}`"
    if action.option_strings and action.nargs != 0:
        names += f" `{action.metavar or action.dest.upper()}`"
    return names


def _help(action: argparse.Action) -> str:
    text = " ".join((action.help or "").split())
    if "%(default)" in text:
        text = text % {"default": action.default}
    elif (
        action.option_strings
        and action.nargs != 0
        and action.default not in (None, False, [], argparse.SUPPRESS)
        and "default" not in text
    ):
        text += f" (default: {action.default})"
    return text.replace("|", "\\|")


def markdown() -> str:
    """The page: every command's purpose, example, usage and flags."""
    from .main import build_parser

    parser = build_parser()
    sub = _subparsers(parser)
    purpose = {a.dest: a.help for a in sub._choices_actions}
    out = [HEADER, "## Commands\n"]
    out += [f"- [`{n}`](#{n}): {purpose.get(n, '')}" for n in parser.commands]
    for name, p in parser.commands.items():
        desc = " ".join((p.description or purpose.get(name) or "").split())
        out += ["", f"## {name}", "", desc, ""]
        if name in EXAMPLES:
            out += ["```bash", EXAMPLES[name], "```", ""]
        usage = " ".join(p.format_usage().split())
        out += ["```text", usage.removeprefix("usage: "), "```", ""]
        out += ["| flag | meaning |", "| --- | --- |"]
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            out.append(f"| {_flag(a)} | {_help(a)} |")
    return "\n".join(out) + "\n"


def main() -> int:
    sys.stdout.write(markdown())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
