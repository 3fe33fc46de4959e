"""The first call of `descend` in a fresh process, with an empty compilation
cache: where its seconds go, and the command line's wall time.

Each round runs, in its own Python process with its own empty cache
directory (`PARAJAX_CACHE_DIR` and `JAX_COMPILATION_CACHE_DIR` both point
at it, so no earlier compilation is reused):

  cargo      `descend("parajax/examples/cargo.toml", 2000.0)`
  personnel  `descend("parajax/examples/personnel.toml", 3000.0, pitch=0.05)`
  cli        `parajax descend parajax/examples/cargo.toml --from 2000 --json`

For the two library cases the child times `import parajax`, the first
call, the same call again and a call from 500 m higher (`time.perf_counter`,
the result read back; the higher release saves more points, so its solve
is compiled again), and splits the first call by JAX's own compile events:
tracing, lowering to MLIR and the XLA compiles (their count and seconds;
each separately compiled function and each eager operation is one), and
gives its CPU seconds (`time.process_time`, less sensitive to other jobs
on a shared machine than the wall time). The CLI case is the wall time
of the whole process (Python start-up and imports included), with its
persistent cache on, as every user's first run has it. The cases rotate
order from round to round (the machine may be shared); every figure is the
median over the rounds, with the min and max.

`--root DIR` times the parajax of another checkout (a commit before a
change, say) with this script and these configs.

Usage:
  python benchmarks/descend_first_call.py                  # 5 rounds
  python benchmarks/descend_first_call.py --rounds 3 --out benchmarks/results/x.json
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
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CARGO = os.path.join(ROOT, "parajax", "examples", "cargo.toml")
PERSONNEL = os.path.join(ROOT, "parajax", "examples", "personnel.toml")
CASES = {
    "cargo": (CARGO, 2000.0, {}),
    "personnel": (PERSONNEL, 3000.0, {"pitch": 0.05}),
}

# the child: one case, its first and second call, JAX's compile events
_CHILD = r"""
import collections, json, sys, time
t0 = time.perf_counter()
import jax
from jax import monitoring
seconds = collections.Counter()
count = collections.Counter()
def listen(event, duration, **kw):
    seconds[event] += duration
    count[event] += 1
monitoring.register_event_duration_secs_listener(listen)
import parajax as pj
path, altitude, kw = json.loads(sys.argv[1])
t1 = time.perf_counter()
c1 = time.process_time()
d = pj.descend(path, altitude, **kw)
float(d.time_to_ground)
t2 = time.perf_counter()
c2 = time.process_time()
first = dict(seconds), dict(count)
d2 = pj.descend(path, altitude, **kw)
float(d2.time_to_ground)
t3 = time.perf_counter()
second = dict(count)
d3 = pj.descend(path, altitude + 500.0, **kw)
float(d3.time_to_ground)
t4 = time.perf_counter()
ev = lambda name: "/jax/core/compile/" + name
print(json.dumps({
    "import_s": t1 - t0,
    "first_call_s": t2 - t1,
    "second_call_s": t3 - t2,
    "first_call_cpu_s": c2 - c1,
    "trace_s": first[0].get(ev("jaxpr_trace_duration"), 0.0),
    "lower_s": first[0].get(ev("jaxpr_to_mlir_module_duration"), 0.0),
    "xla_compile_s": first[0].get(ev("backend_compile_duration"), 0.0),
    "xla_compiles": first[1].get(ev("backend_compile_duration"), 0),
    "second_call_compiles": second.get(ev("backend_compile_duration"), 0)
    - first[1].get(ev("backend_compile_duration"), 0),
    "higher_release_call_s": t4 - t3,
    "time_to_ground_s": float(d.time_to_ground),
    "num_steps": int(d.num_steps),
}))
"""


def _cli() -> list[str]:
    exe = os.path.join(os.path.dirname(sys.executable), "parajax")
    if not os.path.isfile(exe):
        exe = shutil.which("parajax")
    return [exe] if exe else [sys.executable, "-m", "parajax._cli"]


def _env(cache: str, root: str) -> dict:
    env = dict(os.environ, PARAJAX_CACHE_DIR=cache, JAX_COMPILATION_CACHE_DIR=cache)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def run_case(name: str, root: str = ROOT) -> dict:
    """One fresh process of case `name` with an empty cache directory,
    importing the parajax found in `root`."""
    with tempfile.TemporaryDirectory() as cache:
        if name == "cli":
            cmd = [*_cli(), "descend", CARGO, "--from", "2000", "--json"]
            t = time.perf_counter()
            r = subprocess.run(cmd, capture_output=True, text=True, env=_env(cache, root), cwd=root)
            wall = time.perf_counter() - t
            if r.returncode != 0:
                raise RuntimeError(r.stderr[-2000:])
            return {"wall_s": wall, "time_to_ground_s": json.loads(r.stdout)["time_to_ground_s"]}
        path, altitude, kw = CASES[name]
        r = subprocess.run(
            [sys.executable, "-c", _CHILD, json.dumps([path, altitude, kw])],
            capture_output=True,
            text=True,
            env=_env(cache, root),
            cwd=root,
        )
        if r.returncode != 0:
            raise RuntimeError(r.stderr[-2000:])
        return json.loads(r.stdout.strip().splitlines()[-1])


def _stats(values: list[float]) -> dict:
    return {
        "median": round(statistics.median(values), 3),
        "min": round(min(values), 3),
        "max": round(max(values), 3),
    }


def run(rounds: int, root: str = ROOT) -> dict:
    names = [*CASES, "cli"]
    got: dict[str, list[dict]] = {n: [] for n in names}
    load_before = os.getloadavg()[:2]
    for r in range(rounds):
        k = r % len(names)
        for name in names[k:] + names[:k]:
            got[name].append(run_case(name, root))
    out: dict = {"benchmark": "descend_first_call", "rounds": rounds}
    for name in CASES:
        rows = got[name]
        med = {
            key: round(statistics.median(row[key] for row in rows), 3)
            for key in rows[0]
            if key not in ("time_to_ground_s", "num_steps")
        }
        out[name] = {
            **med,
            "first_call": _stats([row["first_call_s"] for row in rows]),
            "second_call": _stats([row["second_call_s"] for row in rows]),
            "time_to_ground_s": rows[0]["time_to_ground_s"],
            "num_steps": rows[0]["num_steps"],
        }
    out["first_call_s"] = out["cargo"]["first_call_s"]
    out["second_call_s"] = out["cargo"]["second_call_s"]
    out["first_call"] = out["cargo"]["first_call"]
    out["cli"] = {
        "command": "parajax descend parajax/examples/cargo.toml --from 2000 --json",
        "wall": _stats([row["wall_s"] for row in got["cli"]]),
        "time_to_ground_s": got["cli"][0]["time_to_ground_s"],
    }
    out.update(
        cores=os.cpu_count(),
        load_avg_before=[round(x, 2) for x in load_before],
        load_avg_after=[round(x, 2) for x in os.getloadavg()[:2]],
        python=platform.python_version(),
        generated=time.strftime("%Y-%m-%d %H:%M:%S"),
    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="rounds (default: 5)")
    ap.add_argument("--out", default=None, help="also write the JSON line here")
    ap.add_argument(
        "--root", default=ROOT, help="the checkout whose parajax is timed (default: this one)"
    )
    args = ap.parse_args()
    line = json.dumps(run(args.rounds, os.path.abspath(args.root)))
    print(line)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(line + "\n")


if __name__ == "__main__":
    main()
