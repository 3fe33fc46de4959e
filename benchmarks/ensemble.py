"""Ensemble throughput of parajax against two baselines, timed in one run.

Workload: the basic system of Eq. 31 (C_Na = 0.552, `presets.white_wolf()`),
N disturbances drawn uniformly in pitch and lateral displacement, each in
[-40, 40] deg (seed 0), integrated from the disturbed glide to t* = 200 at
rtol = 1e-6, atol = 1e-8 (absolute tolerance on every dimensionless state
component; the states are O(1) except the positions, which grow to ~200).
Only the final state is kept.

Methods:
  parajax      `parajax.simulate_ensemble(system, y0, 200, ts=[200], ...)`,
               the batched fast path as a user calls it (all JAX devices).
  naive_vmap   `jax.jit(jax.vmap(diffrax.diffeqsolve))`, Tsit5 + PIDController,
               on `parajax.vector_field`, on one device.
  scipy        `scipy.integrate.solve_ivp(method="RK45")` in a Python loop over
               --scipy-n cases spread evenly over the N, with the
               plain-NumPy/`math` scalar vector field below (quaternion
               attitude, same equations), and its rate scaled to
               per-trajectory throughput. It runs first, in a fresh process
               that never imports JAX; --scipy-reps passes in all, the later
               ones alternating with more timings of parajax, best of each
               kept. Timed in the JAX process after the JAX runs, the same
               loop ran up to 1.9x slower (16 against 30 traj/s, measured),
               which would inflate ratio_vs_scipy.

Agreement: every final state of parajax is compared with naive_vmap (all N
cases) and scipy with naive_vmap (its subset). A rtol = 1e-6 solve over
~500 steps has a global error of up to about the local tolerance times the
number of steps, so the check is, per case and component,
    |a - b| <= num_steps * (atol + rtol * |b|),
and the worst ratio is printed (`agree_*_max_ratio`, pass if <= 1). A tight
reference (rtol = 1e-11) on the scipy cases gives each method's actual
global error.

Timings exclude warm-up (the first call, which compiles, is timed separately
as `compile_s`) and block until every result is ready. The machine may be
shared: `load_avg` (1-minute load average before/after) is recorded.

Usage:
  python benchmarks/ensemble.py --json                # default run (N = 4096)
  python benchmarks/ensemble.py --json --scaling      # + N = 256 ... 65536
  python benchmarks/ensemble.py --n 1000000 --no-baselines   # e.g. on a GPU
  python benchmarks/ensemble.py --cli-cache           # persistent-cache check
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

# Host CPU devices must be requested before JAX starts; this is what a user
# does to use every core with `simulate_ensemble` on a CPU.
if "--worker" not in sys.argv:
    os.environ.setdefault(
        "XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}"
    )

import numpy as np  # noqa: E402

T1 = 200.0
RTOL = 1e-6
ATOL = 1e-8
SEED = 0
HERE = os.path.dirname(os.path.abspath(__file__))


# ---------------------------------------------------------------------------
# The scipy baseline's vector field: the same equations (Eqs. 5, quaternion
# attitude, Eq. 32 polynomial curves) on Python floats, as a scipy user writes it.
# ---------------------------------------------------------------------------


def make_numpy_rhs(k, i, r_c, r_ch, C_T0, alpha0, C_Na, C_Ta):
    sq = math.sqrt
    two_k = 2.0 * k
    two_i = 2.0 * i * (1.0 + r_c)

    def rhs(t, y):
        u, v, w, p, q, e0, e1, e2, e3 = y[:9]
        n = sq(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
        q0, q1, q2, q3 = e0 / n, e1 / n, e2 / n, e3 / n
        gx = 2.0 * (q1 * q3 - q0 * q2)
        gy = 2.0 * (q2 * q3 + q0 * q1)
        gz = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
        u_c = u - q / (1.0 + r_c)
        v_c = v + p / (1.0 + r_c)
        cross = sq(u_c * u_c + v_c * v_c)
        Vc = sq(w * w + cross * cross)
        alpha = math.atan2(cross, w)
        C_N = alpha0 * C_Na * (alpha / alpha0) * (alpha / alpha0 - 1.0)
        C_T = C_T0 + 0.5 * C_Ta * alpha0 * ((alpha / alpha0) ** 2 - 1.0)
        if cross > 0.0:
            F_x = C_N * Vc * Vc * u_c / cross
            F_y = C_N * Vc * Vc * v_c / cross
        else:
            F_x = F_y = 0.0
        du = -F_x / two_k - C_T0 / two_k * (-gx) - q * w
        dv = -F_y / two_k + C_T0 / two_k * gy + p * w
        dw = -C_T * Vc * Vc / two_k + C_T0 / two_k * gz - p * v + q * u
        dp = -F_y / two_i - C_T0 * r_ch / two_i * gy
        dq = F_x / two_i - C_T0 * r_ch / two_i * (-gx)
        dq0 = 0.5 * (-q1 * p - q2 * q)
        dq1 = 0.5 * (q0 * p - q3 * q)
        dq2 = 0.5 * (q0 * q + q3 * p)
        dq3 = 0.5 * (q1 * q - q2 * p)
        dx = (
            (1 - 2 * (q2 * q2 + q3 * q3)) * u
            + 2 * (q1 * q2 - q0 * q3) * v
            + 2 * (q1 * q3 + q0 * q2) * w
        )
        dy = (
            2 * (q1 * q2 + q0 * q3) * u
            + (1 - 2 * (q1 * q1 + q3 * q3)) * v
            + 2 * (q2 * q3 - q0 * q1) * w
        )
        dz = gx * u + gy * v + gz * w
        return [du, dv, dw, dp, dq, dq0, dq1, dq2, dq3, dx, dy, dz]

    return rhs


# ---------------------------------------------------------------------------


def machine():
    cpu, flags = platform.processor() or "", []
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name") and not cpu:
                    cpu = line.split(":", 1)[1].strip()
                if line.startswith("flags") and not flags:
                    have = set(line.split(":", 1)[1].split())
                    flags = [
                        f for f in ("avx2", "fma", "avx512f", "avx512dq", "avx512vl") if f in have
                    ]
    except OSError:
        pass
    return {
        "cpu": cpu,
        "simd": flags,
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }


def peak_rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def workload(n):
    import parajax as pj

    system = pj.presets.white_wolf()
    rng = np.random.default_rng(SEED)
    pitch = np.radians(rng.uniform(-40.0, 40.0, n))
    lateral = np.radians(rng.uniform(-40.0, 40.0, n))
    y0 = np.asarray(pj.disturb(system, pitch, lateral))
    return system, y0


def timed(fn, reps=1):
    """Best wall time of `reps` calls of fn() (each blocks until ready)."""
    import jax

    best, out = math.inf, None
    for _ in range(reps):
        t = time.perf_counter()
        out = jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t)
    return best, out


def fast_path(system, y0, *, t1=T1, **kw):
    import parajax as pj

    tr = pj.simulate_ensemble(
        system, y0, t1, ts=[t1], rtol=kw.pop("rtol", RTOL), atol=kw.pop("atol", ATOL), **kw
    )
    return tr


def naive_solver(system, t1=T1, rtol=RTOL, atol=ATOL):
    import diffrax
    import jax

    import parajax as pj

    term = diffrax.ODETerm(pj.vector_field)

    def one(y):
        sol = diffrax.diffeqsolve(
            term,
            diffrax.Tsit5(),
            0.0,
            t1,
            0.01,
            y,
            args=system,
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
            max_steps=1_000_000,
        )
        return sol.ys[-1], sol.stats["num_steps"]

    return jax.jit(jax.vmap(one))


def agreement(a, b, steps, rtol=RTOL, atol=ATOL):
    """max over cases and components of |a - b| / (steps (atol + rtol |b|))."""
    bound = steps[:, None] * (atol + rtol * np.abs(b))
    return float(np.max(np.abs(a - b) / bound))


def scipy_loop(params, y0):
    """One timed pass of the scipy user's loop over the cases y0 (n, 12)."""
    from scipy.integrate import solve_ivp

    rhs = make_numpy_rhs(*params)
    finals, nfev = [], []
    t = time.perf_counter()
    for y in y0:
        sol = solve_ivp(rhs, (0.0, T1), list(y), method="RK45", rtol=RTOL, atol=ATOL)
        finals.append(sol.y[:, -1])
        nfev.append(sol.nfev)
    dt = time.perf_counter() - t
    return dt, np.array(finals), np.array(nfev)


def scipy_worker(folder):
    """Entry of the fresh scipy process: numpy and scipy only, no JAX."""
    with open(os.path.join(folder, "params.json")) as fh:
        spec = json.load(fh)
    y0 = np.load(os.path.join(folder, "y0.npy"))
    times = []
    for _ in range(spec["reps"]):
        dt, finals, nfev = scipy_loop(spec["params"], y0)
        times.append(dt)
    np.save(os.path.join(folder, "finals.npy"), finals)
    np.save(os.path.join(folder, "nfev.npy"), nfev)
    print(json.dumps({"times_s": times, "jax_imported": "jax" in sys.modules}))
    return 0


def run_scipy(system, y0, reps):
    """Time the scipy loop over y0 in a fresh process (best of `reps`)."""
    a = system.aero
    params = [
        float(x)
        for x in (
            system.k,
            system.i,
            system.r_c,
            system.r_ch,
            system.C_T0,
            a.alpha0,
            a.C_Na,
            a.C_Ta,
        )
    ]
    with tempfile.TemporaryDirectory() as d:
        np.save(os.path.join(d, "y0.npy"), np.asarray(y0))
        with open(os.path.join(d, "params.json"), "w") as fh:
            json.dump({"params": params, "reps": reps}, fh)
        cmd = [sys.executable, os.path.abspath(__file__), "--worker-scipy", d]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        info = json.loads(out.stdout.strip().splitlines()[-1])
        finals = np.load(os.path.join(d, "finals.npy"))
        nfev = np.load(os.path.join(d, "nfev.npy"))
    if info["jax_imported"]:
        raise RuntimeError("the scipy baseline process imported JAX")
    return info["times_s"], finals, nfev


def memory_worker(args):
    """Peak RSS of a --n case ensemble in a fresh process.

    Memory does not depend on t1 when only the final state is saved, so the
    ensemble is integrated to t* = 2 only (a fraction of the time)."""
    system, y0 = workload(1024)
    fast_path(system, y0, t1=2.0)  # compile, allocate the runtime
    base = peak_rss_mib()
    system, y0 = workload(args.n)
    t = time.perf_counter()
    tr = fast_path(system, y0, t1=2.0)
    ok = bool(np.all(np.asarray(tr.result) == 0))
    print(
        json.dumps(
            {
                "n": args.n,
                "t1": 2.0,
                "baseline_rss_mib": base,
                "peak_rss_mib": peak_rss_mib(),
                "wall_s": time.perf_counter() - t,
                "all_success": ok,
            }
        )
    )
    return 0


def worker(args):
    """One measurement in a fresh process (for the 1-core vs 2-core runs)."""
    import jax

    import parajax as pj  # noqa: F401

    if args.worker_memory:
        return memory_worker(args)
    system, y0 = workload(args.n)
    fast_path(system, y0, chunk_size=args.chunk)  # compile
    dt, tr = timed(lambda: fast_path(system, y0, chunk_size=args.chunk).state, reps=args.reps)
    res = {"devices": len(jax.devices()), "traj_per_s": args.n / dt, "wall_s": dt}
    if args.worker_naive:
        f = naive_solver(system)
        yj = jax.numpy.asarray(y0)
        timed(lambda: f(yj))
        dtn, _ = timed(lambda: f(yj), reps=args.reps)
        res["naive_traj_per_s"] = args.n / dtn
    print(json.dumps(res))
    return 0


def run_worker(n, chunk, devices, pin_one_core, naive=False, reps=2):
    env = dict(os.environ)
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    cmd = [
        sys.executable,
        os.path.abspath(__file__),
        "--worker",
        "--n",
        str(n),
        "--reps",
        str(reps),
    ]
    if chunk is not None:
        cmd += ["--chunk", str(chunk)]
    if naive:
        cmd.append("--worker-naive")
    if pin_one_core:
        cmd = ["taskset", "-c", "0"] + cmd
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def cli_cache_check():
    """Two successive `parajax simulate` processes sharing a fresh cache dir."""
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, PARAJAX_CACHE_DIR=d)
        env.pop("XLA_FLAGS", None)
        cmd = [sys.executable, "-m", "parajax._cli", "simulate", "--lateral", "40", "--json"]
        times = []
        for _ in range(2):
            t = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            times.append(time.perf_counter() - t)
        nfiles = sum(len(f) for _, _, f in os.walk(d))
    return {"cli_first_s": times[0], "cli_second_s": times[1], "cache_entries": nfiles}


def effective_chunk():
    import jax

    from parajax import _ensemble as E

    ndev = len(jax.devices())
    cpu = jax.devices()[0].platform == "cpu"
    return (E.CPU_CHUNK if cpu else E.ACCEL_CHUNK) * ndev


def profile(system, y0, steps, args, naive_tps, naive_steps_max):
    """Cost split of the JAX kernel (`backend="jax"`) on this machine.

    vf_ns: one vector-field evaluation per member, (12, lanes) layout, timed
    alone (200 chained evaluations over the whole batch). lane_step_ns: wall
    time of the fast path per lane per loop iteration (a lane is busy or
    idle; the loop of a chunk runs max-steps-of-the-chunk iterations).
    A Tsit5 step costs 6 evaluations, so vf_fraction = 6 vf_ns / lane_step_ns
    and the rest is solver overhead (stage sums, error norm, controller,
    events, loop). lockstep_waste = lanes x iterations / sum of steps.
    """
    import jax
    import jax.numpy as jnp

    from parajax import _ensemble as E
    from parajax._ensemble.vector_fields import lane_vector_field

    n = y0.shape[0]
    yT = jnp.asarray(y0.T)
    out = {}
    vf = lane_vector_field(system, None)
    g = jax.jit(lambda x: jax.lax.fori_loop(0, 200, lambda i, y: y + 1e-9 * vf(y), x))
    jax.block_until_ready(g(yT))
    d, _ = timed(lambda: g(yT), reps=3)
    out["vf_ns"] = d / 200 / n * 1e9
    fast_path(system, y0, chunk_size=args.chunk, backend="jax")
    dt_fast, _ = timed(lambda: fast_path(system, y0, chunk_size=args.chunk, backend="jax"), reps=3)
    ndev = len(jax.devices())
    chunk = args.chunk or effective_chunk()
    order = np.argsort(E.disturbance_size(y0), kind="stable")
    lane_iters = 0
    for start in range(0, n, chunk):
        idx = order[start : start + chunk]
        lane_iters += E.bucket_size(idx.size, ndev, chunk) * int(steps[idx].max())
    out["lockstep_waste"] = lane_iters / float(steps.sum())
    out["lockstep_waste_unsorted"] = n * float(steps.max()) / float(steps.sum())
    # per lane-iteration cost in core-seconds (all devices' cores busy)
    out["lane_step_ns"] = dt_fast * min(ndev, os.cpu_count() or 1) / lane_iters * 1e9
    out["vf_fraction"] = 6 * out["vf_ns"] / out["lane_step_ns"]
    if naive_tps:
        out["naive_lane_step_ns"] = 1e9 / naive_tps / naive_steps_max
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4096, help="ensemble size (default 4096)")
    ap.add_argument(
        "--chunk",
        type=int,
        default=None,
        help="simulate_ensemble chunk_size (default: the library's)",
    )
    ap.add_argument(
        "--scipy-n",
        type=int,
        default=64,
        help="cases run through scipy, spread evenly over the N (default 64)",
    )
    ap.add_argument(
        "--scipy-reps",
        type=int,
        default=2,
        help="passes of the scipy loop, each followed by --reps more "
        "timings of parajax; best of each kept (default 2)",
    )
    ap.add_argument("--reps", type=int, default=4, help="timed repetitions (best kept)")
    ap.add_argument("--json", action="store_true", help="print one JSON line")
    ap.add_argument("--out", default=None, help="also write the JSON to this file")
    ap.add_argument("--scaling", action="store_true", help="throughput for N = 256 ... 65536")
    ap.add_argument("--no-cores", action="store_true", help="skip the 1 vs 2 core runs")
    ap.add_argument(
        "--core-rounds",
        type=int,
        default=3,
        help="alternated 1-core / 2-core process pairs, best kept (default 3)",
    )
    ap.add_argument("--no-baselines", action="store_true", help="parajax only (large N)")
    ap.add_argument(
        "--no-peer", action="store_true", help="skip the rounds against the numba lanes peer"
    )
    ap.add_argument(
        "--peer-rounds",
        type=int,
        default=5,
        help="interleaved rounds against the numba lanes peer (default 5)",
    )
    ap.add_argument(
        "--peer-dtypes",
        default="float64,float32",
        help="float types of the peer rounds (default float64,float32)",
    )
    ap.add_argument(
        "--peer-sizes",
        default="4096,16384",
        help="ensemble sizes of the peer rounds (default 4096,16384)",
    )
    ap.add_argument("--float32", action="store_true", help="also time float32 mode")
    ap.add_argument(
        "--techniques",
        action="store_true",
        help="also time the fast path with each technique switched off",
    )
    ap.add_argument("--cli-cache", action="store_true", help="time two CLI runs (cache)")
    ap.add_argument(
        "--profile",
        action="store_true",
        help="where the time goes: vector field, solver overhead, lockstep",
    )
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--worker-scipy", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--worker-naive", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--worker-memory", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument(
        "--memory",
        type=int,
        default=0,
        metavar="N",
        help="peak RSS of an N-case ensemble (fresh process, t* = 2)",
    )
    args = ap.parse_args(argv)
    if args.worker_scipy:
        return scipy_worker(args.worker_scipy)
    if args.n < 1 or (args.chunk is not None and args.chunk < 1):
        ap.error("--n and --chunk must be positive")
    if args.worker:
        return worker(args)

    import diffrax
    import jax
    import jax.numpy as jnp

    import parajax as pj

    load0 = os.getloadavg()[0]
    res = {
        "n": args.n,
        "t1": T1,
        "rtol": RTOL,
        "atol": ATOL,
        "chunk_size": args.chunk or effective_chunk(),
    }
    system, y0 = workload(args.n)
    n_sub = min(args.scipy_n, args.n)
    sub = np.unique(np.linspace(0, args.n - 1, n_sub).round().astype(int))
    n_sub = sub.size

    if not args.no_baselines:
        # 3 (its first pass runs before any JAX work): the scipy loop over the
        # subset, in a fresh process, scaled to trajectories per second.
        sp_times, sfinal, nfev = run_scipy(system, y0[sub], 1)

    # 1. parajax fast path. First call = compile + run; then steady state.
    t, c = time.perf_counter(), time.process_time()
    jax.block_until_ready(fast_path(system, y0, chunk_size=args.chunk).state)
    first, first_cpu = time.perf_counter() - t, time.process_time() - c
    c = time.process_time()
    dt_fast, tr = timed(lambda: fast_path(system, y0, chunk_size=args.chunk), reps=args.reps)
    run_cpu = (time.process_time() - c) / args.reps
    fast_final = np.asarray(tr.state[:, -1])
    steps = np.asarray(tr.num_steps)
    codes = np.asarray(tr.result)
    res["compile_s"] = max(first - dt_fast, 0.0)
    res["first_call_s"] = first
    # CPU seconds spent compiling (first call's CPU time minus a steady call's):
    # much less sensitive than wall time to other users of a shared machine.
    res["compile_cpu_s"] = max(first_cpu - run_cpu, 0.0)
    res["steps_mean"] = float(steps.mean())
    res["steps_max"] = int(steps.max())
    res["all_success"] = bool(np.all(codes == pj.Result.success))
    tps = {"parajax": args.n / dt_fast}

    if not args.no_baselines:
        # 2. naive jit(vmap(diffeqsolve))
        f = naive_solver(system)
        yj = jnp.asarray(y0)
        t = time.perf_counter()
        jax.block_until_ready(f(yj))
        res["naive_first_call_s"] = time.perf_counter() - t
        dt_naive, (nfinal, nsteps) = timed(lambda: f(yj), reps=args.reps)
        nfinal, nsteps = np.asarray(nfinal), np.asarray(nsteps)
        tps["naive_vmap"] = args.n / dt_naive
        res["naive_steps_mean"] = float(nsteps.mean())
        res["naive_steps_max"] = int(nsteps.max())

        # 3. scipy: its further passes alternate with further timings of the
        # fast path, so that both are sampled in the same time windows (this
        # machine's speed drifts by up to 25% over minutes, measured).
        for _ in range(args.scipy_reps - 1):
            more, sfinal, nfev = run_scipy(system, y0[sub], 1)
            sp_times += more
            d2, _ = timed(lambda: fast_path(system, y0, chunk_size=args.chunk), reps=args.reps)
            dt_fast = min(dt_fast, d2)
        tps["parajax"] = args.n / dt_fast
        tps["scipy"] = n_sub / min(sp_times)
        res["scipy_n"] = n_sub
        res["scipy_traj_per_s_each_pass"] = [n_sub / d for d in sp_times]
        res["scipy_nfev_mean"] = float(nfev.mean())

        res["agree_parajax_vs_naive_max_ratio"] = agreement(fast_final, nfinal, nsteps)
        res["steps_identical_vs_naive"] = bool(np.array_equal(steps, nsteps))
        res["agree_scipy_vs_naive_max_ratio"] = agreement(sfinal, nfinal[sub], nsteps[sub])
        res["max_abs_diff_parajax_vs_naive"] = float(np.max(np.abs(fast_final - nfinal)))
        # tight reference: each method's actual global error
        # (on the scipy cases)
        g = naive_solver(system, rtol=1e-11, atol=1e-13)
        ref, _ = (np.asarray(a) for a in g(jnp.asarray(y0[sub])))
        res["ref_n"] = n_sub
        res["global_err_parajax"] = float(np.max(np.abs(fast_final[sub] - ref)))
        res["global_err_naive_vmap"] = float(np.max(np.abs(nfinal[sub] - ref)))
        res["global_err_scipy"] = float(np.max(np.abs(sfinal - ref)))
        # scipy's RK45 (Dormand-Prince) takes other steps than Tsit5, so in the
        # neutrally stable lateral mode (Eq. 30) the two differ by their global
        # errors, not by the local tolerance. Its check: it is as accurate as
        # naive_vmap against the tight reference (within a factor of 3).
        res["agree"] = bool(
            res["agree_parajax_vs_naive_max_ratio"] <= 1.0
            and res["global_err_scipy"] <= 3.0 * res["global_err_naive_vmap"]
        )
        res["ratio_vs_scipy"] = tps["parajax"] / tps["scipy"]
        res["ratio_vs_naive_vmap"] = tps["parajax"] / tps["naive_vmap"]
    res["traj_per_s"] = tps

    if args.float32:
        fast_path(system, y0, chunk_size=args.chunk, dtype=jnp.float32)
        dt32, tr32 = timed(
            lambda: fast_path(system, y0, chunk_size=args.chunk, dtype=jnp.float32),
            reps=args.reps,
        )
        f32 = np.asarray(tr32.state[:, -1])
        ok = np.asarray(tr32.result) == pj.Result.success
        dyn = slice(0, 9)  # velocities, rates, quaternion (positions grow with t)
        res["float32"] = {
            "traj_per_s": args.n / dt32,
            "success_fraction": float(ok.mean()),
            "max_abs_err_uvwpq_quat": float(np.max(np.abs(f32[ok, dyn] - fast_final[ok, dyn]))),
            "max_abs_err_xyz": float(np.max(np.abs(f32[ok, 9:] - fast_final[ok, 9:]))),
            "steps_mean": float(np.asarray(tr32.num_steps).mean()),
        }

    if args.techniques:
        variants = {
            "all_on": {},
            "no_sort": {"sort": False},
            "jax_backend": {"backend": "jax"},
            "one_device": {"devices": 1},
            "chunk_4096": {"chunk_size": 4096},
            "chunk_1024": {"chunk_size": 1024},
            "chunk_256": {"chunk_size": 256},
        }
        best = {}
        for kw in variants.values():  # compile every variant first
            fast_path(system, y0, **{"chunk_size": args.chunk, **kw})
        for _ in range(max(args.reps, 2)):  # interleaved rounds: load drifts hit all
            for name, kw in variants.items():
                kw = {"chunk_size": args.chunk, **kw}
                d, _ = timed(lambda kw=kw: fast_path(system, y0, **kw).state)
                best[name] = min(best.get(name, math.inf), d)
        res["techniques_traj_per_s"] = {k: args.n / v for k, v in best.items()}

    if args.scaling:
        sc = []
        for n in (256, 1024, 4096, 16384, 65536):
            s_sys, s_y0 = workload(n)
            fast_path(s_sys, s_y0[: min(n, 4096)], chunk_size=args.chunk)
            d, _ = timed(
                lambda s_sys=s_sys, s_y0=s_y0: fast_path(s_sys, s_y0, chunk_size=args.chunk).state
            )
            sc.append({"n": n, "traj_per_s": n / d, "peak_rss_mib": peak_rss_mib()})
        res["scaling"] = sc

    if not args.no_cores:
        # fresh processes, alternated over rounds so that a passing load
        # spike hits both; best of each kept
        one, two = [], []
        for _ in range(args.core_rounds):
            one.append(
                run_worker(args.n, args.chunk, devices=1, pin_one_core=True, reps=args.reps)[
                    "traj_per_s"
                ]
            )
            two.append(
                run_worker(args.n, args.chunk, devices=2, pin_one_core=False, reps=args.reps)[
                    "traj_per_s"
                ]
            )
        res["cores"] = {
            "one_core_traj_per_s": max(one),
            "two_core_traj_per_s": max(two),
            "speedup": max(two) / max(one),
            "rounds": {"one_core": one, "two_cores": two},
        }

    if not args.no_peer:
        import numba_peer

        res["vs_numba_lanes"] = numba_peer.compare(
            system,
            workload,
            sizes=tuple(int(x) for x in args.peer_sizes.split(",")),
            dtypes=tuple(args.peer_dtypes.split(",")),
            rounds=args.peer_rounds,
            t1=T1,
            rtol=RTOL,
            atol=ATOL,
        )
        per = res["vs_numba_lanes"].values()
        for key in ("ratio_vs_numba_lanes", "ratio_vs_numba_lanes_contract",
                    "fraction_of_rhs_bound", "fraction_of_rhs_bound_contract"):  # fmt: skip
            res[key] = min(r[key] for r in per)
        # float64: the same steps; float32: the same codes (its step counts
        # are rounding-dominated at rtol = 1e-6: benchmarks/float32_steps.py)
        res["peer_agree"] = all(
            r[f"codes_identical{v}"] and (r[f"steps_identical{v}"] or k.endswith("float32"))
            for k, r in res["vs_numba_lanes"].items()
            for v in ("", "_peer_contract")
        )

    if args.cli_cache:
        res["cli_cache"] = cli_cache_check()

    if args.memory:
        cmd = [
            sys.executable,
            os.path.abspath(__file__),
            "--worker",
            "--worker-memory",
            "--n",
            str(args.memory),
        ]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        res["memory"] = json.loads(out.stdout.strip().splitlines()[-1])

    if args.profile:
        res["profile"] = profile(
            system, y0, steps, args, tps.get("naive_vmap"), res.get("naive_steps_max")
        )

    res["peak_rss_mib"] = peak_rss_mib()
    res["devices"] = [str(d) for d in jax.devices()]
    res["load_avg"] = [load0, os.getloadavg()[0]]
    res["machine"] = machine()
    res["versions"] = {
        "jax": jax.__version__,
        "diffrax": diffrax.__version__,
        "numpy": np.__version__,
        "numba": __import__("numba").__version__,
    }
    line = json.dumps(res)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as fh:
            fh.write(line + "\n")
    if args.json:
        print(line)
    else:
        print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
