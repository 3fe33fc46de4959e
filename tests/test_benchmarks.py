"""The benchmark scripts keep running: a tiny `benchmarks/ensemble.py` run
prints the JSON line with every key issue 7 asks for, and its agreement
checks pass. No timing is asserted (the machines are shared)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ensemble_benchmark_runs_and_agrees():
    cmd = [
        sys.executable,
        str(ROOT / "benchmarks" / "ensemble.py"),
        "--n",
        "48",
        "--no-cores",
        "--scipy-n",
        "3",
        "--scipy-reps",
        "2",
        "--reps",
        "1",
        "--peer-sizes",
        "48",
        "--peer-rounds",
        "1",
        "--peer-dtypes",
        "float64",
        "--json",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    for key in (
        "traj_per_s",
        "ratio_vs_scipy",
        "ratio_vs_naive_vmap",
        "compile_s",
        "steps_mean",
        "steps_max",
        "peak_rss_mib",
        "devices",
    ):
        assert key in res, key
    assert set(res["traj_per_s"]) == {"parajax", "naive_vmap", "scipy"}
    assert res["scipy_n"] == 3 and len(res["scipy_traj_per_s_each_pass"]) == 2
    assert res["all_success"] and res["agree"]
    # the fast path takes the naive path's steps, so it agrees far inside the bound
    assert res["agree_parajax_vs_naive_max_ratio"] < 0.05
    assert res["steps_mean"] == res["naive_steps_mean"]
    assert res["steps_identical_vs_naive"]
    # the numba lanes peer: same steps and codes, and its ratio reported
    assert res["peer_agree"]
    peer = res["vs_numba_lanes"]
    assert set(peer) == {"n48_1core_float64", "n48_2core_float64"}
    for rec in peer.values():
        assert rec["steps_identical"] and rec["codes_identical"]
        assert rec["steps_identical_peer_contract"] and rec["codes_identical_peer_contract"]
        assert rec["max_abs_diff_final"] < 1e-6
        for v in ("", "_contract"):
            assert rec[f"ratio_vs_numba_lanes{v}"] > 0 and 0 < rec[f"fraction_of_rhs_bound{v}"]
            assert len(rec[f"rounds_peer{v}"]) == 1


def test_float32_steps_benchmark_runs():
    """benchmarks/float32_steps.py on a few members: in float64 diffrax, the
    JAX kernel and the numba lanes take the same steps and codes on every
    member; in float32 the codes agree, and the error norm's two summation
    orders differ by float32 rounding, far above float64's."""
    cmd = [sys.executable, "benchmarks/float32_steps.py", "--n", "16", "--m", "2", "--no-peer",
           "--json"]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    pairs64, pairs32 = res["pairs"]["float64"], res["pairs"]["float32"]
    names = ("diffrax~parajax_jax", "diffrax~parajax_numba", "parajax_jax~parajax_numba")
    for name in names:
        assert pairs64[name]["steps_identical_fraction"] == 1.0
        assert pairs64[name]["codes_identical_fraction"] == 1.0
        assert pairs32[name]["codes_identical_fraction"] == 1.0
    norm = res["error_norm"]
    assert norm["accepted_steps"] > 100
    assert norm["float64_two_orders_rel_diff"]["median"] < 1e-9
    assert norm["float32_two_orders_rel_diff"]["median"] > 1e-5
