"""Sweeps: spec parsing, chunked execution against direct solves, the Zarr
store (resume after a real kill, refusal of mismatched/corrupt stores),
determinism, and Dask == local."""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import (
    assert_same_store,
    grid_sweep_spec,
    load_store,
    run_cli,
    shared_xla_cache,
    sweep_spec_toml,
)

import parajax as pj
from parajax._sweep import SweepSpec, chunk_params, load_spec, open_sweep, sweep

HERE = os.path.dirname(__file__)
ROOT = os.path.dirname(HERE)

# One set of run settings and one chunk size for every in-process sweep of
# this module, so the vmapped solve compiles once.
RUN = {"t1": 600.0, "n_late": 61}
CHUNK = 32


@pytest.fixture(scope="module", autouse=True)
def shared_compilation_cache(tmp_path_factory):
    """One persistent XLA cache for this process and every worker it starts."""
    yield from shared_xla_cache(str(tmp_path_factory.mktemp("xla-cache")))


def grid_spec(n_pitch=4, n_lat=3, **extra):
    lateral = [0.0, 3.0, 40.0][:n_lat]
    return grid_sweep_spec(
        run=RUN, chunk_size=CHUNK, n_pitch=n_pitch, pitch_stop=30.0, lateral=lateral, **extra
    )


# -- spec -------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad, key, match",
    [
        ({"grid": {"k": {"values": [1.0, -1.0]}}}, "grid.k", "k must be"),
        ({"grid": {"bogus": {"values": [1.0]}}}, "grid.bogus", "not a parameter"),
        (
            {"grid": {"pitch_deg": {"start": 0, "stop": 1}}},
            "grid.pitch_deg.num",
            "missing required key",
        ),
        (
            {"random": {"C_Na": {"dist": "gamma", "low": 0, "high": 1}}, "samples": 3},
            "random.C_Na.dist",
            "must be one of choice, loguniform, normal, uniform, got 'gamma'",
        ),
        (
            {"random": {"C_Na": {"dist": "uniform", "low": 1, "high": 0}}, "samples": 3},
            "random.C_Na.high",
            "low < high",
        ),
        (
            {"random": {"C_Na": {"dist": "uniform", "low": 0.3, "high": 0.8}}},
            "samples",
            "needs samples",
        ),
        ({"run": {"t1": -5}}, "run.t1", "must be > 0, got -5"),
        ({"system": {"froude": 2.0}}, "system.froude", "not a parameter of the 'preset'"),
        ({"chunk_size": 0}, "chunk_size", "must be > 0, got 0"),
        ({"whatever": 1}, "whatever", "unknown key; allowed: name, seed"),
        ({"sed": 1}, "sed", "unknown key; did you mean 'seed'?"),
        (
            {"system": {"C_Na": 0.5}, "grid": {"C_Na": {"values": [0.4]}}},
            "grid.C_Na",
            "both fixed and swept",
        ),
    ],
)
def test_bad_specs_are_refused(bad, key, match):
    with pytest.raises(ValueError, match=match) as info:
        SweepSpec(bad)
    # a spec given as a dict has no file: the message starts with the key
    assert str(info.value).startswith(f"key '{key}': ")


SPEC_TEXT = """\
seed = 3
chunk_size = 8

[run]
t1 = 600.0
n_late = 61

[grid.pitch_deg]
start = -40.0
stop = 30.0
num = 4

[random.C_Na]
dist = "uniform"
low = 0.4
high = 0.7
"""


# (edit of SPEC_TEXT, the start of the line the error names, the message
# after "FILE:LINE: "): a wrong value, a wrong type, an unknown key (with its
# suggestion, or the allowed keys), a missing key (the line of its table), ...
BAD_FILES = [
    (("t1 = 600.0", "t1 = -1.0"), "t1", "key 'run.t1': must be > 0, got -1"),
    (("seed = 3", 'seed = "three"'), "seed", "key 'seed': expected a number, got 'three'"),
    (("n_late = 61", "n_late = 6.5"), "n_late", "key 'run.n_late': must be an integer, got 6.5"),
    (
        ("t1 = 600.0", "t1 = 600.0\nrtl = 1e-6"),
        "rtl",
        "key 'run.rtl': unknown key; did you mean 'rtol'?",
    ),
    (
        ("seed = 3", "seed = 3\nzzz = 1"),
        "zzz",
        "key 'zzz': unknown key; allowed: name, seed, chunk_size, samples, system, disturbance, "
        "run, grid, random, wind",
    ),
    (
        ("[grid.pitch_deg]", "[grid.pitch_dg]"),
        "[grid.pitch_dg]",
        "key 'grid.pitch_dg': not a parameter of the 'preset' constructor, a disturbance or "
        "a wind parameter; did you mean 'pitch_deg'?",
    ),
    (("num = 4\n", ""), "[grid.pitch_deg]", "key 'grid.pitch_deg.num': missing required key"),
    (
        ('dist = "uniform"\n', ""),
        "[random.C_Na]",
        "key 'random.C_Na.dist': missing required key (one of choice, loguniform, normal, uniform)",
    ),
    (("high = 0.7", "high = 0.3"), "high", "key 'random.C_Na.high': need low < high"),
    (
        ("high = 0.7", "high = 0.7\n[system]\nk = -1.0"),
        "[system]",
        "k must be in (0, inf), got -1",
    ),
    (("seed = 3", "seed = = 3"), "seed", "key 'seed': TOML syntax error: invalid value (column 8)"),
]


@pytest.mark.parametrize("edit, anchor, message", BAD_FILES, ids=[m[:36] for _, _, m in BAD_FILES])
def test_spec_file_errors_name_file_line_and_key(tmp_path, edit, anchor, message):
    old, new = edit
    assert old in SPEC_TEXT
    text = SPEC_TEXT.replace(old, new)
    path = tmp_path / "s.toml"
    path.write_text(text)
    line = next(n for n, s in enumerate(text.splitlines(), 1) if s.startswith(anchor))
    with pytest.raises(ValueError) as info:
        load_spec(path)
    assert str(info.value).startswith(f"{path}:{line}: {message}"), str(info.value)
    assert "\n" not in str(info.value)


def test_cli_prints_a_spec_file_error_as_one_line(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SPEC_TEXT.replace("t1 = 600.0", "t1 = 600.0\nrtl = 1e-6"))
    code, out, err = run_cli(["sweep", path, "--out", tmp_path / "x.zarr"])
    assert (code, out) == (2, "")
    assert err.splitlines() == [
        f"parajax sweep: error: {path}:6: key 'run.rtl': unknown key; did you mean 'rtol'?"
    ]
    assert not (tmp_path / "x.zarr").exists()


def test_case_numbering_and_random_draws_depend_on_case_only():
    base = {
        "grid": {"pitch_deg": {"values": [-10.0, 0.0, 10.0]}},
        "random": {
            "C_Na": {"dist": "uniform", "low": 0.4, "high": 0.7},
            "lateral_deg": {"dist": "normal", "mean": 0.0, "std": 5.0, "low": -10.0, "high": 10.0},
        },
        "samples": 5,
        "seed": 7,
    }
    a = load_spec({**base, "chunk_size": 4})
    b = load_spec({**base, "chunk_size": 15})
    assert a.n_cases == b.n_cases == 15
    pa = {
        k: np.concatenate(
            [chunk_params(a, c)[0][k][: chunk_params(a, c)[1]] for c in range(a.n_chunks)]
        )
        for k in a.inputs
    }
    pb, nb = chunk_params(b, 0)
    for k in a.inputs:
        np.testing.assert_array_equal(pa[k], pb[k][:nb])
    # C order over (grid..., sample): the pitch value is constant over 5 samples
    np.testing.assert_array_equal(pa["pitch_deg"], np.repeat([-10.0, 0.0, 10.0], 5))
    assert np.all((pa["C_Na"] >= 0.4) & (pa["C_Na"] < 0.7))
    assert np.all(np.abs(pa["lateral_deg"]) <= 10.0)
    assert np.unique(pa["C_Na"]).size == 15
    other = load_spec({**base, "chunk_size": 4, "seed": 8})
    assert not np.array_equal(chunk_params(other, 0)[0]["C_Na"], chunk_params(a, 0)[0]["C_Na"])


def test_practical_constructor_matches_from_practical():
    spec = load_spec(
        {
            "system": {
                "constructor": "practical",
                "slenderness": 0.5,
                "mass_ratio": 0.1,
                "C_T0": 0.8,
                "porosity": 0.1,
            },
            "grid": {"froude": {"values": [2.0, 5.0]}},
        }
    )
    from parajax._sweep import build_case_inputs

    system, y0 = build_case_inputs(spec, {"froude": np.array([2.0, 5.0])})
    bm, bi = pj.apparent_mass(0.1)
    ref = pj.System.from_practical(
        np.array([2.0, 5.0]), 0.5, 0.1, 0.8, bm, bi, pj.presets.white_wolf().aero
    )
    np.testing.assert_allclose(system.k, ref.k)
    np.testing.assert_allclose(system.i, ref.i)
    assert y0.shape == (2, 12)


# -- execution against direct solves ------------------------------------------


def test_sweep_matches_direct_simulate_and_classify(tmp_path):
    spec = grid_spec()
    ds = sweep(spec, tmp_path / "s.zarr", workers=1, progress=False).load()
    assert ds.sizes["case"] == 12 and int(ds.chunk_done.sum()) == 1
    system = pj.presets.white_wolf()
    pitch = np.asarray(ds.pitch_deg)
    lat = np.asarray(ds.lateral_deg)
    # C order: pitch is the slow axis
    np.testing.assert_array_equal(pitch, np.repeat(np.linspace(-40, 30, 4), 3))
    ts = np.linspace(450.0, 600.0, RUN["n_late"])
    for j in (0, 4, 7, 11):
        y0 = pj.disturb(system, math.radians(pitch[j]), math.radians(lat[j]))
        # The sweep integrates with the fast ensemble path; the diffrax path
        # of `simulate` takes other steps, so the late measures agree to the
        # accumulated solver error after t* = 600 (rtol 1e-8 per step), and
        # the classes exactly.
        traj = pj.simulate(system, y0, 600.0, ts=ts)
        s = pj.classify(traj, late_fraction=1.0)
        assert int(ds.motion[j]) == int(s.motion)
        assert int(ds.result[j]) == int(s.result)
        np.testing.assert_allclose(
            float(ds.beta_deg[j]), math.degrees(float(s.coning_angle)), rtol=1e-4, atol=1e-6
        )
        np.testing.assert_allclose(
            float(ds.gamma_dot[j]), float(s.coning_rate), rtol=1e-4, atol=1e-6
        )
        np.testing.assert_allclose(
            float(ds.pitch_amplitude_deg[j]),
            math.degrees(float(s.pitch_amplitude)),
            rtol=1e-4,
            atol=1e-6,
        )
    # the physics of the paper's basic system: 40 deg lateral cones at ~38.7 deg
    cone = lat == 40.0
    assert np.all(ds.motion.values[cone] == pj.Motion.coning)
    np.testing.assert_allclose(ds.beta_deg.values[cone], 38.69, atol=0.05)
    assert ds.attrs["parajax_version"] == pj.__version__
    assert ds.attrs["seed"] == 0
    assert json.loads(ds.attrs["spec"]) == load_spec(spec).data


def test_history_is_stored_only_on_request(tmp_path):
    spec = grid_spec(n_pitch=2, n_lat=1)
    spec["run"] = {"t1": 600.0, "n_late": 61, "history": True, "n_history": 121}
    ds = sweep(spec, tmp_path / "h", workers=1, progress=False).load()
    assert ds.history.shape == (2, 121, 12)
    np.testing.assert_allclose(ds.time.values, np.linspace(0, 600, 121))
    system = pj.presets.white_wolf()
    y0 = pj.disturb(system, math.radians(-40.0), 0.0)
    ts = np.linspace(0, 600, 121)
    # the sweep's own integrator (the ensemble path) reproduces it exactly ...
    fast = pj.simulate_ensemble(system, y0, 600.0, ts=ts)
    np.testing.assert_allclose(ds.history.values[0], np.asarray(fast.state), rtol=1e-12, atol=1e-12)
    # ... and the diffrax path to the solver error accumulated over t* = 600
    traj = pj.simulate(system, y0, 600.0, ts=ts)
    np.testing.assert_allclose(ds.history.values[0], np.asarray(traj.state), atol=2e-4)
    plain = sweep(grid_spec(n_pitch=2, n_lat=1), tmp_path / "p", workers=1, progress=False)
    assert "history" not in plain


def test_same_seed_bit_identical_and_finished_sweep_does_nothing(tmp_path):
    spec = grid_spec(
        n_pitch=1,
        n_lat=1,
        random={
            "C_Na": {"dist": "uniform", "low": 0.4, "high": 0.8},
            "pitch_deg": {"dist": "uniform", "low": -30.0, "high": 30.0},
        },
        samples=40,
    )
    spec["grid"] = {"lateral_deg": {"values": [0.0]}}
    a = sweep(spec, tmp_path / "a", workers=1, progress=False).load()
    b = sweep(spec, tmp_path / "b", workers=1, progress=False).load()
    assert_same_store(a, b)
    assert a.sizes["case"] == 40 and int(a.chunk_done.sum()) == 2
    # re-running a finished store runs nothing and rewrites nothing
    files = {}
    for root, _, names in os.walk(tmp_path / "a"):
        for f in names:
            files[os.path.join(root, f)] = os.stat(os.path.join(root, f)).st_mtime_ns
    t = time.perf_counter()
    c = sweep(spec, tmp_path / "a", workers=1, progress=False).load()
    assert time.perf_counter() - t < 30
    assert_same_store(a, c)
    for path, mt in files.items():
        assert os.stat(path).st_mtime_ns == mt, path


def test_mismatched_corrupt_and_unfinished_stores_are_refused(tmp_path):
    spec = grid_spec(n_pitch=2, n_lat=1)
    store = tmp_path / "s"
    sweep(spec, store, workers=1, progress=False)
    other = grid_spec(n_pitch=3, n_lat=1)
    with pytest.raises(ValueError, match="different spec.*grid"):
        sweep(other, store, progress=False)
    with pytest.raises(ValueError, match="different spec.*seed"):
        sweep({**spec, "seed": 3}, store, progress=False)
    # an unfinished store needs --resume
    big = grid_spec(n_pitch=12, n_lat=3)
    sweep(big, tmp_path / "u", workers=1, progress=False, max_chunks=1)
    with pytest.raises(ValueError, match="unfinished.*resume"):
        sweep(big, tmp_path / "u", progress=False)
    # damaged: a data variable's metadata removed
    import shutil

    shutil.rmtree(tmp_path / "u" / "beta_deg")
    with pytest.raises(ValueError, match="damaged.*beta_deg"):
        sweep(big, tmp_path / "u", resume=True, progress=False)
    # not a store at all / garbage metadata
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "zarr.json").write_text("{not json")
    with pytest.raises(ValueError, match="not a readable Zarr store|not a parajax sweep store"):
        sweep(spec, tmp_path / "junk", progress=False)
    # a chunk_done flag overwritten with garbage reads as "not done": the
    # chunk is recomputed by --resume (refused without it)
    ref = load_store(store)
    done_dir = store / "chunk_done" / "c"
    flag = next(p for p in done_dir.rglob("*") if p.is_file())
    flag.write_bytes(b"\x07garbage")
    with pytest.raises(ValueError, match="unfinished.*resume"):
        sweep(spec, store, progress=False)
    assert_same_store(sweep(spec, store, resume=True, workers=1, progress=False).load(), ref)


# -- killed and resumed -------------------------------------------------------


def test_killed_sweep_resumes_to_the_uninterrupted_result(tmp_path):
    spec = grid_spec(n_pitch=16, n_lat=3)  # 48 cases, 2 chunks of 32... make it more
    spec["grid"]["pitch_deg"]["num"] = 64  # 192 cases = 6 chunks
    path = tmp_path / "spec.toml"
    path.write_text(sweep_spec_toml(spec))
    store = tmp_path / "killed"
    env = dict(os.environ)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "parajax._cli",
            "sweep",
            str(path),
            "--out",
            str(store),
            "--workers",
            "1",
            "--no-progress",
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    flags = store / "chunk_done" / "c"
    deadline = time.time() + 240
    try:
        while time.time() < deadline:
            if flags.exists() and any(
                p.is_file() and not p.name.endswith(".partial") for p in flags.rglob("*")
            ):
                break
            if proc.poll() is not None:
                pytest.fail(f"sweep exited early: {proc.stderr.read().decode()[-2000:]}")
            time.sleep(0.01)
        else:
            pytest.fail("no chunk finished in time")
        os.kill(proc.pid, signal.SIGKILL)  # a real kill, mid-run
        proc.wait()
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
    done = load_store(store).chunk_done.values
    n_chunks = load_spec(spec).n_chunks
    assert 1 <= done.sum() < n_chunks, done
    resumed = sweep(spec, store, resume=True, workers=1, progress=False).load()
    assert int(resumed.chunk_done.sum()) == n_chunks
    ref = sweep(spec, tmp_path / "ref", workers=1, progress=False).load()
    assert_same_store(resumed, ref)


def test_toml_spec_equals_dict_spec(tmp_path):
    spec = grid_spec(
        seed=5, random={"C_Na": {"dist": "uniform", "low": 0.4, "high": 0.8}}, samples=2
    )
    path = tmp_path / "s.toml"
    path.write_text(sweep_spec_toml(spec))
    assert load_spec(path).to_json() == load_spec(spec).to_json()
    with pytest.raises(ValueError, match="does not exist"):
        load_spec(tmp_path / "nope.toml")


# -- Dask -----------------------------------------------------------------------


def test_dask_local_cluster_equals_local(tmp_path):
    pytest.importorskip("distributed")
    spec = grid_spec(n_pitch=16, n_lat=3)  # 48 cases, 2 chunks
    local = sweep(spec, tmp_path / "local", workers=1, progress=False).load()
    dask = sweep(spec, tmp_path / "dask", dask_workers=2, progress=False).load()
    assert_same_store(local, dask)
    assert set(np.unique(local.motion.values)) >= {pj.Motion.glide, pj.Motion.coning}


def test_dask_worker_killed_mid_chunk_is_retried(tmp_path):
    distributed = pytest.importorskip("distributed")
    import threading

    spec = grid_spec(n_pitch=16, n_lat=3)
    local = sweep(spec, tmp_path / "local", workers=1, progress=False).load()
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        pids = client.run(os.getpid)  # worker address -> pid
        killed = {}

        def kill_when_busy():
            # kill the first worker seen holding a chunk task: mid-chunk
            deadline = time.time() + 120
            while time.time() < deadline and not killed:
                for addr, keys in client.processing().items():
                    if keys and addr in pids:
                        os.kill(pids[addr], signal.SIGKILL)
                        killed["pid"] = pids[addr]
                        break
                time.sleep(0.005)

        killer = threading.Thread(target=kill_when_busy)
        killer.start()
        ds = sweep(
            spec, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False
        ).load()
        killer.join()
        assert killed, "no worker was seen processing a chunk"
        assert killed["pid"] not in client.run(os.getpid).values()  # it really died
    assert_same_store(local, ds)


def test_local_worker_processes_equal_in_process(tmp_path):
    spec = grid_spec(n_pitch=16, n_lat=3)
    a = sweep(spec, tmp_path / "a", workers=1, progress=False).load()
    b = sweep(spec, tmp_path / "b", workers=2, progress=False).load()
    assert_same_store(a, b)


def test_open_sweep_refuses_non_store(tmp_path):
    with pytest.raises(ValueError, match="cannot be opened|not a parajax"):
        open_sweep(tmp_path)
