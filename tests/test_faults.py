"""Sweeps under injected faults: Dask runs of many chunks, damaged chunk
files, inputs that would exhaust the machine, bad paths and addresses,
workers that die, concurrent writers, and the far tails of truncated draws."""

import json
import os
import shutil
import subprocess
import sys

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
from parajax._sweep import SweepSpec, chunk_params, load_spec, open_sweep, sweep, verify_sweep

HERE = os.path.dirname(__file__)
ROOT = os.path.dirname(HERE)

# A tiny, fast spec: short t1 and few saved points, one case per chunk for
# the many-chunk Dask runs.
RUN = {"t1": 5.0, "n_late": 5}


def tiny(n_pitch=4, n_lat=2, chunk_size=2, **extra):
    lateral = [0.0, 30.0, 10.0][:n_lat]
    return grid_sweep_spec(
        run=RUN, chunk_size=chunk_size, n_pitch=n_pitch, pitch_stop=40.0, lateral=lateral, **extra
    )


def cli(*argv):
    """Run the CLI in this process: (exit code, stdout, stderr)."""
    return run_cli(argv)


def assert_one_line_error(code, err, match=None):
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    if match:
        assert match in lines[0], lines[0]


@pytest.fixture(scope="module", autouse=True)
def shared_compilation_cache(tmp_path_factory):
    """One persistent XLA cache for this process and every worker it starts."""
    yield from shared_xla_cache(str(tmp_path_factory.mktemp("xla-cache")))


# -- Dask: every chunk of a many-chunk sweep ----------------------------------


@pytest.fixture(scope="module")
def many_chunks(tmp_path_factory):
    """A 42-chunk sweep (one case per chunk) and its in-process result."""
    spec = tiny(n_pitch=14, n_lat=3, chunk_size=1)
    d = tmp_path_factory.mktemp("many")
    path = d / "spec.toml"
    path.write_text(sweep_spec_toml(spec))
    ref = sweep(spec, d / "ref.zarr", workers=1, progress=False).load()
    assert load_spec(spec).n_chunks == 42
    return path, ref


def test_dask_workers_compute_every_chunk(many_chunks, tmp_path):
    pytest.importorskip("distributed")
    path, ref = many_chunks
    code, out, err = cli(
        "sweep", path, "--out", tmp_path / "d.zarr", "--dask-workers", 2, "--json", "--no-progress"
    )
    assert code == 0, err
    summary = json.loads(out)
    assert summary["chunks_done"] == summary["n_chunks"] == 42
    assert_same_store(load_store(tmp_path / "d.zarr"), ref)


def test_dask_scheduler_computes_every_chunk(many_chunks, tmp_path):
    distributed = pytest.importorskip("distributed")
    path, ref = many_chunks
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        code, out, err = cli(
            "sweep",
            path,
            "--out",
            tmp_path / "s.zarr",
            "--scheduler",
            cluster.scheduler_address,
            "--json",
            "--no-progress",
        )
    assert code == 0, err
    assert json.loads(out)["chunks_done"] == 42
    assert_same_store(load_store(tmp_path / "s.zarr"), ref)


# -- damaged finished chunks ----------------------------------------------------


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished 4-chunk store, its spec file and its data."""
    d = tmp_path_factory.mktemp("finished")
    spec = tiny()
    path = d / "spec.toml"
    path.write_text(sweep_spec_toml(spec))
    sweep(spec, d / "ref.zarr", workers=1, progress=False)
    return path, d / "ref.zarr", load_store(d / "ref.zarr")


def _delete(f):
    os.remove(f)


def _truncate(f):
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])


def _flip(f):
    data = bytearray(f.read_bytes())
    data[len(data) // 2] ^= 0x10
    f.write_bytes(bytes(data))


def _garbage(f):
    f.write_bytes(b"\x00not a zstd frame at all" * 3)


@pytest.mark.parametrize("damage", [_delete, _truncate, _flip, _garbage])
@pytest.mark.parametrize("repair", ["resume", "verify"])
def test_damaged_chunk_is_detected_and_recomputed(finished, tmp_path, damage, repair):
    path, ref_store, ref = finished
    store = tmp_path / "s.zarr"
    shutil.copytree(ref_store, store)
    damage(store / "motion" / "c" / "2")
    if damage is _flip:
        damage(store / "beta_deg" / "c" / "1")
    # reading masks the damaged rows with a fill that is no class
    with pytest.warns(UserWarning, match="fail verification"):
        ds = open_sweep(store)
    assert (ds.motion.values[4:6] == -1).all() and int(ds.chunk_done[2]) == 0
    assert int(pj.class_fractions(ds)["n"][0]) == ref.sizes["case"] - (4 if damage is _flip else 2)
    # a plain rerun refuses it, naming the remedy
    code, _, err = cli("sweep", path, "--out", store, "--no-progress")
    assert_one_line_error(code, err, "fail verification")
    if repair == "resume":
        code, out, err = cli("sweep", path, "--out", store, "--resume", "--no-progress", "--json")
        assert code == 0, err
        assert json.loads(out)["chunks_done"] == 4
    else:
        code, out, err = cli("sweep", "--verify", store, "--json", "--no-progress")
        assert code == 0, err
        summary = json.loads(out)
        assert summary["damaged"] == ([1, 2] if damage is _flip else [2])
        assert summary["chunks_done"] == 4
    assert_same_store(load_store(store), ref)
    assert verify_sweep(store)["damaged"] == []


def test_unfinished_rows_read_as_no_class(tmp_path):
    spec = tiny()
    ds = sweep(spec, tmp_path / "u.zarr", workers=1, progress=False, max_chunks=1).load()
    assert ds.chunk_done.values.tolist() == [1, 0, 0, 0]
    assert (ds.motion.values[2:] == -1).all() and (ds.result.values[2:] == -1).all()
    assert (ds.glide_sign.values[2:] == -128).all()
    assert np.isnan(ds.beta_deg.values[2:]).all()
    assert (ds.motion.values[:2] >= 0).all()
    # the raw store (read without parajax) holds the same fill values
    raw = load_store(tmp_path / "u.zarr")
    assert (raw.motion.values[2:] == -1).all() and (raw.result.values[2:] == -1).all()
    assert int(pj.class_fractions(ds)["n"][0]) == 2


# -- inputs that would exhaust the machine -----------------------------------------


def _refused_quickly(tmp_path, spec_path):
    """Run `parajax sweep spec_path` in a child process and measure what does
    not depend on the machine's load: (rc, stderr, CPU seconds, peak RSS MiB,
    bytes read). Wall time is a benchmark's business, not a test's."""
    probe = (
        "import contextlib, io, resource, sys\n"
        "from parajax._cli.main import main\n"
        "err = io.StringIO()\n"
        "with contextlib.redirect_stderr(err):\n"
        "    rc = main(['sweep', sys.argv[1], '--out', sys.argv[2]])\n"
        "ru = resource.getrusage(resource.RUSAGE_SELF)\n"
        "io_ = dict(line.split(': ') for line in open('/proc/self/io').read().splitlines())\n"
        # VmHWM, not ru_maxrss: Linux carries the parent's peak into ru_maxrss across
        # the exec, so it would measure the test process, not this child
        "st = dict(l.split(':', 1) for l in open('/proc/self/status').read().splitlines())\n"
        "hwm = int(st['VmHWM'].split()[0]) / 1024\n"
        "print(repr((rc, err.getvalue(), ru.ru_utime + ru.ru_stime, hwm,"
        " int(io_['rchar']))))\n"
    )
    env = dict(os.environ, PYTHONPATH=ROOT)
    r = subprocess.run(
        [sys.executable, "-c", probe, str(spec_path), str(tmp_path / "x.zarr")],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    out = eval(r.stdout.strip())  # noqa: S307 - our own repr
    assert not (tmp_path / "x.zarr").exists()
    return out


@pytest.mark.parametrize("kind", ["cases", "devzero", "fifo"])
def test_huge_inputs_refused_fast_and_small(tmp_path, kind):
    if kind == "cases":
        spec_path = tmp_path / "big.toml"
        spec_path.write_text("[grid.pitch_deg]\nstart = 0.0\nstop = 1.0\nnum = 1000000000000\n")
        match = f"{spec_path}:4: key 'grid.pitch_deg.num': must be <= 100000000"
    elif kind == "devzero":
        spec_path = "/dev/zero"
        match = "not a regular file"
    else:
        spec_path = tmp_path / "fifo.toml"
        os.mkfifo(spec_path)
        match = "not a regular file"
    rc, err, cpu_s, rss, read = _refused_quickly(tmp_path, spec_path)
    assert_one_line_error(rc, err, match)
    # Nothing is read, allocated or computed for the huge input: the CPU
    # time is that of starting Python and importing the libraries (about
    # 4-5 s of CPU), far below what a run, a read of /dev/zero or a 10^12-case
    # table would take; a generous bound, since CPU time too varies a little
    # with the machine. Bytes read are Python's own imports.
    assert cpu_s < 30.0, cpu_s
    assert rss < 300, rss
    assert read < 256 * 2**20, read


@pytest.mark.parametrize(
    "spec, match",
    [
        ({"grid": {"pitch_deg": {"start": 0.0, "stop": 1.0, "num": 400_000_000}}}, "case limit"),
        (
            {
                "samples": 4294967295,
                "random": {"C_Na": {"dist": "uniform", "low": 0.4, "high": 0.6}},
            },
            "case limit",
        ),
        (
            {
                "grid": {
                    "pitch_deg": {"start": 0.0, "stop": 1.0, "num": 20000},
                    "lateral_deg": {"start": 0.0, "stop": 1.0, "num": 20000},
                }
            },
            "the limit is 100000000 cases",
        ),
        ({"seed": 10**400}, "key 'seed': out of range"),
        ({"grid": {"pitch_deg": {"values": [10**400]}}}, "out of range"),
        (
            {"chunk_size": 1e30, "grid": {"pitch_deg": {"start": 0, "stop": 1, "num": 10**6}}},
            "key 'chunk_size': must be <=",
        ),
        (
            {
                "chunk_size": 60000,
                "run": {"n_late": 10**4},
                "grid": {"pitch_deg": {"start": 0, "stop": 1, "num": 10**6}},
            },
            "chunk_size x run.n_late",
        ),
    ],
)
def test_sizes_are_checked_before_allocation(spec, match):
    with pytest.raises(ValueError, match=match):
        SweepSpec(spec)


def test_chunk_size_capped_at_case_count():
    spec = load_spec(tiny(n_pitch=5, n_lat=1, chunk_size=10_000_000))
    assert spec.chunk_size == 5 and spec.n_chunks == 1
    spec = load_spec(tiny(n_pitch=5, n_lat=1, chunk_size=1e30))
    assert spec.chunk_size == 5


def test_worker_counts_capped_at_chunks_and_cores(tmp_path, monkeypatch):
    import parajax._sweep._exec as ex

    seen = {}
    real = ex.local_results

    def spy(spec_json, todo, workers):
        seen["workers"] = workers
        return real(spec_json, todo, 1)

    monkeypatch.setattr(ex, "local_results", spy)
    sweep(tiny(), tmp_path / "w.zarr", workers=1000, progress=False)
    assert seen["workers"] == min(4, ex.default_workers())


def test_dask_worker_count_capped_at_chunks_and_cores(tmp_path, monkeypatch):
    import parajax._sweep._exec as ex

    seen = {}

    def refuse(scheduler, n):
        seen["n"] = n
        raise ex.SweepError("no cluster in this test")

    monkeypatch.setattr(ex, "dask_connect", refuse)
    with pytest.raises(ex.SweepError, match="no cluster"):
        sweep(tiny(), tmp_path / "d.zarr", dask_workers=1000, progress=False)
    assert seen["n"] == min(4, ex.default_workers())
    assert not (tmp_path / "d.zarr").exists()


def test_old_store_format_is_named(finished, tmp_path):
    import zarr

    path, ref_store, _ = finished
    store = tmp_path / "old.zarr"
    shutil.copytree(ref_store, store)
    zarr.open_group(store, mode="r+").attrs["format"] = "parajax-sweep/1"
    code, _, err = cli("sweep", path, "--out", store, "--resume")
    assert_one_line_error(code, err, "older store format 'parajax-sweep/1'")


@pytest.mark.parametrize(
    "text, match",
    [
        ("seed = " + "9" * 400 + "\n", "{path}:1: key 'seed': out of range"),
        (
            "[grid.pitch_deg]\nvalues = " + "[" * 5000 + "]" * 5000 + "\n",
            "{path}: sweep spec: values nested too deeply",
        ),
        (
            "chunk_size = 1e30\n[grid.pitch_deg]\nstart = 0.0\nstop = 1.0\nnum = 1000000\n",
            "{path}:1: key 'chunk_size': must be <= 65536",
        ),
        ("\nchunk_size = = 3\n", "{path}:2: key 'chunk_size': TOML syntax error: invalid value"),
        ("seed = " + "7" * 5000 + "\n", "{path}: sweep spec: a value cannot be read"),
    ],
)
def test_bad_spec_text_is_one_line(tmp_path, text, match):
    path = tmp_path / "s.toml"
    path.write_text(text)
    code, _, err = cli("sweep", path, "--out", tmp_path / "x.zarr")
    assert_one_line_error(code, err, match.format(path=path))
    assert not (tmp_path / "x.zarr").exists()


def test_oversized_spec_file_is_refused(tmp_path):
    path = tmp_path / "huge.toml"
    with open(path, "wb") as f:
        f.truncate(64 * 1024 * 1024)  # sparse: costs no disk
    code, _, err = cli("sweep", path, "--out", tmp_path / "x.zarr")
    assert_one_line_error(code, err, "limit")


# -- bad paths and addresses: one line, nothing left behind ------------------------


def test_unreachable_scheduler_fails_fast_and_leaves_nothing(finished, tmp_path):
    pytest.importorskip("distributed")
    path = finished[0]
    code, _, err = cli(
        "sweep", path, "--out", tmp_path / "x.zarr", "--scheduler", "tcp://127.0.0.1:1"
    )
    assert_one_line_error(code, err, "cannot connect")
    assert os.listdir(tmp_path) == []
    code, _, err = cli("sweep", path, "--out", tmp_path / "x.zarr", "--scheduler", "nonsense")
    assert_one_line_error(code, err, "--scheduler")


def test_bad_plot_path_refused_before_running(finished, tmp_path):
    path = finished[0]
    code, _, err = cli("sweep", path, "--out", tmp_path / "x.zarr", "--plot", "/nonexistent/x.png")
    assert_one_line_error(code, err, "does not exist")
    code, _, err = cli("sweep", path, "--out", tmp_path / "x.zarr", "--plot", tmp_path / "x.bogus")
    assert_one_line_error(code, err, "must end in")
    assert os.listdir(tmp_path) == []


def test_bad_out_paths(finished, tmp_path):
    path = finished[0]
    code, _, err = cli("sweep", path, "--out", "")
    assert_one_line_error(code, err, "empty")
    link = tmp_path / "dangling"
    link.symlink_to(tmp_path / "nowhere" / "s.zarr")
    code, _, err = cli("sweep", path, "--out", link)
    assert_one_line_error(code, err, "dangling")
    (tmp_path / "file").write_text("x")
    code, _, err = cli("sweep", path, "--out", tmp_path / "file")
    assert_one_line_error(code, err, "not a directory")
    code, _, err = cli("sweep", path, "--out", tmp_path / "no" / "such" / "dir")
    assert_one_line_error(code, err, "does not exist")
    assert sorted(os.listdir(tmp_path)) == ["dangling", "file"]
    assert not any(".creating-" in f for f in os.listdir(os.getcwd()))


def test_reordered_grid_axes_named_on_resume(tmp_path):
    spec = tiny()
    sweep(spec, tmp_path / "s.zarr", workers=1, progress=False, max_chunks=1)
    flipped = dict(spec, grid=dict(reversed(list(spec["grid"].items()))))
    with pytest.raises(ValueError, match=r"differs in: grid \(order: stored \['pitch_deg', "):
        sweep(flipped, tmp_path / "s.zarr", resume=True, progress=False)


def test_second_writer_is_refused(finished, tmp_path):
    path, ref_store, _ = finished
    store = tmp_path / "s.zarr"
    shutil.copytree(ref_store, store)
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import filelock, sys, time\n"
            "lock = filelock.FileLock(sys.argv[1]); lock.acquire()\n"
            "print('locked', flush=True); time.sleep(120)\n",
            f"{store}.lock",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        for argv in (["sweep", path, "--out", store, "--resume"], ["sweep", "--verify", store]):
            code, _, err = cli(*argv)
            assert_one_line_error(code, err, "being written by another parajax process")
    finally:
        holder.kill()
        holder.wait()
    code, _, err = cli("sweep", path, "--out", store, "--resume", "--no-progress")
    assert code == 0, err


# -- local workers that die ---------------------------------------------------------


def test_killed_local_worker_is_replaced(finished, tmp_path, monkeypatch):
    path, _, ref = finished
    marker = tmp_path / "killed-once"
    monkeypatch.setenv("PARAJAX_TEST_KILL_WORKER", str(marker))
    code, out, err = cli(
        "sweep", path, "--out", tmp_path / "w.zarr", "--workers", 2, "--json", "--no-progress"
    )
    assert code == 0, err
    assert marker.exists(), "no worker was killed"
    assert json.loads(out)["chunks_done"] == 4
    assert_same_store(load_store(tmp_path / "w.zarr"), ref)


def test_worker_that_keeps_dying_is_one_line_and_keeps_finished_chunks(
    finished, tmp_path, monkeypatch
):
    path = finished[0]
    store = tmp_path / "w.zarr"
    sweep(tiny(), store, workers=1, progress=False, max_chunks=1)
    monkeypatch.setenv("PARAJAX_TEST_KILL_WORKER", "always")
    # one retry instead of MAX_CHUNK_RETRIES: each retry starts a new interpreter
    monkeypatch.setattr("parajax._sweep._exec.MAX_CHUNK_RETRIES", 1)
    code, _, err = cli("sweep", path, "--out", store, "--resume", "--workers", 2, "--no-progress")
    assert_one_line_error(code, err, "died 2 times (last: killed by SIGKILL)")
    assert load_store(store).chunk_done.values.tolist() == [1, 0, 0, 0]


# -- truncated normal draws in the far tail -------------------------------------------


@pytest.mark.parametrize("lo, hi", [(9.0, 10.0), (-40.0, -39.0), (-1.0, 2.0)])
def test_truncated_normal_tail(lo, hi):
    from scipy import stats

    spec = load_spec(
        {
            "samples": 2000,
            "chunk_size": 2000,
            "random": {
                "pitch_deg": {"dist": "normal", "mean": 0.0, "std": 1.0, "low": lo, "high": hi}
            },
        }
    )
    z = chunk_params(spec, 0)[0]["pitch_deg"]
    assert np.all((z >= lo) & (z <= hi))
    assert np.unique(z).size == z.size
    # the draws follow the truncated normal (not the bound, not a uniform)
    assert stats.kstest(z, stats.truncnorm(lo, hi).cdf).pvalue > 1e-4
    np.testing.assert_allclose(z.mean(), stats.truncnorm.mean(lo, hi), atol=5 * z.std() / 44)


def test_verification_reads_runs_of_finished_chunks(finished, tmp_path):
    import zarr

    from parajax._sweep._store import chunk_runs

    assert list(chunk_runs([0, 1, 2, 5, 6, 9, 10, 11, 12], 3)) == [
        [0, 1, 2],
        [5, 6],
        [9, 10, 11],
        [12],
    ]
    # finished chunks with a gap: the gap is neither read as data nor reported
    path, ref_store, ref = finished
    store = tmp_path / "s.zarr"
    shutil.copytree(ref_store, store)
    zarr.open_group(store, mode="r+")["chunk_done"][1] = 0
    _flip(store / "t_end" / "c" / "3")
    summary = verify_sweep(store)
    assert summary["checked"] == 3 and summary["damaged"] == [3]
    assert summary["chunks_done"] == 3
    code, _, err = cli("sweep", path, "--out", store, "--resume", "--no-progress")
    assert code == 0, err
    assert_same_store(load_store(store), ref)


# -- spec numbers the code after the spec cannot hold ---------------------------------


@pytest.mark.parametrize(
    "text, match",
    [
        ("[run]\nmax_steps = 1e30\n", "{path}:2: key 'run.max_steps': must be an integer in [1, "),
        ("[run]\nmax_steps = 1e19\n", "key 'run.max_steps': must be an integer in [1, 2147483647]"),
        ("[run]\nmax_steps = 2147483648\n", "key 'run.max_steps': must be an integer in [1, "),
        ("[run]\nn_history = 1e19\n", "key 'run.n_history': must be an integer in [2, 11184810]"),
        ("[run]\nn_late = 1e19\n", "key 'run.n_late': must be an integer in [2, 11184810]"),
        ("seed = 9223372036854775808\n", "key 'seed': out of range"),
    ],
)
def test_spec_numbers_out_of_range_create_no_store(tmp_path, text, match):
    path = tmp_path / "s.toml"
    path.write_text(text)
    code, _, err = cli("sweep", path, "--out", tmp_path / "x.zarr", "--no-progress")
    assert_one_line_error(code, err, match.format(path=path))
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]


def test_spec_that_would_not_read_back_creates_no_store(tmp_path, monkeypatch):
    """Any spec whose recorded form fails to load again is refused before the
    store is made (the store could never be opened, resumed or verified)."""
    import parajax._sweep._spec as sp

    spec = load_spec(tiny())
    monkeypatch.setattr(sp.SweepSpec, "to_json", lambda self: '{"seed": -1}')
    with pytest.raises(ValueError, match="cannot be recorded in a store: key 'seed'"):
        sweep(spec, tmp_path / "x.zarr", workers=1, progress=False)
    assert os.listdir(tmp_path) == []


# -- nesting beyond the stated limit: one line, for every file kind ---------------------


def _deep_header(levels):
    return "[" + ".".join(["a"] * levels) + "]\nx = 1\n"


@pytest.mark.parametrize("kind", ["sweep", "config", "design", "descend"])
def test_deep_table_header_is_one_line(tmp_path, kind):
    from parajax._files import MAX_NESTING

    path = tmp_path / "f.toml"
    path.write_text(_deep_header(500))
    argv = {
        "sweep": ["sweep", path, "--out", tmp_path / "x.zarr"],
        "config": ["stability", "--config", path],
        "design": ["design", path],
        "descend": ["descend", path, "--from", 100],
    }[kind]
    code, _, err = cli(*argv)
    assert_one_line_error(code, err, f"nested too deeply (tables and arrays at most {MAX_NESTING}")
    assert str(path) in err
    assert not (tmp_path / "x.zarr").exists()


def test_deep_spec_from_python_is_one_error(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(_deep_header(500))
    with pytest.raises(ValueError, match="nested too deeply"):
        sweep(path, tmp_path / "x.zarr", progress=False)
    deep = {}
    node = deep
    for _ in range(5000):
        node["a"] = node = {}
    with pytest.raises(ValueError, match="a sweep spec: values nested too deeply"):
        sweep({"grid": deep}, tmp_path / "x.zarr", progress=False)
    assert os.listdir(tmp_path) == ["s.toml"]
    # a shallow header of a real nesting is still read (and refused as an unknown key)
    path.write_text(_deep_header(3))
    with pytest.raises(ValueError, match="key 'a': unknown key"):
        load_spec(path)


# -- draws that cannot be valid: refused before the run ---------------------------------


@pytest.mark.parametrize(
    "name, dist, match",
    [
        ("k", {"mean": 1.0, "std": 1.0}, "key 'random.k': k must be in (0, inf)"),
        ("k", {"mean": 1.0, "std": 0.5, "high": 2.0}, "key 'random.k': k must be in (0, inf)"),
        (
            "turbulence_intensity",
            {"mean": 0.1, "std": 0.05},
            "key 'random.turbulence_intensity': turbulence_intensity must be in [0, 1]",
        ),
    ],
)
def test_untruncated_normal_of_a_bounded_parameter_is_refused(tmp_path, name, dist, match):
    spec = {"samples": 4, "run": RUN, "random": {name: {"dist": "normal", **dist}}}
    path = tmp_path / "s.toml"
    path.write_text(sweep_spec_toml(spec))
    code, _, err = cli("sweep", path, "--out", tmp_path / "x.zarr", "--no-progress")
    assert_one_line_error(code, err, match)
    assert "give low and high inside the allowed range" in err
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]


def test_normal_checked_over_every_value_it_can_draw():
    from parajax._sweep._cases import _draw, draw_extremes

    # truncated into range, or narrow enough that no draw leaves it: accepted
    load_spec(
        {"samples": 4, "random": {"k": {"dist": "normal", "mean": 1.0, "std": 1.0, "low": 0.1}}}
    )
    load_spec({"samples": 4, "random": {"k": {"dist": "normal", "mean": 1.0, "std": 0.1}}})
    # the extremes bound every draw, even of the extreme uniforms
    import jax

    d = {"dist": "normal", "mean": 0.0, "std": 1.0}
    lo, hi = draw_extremes(d)
    keys = jax.random.split(jax.random.PRNGKey(0), 4096)
    z = np.asarray(_draw(d, keys))
    assert lo <= z.min() and z.max() <= hi and 8.0 < hi == -lo < 8.5


# -- options that would quietly do something else, or never finish -------------------


def test_empty_scheduler_is_refused(finished, tmp_path):
    path = finished[0]
    for addr in ("", "  "):
        code, _, err = cli("sweep", path, "--out", tmp_path / "x.zarr", "--scheduler", addr)
        assert_one_line_error(code, err, "--scheduler: empty address")
    with pytest.raises(ValueError, match="scheduler: empty address"):
        sweep(tiny(), tmp_path / "x.zarr", scheduler="", progress=False)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--dt", "1e-12"], "--dt must be in [0.0001, 1] t*, got 1e-12"),
        (["--dt", "0.001", "--t-turb", "60000"], "is 60000000 filter steps per flight; the limit"),
        (["--t-turb", "1e5"], "--t-turb must be in (0, 65536], got 100000"),
        (["--intensities", "0,,0.1"], "(item 2 of 3 is empty)"),
        (["--intensities", "0.1,"], "(item 2 of 2 is empty)"),
        (["--intensities", ""], "(item 1 of 1 is empty)"),
    ],
)
def test_gust_options_that_would_not_finish_are_refused(argv, match):
    code, _, err = cli("gust", "--flights", 1, *argv)
    assert_one_line_error(code, err, match)


@pytest.mark.parametrize(
    "wind, match",
    [
        ({"turbulence_dt": 1e-12}, "key 'wind.turbulence_dt': must be in [0.0001, 1]"),
        (
            {"turbulence_dt": 0.001, "turbulence_time": 60000.0},
            "key 'wind.turbulence_dt': wind.turbulence_time / wind.turbulence_dt = 60000 / 0.001",
        ),
        ({"turbulence_time": 1e5}, "key 'wind.turbulence_time': must be in (0, 65536]"),
    ],
)
def test_sweep_turbulence_step_limits(tmp_path, wind, match):
    path = tmp_path / "s.toml"
    table = {"turbulence_intensity": 0.1, **wind}
    path.write_text(
        "[run]\nt1 = 5.0\n[wind]\n" + "".join(f"{k} = {v!r}\n" for k, v in table.items())
    )
    code, _, err = cli("sweep", path, "--out", tmp_path / "x.zarr", "--no-progress")
    assert_one_line_error(code, err, match)
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]


def test_turbulence_limits_agree_and_bind_the_library():
    from parajax._cli import gust
    from parajax._sweep._wind import WIND_KEYS
    from parajax._wind import turbulence as tu

    assert gust.MIN_DT == tu.MIN_TURBULENCE_DT == WIND_KEYS["turbulence_dt"][0][0]
    assert gust.MAX_STEPS == tu.MAX_TURBULENCE_STEPS
    assert gust.T_AIR == tu.T_AIR == WIND_KEYS["turbulence_time"][0][1]
    s = pj.presets.get("white-wolf")
    turb = tu.DrydenTurbulence.isotropic(0.1, 30.0, seed=0)
    with pytest.raises(ValueError, match=r"dt must be >= 0.0001 t\*"):
        tu.simulate_turbulence(s, pj.glide_state(s), 10.0, turb, dt=1e-12)
    with pytest.raises(ValueError, match="steps per flight"):
        tu.sample_turbulence(turb, 60000.0, dt=1e-3)


# -- nothing left beside a store --------------------------------------------------------


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_creating_dirs_of_dead_processes_are_removed(finished, tmp_path):
    _, ref_store, ref = finished
    store = tmp_path / "s.zarr"
    shutil.copytree(ref_store, store)
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:
        stale = tmp_path / f"s.zarr.creating-{_dead_pid()}"
        live = tmp_path / f"s.zarr.creating-{alive.pid}"
        other = tmp_path / f"t.zarr.creating-{_dead_pid()}"
        for d in (stale, live, other):
            (d / "zarr.json").parent.mkdir()
            (d / "zarr.json").write_text("{}")
        sweep(tiny(), store, resume=True, progress=False)
        assert not stale.exists()
        assert live.exists() and other.exists()  # a living creator's, another store's
    finally:
        alive.kill()
        alive.wait()
    assert_same_store(load_store(store), ref)


def test_finished_store_leaves_no_lock_file(finished, tmp_path):
    from parajax._sweep._lock import StoreLock

    _, ref_store, _ = finished
    assert not os.path.exists(f"{ref_store}.lock")
    store = str(tmp_path / "s.zarr")
    shutil.copytree(ref_store, store)
    verify_sweep(store)
    assert os.listdir(tmp_path) == ["s.zarr"]
    # held: a second taker is refused; released: the file is gone and the lock free
    with StoreLock(store):
        assert os.path.exists(f"{store}.lock")
        with pytest.raises(ValueError, match="being written by another parajax process"):
            StoreLock(store).__enter__()
    assert not os.path.exists(f"{store}.lock")
    # a file left by a writer killed outright is taken over (and removed at the end)
    open(f"{store}.lock", "w").close()
    with StoreLock(store):
        pass
    assert not os.path.exists(f"{store}.lock")


def test_lock_taken_on_a_removed_file_is_not_held(tmp_path, monkeypatch):
    """A taker that opened the lock file just before its holder removed it
    must not think it holds the lock (else two writers could run at once)."""
    import parajax._sweep._lock as st

    store = str(tmp_path / "s.zarr")
    lock_path = f"{store}.lock"
    real_open = os.open
    calls = []

    def racing_open(path, *args, **kw):
        fd = real_open(path, *args, **kw)
        if path == lock_path and not calls:
            calls.append(path)
            os.unlink(path)  # the holder ends between our open and our flock
        return fd

    monkeypatch.setattr(st.os, "open", racing_open)
    with st.StoreLock(store) as lock:
        assert os.fstat(lock._fd).st_ino == os.stat(lock_path).st_ino
    assert calls == [lock_path] and not os.path.exists(lock_path)


def test_descend_names_the_option_given():
    """`--max-time 1e12` once said "save_every must be at least ...", an option
    the CLI does not have; the message names --max-time and its limit."""
    config = os.path.join(os.path.dirname(pj.__file__), "examples", "personnel.toml")
    code, _, err = cli("descend", config, "--from", 100, "--max-time", 1e12)
    assert_one_line_error(code, err, "--max-time must be in (0, 1e+06] s")
    assert "save_every" not in err
    # from Python both are named, either may be the one to change
    with pytest.raises(ValueError, match=r"max_time must be at most 1e\+06 s, or save_every"):
        pj.descend(config, 100.0, max_time=1e12)


# -- a chunk copied over another ----------------------------------------------------------


def test_chunk_copied_over_another_fails_verification(finished, tmp_path):
    """The digest covers the chunk's index and the spec, and the inputs are
    recomputed: all of chunk 1's files (digest included) over chunk 2's fail."""
    import zarr

    path, ref_store, ref = finished
    store = tmp_path / "s.zarr"
    shutil.copytree(ref_store, store)
    for var in os.listdir(store):
        src, dst = store / var / "c" / "1", store / var / "c" / "2"
        if src.is_file():
            shutil.copyfile(src, dst)
    g = zarr.open_group(store, mode="r")
    assert g["chunk_digest"][1] == g["chunk_digest"][2]
    summary = verify_sweep(store)
    assert summary["damaged"] == [2]
    assert_same_store(load_store(store), ref)


def test_inputs_that_differ_from_the_spec_fail_verification(finished, tmp_path):
    import zarr

    from parajax._sweep._store import chunk_digest, data_names

    _, ref_store, _ = finished
    store = tmp_path / "s.zarr"
    shutil.copytree(ref_store, store)
    g = zarr.open_group(store, mode="r+")
    spec = load_spec(json.loads(g.attrs["spec"]))
    # rows and digest rewritten consistently, with an input the spec does not give
    rows = {k: np.asarray(g[k][0:2]) for k in data_names(spec)}
    rows["pitch_deg"] = rows["pitch_deg"] + 1.0
    g["pitch_deg"][0:2] = rows["pitch_deg"]
    g["chunk_digest"][0] = np.uint64(chunk_digest(spec, rows, 0))
    assert verify_sweep(store)["damaged"] == [0]


# -- local workers whose parent dies ----------------------------------------------------


def _children(pid):
    """The pids of `pid`'s child processes (Linux /proc)."""
    kids = []
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/children") as f:
            kids += [int(p) for p in f.read().split()]
    return kids


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_workers_exit_quietly_when_the_parent_is_killed(tmp_path):
    """A parent SIGKILLed while its local workers solve chunks: each worker
    exits by itself, and prints no BrokenPipeError traceback."""
    import signal
    import time

    spec = tmp_path / "spec.toml"
    spec.write_text(sweep_spec_toml(tiny(n_pitch=8, n_lat=2, chunk_size=1)))
    store = tmp_path / "s.zarr"
    log = open(tmp_path / "stderr.txt", "w")
    # each worker holds its result 3 s before sending it: the parent is killed
    # while a worker is about to write to its pipe
    env = dict(os.environ, PYTHONPATH=ROOT, PARAJAX_TEST_WORKER_SLEEP="3")
    parent = subprocess.Popen(
        [sys.executable, "-m", "parajax._cli", "sweep", str(spec), "--out", str(store)]
        + ["--workers", "2", "--no-progress"],
        stdout=subprocess.DEVNULL,
        stderr=log,
        env=env,
    )
    try:
        deadline = time.monotonic() + 240
        while not (store / "chunk_done" / "c").is_dir() or not os.listdir(
            store / "chunk_done" / "c"
        ):
            assert parent.poll() is None, open(tmp_path / "stderr.txt").read()
            assert time.monotonic() < deadline, "no chunk finished"
            time.sleep(0.2)
        workers = _children(parent.pid)
        assert len(workers) == 2, workers
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        while any(_alive(w) for w in workers):
            assert time.monotonic() < deadline + 60, "a worker outlived its parent"
            time.sleep(0.2)
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        log.close()
    err = (tmp_path / "stderr.txt").read_text()
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


# -- a Dask cluster whose workers are all gone ---------------------------------------------


def test_dask_run_without_live_workers_exits_and_keeps_chunks(many_chunks, tmp_path):
    """A cluster whose workers are all closed: the sweep ends (exit 2, one
    line naming the scheduler) after --worker-timeout instead of waiting
    forever, and the chunks finished before are kept for --resume."""
    distributed = pytest.importorskip("distributed")
    import time

    path, ref = many_chunks
    store = tmp_path / "s.zarr"
    sweep(load_spec(path), store, workers=1, progress=False, max_chunks=2)
    with (
        distributed.LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=False,
            protocol="tcp",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        address = cluster.scheduler_address
        cluster.scale(0)  # every worker closed
        deadline = time.monotonic() + 60
        while client.nthreads():
            assert time.monotonic() < deadline, "the worker did not close"
            time.sleep(0.1)
        env = dict(os.environ, PYTHONPATH=ROOT)
        argv = ["sweep", str(path), "--out", str(store), "--resume", "--scheduler", address]
        r = subprocess.run(
            [sys.executable, "-m", "parajax._cli", *argv, "--worker-timeout", "3", "--no-progress"],
            capture_output=True,
            text=True,
            env=env,
            timeout=300,  # the guard: without the fix the run never returns
        )
    assert_one_line_error(r.returncode, r.stderr, f"the Dask scheduler {address} has had no live")
    assert r.stderr.startswith("parajax sweep: error: ") and "--resume continues" in r.stderr
    assert load_store(store).chunk_done.values.sum() == 2
    code, _, err = cli("sweep", path, "--out", store, "--resume", "--workers", 1, "--no-progress")
    assert code == 0, err
    assert_same_store(load_store(store), ref)


# -- refusals that need no JAX come before it loads -----------------------------------------


def _refused_without_jax(argv):
    """Run `parajax *argv` in a child process: (rc, stderr, whether JAX was
    imported, CPU seconds, peak RSS MiB). Wall time is not measured."""
    probe = (
        "import contextlib, io, json, resource, sys\n"
        "from parajax._cli.main import main\n"
        "err = io.StringIO()\n"
        "with contextlib.redirect_stderr(err):\n"
        "    rc = main(sys.argv[1:])\n"
        "ru = resource.getrusage(resource.RUSAGE_SELF)\n"
        "st = dict(l.split(':', 1) for l in open('/proc/self/status').read().splitlines())\n"
        "print(json.dumps([rc, err.getvalue(), 'jax' in sys.modules,"
        " ru.ru_utime + ru.ru_stime, int(st['VmHWM'].split()[0]) / 1024]))\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", probe, *map(str, argv)],
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=ROOT),
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("case", ["locked", "not-a-store", "a-file", "verify-locked"])
def test_store_refusals_come_before_jax(finished, tmp_path, case):
    path, ref_store, _ = finished
    store = tmp_path / "s.zarr"
    holder = None
    if case in ("locked", "verify-locked"):
        shutil.copytree(ref_store, store)
        holder = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "import fcntl, os, sys, time\n"
                "fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)\n"
                "fcntl.flock(fd, fcntl.LOCK_EX)\n"
                "print('locked', flush=True); time.sleep(120)\n",
                f"{store}.lock",
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert holder.stdout.readline().strip() == "locked"
        match = "being written by another parajax process"
    elif case == "not-a-store":
        store.mkdir()
        (store / "data.txt").write_text("mine")
        match = "delete it or choose another --out"
    else:
        store.write_text("x")
        match = "exists and is not a directory"
    argv = ["sweep", "--verify", store] if case == "verify-locked" else ["sweep", path]
    if case != "verify-locked":
        argv += ["--out", store, "--resume"]
    try:
        rc, err, jax_loaded, cpu_s, rss = _refused_without_jax(argv)
    finally:
        if holder is not None:
            holder.kill()
            holder.wait()
    assert_one_line_error(rc, err, match)
    assert err.startswith("parajax sweep: error: ")
    assert not jax_loaded
    # Python, numpy and zarr only: far below JAX's import (and the run's)
    assert cpu_s < 15.0, cpu_s
    assert rss < 250, rss
