"""Case rate and peak resident memory of a 10^6-case sweep.

The spec is the basic system's pitch x lateral plane at 1000 x 1000. The
full store (10^6 cases, 4000 chunks) is created, then a measured fraction
of its chunks is run (``--chunks``, default 24 = 6000 cases) with each
executor setting; the process tree's resident memory (this process plus
worker processes) is sampled every 50 ms. Nothing in the sweep loop grows
with the number of cases (inputs are built per chunk from the case index,
results are written per chunk), so the peak of the fraction is the peak of
the full run, and the full run time is n_cases / rate.

    python benchmarks/sweep_memory.py [--chunks 24] [--workers 1 2] [--full]

Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import threading
import time

import psutil

SPEC = {
    "name": "10^6 basin",
    "seed": 0,
    "chunk_size": 250,
    "run": {"t1": 600.0, "n_late": 121},
    "grid": {
        "pitch_deg": {"start": -60.0, "stop": 60.0, "num": 1000},
        "lateral_deg": {"start": 0.0, "stop": 30.0, "num": 1000},
    },
}


class PeakRSS:
    """Peak of the summed RSS of this process and all its descendants."""

    def __init__(self, interval=0.05):
        self.interval = interval
        self.peak = 0
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _sample(self):
        me = psutil.Process()
        total = me.memory_info().rss
        for c in me.children(recursive=True):
            try:
                total += c.memory_info().rss
            except psutil.Error:
                pass
        self.peak = max(self.peak, total)

    def _run(self):
        while not self._stop.is_set():
            self._sample()
            time.sleep(self.interval)

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()
        self._sample()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chunks", type=int, default=24, help="chunks to run per executor setting")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--full", action="store_true", help="run all 10^6 cases (hours on 2 cores)")
    args = ap.parse_args()

    import jax

    import parajax as pj
    from parajax._sweep import load_spec

    # As the CLI does: a persistent XLA cache, so worker processes load the
    # chunk solve compiled by the first chunk instead of compiling it again.
    cache = tempfile.mkdtemp(prefix="parajax-bench-cache-")
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)

    spec = load_spec(SPEC)
    out = {
        "n_cases": spec.n_cases,
        "chunk_size": spec.chunk_size,
        "n_chunks": spec.n_chunks,
        "cpu_count": os.cpu_count(),
        "load_avg_start": os.getloadavg(),
        "runs": [],
    }
    base = tempfile.mkdtemp(prefix="parajax-bench-")
    try:
        for w in args.workers:
            store = os.path.join(base, f"w{w}.zarr")
            n_chunks = None if args.full else args.chunks
            with PeakRSS() as mem:
                t0 = time.perf_counter()
                pj.sweep(spec, store, workers=w, progress=False, max_chunks=1)  # create + compile
                t1 = time.perf_counter()
                ds = pj.sweep(
                    spec,
                    store,
                    resume=True,
                    workers=w,
                    progress=False,
                    max_chunks=None if n_chunks is None else n_chunks - 1,
                )
                t2 = time.perf_counter()
            done = int(ds.chunk_done.sum())
            cases_timed = (done - 1) * spec.chunk_size
            rate = cases_timed / (t2 - t1)
            out["runs"].append(
                {
                    "workers": w,
                    "chunks_done": done,
                    "cases_timed": cases_timed,
                    "first_chunk_s": round(t1 - t0, 2),
                    "timed_s": round(t2 - t1, 2),
                    "case_rate_per_s": round(rate, 1),
                    "peak_rss_MiB": round(mem.peak / 2**20, 1),
                    "full_run_estimate_h": round(spec.n_cases / rate / 3600, 2),
                    "note": "timed part includes worker start-up (import, cached compile)"
                    if w > 1
                    else "in-process, compiled in the first chunk",
                }
            )
            shutil.rmtree(store, ignore_errors=True)
    finally:
        shutil.rmtree(base, ignore_errors=True)
        shutil.rmtree(cache, ignore_errors=True)
    out["load_avg_end"] = os.getloadavg()
    out["full_memory_statement"] = (
        "peak RSS of the full 10^6-case run = peak of the measured fraction: per-chunk memory "
        "is constant; the only state that grows with the sweep is the 4000-entry chunk_done array"
    )
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
