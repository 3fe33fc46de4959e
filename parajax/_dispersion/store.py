"""The members of a dispersion run on disk: one Zarr group, a chunk of the
run per Zarr chunk, each written whole with its digest and then its done
flag (docs/dispersion.md, "The run directory").

A chunk counts as done only when its flag is set and its rows match its
digest, so a run killed while writing, or a chunk file damaged since,
is flown again rather than read as results.
"""

from __future__ import annotations

import hashlib
import os
import shutil

import numpy as np

from .._sweep._lock import remove_stale_creations

__all__ = ["STORE_NAME", "member_variables", "chunk_digest", "create", "Members"]

#: the store's directory name inside the run directory
STORE_NAME = "members.zarr"

#: the integer variables and their dtypes; every other variable is float64
_INTEGER = {
    "landed": "int8",
    "result": "int32",
    "num_steps": "int64",
    "landing_class": "int8",
    "coning": "int8",
}
#: the fill value of a float variable never written (a chunk not yet flown)
_FILL = {"float64": np.nan, "int8": -1, "int32": -1, "int64": -1}


def member_variables(units: dict, draws) -> dict[str, tuple[str, str]]:
    """name -> (dtype, units) of every per-member variable: those of `units`
    (the run's table) and ``draw_NAME`` for each drawn quantity."""
    out = {k: (_INTEGER.get(k, "float64"), u) for k, u in units.items()}
    for name in sorted(draws):
        out[f"draw_{name}"] = ("float64", "")
    return out


def chunk_digest(spec_json: str, c: int, names, values: dict) -> int:
    """BLAKE2b-64 of chunk c's rows in every variable, keyed by the spec and
    the chunk's index (rows copied from another chunk or run fail it)."""
    h = hashlib.blake2b(digest_size=8)
    h.update(hashlib.blake2b(spec_json.encode(), digest_size=16).digest())
    h.update(np.int64(c).tobytes())
    for name in names:
        a = np.ascontiguousarray(values[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(a.tobytes())
    return int.from_bytes(h.digest(), "little") or 1  # 0 is the fill: never written


def create(path: str, variables: dict, n: int, chunk_size: int, attrs: dict) -> None:
    """An empty store at `path`, built beside it and renamed into place, so
    a kill while creating leaves no half store."""
    import zarr
    from zarr.codecs import ZstdCodec

    remove_stale_creations(path)
    tmp = f"{path}.creating-{os.getpid()}"
    n_chunks = -(-n // chunk_size)
    try:
        if os.path.exists(tmp):
            shutil.rmtree(tmp)
        g = zarr.open_group(tmp, mode="w", zarr_format=3, attributes=attrs)
        zstd = [ZstdCodec(level=0, checksum=True)]
        member = g.create_array(
            "member", shape=(n,), chunks=(chunk_size,), dtype="int64",
            dimension_names=("member",), compressors=zstd,
        )  # fmt: skip
        member[:] = np.arange(n)
        for name, (dt, units) in variables.items():
            g.create_array(
                name, shape=(n,), chunks=(chunk_size,), dtype=dt, fill_value=_FILL[dt],
                dimension_names=("member",), compressors=zstd, attributes={"units": units},
            )  # fmt: skip
        for name, dt, what in (
            ("chunk_digest", "uint64", "BLAKE2b-64 digest of the chunk's rows"),
            ("chunk_done", "int8", "1 = chunk finished"),
        ):
            g.create_array(
                name, shape=(n_chunks,), chunks=(n_chunks,), dtype=dt, fill_value=0,
                dimension_names=("chunk",), attributes={"description": what},
            )  # fmt: skip
        if not os.path.exists(path):
            os.replace(tmp, path)
    except OSError as exc:
        raise ValueError(f"store {path!r} cannot be created: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):
            shutil.rmtree(tmp, ignore_errors=True)


class Members:
    """The open store of a run: write chunks, tell the done ones, read it all.

    Arguments:
        path: the store (`STORE_NAME` in the run directory).
        spec_json: the canonical spec (it keys the digests).
        variables: `member_variables`' table.
        n, chunk_size: members, and members per chunk.
    """

    def __init__(self, path: str, spec_json: str, variables: dict, n: int, chunk_size: int):
        import zarr

        self.path = path
        self.spec_json = spec_json
        self.names = list(variables)
        self.n, self.chunk_size = int(n), int(chunk_size)
        self.n_chunks = -(-self.n // self.chunk_size)
        try:
            self.group = zarr.open_group(path, mode="r+", zarr_format=3)
            missing = [k for k in (*self.names, "chunk_done", "chunk_digest")
                       if k not in self.group]  # fmt: skip
            shape = self.group["chunk_done"].shape if not missing else None
        except Exception as exc:  # noqa: BLE001 - not a store, or a damaged one
            raise ValueError(
                f"{path}: not a readable dispersion store ({type(exc).__name__}); "
                "remove the run directory to start again"
            ) from None
        if missing or shape != (self.n_chunks,):
            raise ValueError(
                f"{path}: does not hold this run's variables ({', '.join(missing) or 'chunks'}); "
                "remove the run directory to start again"
            )

    def rows(self, c: int) -> slice:
        return slice(c * self.chunk_size, min(self.n, (c + 1) * self.chunk_size))

    def write(self, c: int, data: dict) -> None:
        """Chunk c's rows, then their digest, then the done flag."""
        sl = self.rows(c)
        values = {}
        for name in self.names:
            arr = self.group[name]
            v = np.asarray(data[name]).astype(arr.dtype)
            arr[sl] = v
            values[name] = v
        self.group["chunk_digest"][c] = np.uint64(
            chunk_digest(self.spec_json, c, self.names, values)
        )
        self.group["chunk_done"][c] = 1

    def done(self) -> tuple[list[int], list[int]]:
        """(done, damaged): the chunks flagged whose rows match their digest,
        and those flagged whose rows do not (or cannot be read)."""
        flags = np.asarray(self.group["chunk_done"][:])
        digests = np.asarray(self.group["chunk_digest"][:])
        done, damaged = [], []
        for c in np.flatnonzero(flags == 1):
            sl = self.rows(int(c))
            try:
                values = {k: np.asarray(self.group[k][sl]) for k in self.names}
            except Exception:  # noqa: BLE001 - a chunk file missing or garbled
                damaged.append(int(c))
                continue
            ok = chunk_digest(self.spec_json, int(c), self.names, values) == int(digests[c])
            (done if ok else damaged).append(int(c))
        return done, damaged

    def dataset(self):
        """Every member as an xarray Dataset (dimension ``member``), loaded."""
        import xarray as xr

        ds = xr.open_zarr(self.path, consolidated=False, zarr_format=3)
        return ds.drop_vars(["chunk_done", "chunk_digest"]).load()
