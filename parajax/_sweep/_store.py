"""The Zarr store of a sweep: layout, creation, one writer, chunk digests, masked reading.

Every finished chunk carries a digest (BLAKE2b, 64 bits) of all its rows in
every variable, its index and the spec, written with its done flag; its
inputs are also recomputed from the spec and compared. `verify_chunks` recomputes the
digests of the finished chunks; a chunk whose file is missing, truncated,
flipped or undecodable fails and is recomputed by ``--resume`` or
``--verify``. `open_sweep` reads rows of unfinished or failed chunks as fill
values that are no class (``FILL``), never as data.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import warnings

import numpy as np

from .._version import __version__
from ._lock import StoreLock, remove_stale_creations
from ._spec import OUTPUTS, SweepSpec, save_times

__all__ = [
    "STORE_FORMAT",
    "FILL",
    "open_sweep",
    "verify_chunks",
    "chunk_runs",
]

#: /4: the chunk digest covers the chunk's index and the spec (a /3 store is
#: refused by name: its digests would let a chunk copied over another pass)
STORE_FORMAT = "parajax-sweep/4"

#: what the rows of an unfinished or damaged chunk read as (no class, no value)
FILL = {"int8": -1, "int32": -1, "float64": float("nan")}
#: glide_sign's -1 is a value (glide at -alpha0), so its fill is another number
FILL_GLIDE_SIGN = -128

# Bytes of store data read at once when verifying (bounds the memory of --verify).
_VERIFY_BLOCK_BYTES = 64 * 1024 * 1024


def _fill(name: str, dtype: str):
    return FILL_GLIDE_SIGN if name == "glide_sign" else FILL[dtype]


def variables(spec):
    """name -> (dims, shape, dtype, zarr chunks, attrs) of every stored variable."""
    n, cs = spec.n_cases, spec.chunk_size
    v = {}
    for name in spec.inputs:
        v[name] = (("case",), (n,), "float64", (cs,), {"description": f"input {name}"})
    for name, (dt, desc) in OUTPUTS.items():
        v[name] = (("case",), (n,), dt, (cs,), {"description": desc})
    run = spec.data["run"]
    if run["history"]:
        nt = run["n_history"]
        v["history"] = (
            ("case", "time", "state"),
            (n, nt, 12),
            "float64",
            (cs, nt, 12),
            {"description": "state history [u v w p q quat0..3 x y z]"},
        )
    v["chunk_digest"] = (
        ("chunk",),
        (spec.n_chunks,),
        "uint64",
        (1,),
        {"description": "BLAKE2b-64 digest of the chunk's rows in every variable"},
    )
    v["chunk_done"] = (
        ("chunk",),
        (spec.n_chunks,),
        "int8",
        (1,),
        {"description": "1 = chunk finished"},
    )
    return v


def data_names(spec) -> list[str]:
    """The per-case variables, in the order the digest covers them."""
    return [k for k in variables(spec) if k not in ("chunk_done", "chunk_digest")]


def chunk_digest(spec, values, chunk_index: int) -> int:
    """The digest of one chunk's rows (`values`: name -> array of its valid rows).

    It covers the spec and the chunk's index too, so the rows of another
    chunk, or of the same chunk of another store, copied in its place fail."""
    specs = variables(spec)
    h = hashlib.blake2b(digest_size=8)
    h.update(hashlib.blake2b(spec.to_json().encode(), digest_size=16).digest())
    h.update(np.int64(chunk_index).tobytes())
    for name in data_names(spec):
        a = np.ascontiguousarray(values[name], dtype=specs[name][2])
        h.update(name.encode())
        h.update(np.asarray(a.shape, dtype=np.int64).tobytes())
        h.update(a.tobytes())
    # 0 is the fill value of chunk_digest (never written)
    return int.from_bytes(h.digest(), "little") or 1


def attrs(spec):
    return {
        "format": STORE_FORMAT,
        "parajax_version": __version__,
        "seed": spec.seed,
        "spec": spec.to_json(),
        "n_cases": spec.n_cases,
        "chunk_size": spec.chunk_size,
        "n_chunks": spec.n_chunks,
        "samples": spec.samples,
        "grid_axes": json.dumps(spec.grid_axes),
        "grid_shape": json.dumps(list(spec.grid_shape)),
        "random_vars": json.dumps(spec.random_vars),
    }


def check_store_path(path: str) -> None:
    """Refuse a store path that cannot be a store directory, before anything is made."""
    if path == "":
        raise ValueError("store path is empty; give a directory for the Zarr store")
    if os.path.islink(path) and not os.path.exists(path):
        raise ValueError(f"store {path!r} is a dangling symbolic link; remove it or choose another")
    if os.path.exists(path):
        if not os.path.isdir(path):
            raise ValueError(f"store {path!r} exists and is not a directory")
        return
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise ValueError(f"store {path!r}: parent directory {parent!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"store {path!r}: parent directory {parent!r} is not writable")


def create_store(spec, path: str) -> None:
    """Create an empty store atomically: built in a temporary directory and
    renamed into place, so a kill or an error during creation leaves no half store."""
    import dask.array as da
    import xarray as xr
    from zarr.codecs import ZstdCodec

    remove_stale_creations(path)
    tmp = f"{path}.creating-{os.getpid()}"
    data_vars = {}
    encoding = {}
    for name, (dims, shape, dt, chunks, vattrs) in variables(spec).items():
        data_vars[name] = xr.Variable(dims, da.zeros(shape, dtype=dt, chunks=chunks), attrs=vattrs)
        # zstd's own checksum catches most damage at decoding; the chunk
        # digest catches the rest (a deleted file reads as fill values).
        encoding[name] = {
            "chunks": chunks,
            "compressors": [ZstdCodec(level=0, checksum=True)],
        }
        if name == "chunk_digest":
            encoding[name]["fill_value"] = 0
        elif name == "chunk_done":
            encoding[name]["fill_value"] = 0
        elif dt.startswith("int"):
            encoding[name]["fill_value"] = _fill(name, dt)
    coords = {}
    run = spec.data["run"]
    if run["history"]:
        coords["time"] = ("time", save_times(run)[0])
    ds = xr.Dataset(data_vars, coords=coords, attrs=attrs(spec))
    try:
        if os.path.exists(tmp):
            shutil.rmtree(tmp)
        ds.to_zarr(
            tmp, mode="w", compute=False, encoding=encoding, consolidated=False, zarr_format=3
        )
        if not os.path.exists(path):
            os.replace(tmp, path)
    except OSError as exc:
        raise ValueError(f"store {path!r} cannot be created: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):  # an error, or someone created `path` meanwhile
            shutil.rmtree(tmp, ignore_errors=True)


def _refuse(path, why):
    raise ValueError(f"store {path!r} {why}")


def _read_flags(arr, n: int, default) -> np.ndarray:
    """A per-chunk array read whole, or chunk by chunk where some chunk is
    unreadable (that chunk then reads as `default`)."""
    try:
        return np.asarray(arr[:])
    except Exception:  # noqa: BLE001 - a damaged chunk file
        out = np.full(n, default, dtype=arr.dtype)
        for i in range(n):
            try:
                out[i] = arr[i]
            except Exception:  # noqa: BLE001
                pass
        return out


def _check_format(path, gattrs) -> None:
    """Refuse a store whose attributes are not this version's sweep format."""
    fmt = gattrs.get("format")
    if isinstance(fmt, str) and fmt.startswith("parajax-sweep/") and fmt != STORE_FORMAT:
        _refuse(
            path,
            f"is in the older store format {fmt!r} (this parajax reads and writes "
            f"{STORE_FORMAT!r}, with chunk digests); rerun the sweep into a new --out",
        )
    if fmt != STORE_FORMAT:
        _refuse(
            path,
            f"is not a parajax sweep store (format {gattrs.get('format')!r}, "
            f"expected {STORE_FORMAT!r}); delete it or choose another --out",
        )


def precheck_store(path: str) -> None:
    """The refusals of a store that need neither the spec's systems nor JAX:
    its path (`check_store_path`), an existing directory that is not a sweep
    store of this format, and a lock held by another writer. The command line
    runs them before it loads JAX (seconds); `sweep` checks all again."""
    import zarr

    check_store_path(path)
    if os.path.isdir(path):
        try:
            gattrs = dict(zarr.open_group(path, mode="r").attrs)
        except Exception as exc:  # noqa: BLE001 - any failure means unusable
            _refuse(
                path,
                f"is not a readable Zarr store ({type(exc).__name__}: {str(exc)[:200]}); "
                "delete it or choose another --out",
            )
        _check_format(path, gattrs)
        with StoreLock(path):  # refused here if another process holds it
            pass


def check_store(spec, path: str, mode: str = "r+"):
    """Open an existing store; refuse it if it is not a parajax sweep store,
    its metadata is damaged, or it was made from another spec or version.

    Returns (arrays, done): the zarr arrays by name, and the chunks whose
    flag reads 1 (an unreadable flag reads as not done)."""
    import zarr

    try:
        group = zarr.open_group(path, mode=mode)
        gattrs = dict(group.attrs)
    except Exception as exc:  # noqa: BLE001 - any failure means unusable
        _refuse(
            path,
            f"is not a readable Zarr store ({type(exc).__name__}: {str(exc)[:200]}); "
            "delete it or choose another --out",
        )
    _check_format(path, gattrs)
    stored = gattrs.get("spec")
    if stored != spec.to_json():
        _refuse(
            path,
            f"was made from a different spec (differs in: {spec_diff(stored, spec.data)}); "
            "use a new --out, or the spec it was made from",
        )
    if mode != "r" and gattrs.get("parajax_version") != __version__:
        _refuse(
            path,
            f"was made by parajax {gattrs.get('parajax_version')}, this is "
            f"{__version__}; results would not be reproducible, so it is not resumed",
        )
    arrays = {}
    for name, (dims, shape, dt, chunks, _) in variables(spec).items():
        try:
            arr = group[name]
        except Exception:  # noqa: BLE001
            _refuse(path, f"is damaged: variable {name!r} is missing")
        if tuple(arr.shape) != shape or str(arr.dtype) != dt or tuple(arr.chunks) != chunks:
            _refuse(
                path,
                f"is damaged: variable {name!r} has shape {arr.shape} dtype "
                f"{arr.dtype} chunks {arr.chunks}, expected {shape} {dt} {chunks}",
            )
        arrays[name] = arr
    done = _read_flags(arrays["chunk_done"], spec.n_chunks, 0) == 1
    return arrays, done


def spec_diff(stored, data) -> str:
    """Which top-level keys of two canonical specs differ, in words."""
    try:
        old = json.loads(stored)
        if not isinstance(old, dict):
            raise ValueError
    except Exception:  # noqa: BLE001 - unreadable spec attribute
        return "spec (the stored spec is unreadable)"
    out = []
    for k in sorted(set(old) | set(data)):
        a, b = old.get(k), data.get(k)
        if a != b:
            out.append(k)
        elif json.dumps(a) != json.dumps(b):
            # equal as dicts, different in order: the order of grid axes and
            # random variables numbers the cases and keys the draws
            out.append(f"{k} (order: stored {list(a)}, given {list(b)})")
    return ", ".join(out) or "spec"


def _chunk_rows(spec, c: int) -> tuple[int, int]:
    a = c * spec.chunk_size
    return a, min(a + spec.chunk_size, spec.n_cases)


def write_chunk(spec, arrays, res) -> None:
    """Write one computed chunk: its rows, then its digest, then its flag last,
    so a chunk is flagged only once all of its data is on disk."""
    ci = int(res["chunk_index"])
    a, b = _chunk_rows(spec, ci)
    names = data_names(spec)
    for name in names:
        arrays[name][a:b] = res[name]
    arrays["chunk_digest"][ci] = np.uint64(chunk_digest(spec, {k: res[k] for k in names}, ci))
    arrays["chunk_done"][ci] = 1


def verify_chunks(spec, arrays, done: np.ndarray) -> list[int]:
    """The finished chunks whose stored rows do not match their digest or
    cannot be read (missing, truncated or garbage chunk files)."""
    names = data_names(spec)
    specs = variables(spec)
    digests = _read_flags(arrays["chunk_digest"], spec.n_chunks, 0)
    row_bytes = sum(
        np.dtype(specs[k][2]).itemsize * int(np.prod(specs[k][1][1:], dtype=np.int64))
        for k in names
    )
    block = max(1, _VERIFY_BLOCK_BYTES // max(row_bytes * spec.chunk_size, 1))
    damaged = []
    for todo in chunk_runs(np.flatnonzero(done), block):
        a0, b0 = _chunk_rows(spec, todo[0])[0], _chunk_rows(spec, todo[-1])[1]
        bad: set[int] = set()
        data = {}
        for name in names:
            arr = arrays[name]
            try:
                data[name] = arr[a0:b0]
            except Exception:  # noqa: BLE001 - some chunk in the block is unreadable
                per = {}
                for c in todo:
                    a, b = _chunk_rows(spec, c)
                    try:
                        per[c] = arr[a:b]
                    except Exception:  # noqa: BLE001
                        bad.add(c)
                data[name] = per
        for c in todo:
            if c in bad:
                damaged.append(c)
                continue
            a, b = _chunk_rows(spec, c)
            vals = {}
            for name in names:
                d = data[name]
                vals[name] = d[c] if isinstance(d, dict) else d[a - a0 : b - a0]
            if chunk_digest(spec, vals, c) != int(digests[c]) or not _inputs_match(spec, c, vals):
                damaged.append(c)
    return damaged


def _inputs_match(spec, c: int, vals) -> bool:
    """Whether a chunk's stored inputs are those its spec gives it (recomputed:
    the grid values and the random draws of its cases)."""
    if not spec.inputs:
        return True
    from ._cases import chunk_params

    params, n = chunk_params(spec, c)
    return all(
        np.array_equal(np.asarray(params[k], dtype=np.float64)[:n], vals[k], equal_nan=True)
        for k in spec.inputs
    )


def chunk_runs(chunks, most: int):
    """Split sorted chunk indices into runs of consecutive ones, at most `most` long
    (one read per run: a run's rows are contiguous, and its size is bounded)."""
    run: list[int] = []
    for c in map(int, chunks):
        if run and (c != run[-1] + 1 or len(run) == most):
            yield run
            run = []
        run.append(c)
    if run:
        yield run


class _MaskedChunks:
    """Array-like view of a zarr array that reads the rows of chunks not in
    `ok` as the fill value without touching their (possibly garbage) files."""

    def __init__(self, arr, ok, chunk_size, fill):
        self.arr = arr
        self.ok = ok
        self.cs = chunk_size
        self.fill = fill
        self.shape = tuple(arr.shape)
        self.dtype = np.dtype(str(arr.dtype))
        self.ndim = len(self.shape)

    def __getitem__(self, key):
        key = key if isinstance(key, tuple) else (key,)
        key = key + (slice(None),) * (self.ndim - len(key))
        first, rest = key[0], key[1:]
        if not isinstance(first, slice):
            i = int(first) % self.shape[0]
            return self[(slice(i, i + 1),) + rest][0]
        start, stop, step = first.indices(self.shape[0])
        if step != 1:
            return self[(slice(start, stop),) + rest][::step]
        rest_shape = np.empty(self.shape[1:], dtype=bool)[rest].shape
        out = np.full((max(stop - start, 0),) + rest_shape, self.fill, dtype=self.dtype)
        c = start // self.cs
        while c * self.cs < stop:
            a, b = max(c * self.cs, start), min((c + 1) * self.cs, stop)
            if self.ok[c]:
                out[a - start : b - start] = self.arr[(slice(a, b),) + rest]
            c += 1
        return out


def open_sweep(store, verify: bool = True):
    """The Dataset of a sweep store (lazy), with unusable rows masked.

    Arguments:
        store: the store directory.
        verify: check every finished chunk against its digest first (reads
            the whole store once). A chunk that fails is masked and a warning
            says so; ``parajax sweep --verify STORE`` recomputes it.

    Rows of unfinished chunks, and of chunks that fail verification, read as
    fill values that are no class: -1 for ``motion``, ``result`` and
    ``num_steps``, -128 for ``glide_sign``, NaN for floats; their
    ``chunk_done`` reads 0.
    """
    import dask.array as da
    import xarray as xr

    store = os.fspath(store)
    if not os.path.isdir(store):
        raise ValueError(f"store {store!r} cannot be opened as a sweep store: not a directory")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = xr.open_zarr(store, consolidated=False)
    except Exception as exc:  # noqa: BLE001
        raise ValueError(
            f"store {store!r} cannot be opened as a sweep store: {str(exc)[:200]}"
        ) from None
    if ds.attrs.get("format") != STORE_FORMAT:
        raise ValueError(f"store {store!r} is not a parajax sweep store")
    try:
        spec = SweepSpec(json.loads(ds.attrs["spec"]))
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"store {store!r} has a damaged spec attribute: {exc}") from None
    arrays, done = check_store(spec, store, mode="r")
    ok = done.copy()
    if verify:
        damaged = verify_chunks(spec, arrays, done)
        if damaged:
            ok[damaged] = False
            shown = ", ".join(map(str, damaged[:10])) + (" ..." if len(damaged) > 10 else "")
            warnings.warn(
                f"store {store!r}: {len(damaged)} finished chunk(s) fail verification and "
                f"are masked ({shown}); `parajax sweep --verify {store}` recomputes them",
                stacklevel=2,
            )
    specs = variables(spec)
    for name in data_names(spec):
        arr = arrays[name]
        view = _MaskedChunks(arr, ok, spec.chunk_size, _fill(name, specs[name][2]))
        data = da.from_array(view, chunks=specs[name][3], name=False, fancy=False, lock=False)
        ds[name] = ds[name].copy(data=data)
    ds["chunk_done"] = ds["chunk_done"].copy(data=ok.astype(np.int8))
    ds["chunk_digest"] = ds["chunk_digest"].copy(
        data=np.where(ok, _read_flags(arrays["chunk_digest"], spec.n_chunks, 0), 0).astype(
            np.uint64
        )
    )
    return ds


def clean_partials(path: str) -> None:
    # zarr's atomic writes leave `*.partial` temporaries when killed mid-write
    for root, _, files in os.walk(path):
        for f in files:
            if f.endswith(".partial"):
                try:
                    os.remove(os.path.join(root, f))
                except OSError:
                    pass
