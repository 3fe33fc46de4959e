"""Wall time and peak memory of a whole 10^6-case `parajax sweep`.

Runs the command line, `parajax sweep benchmarks/sweep_million.toml --out
STORE --json` (its default executor: one worker process per core), to the
end in a fresh store, sampling the summed resident memory of the process
tree every 50 ms, and prints one JSON line: wall time, case rate, peak RSS,
the class counts and the machine. `--python` runs another interpreter and
`--path` puts another checkout of parajax first on its path, which is how
the version before a change is timed on the same machine.

    python benchmarks/sweep_million.py [--path ../old-checkout] [--out result.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from sweep_memory import PeakRSS  # noqa: E402


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=os.path.join(HERE, "sweep_million.toml"))
    ap.add_argument("--label", default="", help="a name for this run, kept in the JSON")
    ap.add_argument("--path", default=None, help="a parajax checkout to run instead")
    ap.add_argument("--python", default=sys.executable)
    ap.add_argument("--out", default=None, help="also write the JSON line here")
    args = ap.parse_args(argv)
    env = dict(os.environ)
    if args.path:
        env["PYTHONPATH"] = os.path.abspath(args.path) + os.pathsep + env.get("PYTHONPATH", "")
    tmp = tempfile.mkdtemp(prefix="parajax-million-")
    store = os.path.join(tmp, "million.zarr")
    cmd = [args.python, "-c", "from parajax._cli.main import main; main()", "sweep", args.spec,
           "--out", store, "--json", "--no-progress"]  # fmt: skip
    load0 = os.getloadavg()
    try:
        with PeakRSS() as mem:
            t = time.perf_counter()
            r = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tmp)
            wall = time.perf_counter() - t
        if r.returncode != 0:
            raise SystemExit(f"sweep failed ({r.returncode}): {r.stderr[-3000:]}")
        summary = json.loads(r.stdout.strip().splitlines()[-1])
        version = subprocess.run(
            [args.python, "-c", "import parajax, os; print(os.path.dirname(parajax.__file__))"],
            env=env, capture_output=True, text=True, cwd=tmp,
        ).stdout.strip()  # fmt: skip
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    res = {
        "label": args.label,
        "spec": os.path.relpath(os.path.abspath(args.spec), os.path.dirname(HERE)),
        "parajax": version,
        "wall_s": round(wall, 1),
        "case_rate_per_s": round(1e6 / wall, 1),
        "peak_rss_MiB": round(mem.peak / 2**20, 1),
        "summary": summary,
        "load_avg_start": load0,
        "load_avg_end": os.getloadavg(),
        "machine": {
            "cpu": _cpu_name(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        },
    }
    line = json.dumps(res)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(line + "\n")
    print(line)


if __name__ == "__main__":
    main()
