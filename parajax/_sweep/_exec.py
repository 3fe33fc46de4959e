"""Executors of a sweep: local worker processes and Dask.

Every executor calls `parajax._sweep._chunk.run_chunk(spec_json, chunk_index)` and
yields its results; only the caller writes the store. A local worker that
dies (killed, out of memory) is replaced and its chunk retried up to
`MAX_CHUNK_RETRIES` times, as Dask's nanny does for Dask workers.
"""

from __future__ import annotations

import itertools
import os
import signal
import time

__all__ = ["SweepError", "MAX_CHUNK_RETRIES", "DEFAULT_WORKER_TIMEOUT", "default_workers"]

#: times a chunk is retried after the worker process running it died
MAX_CHUNK_RETRIES = 3

#: Test hook: a local worker process that receives a chunk while this
#: variable names a path it can create (exclusively, so once per path) kills
#: itself with SIGKILL before solving it; the value ``always`` makes every
#: worker do so. Used by the tests of worker replacement.
KILL_HOOK = "PARAJAX_TEST_KILL_WORKER"

#: Test hook: a local worker process waits this many seconds after solving a
#: chunk before it sends the result. Used by the tests of a parent that dies
#: while its workers are busy.
SLEEP_HOOK = "PARAJAX_TEST_WORKER_SLEEP"

#: seconds to wait for a Dask scheduler to answer
DASK_CONNECT_TIMEOUT = 5

#: seconds a Dask run waits while its cluster has no live worker, by default
DEFAULT_WORKER_TIMEOUT = 60.0
#: seconds between two looks at the cluster's workers while no chunk is ready
_WORKER_POLL = 0.5


class SweepError(RuntimeError):
    """A sweep could not go on (a worker kept dying, the cluster failed).
    ``str(err)`` is one line; the chunks finished so far are kept."""


def default_workers() -> int:
    """Worker processes of the local executor: one per core."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # pragma: no cover
        return max(os.cpu_count() or 1, 1)


def _one_host_device(flags: str) -> str:
    """XLA_FLAGS with the host device count set to 1."""
    kept = [f for f in flags.split() if "xla_force_host_platform_device_count" not in f]
    return " ".join(kept + ["--xla_force_host_platform_device_count=1"])


def _signal_name(rc) -> str:
    if rc is None:
        return "still running"
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exit status {rc}"


class _ProcessPool:
    """`n` worker processes (`worker_main` in a fresh interpreter), each
    solving one chunk at a time. Tasks and results travel as length-prefixed
    pickles over the workers' stdin/stdout. Unlike multiprocessing's spawn,
    the workers never re-import the caller's ``__main__``, so a plain script
    calling `sweep` needs no ``if __name__ == "__main__"`` guard; and they
    exit by themselves when this process dies (their stdin closes)."""

    def __init__(self, n: int):
        import jax

        env = dict(os.environ)
        cache = jax.config.jax_compilation_cache_dir
        if cache:
            env["PARAJAX_CACHE_DIR"] = cache
        # the workers are the parallelism: one JAX device (one core) each,
        # and one thread of the numba ensemble integrator
        env["XLA_FLAGS"] = _one_host_device(env.get("XLA_FLAGS", ""))
        env["PARAJAX_THREADS"] = "1"
        self.env = env
        self.stopping = False
        self.procs = [self._spawn() for _ in range(n)]

    def _spawn(self):
        import subprocess
        import sys

        return subprocess.Popen(
            [sys.executable, "-c", "from parajax._sweep._exec import worker_main; worker_main()"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=self.env,
        )

    def map_unordered(self, fn_args):
        import queue
        import threading

        tasks: queue.Queue = queue.Queue()
        results: queue.Queue = queue.Queue()
        for a in fn_args:
            tasks.put((a, 0))

        def serve(slot):
            try:
                serve_chunks(slot)
            except Exception as exc:  # noqa: BLE001 - e.g. no new process could be started
                results.put(("failed", f"{type(exc).__name__}: {exc}"))

        def serve_chunks(slot):
            while not self.stopping:
                try:
                    a, retries = tasks.get_nowait()
                except queue.Empty:
                    return
                proc = self.procs[slot]
                try:
                    _send(proc.stdin, a)
                    msg = _recv(proc.stdout)
                except Exception:  # noqa: BLE001 - the worker died mid-chunk
                    if self.stopping:
                        return
                    try:
                        rc = proc.wait(timeout=5)
                    except Exception:  # noqa: BLE001
                        proc.kill()
                        rc = proc.wait()
                    if retries >= MAX_CHUNK_RETRIES:
                        results.put(("lost", (a[1], retries + 1, rc)))
                        return
                    self.procs[slot] = self._spawn()
                    tasks.put((a, retries + 1))
                    continue
                results.put(msg)

        threads = [
            threading.Thread(target=serve, args=(i,), daemon=True) for i in range(len(self.procs))
        ]
        for t in threads:
            t.start()
        for _ in range(len(fn_args)):
            status, payload = results.get()
            if status == "lost":
                ci, tries, rc = payload
                raise SweepError(
                    f"chunk {ci}: its worker process died {tries} times (last: "
                    f"{_signal_name(rc)}); the finished chunks are kept, --resume continues"
                )
            if status == "failed":
                raise SweepError(f"the local worker pool failed: {payload}")
            if status == "error":
                ci, last = payload
                raise SweepError(f"chunk {ci} failed in a worker process: {last}")
            yield payload

    def close(self):
        self.stopping = True
        for p in self.procs:
            try:
                p.stdin.close()
            except OSError:
                pass
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except Exception:  # noqa: BLE001
                p.kill()
                p.wait()


def _send(f, obj) -> None:
    import pickle

    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    f.write(len(data).to_bytes(8, "little") + data)
    f.flush()


def _recv(f):
    import pickle

    head = f.read(8)
    if len(head) < 8:
        raise EOFError("worker closed its pipe")
    n = int.from_bytes(head, "little")
    data = f.read(n)
    if len(data) < n:
        raise EOFError("worker closed its pipe mid-message")
    return pickle.loads(data)


def _kill_hook() -> bool:
    hook = os.environ.get(KILL_HOOK)
    if not hook:
        return False
    if hook == "always":
        return True
    try:
        os.close(os.open(hook, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        return True
    except OSError:
        return False


def _exit_with_parent(parent: int) -> None:  # pragma: no cover - worker processes
    """End this worker, quietly, soon after the process that started it dies
    (SIGKILL included): a chunk nobody will read is not worth finishing."""
    import threading

    def watch():
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=watch, daemon=True, name="parajax-parent-watch").start()


def worker_main() -> None:  # pragma: no cover - runs in the worker processes
    import sys
    import traceback

    _exit_with_parent(os.getppid())
    # The protocol owns the real stdout; anything printed goes to stderr.
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    inp = sys.stdin.buffer
    import jax

    import parajax  # noqa: F401  (float64)
    from parajax._sweep._chunk import run_chunk

    cache = os.environ.get("PARAJAX_CACHE_DIR")
    if cache:
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    while True:
        try:
            spec_json, ci = _recv(inp)
        except (EOFError, OSError):  # the parent closed the pipe, or died
            return
        if _kill_hook():
            os.kill(os.getpid(), signal.SIGKILL)
        try:
            msg = ("ok", run_chunk(spec_json, ci))
        except Exception as exc:  # noqa: BLE001
            traceback.print_exc()
            msg = (
                "error",
                (ci, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"),
            )
        if os.environ.get(SLEEP_HOOK):
            time.sleep(float(os.environ[SLEEP_HOOK]))
        try:
            _send(out, msg)
        except OSError:  # BrokenPipeError: the parent died; nobody reads the result
            # _exit: the interpreter's own flush at exit would fail the same way
            os._exit(0)


def local_results(spec_json, todo, workers):
    """Results of the chunks `todo`, in-process (workers <= 1) or in a pool."""
    from ._chunk import run_chunk

    if workers <= 1:
        for ci in todo:
            yield run_chunk(spec_json, ci)
        return
    try:
        pool = _ProcessPool(workers)
    except OSError as exc:
        raise SweepError(
            f"cannot start {workers} worker processes: {exc.strerror or exc}"
        ) from None
    try:
        yield from pool.map_unordered([(spec_json, ci) for ci in todo])
    finally:
        pool.close()


def dask_connect(scheduler, dask_workers):
    """(client, cluster or None): connect to `scheduler`, or start a LocalCluster.
    Fails within `DASK_CONNECT_TIMEOUT` s with a `SweepError`."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:
        if "://" not in scheduler:
            raise SweepError(
                f"--scheduler {scheduler!r}: expected an address such as tcp://HOST:PORT"
            )
        # distributed logs the failed connection attempts at length
        log = logging.getLogger("distributed")
        level = log.level
        log.setLevel(logging.CRITICAL)
        try:
            return Client(scheduler, timeout=DASK_CONNECT_TIMEOUT), None
        except Exception as exc:  # noqa: BLE001 - refused, timed out, bad address
            msg = str(exc).splitlines()[0][:200] if str(exc) else ""
            raise SweepError(
                f"--scheduler {scheduler!r}: cannot connect ({type(exc).__name__}: {msg})"
            ) from None
        finally:
            log.setLevel(level)
    try:
        cluster = LocalCluster(
            n_workers=dask_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            env={
                "XLA_FLAGS": _one_host_device(os.environ.get("XLA_FLAGS", "")),
                "PARAJAX_THREADS": "1",
            },
        )
        return Client(cluster), cluster
    except Exception as exc:  # noqa: BLE001
        raise SweepError(f"cannot start a Dask LocalCluster: {type(exc).__name__}: {exc}") from None


def dask_close(client, cluster) -> None:
    try:
        client.close()
    finally:
        if cluster is not None:
            cluster.close()


def _live_workers(client) -> int:
    """Workers the scheduler knows now (0 where it cannot be asked)."""
    try:
        return len(client.nthreads())
    except Exception:  # noqa: BLE001 - the scheduler is gone or not answering
        return 0


def dask_results(spec_json, todo, client, worker_timeout=DEFAULT_WORKER_TIMEOUT, fn=None):
    """Results of the chunks `todo` on a Dask cluster, in a sliding window
    of 2 x workers + 1 futures. Raises `SweepError` once the cluster has had
    no live worker for `worker_timeout` s (a scheduler waits for workers
    forever; the user would see nothing happen).

    `fn(spec_json, chunk_index)` computes a chunk (default: a sweep's
    `run_chunk`); it must be importable on the workers."""
    from distributed import as_completed

    from ._chunk import run_chunk

    fn = run_chunk if fn is None else fn

    nworkers = max(len(client.scheduler_info().get("workers", {})), 1)
    tag = str(abs(hash(spec_json)) % 10**12)
    it = iter(todo)
    address = getattr(client.scheduler, "address", None) or "?"

    def submit(ci):
        # Only the client writes the store; workers return arrays. A
        # worker lost mid-chunk makes the scheduler rerun that chunk
        # elsewhere; `retries` also covers exceptions raised in a worker.
        return client.submit(
            fn, spec_json, ci, key=f"parajax-chunk-{tag}-{ci}", retries=3, pure=False
        )

    # islice takes exactly the window from the iterator: zip(it, range(n))
    # would pull one chunk more than it submits and lose it.
    futs = {submit(ci): ci for ci in itertools.islice(it, 2 * nworkers + 1)}
    ac = as_completed(list(futs))
    idle_since = None  # when the cluster was first seen without workers
    poll = min(_WORKER_POLL, worker_timeout / 4)
    while not ac.is_empty():
        if not ac.has_ready():
            if _live_workers(client):
                idle_since = None
            elif idle_since is None:
                idle_since = time.monotonic()
            elif time.monotonic() - idle_since >= worker_timeout:
                raise SweepError(
                    f"the Dask scheduler {address} has had no live workers for "
                    f"{worker_timeout:g} s ({len(futs)} chunk(s) waiting); the finished "
                    "chunks are kept, --resume continues"
                )
            time.sleep(poll)
            continue
        for fut in ac.next_batch(block=False):
            yield _dask_result(futs, fut)
            nxt = next(it, None)
            if nxt is not None:
                f = submit(nxt)
                futs[f] = nxt
                ac.add(f)


def _dask_result(futs, fut):
    ci = futs.pop(fut)
    try:
        res = fut.result()
    except Exception as exc:  # noqa: BLE001 - KilledWorker, lost scheduler, ...
        msg = str(exc).splitlines()[0][:200] if str(exc) else ""
        raise SweepError(
            f"chunk {ci} failed on the Dask cluster ({type(exc).__name__}: {msg}); "
            "the finished chunks are kept, --resume continues"
        ) from None
    fut.release()
    return res
