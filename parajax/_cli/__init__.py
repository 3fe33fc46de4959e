"""The `parajax` command line: argparse and formatting only, one module per command.

`main` (in `main.py`) parses and dispatches; nothing heavy is imported until a
command runs, so `parajax --help` answers at once.
"""

from .main import main as main

__all__ = ["main"]
