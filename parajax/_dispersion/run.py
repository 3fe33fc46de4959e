"""The dispersion run: a spec's members flown chunk by chunk into a Zarr
store, and their landings reduced to ellipses, GIS files, a figure and a
summary (docs/dispersion.md, "The run").

The directory holds ``spec.json`` (the canonical spec), the store
``members.zarr`` (`store.Members`: each chunk written whole with its
digest, then flagged done), and the outputs. A rerun on the same directory
flies only the chunks not done (or found damaged), after checking that the
spec is the same. Chunks run in this process, or on a Dask cluster
(``scheduler``), whose workers return rows and never write the store.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os

import numpy as np

from .fly import UNITS, fly_chunk, fly_indexed, plan
from .spec import DispersionSpec, load_dispersion
from .store import STORE_NAME, Members, create, member_variables

__all__ = ["Dispersion", "run_dispersion", "UNITS", "KML_POINTS"]

#: the most landings the KML file holds (the GeoJSON holds them all)
KML_POINTS = 20_000


def _fastest_save_every(system, t_scale, max_time) -> float:
    """`descend`'s default save interval (`default_save_every`) of the
    member that needs the finest, for a batched System at once: 1 s, or
    1/16 of a member's fastest linear period in s where shorter, no finer
    than max_time over MAX_SAVES points."""
    from .._horizon import SAMPLES_PER_PERIOD
    from .._linear import lateral_period, quartic_roots
    from .._wind.descent import MAX_SAVES

    n = np.size(t_scale)
    roots = np.asarray(quartic_roots(system)).reshape(-1, 4)
    im = np.abs(roots.imag)
    with np.errstate(divide="ignore", invalid="ignore"):
        osc = np.where(im > 1e-12, 2.0 * math.pi / np.where(im > 1e-12, im, 1.0), np.inf)
    lat = np.asarray(lateral_period(system), dtype=float).reshape(-1)
    lat = np.where(np.isfinite(lat), lat, np.inf)
    fast_t = np.minimum(np.broadcast_to(osc.min(axis=1), (n,)), np.broadcast_to(lat, (n,)))
    fast = fast_t * np.asarray(t_scale)
    ok = np.isfinite(fast) & (fast > 0)
    dt = np.where(ok, fast / SAMPLES_PER_PERIOD, 1.0)
    return float(np.min(np.minimum(1.0, np.maximum(dt, max_time / MAX_SAVES))))


def run_options(p) -> tuple[float, float]:
    """(max_time, save_every) for every member of a `Plan` at once, as
    `descend_batch` would choose them for the whole batch: given per chunk,
    they make a member's descent independent of the members it runs with."""
    from .._atmosphere import density_jnp
    from .._wind.descent import default_max_time, physical_of, release_air
    from .._wind.descent_batch import member_params

    spec = p.spec
    h0 = spec.data["release"]["altitude"]
    h1 = spec.data["release"]["ground_altitude"]
    params, _ = member_params(p.physical, p.members, spec.samples)
    phys, C_T0 = physical_of(params)
    atmosphere = density_jnp if p.atmosphere is None else p.atmosphere
    rho_ref, rho_end = release_air(atmosphere, h0, h1)
    system0 = phys.system(rho_ref, C_T0)
    V0 = np.broadcast_to(np.asarray(phys.glide_speed(rho_ref, C_T0)), (spec.samples,))
    L = np.broadcast_to(np.asarray(phys.line_length), (spec.samples,))
    max_time = spec.data.get("max_time")
    if max_time is None:
        max_time = default_max_time(V0, system0.alpha0, rho_ref, rho_end, h0, h1)
    save_every = _fastest_save_every(system0, L / V0, max_time)
    return float(max_time), float(save_every)


def _check_store(out: str, spec_json: str) -> None:
    path = os.path.join(out, "spec.json")
    if os.path.isfile(path):
        with open(path, encoding="utf-8") as f:
            old = f.read()
        if old != spec_json:
            a, b = json.loads(old), json.loads(spec_json)
            diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
            raise ValueError(
                f"{out}: holds a run of another spec (it differs in {', '.join(diff)}); "
                "give another --out, or remove the directory to start again"
            )
        return
    if os.path.isdir(out) and os.listdir(out):
        raise ValueError(f"{out}: exists and is not a dispersion run; give another --out")
    os.makedirs(out, exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(spec_json)
    os.replace(tmp, path)


@dataclasses.dataclass
class Dispersion:
    """The result of `run_dispersion`.

    Attributes:
        spec: the `DispersionSpec`.
        dataset: the members as an xarray Dataset (dimension ``member``).
        stats: the `LandingStats` of the landed members about the release
            point (None with fewer than 3).
        target: (east, north) of the target about the release point, m, or None.
        files: what was written, name -> path.
        chunks_run, chunks_skipped: chunks flown now and found done.
        max_time, save_every: the options every member was flown with, s.
        chunks_damaged: chunks flagged done whose rows did not match their
            digest, flown again.
        kml_points: the landings in the KML file (every k-th landing where
            there are more than `KML_POINTS`), or None before it is written.
    """

    spec: DispersionSpec
    dataset: object
    stats: object
    target: tuple[float, float] | None
    files: dict
    chunks_run: int
    chunks_skipped: int
    max_time: float
    save_every: float
    chunks_damaged: list = dataclasses.field(default_factory=list)
    kml_points: int | None = None

    def summary(self) -> dict:
        """Plain JSON values: counts, landing statistics, swing and speeds."""
        ds = self.dataset
        landed = np.asarray(ds["landed"]).astype(bool)
        rel = self.spec.data["release"]
        out = {
            "name": self.spec.data.get("name", ""),
            "samples": int(ds.sizes["member"]),
            "landed": int(landed.sum()),
            "release": [rel["latitude"], rel["longitude"], rel["altitude"]],
            "ground_altitude_m": rel["ground_altitude"],
            "max_time_s": self.max_time,
            "chunks_run": self.chunks_run,
            "chunks_skipped": self.chunks_skipped,
            "chunks_damaged": list(self.chunks_damaged),
        }
        for k in ("time_to_ground", "impact_speed", "max_swing_deg", "rms_swing_deg"):
            v = np.asarray(ds[k])[landed]
            out[k] = (
                {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max())}
                if v.size
                else None
            )
        if "landing_class" in ds:
            from .._classify import Motion

            codes = np.asarray(ds["landing_class"])[landed]
            out["landing_classes"] = {
                ("not classified" if c < 0 else Motion(int(c)).name): int((codes == c).sum())
                for c in np.unique(codes)
            }
            cone = np.asarray(ds["coning"])[landed].astype(bool)
            angle = np.asarray(ds["coning_angle_deg"])[landed][cone]
            out["coning"] = {
                "members": int(cone.sum()),
                "angle_deg": None if not cone.any() else
                {"mean": float(angle.mean()), "min": float(angle.min()), "max": float(angle.max())},
            }  # fmt: skip
        out["stats"] = None if self.stats is None else self.stats.to_dict()
        if self.target is not None and self.stats is not None:
            c = np.asarray(self.stats.mean) - np.asarray(self.target)
            out["mean_from_target_m"] = [float(c[0]), float(c[1])]
        out["kml_points"] = self.kml_points
        out["files"] = dict(self.files)
        return out

    def describe(self) -> str:
        """The one-screen text summary."""
        s = self.summary()
        lines = [
            f"dispersion {s['name']!r}: {s['landed']} of {s['samples']} members landed "
            f"(from {s['release'][2]:g} m at {s['release'][0]:.6f}, {s['release'][1]:.6f} "
            f"to {s['ground_altitude_m']:g} m)",
        ]
        for k, label, unit in (
            ("time_to_ground", "time to ground", "s"),
            ("impact_speed", "impact speed", "m/s"),
            ("max_swing_deg", "max swing", "deg"),
            ("rms_swing_deg", "RMS swing", "deg"),
        ):
            v = s[k]
            if v is not None:
                lines.append(
                    f"  {label:>15}: mean {v['mean']:.4g}, range {v['min']:.4g} to "
                    f"{v['max']:.4g} {unit}"
                )
        if "landing_classes" in s:
            classes = ", ".join(f"{n} {k}" for k, n in sorted(s["landing_classes"].items(),
                                                              key=lambda kv: -kv[1]))  # fmt: skip
            lines.append(f"  at landing: {classes}")
            c = s["coning"]
            if c["members"]:
                a = c["angle_deg"]
                lines.append(
                    f"  coning at landing: {c['members']} members, half-angle {a['min']:.3g} "
                    f"to {a['max']:.3g} deg"
                )
        st = self.stats
        if st is None:
            lines.append("  too few landings (< 3) for ellipses")
        else:
            lines.append(
                f"  mean landing: {st.mean[0]:.1f} m east, {st.mean[1]:.1f} m north of release"
            )
            if "mean_from_target_m" in s:
                e, n = s["mean_from_target_m"]
                lines.append(f"  mean from target: {e:.1f} m east, {n:.1f} m north")
            for el in st.ellipses:
                lines.append(
                    f"  {el.k:g}-sigma ellipse: semi-axes {el.semi_major:.1f} x "
                    f"{el.semi_minor:.1f} m, major axis at {el.orientation_deg:.1f} deg; holds "
                    f"{el.coverage:.1%} of landings (normal: {el.expected:.1%})"
                )
            r = st.ring
            if st.shape == "ring":
                lines.append(
                    f"  the landings form a ring: centre {r.center[0]:.1f} m east, "
                    f"{r.center[1]:.1f} m north, radius {r.radius:.1f} m, width {r.width:.1f} m "
                    "(the ellipses cover its empty middle)"
                )
        if self.files:
            lines.append(
                "  wrote: " + ", ".join(sorted(os.path.basename(p) for p in self.files.values()))
            )
        return "\n".join(lines)


def run_dispersion(
    spec,
    out: str | os.PathLike,
    *,
    progress: bool | None = None,
    outputs: bool = True,
    scheduler: str | None = None,
    workers: int | None = None,
) -> Dispersion:
    """Fly a dispersion spec's members and write the run to the directory `out`.

    Arguments:
        spec: a dispersion spec (a TOML path, a dict or a `DispersionSpec`).
        out: the run's directory; a rerun on it flies only the chunks not
            done (the spec must be the same).
        progress: a bar over the chunks (default: on a terminal).
        outputs: write the dataset, GIS files, figure and summary.
        scheduler: None to fly the chunks in this process; "local" for a
            Dask LocalCluster of `workers` processes; or a Dask scheduler's
            address (``tcp://HOST:PORT``). Workers fly chunks and return
            their rows; only this process writes the store.
        workers: the LocalCluster's processes (default 2).

    Returns:
        a `Dispersion`.
    """
    from .geo import from_latlon

    spec = load_dispersion(spec)
    out = os.fspath(out)
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler):
        raise ValueError(f'scheduler: None, "local" or tcp://HOST:PORT, got {scheduler!r}')
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers
                                or workers < 1):  # fmt: skip
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    # everything that can be refused is checked before the directory is made
    p = plan(spec)
    try:
        max_time, save_every = run_options(p)
    except ValueError as exc:
        keys = ", ".join(f"random.{k}" for k in p.members) or "system"
        raise ValueError(f"{keys}: the drawn members are refused: {exc}") from None
    spec_json = spec.to_json()
    _check_store(out, spec_json)
    variables = member_variables(UNITS, p.draws)
    N, size = spec.samples, spec.chunk_size
    path = os.path.join(out, STORE_NAME)
    from .._sweep._lock import StoreLock

    with StoreLock(path):
        if not os.path.isdir(path):
            create(path, variables, N, size, {"spec": spec_json})
        store = Members(path, spec_json, variables, N, size)
        done, damaged = store.done()
        todo = [c for c in range(store.n_chunks) if c not in set(done)]
        _fly(store, p, todo, max_time, save_every, progress, scheduler, workers)
        ds = store.dataset()
    rel = spec.data["release"]
    ds.attrs.update(
        spec=spec_json,
        release_latitude=rel["latitude"],
        release_longitude=rel["longitude"],
        release_altitude_m=rel["altitude"],
        ground_altitude_m=rel["ground_altitude"],
        max_time_s=max_time,
        save_every_s=save_every,
    )
    target = None
    if "target" in spec.data:
        t = spec.data["target"]
        te, tn = from_latlon(rel["latitude"], rel["longitude"], t["latitude"], t["longitude"])
        target = (float(te), float(tn))
    landed = np.asarray(ds["landed"]).astype(bool)
    stats = None
    if landed.sum() >= 3:
        from .ellipses import landing_stats

        stats = landing_stats(np.asarray(ds["east"])[landed], np.asarray(ds["north"])[landed])
    result = Dispersion(spec, ds, stats, target, {}, len(todo), store.n_chunks - len(todo),
                        max_time, save_every, damaged)  # fmt: skip
    if outputs:
        result.files.update(_write_outputs(result, out))
    return result


def _fly(store, p, todo, max_time, save_every, progress, scheduler, workers) -> None:
    """Fly the chunks `todo` into the store, here or on Dask, with a bar."""
    import sys

    bar = None
    on = sys.stderr.isatty() if progress is None else bool(progress)
    if on and todo:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc="dispersion", unit="chunk")
    try:
        if scheduler is None:
            for c in todo:
                store.write(c, fly_chunk(p, c, max_time, save_every))
                if bar is not None:
                    bar.update(1)
            return
        from .._sweep._exec import SweepError, dask_close, dask_connect, dask_results

        fn = functools.partial(fly_indexed, max_time=max_time, save_every=save_every)
        try:
            client, cluster = dask_connect(
                None if scheduler == "local" else scheduler, workers or 2
            )
        except SweepError as exc:
            raise ValueError(str(exc).replace("--scheduler", "scheduler")) from None
        try:
            for res in dask_results(store.spec_json, todo, client, fn=fn):
                store.write(int(res.pop("chunk_index")), res)
                if bar is not None:
                    bar.update(1)
        except SweepError as exc:
            msg = str(exc).replace("--resume continues", "a rerun on the same directory goes on")
            raise RuntimeError(msg) from None
        finally:
            dask_close(client, cluster)
    finally:
        if bar is not None:
            bar.close()


def _write_outputs(r: Dispersion, out: str) -> dict:
    from .export import Landings, write_geojson, write_kml
    from .plot import plot_dispersion

    ds = r.dataset
    files = {"dataset": os.path.join(out, "dispersion.nc")}
    tmp = files["dataset"] + ".tmp"
    ds.to_netcdf(tmp, engine="h5netcdf")
    os.replace(tmp, files["dataset"])
    landed = np.asarray(ds["landed"]).astype(bool)
    if landed.any():
        rel = r.spec.data["release"]
        from .._classify import Motion

        def lands(keep):
            sel = lambda k: np.asarray(ds[k])[keep]  # noqa: E731
            return Landings(
                origin=(rel["latitude"], rel["longitude"]),
                east=sel("east"),
                north=sel("north"),
                member=sel("member"),
                time_to_ground=sel("time_to_ground"),
                impact_speed=sel("impact_speed"),
                max_swing=sel("max_swing_deg"),
                landing_class=[
                    None if c < 0 else Motion(int(c)).name for c in sel("landing_class")
                ],  # fmt: skip
            )

        every = np.flatnonzero(landed)
        files["geojson"] = write_geojson(
            os.path.join(out, "landings.geojson"), lands(every), r.stats
        )
        # a globe viewer, and simplekml's object tree (about 26 kB a
        # placemark), hold at most KML_POINTS of them: every k-th landing
        step = -(-every.size // KML_POINTS)
        name = r.spec.data.get("name") or "parajax dispersion"
        if step > 1:
            name += f" (every {step}th of {every.size} landings)"
        files["kml"] = write_kml(
            os.path.join(out, "landings.kml"), lands(every[::step]), r.stats, name=name
        )
        r.kml_points = int(every[::step].size)
    files["figure"] = plot_dispersion(r, os.path.join(out, "dispersion.png"))
    files["summary"] = os.path.join(out, "summary.json")
    r.files.update(files)
    from .._json import jsonable

    with open(files["summary"], "w", encoding="utf-8") as f:
        json.dump(jsonable(r.summary()), f, indent=1)
    return files
