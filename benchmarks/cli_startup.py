"""Start-up time of the `parajax` command: `--help`, `simulate --help`, `--version`.

Each command runs in a fresh subprocess, interleaved with `python -c pass` (the
interpreter's own start-up, the baseline) in the same rounds, so a busy
machine slows both alike. Prints one JSON line: the median wall time of each,
and each command's time over the baseline.

    python benchmarks/cli_startup.py [--rounds 15] [--out results/cli-startup.json]

The command is the `parajax` console script when it is installed and imports
the package found first on sys.path (PYTHONPATH), else `python -m parajax._cli`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import time


def _command() -> tuple[list[str], str]:
    # the script beside this interpreter, not a version manager's shim on PATH,
    # whose own start-up (a shell and a lookup) is no part of parajax's
    exe = os.path.join(os.path.dirname(sys.executable), "parajax")
    if not os.path.isfile(exe):
        exe = shutil.which("parajax")
    return ([exe], "console script") if exe else ([sys.executable, "-m", "parajax._cli"], "-m")


def _time(cmd: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=15, help="rounds (default: 15)")
    ap.add_argument("--out", default=None, help="also write the JSON here")
    args = ap.parse_args()
    cli, how = _command()
    cases = {
        "baseline_python_c_pass": [sys.executable, "-c", "pass"],
        "help": [*cli, "--help"],
        "simulate_help": [*cli, "simulate", "--help"],
        "version": [*cli, "--version"],
    }
    for cmd in cases.values():  # warm the OS file cache and the .pyc files
        _time(cmd)
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.rounds):
        for key, cmd in cases.items():
            times[key].append(_time(cmd))
    med = {k: statistics.median(v) for k, v in times.items()}
    base = med["baseline_python_c_pass"]
    out = {
        "benchmark": "cli_startup",
        "command": how,
        "rounds": args.rounds,
        "median_s": {k: round(v, 4) for k, v in med.items()},
        "over_baseline_s": {
            k: round(v - base, 4) for k, v in med.items() if k != "baseline_python_c_pass"
        },
        "max_s": {k: round(max(v), 4) for k, v in times.items()},
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "generated": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    line = json.dumps(out)
    print(line)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(line + "\n")


if __name__ == "__main__":
    main()
