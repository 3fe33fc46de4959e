"""Sweeps: grids and random draws of systems and disturbances, run in chunks.

A sweep is described by a *spec* (a dict, or a TOML file with the same
content)::

    seed = 0            # random draws derive from this and the case index
    chunk_size = 256    # cases per vmapped solve (the unit of work)
    samples = 1         # random draws per grid point

    [system]            # the base system and its fixed values
    preset = "white-wolf"
    C_Na = 0.552        # any fixed parameter of the constructor (see below)

    [disturbance]       # fixed disturbance values (default 0)
    q = 0.0

    [run]               # simulation settings
    t1 = 600.0          # final time t*
    late_fraction = 0.25
    n_late = 121        # samples saved over the late window
    rtol = 1e-8
    atol = 1e-10
    max_steps = 200000
    history = false     # store full time histories (n_history samples)
    n_history = 1201

    [grid.pitch_deg]    # grid axes: outer product, in the order given
    start = -90.0
    stop = 90.0
    num = 100
    [grid.lateral_deg]
    values = [0.0, 10.0, 20.0]

    [random.C_Na]       # random variables: one draw per case
    dist = "uniform"    # uniform | loguniform | normal | choice
    low = 0.3
    high = 0.8

Parameter names. The system comes from one *constructor*
(``[system] constructor = "preset" | "practical" | "physical"``):

* ``preset`` (default): a named preset modified through `System.replace`;
  parameters k, i, r_c, r_ch, C_T0, alpha0_deg, C_Na, C_Ta.
* ``practical``: `System.from_practical` (Eq. 27); parameters froude,
  slenderness, mass_ratio, C_T0, B_m, B_i or porosity (via `apparent_mass`),
  and the aero parameters alpha0_deg, C_Na, C_Ta (default: the preset's).
* ``physical``: `System.from_physical`; canopy_mass, payload_mass, diameter,
  line_length, density, g, V0 or C_T0, B_m, B_i or porosity, and the aero
  parameters.

Disturbances (see `disturb`): pitch_deg, lateral_deg, psi_deg (degrees) and
the dimensionless rates p, q.

Cases are numbered in C order over (grid axes..., sample). The random draws
of case ``c`` for variable ``v`` use the key
``fold_in(fold_in(PRNGKey(seed), index of v), c)``: they depend on the seed
and the case only, never on the chunking, the order chunks run in or the
executor. Every chunk is solved with the same shape (the last one is padded
with copies of its last case), so the same spec and seed give bit-identical
stores whichever way they were run.

The store is a Zarr directory holding an xarray Dataset with one row per
case (dimension ``case``): the inputs, ``motion`` (`Motion` code),
``glide_sign``, ``result`` (`Result` code), late amplitudes, beta, gamma-dot,
alpha range, t_end and the solver step count; ``chunk_done`` (dimension
``chunk``) says which chunks are finished. Each Zarr chunk of the store is
exactly one sweep chunk, Zarr's local store writes every chunk file
atomically (temporary file + rename), and a chunk's ``chunk_done`` flag is
written only after all of its data: a process killed at any moment leaves
every flagged chunk complete, and `sweep(..., resume=True)` recomputes only
the unflagged ones.
"""

from __future__ import annotations

import copy
import functools
import json
import math
import os
import shutil
from collections.abc import Mapping
from typing import Any

import numpy as np
import tomllib

__all__ = ["sweep", "load_spec", "open_sweep", "SweepSpec", "STORE_FORMAT"]

STORE_FORMAT = "parajax-sweep/1"

SYSTEM_KEYS = {
    "preset": ("k", "i", "r_c", "r_ch", "C_T0", "alpha0_deg", "C_Na", "C_Ta"),
    "practical": (
        "froude",
        "slenderness",
        "mass_ratio",
        "C_T0",
        "B_m",
        "B_i",
        "porosity",
        "alpha0_deg",
        "C_Na",
        "C_Ta",
    ),
    "physical": (
        "canopy_mass",
        "payload_mass",
        "diameter",
        "line_length",
        "density",
        "g",
        "V0",
        "C_T0",
        "B_m",
        "B_i",
        "porosity",
        "alpha0_deg",
        "C_Na",
        "C_Ta",
    ),
}
DISTURBANCE_KEYS = ("pitch_deg", "lateral_deg", "psi_deg", "p", "q")

RUN_DEFAULTS = {
    "t1": 600.0,
    "late_fraction": 0.25,
    "n_late": 121,
    "rtol": 1e-8,
    "atol": 1e-10,
    "max_steps": 200_000,
    "history": False,
    "n_history": 1201,
}

DISTS = {
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "normal": ("mean", "std"),
    "choice": ("values",),
}

#: per-case outputs: name -> (dtype, description)
OUTPUTS = {
    "motion": ("int8", "final motion, parajax.Motion code"),
    "glide_sign": ("int8", "+1/-1 glide at +-alpha0, 0 otherwise"),
    "result": ("int8", "solver outcome, parajax.Result code"),
    "pitch_amplitude_deg": ("float64", "late (max-min)/2 of theta, deg"),
    "lateral_amplitude_deg": ("float64", "late (max-min)/2 of phi, deg"),
    "beta_deg": ("float64", "late mean coning angle beta (Eq. 33), deg"),
    "beta_range_deg": ("float64", "late max-min of beta, deg"),
    "gamma_dot": ("float64", "late mean azimuth rate of the axis (coning rate)"),
    "alpha_min_deg": ("float64", "late minimum canopy angle of attack, deg"),
    "alpha_max_deg": ("float64", "late maximum canopy angle of attack, deg"),
    "q_rms": ("float64", "late root-mean-square pitch rate q"),
    "t_end": ("float64", "time reached"),
    "num_steps": ("int32", "solver steps"),
}


def _version() -> str:
    from . import __version__

    return __version__


# ---------------------------------------------------------------------------
# Spec
# ---------------------------------------------------------------------------


def _num(where: str, x, *, integer: bool = False, positive: bool = False):
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ValueError(f"{where} must be a number, got {x!r}")
    if integer and (not float(x).is_integer()):
        raise ValueError(f"{where} must be an integer, got {x!r}")
    x = int(x) if integer else float(x)
    if not math.isfinite(x):
        raise ValueError(f"{where} must be finite, got {x!r}")
    if positive and x <= 0:
        raise ValueError(f"{where} must be > 0, got {x!r}")
    return x


class SweepSpec:
    """A parsed, validated and canonicalised sweep spec (see module docs).

    Attributes:
        data: the canonical spec dict (defaults filled in); `to_json()` is
            what the store records and compares on resume.
        grid_axes: names of the grid axes, in order; `grid_values` their values.
        random_vars: names of the random variables, in order.
        n_cases, n_chunks, chunk_size, seed, samples.
    """

    def __init__(self, spec: Mapping[str, Any]):
        if not isinstance(spec, Mapping):
            raise ValueError(f"a sweep spec must be a table/dict, got {type(spec).__name__}")
        spec = copy.deepcopy(dict(spec))
        allowed = {
            "seed",
            "chunk_size",
            "samples",
            "system",
            "disturbance",
            "run",
            "grid",
            "random",
            "name",
        }
        unknown = sorted(set(spec) - allowed)
        if unknown:
            raise ValueError(f"unknown top-level spec key(s) {unknown}; allowed: {sorted(allowed)}")
        seed = _num("seed", spec.get("seed", 0), integer=True)
        if not 0 <= seed < 2**32:
            raise ValueError(f"seed must be in [0, 2**32), got {seed}")
        chunk_size = _num("chunk_size", spec.get("chunk_size", 256), integer=True, positive=True)
        samples = _num("samples", spec.get("samples", 1), integer=True, positive=True)

        system = dict(spec.get("system", {}))
        constructor = system.pop("constructor", "preset")
        if constructor not in SYSTEM_KEYS:
            raise ValueError(
                f"system.constructor must be one of {sorted(SYSTEM_KEYS)}, got {constructor!r}"
            )
        preset = system.pop("preset", "white-wolf")
        from . import presets

        if preset not in presets.PRESETS:
            raise ValueError(
                f"system.preset: unknown preset {preset!r}; choose one of {sorted(presets.PRESETS)}"
            )
        sys_keys = SYSTEM_KEYS[constructor]
        for key, val in system.items():
            if key not in sys_keys:
                raise ValueError(
                    f"system.{key}: not a parameter of the {constructor!r} constructor; "
                    f"allowed: {', '.join(sys_keys)}"
                )
            system[key] = _num(f"system.{key}", val)
        disturbance = dict(spec.get("disturbance", {}))
        for key, val in disturbance.items():
            if key not in DISTURBANCE_KEYS:
                raise ValueError(
                    f"disturbance.{key}: unknown; allowed: {', '.join(DISTURBANCE_KEYS)}"
                )
            disturbance[key] = _num(f"disturbance.{key}", val)

        run = dict(RUN_DEFAULTS)
        for key, val in dict(spec.get("run", {})).items():
            if key not in RUN_DEFAULTS:
                raise ValueError(f"run.{key}: unknown; allowed: {', '.join(RUN_DEFAULTS)}")
            if key == "history":
                if not isinstance(val, bool):
                    raise ValueError(f"run.history must be true or false, got {val!r}")
                run[key] = val
            elif key in ("n_late", "n_history", "max_steps"):
                run[key] = _num(f"run.{key}", val, integer=True, positive=True)
            else:
                run[key] = _num(f"run.{key}", val, positive=True)
        if not 0 < run["late_fraction"] <= 1:
            raise ValueError(f"run.late_fraction must be in (0, 1], got {run['late_fraction']}")
        if not (run["rtol"] < 1 and run["atol"] < 1):
            raise ValueError("run.rtol and run.atol must be in (0, 1)")
        if run["n_late"] < 2 or run["n_history"] < 2:
            raise ValueError("run.n_late and run.n_history must be >= 2")

        names_ok = set(sys_keys) | set(DISTURBANCE_KEYS)
        grid = {}
        for name, ax in dict(spec.get("grid", {})).items():
            self._check_name(f"grid.{name}", name, names_ok, constructor)
            if not isinstance(ax, Mapping):
                raise ValueError(f"grid.{name} must be a table with start/stop/num or values")
            ax = dict(ax)
            if "values" in ax:
                if set(ax) != {"values"}:
                    raise ValueError(f"grid.{name}: give either values or start/stop/num")
                vals = ax["values"]
                if not isinstance(vals, list) or not vals:
                    raise ValueError(f"grid.{name}.values must be a non-empty list")
                grid[name] = {"values": [_num(f"grid.{name}.values", v) for v in vals]}
            else:
                if set(ax) != {"start", "stop", "num"}:
                    raise ValueError(
                        f"grid.{name} needs keys start, stop, num (or values), got {sorted(ax)}"
                    )
                grid[name] = {
                    "start": _num(f"grid.{name}.start", ax["start"]),
                    "stop": _num(f"grid.{name}.stop", ax["stop"]),
                    "num": _num(f"grid.{name}.num", ax["num"], integer=True, positive=True),
                }
        rand = {}
        for name, d in dict(spec.get("random", {})).items():
            self._check_name(f"random.{name}", name, names_ok, constructor)
            if name in grid:
                raise ValueError(f"random.{name}: {name} is already a grid axis")
            if not isinstance(d, Mapping) or "dist" not in d:
                raise ValueError(f"random.{name} must be a table with a dist key")
            d = dict(d)
            dist = d.pop("dist")
            if dist not in DISTS:
                raise ValueError(f"random.{name}.dist must be one of {sorted(DISTS)}, got {dist!r}")
            need = set(DISTS[dist])
            opt = {"low", "high"} if dist == "normal" else set()
            if not need <= set(d) or not set(d) <= need | opt:
                raise ValueError(
                    f"random.{name} ({dist}) needs {sorted(need)}"
                    + (f" (optional {sorted(opt)})" if opt else "")
                    + f", got {sorted(d)}"
                )
            out = {"dist": dist}
            if dist == "choice":
                if not isinstance(d["values"], list) or not d["values"]:
                    raise ValueError(f"random.{name}.values must be a non-empty list")
                out["values"] = [_num(f"random.{name}.values", v) for v in d["values"]]
            else:
                for key in sorted(d):
                    out[key] = _num(f"random.{name}.{key}", d[key])
            if dist in ("uniform", "loguniform") and not out["low"] < out["high"]:
                raise ValueError(f"random.{name}: need low < high, got {out['low']}, {out['high']}")
            if dist == "loguniform" and out["low"] <= 0:
                raise ValueError(f"random.{name}: loguniform needs low > 0")
            if dist == "normal":
                if out["std"] <= 0:
                    raise ValueError(f"random.{name}.std must be > 0")
                if "low" in out and "high" in out and not out["low"] < out["high"]:
                    raise ValueError(f"random.{name}: need low < high")
            rand[name] = out
        for name in list(grid) + list(rand):
            if name in system or name in disturbance:
                raise ValueError(f"{name} is both fixed and swept; give it in one place only")

        if rand and "samples" not in spec and not grid:
            raise ValueError("a random sweep needs samples = N (the number of draws)")
        self.data = {
            "name": str(spec.get("name", "")),
            "seed": seed,
            "chunk_size": chunk_size,
            "samples": samples,
            "system": {
                "constructor": constructor,
                "preset": preset,
                **dict(sorted(system.items())),
            },
            "disturbance": dict(sorted(disturbance.items())),
            "run": run,
            "grid": grid,
            "random": rand,
        }
        self.seed = seed
        self.chunk_size = chunk_size
        self.samples = samples
        self.constructor = constructor
        self.grid_axes = list(grid)
        self.grid_values = {n: _axis_values(a) for n, a in grid.items()}
        self.grid_shape = tuple(len(v) for v in self.grid_values.values())
        self.random_vars = list(rand)
        self.n_cases = int(np.prod(self.grid_shape, dtype=np.int64)) * samples
        if self.n_cases >= 2**32:
            raise ValueError(f"a sweep may hold at most 2**32 - 1 cases, got {self.n_cases}")
        self.n_chunks = -(-self.n_cases // chunk_size)
        self._validate_values()

    @staticmethod
    def _check_name(where, name, names_ok, constructor):
        if name not in names_ok:
            raise ValueError(
                f"{where}: {name!r} is not a parameter of the {constructor!r} constructor "
                f"or a disturbance; allowed: {', '.join(sorted(names_ok))}"
            )

    @property
    def inputs(self) -> list[str]:
        return self.grid_axes + self.random_vars

    def to_json(self) -> str:
        # Not sort_keys: the order of the grid axes and random variables is
        # meaningful (case numbering, key derivation); every other table is
        # built in a fixed order by the parser.
        return json.dumps(self.data, separators=(",", ":"))

    def _validate_values(self):
        """Build the system once from the extremes of every swept variable, so
        out-of-range values are refused before any chunk runs."""
        probe = {}
        for n, v in self.grid_values.items():
            probe[n] = np.asarray(v)
        for n, d in self.data["random"].items():
            if d["dist"] == "choice":
                probe[n] = np.asarray(d["values"])
            elif d["dist"] in ("uniform", "loguniform"):
                probe[n] = np.asarray([d["low"], d["high"]])
            elif "low" in d and "high" in d:
                probe[n] = np.asarray([d["low"], d["high"]])
            else:
                probe[n] = np.asarray([d["mean"]])
        first = {n: v[:1] for n, v in probe.items()}
        for n, v in probe.items():
            params = {m: np.broadcast_to(f, v.shape) for m, f in first.items()}
            params[n] = v
            build_case_inputs(self, params)


def _axis_values(ax) -> np.ndarray:
    if "values" in ax:
        return np.asarray(ax["values"], dtype=float)
    return np.linspace(ax["start"], ax["stop"], ax["num"])


def load_spec(spec) -> SweepSpec:
    """A `SweepSpec` from a dict, a TOML file path, or a SweepSpec."""
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        path = os.fspath(spec)
        if not os.path.isfile(path):
            raise ValueError(f"spec file {path!r} does not exist")
        try:
            with open(path, "rb") as f:
                data = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"spec file {path!r} is not valid TOML: {exc}") from None
        return SweepSpec(data)
    return SweepSpec(spec)


# ---------------------------------------------------------------------------
# Case inputs -> System and y0
# ---------------------------------------------------------------------------


def build_case_inputs(spec: SweepSpec, params: Mapping[str, np.ndarray]):
    """(System, y0) for a batch of cases. `params` maps swept names to 1-D
    arrays; fixed values come from the spec. Validation errors name the field."""
    import jax.numpy as jnp

    from . import presets
    from ._state import disturb
    from ._system import System, apparent_mass

    vals = {**spec.data["system"], **spec.data["disturbance"], **params}
    vals.pop("constructor")
    preset = vals.pop("preset")
    base = presets.get(preset)
    n = max([np.size(v) for v in params.values()] + [1])

    def get(name, default=None):
        v = vals.get(name, default)
        return None if v is None else jnp.asarray(v, dtype=float)

    def aero_from_base():
        aero_changes = {}
        if "alpha0_deg" in vals:
            aero_changes["alpha0"] = get("alpha0_deg") * (math.pi / 180.0)
        for key in ("C_Na", "C_Ta"):
            if key in vals:
                aero_changes[key] = get(key)
        if not aero_changes:
            return base.aero
        return base.replace(**aero_changes).aero

    if spec.constructor == "preset":
        changes = {
            k: get(k) for k in ("k", "i", "r_c", "r_ch", "C_T0", "C_Na", "C_Ta") if k in vals
        }
        if "alpha0_deg" in vals:
            changes["alpha0"] = get("alpha0_deg") * (math.pi / 180.0)
        system = base.replace(**changes) if changes else base
    else:
        bm, bi = get("B_m"), get("B_i")
        if bm is None or bi is None:
            pm, pi_ = apparent_mass(get("porosity", 0.0))
            bm = pm if bm is None else bm
            bi = pi_ if bi is None else bi
        elif "porosity" in vals:
            raise ValueError("give either porosity or both B_m and B_i, not all three")
        aero = aero_from_base()
        if spec.constructor == "practical":
            missing = [k for k in ("froude", "slenderness", "mass_ratio") if k not in vals]
            if missing:
                raise ValueError(f"the practical constructor needs {missing}")
            system = System.from_practical(
                get("froude"),
                get("slenderness"),
                get("mass_ratio"),
                get("C_T0", float(base.C_T0)),
                bm,
                bi,
                aero,
            )
        else:
            missing = [
                k
                for k in ("canopy_mass", "payload_mass", "diameter", "line_length")
                if k not in vals
            ]
            if missing:
                raise ValueError(f"the physical constructor needs {missing}")
            kw = {}
            if "V0" in vals:
                kw["V0"] = get("V0")
            if "C_T0" in vals:
                kw["C_T0"] = get("C_T0")
            system = System.from_physical(
                canopy_mass=get("canopy_mass"),
                payload_mass=get("payload_mass"),
                diameter=get("diameter"),
                line_length=get("line_length"),
                density=get("density", 1.225),
                g=get("g", 9.80665),
                B_m=bm,
                B_i=bi,
                aero=aero,
                **kw,
            )
    deg = math.pi / 180.0
    y0 = disturb(
        system,
        get("pitch_deg", 0.0) * deg,
        get("lateral_deg", 0.0) * deg,
        p=get("p", 0.0),
        q=get("q", 0.0),
        psi=get("psi_deg", 0.0) * deg,
    )
    y0 = jnp.broadcast_to(y0, (n, 12)) if y0.ndim == 1 else y0
    return system, y0


def _draw(dist: Mapping[str, Any], keys):
    import jax
    import jax.numpy as jnp

    kind = dist["dist"]
    if kind == "uniform":
        u = jax.vmap(lambda k: jax.random.uniform(k, dtype=jnp.float64))(keys)
        return dist["low"] + (dist["high"] - dist["low"]) * u
    if kind == "loguniform":
        u = jax.vmap(lambda k: jax.random.uniform(k, dtype=jnp.float64))(keys)
        lo, hi = math.log(dist["low"]), math.log(dist["high"])
        return jnp.exp(lo + (hi - lo) * u)
    if kind == "normal":
        lo = (dist.get("low", -jnp.inf) - dist["mean"]) / dist["std"]
        hi = (dist.get("high", jnp.inf) - dist["mean"]) / dist["std"]
        z = jax.vmap(lambda k: jax.random.truncated_normal(k, lo, hi, dtype=jnp.float64))(keys)
        return dist["mean"] + dist["std"] * z
    if kind == "choice":
        vals = jnp.asarray(dist["values"], dtype=float)
        j = jax.vmap(lambda k: jax.random.randint(k, (), 0, vals.shape[0]))(keys)
        return vals[j]
    raise AssertionError(kind)


def chunk_params(spec: SweepSpec, chunk_index: int):
    """Swept inputs of one chunk: (params dict of (chunk_size,) arrays, n_valid).

    Only this chunk's inputs are built (memory is O(chunk_size) whatever the
    number of cases). The last chunk is padded with copies of its last case.
    """
    import jax

    start = chunk_index * spec.chunk_size
    idx = np.arange(start, start + spec.chunk_size, dtype=np.int64)
    n_valid = int(min(spec.chunk_size, spec.n_cases - start))
    idx = np.minimum(idx, spec.n_cases - 1)
    params = {}
    if spec.grid_axes:
        g = idx // spec.samples
        sub = np.unravel_index(g, spec.grid_shape)
        for name, j in zip(spec.grid_axes, sub):
            params[name] = spec.grid_values[name][j]
    if spec.random_vars:
        base = jax.random.PRNGKey(spec.seed)
        cases = np.asarray(idx, dtype=np.uint32)
        for v, name in enumerate(spec.random_vars):
            kv = jax.random.fold_in(base, v)
            keys = jax.vmap(lambda c, kv=kv: jax.random.fold_in(kv, c))(cases)
            params[name] = np.asarray(_draw(spec.data["random"][name], keys))
    return params, n_valid


# ---------------------------------------------------------------------------
# One chunk
# ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=8)
def _spec_from_json(spec_json: str) -> SweepSpec:
    return SweepSpec(json.loads(spec_json))


def _save_times(run):
    t1 = run["t1"]
    if run["history"]:
        return np.linspace(0.0, t1, run["n_history"]), run["late_fraction"]
    # Only the late window is saved: classification needs nothing else, and
    # it keeps the per-chunk memory at chunk_size * n_late * 12 floats.
    return np.linspace(t1 * (1.0 - run["late_fraction"]), t1, run["n_late"]), 1.0


def _solve_classify(system, y0, run):
    import jax.numpy as jnp

    from ._classify import classify
    from ._ensemble import simulate_ensemble

    ts, lf = _save_times(run)
    # The fast ensemble path (benchmarks/README.md): a sweep needs no
    # gradients, and it is 2-3x faster per chunk than the diffrax path.
    traj = simulate_ensemble(
        system,
        y0,
        run["t1"],
        ts=ts,
        rtol=run["rtol"],
        atol=run["atol"],
        max_steps=run["max_steps"],
    )
    s = classify(traj, late_fraction=lf)
    deg = 180.0 / math.pi
    t_end = traj.t_end[..., None]
    window = traj.valid & (traj.ts >= t_end - lf * (t_end - traj.ts[0]))
    cnt = jnp.maximum(jnp.sum(window, -1), 1)
    q_rms = jnp.sqrt(jnp.sum(jnp.where(window, traj.q**2, 0.0), -1) / cnt)
    q_rms = jnp.where(jnp.any(window, -1), q_rms, jnp.nan)
    out = {
        "motion": s.motion,
        "glide_sign": s.glide_sign,
        "result": s.result,
        "pitch_amplitude_deg": s.pitch_amplitude * deg,
        "lateral_amplitude_deg": s.lateral_amplitude * deg,
        "beta_deg": s.coning_angle * deg,
        "beta_range_deg": s.coning_angle_range * deg,
        "gamma_dot": s.coning_rate,
        "alpha_min_deg": s.alpha_min * deg,
        "alpha_max_deg": s.alpha_max * deg,
        "q_rms": q_rms,
        "t_end": traj.t_end,
        "num_steps": traj.num_steps,
    }
    hist = traj.state if run["history"] else None
    return out, hist


def _run_chunk(spec_json: str, chunk_index: int) -> dict[str, np.ndarray]:
    """Solve and classify one chunk; returns numpy arrays of its valid cases.

    This is the unit of work of every executor (in-process, worker process,
    Dask worker). It is a pure function of (spec, chunk_index).
    """
    spec = _spec_from_json(spec_json)
    params, n_valid = chunk_params(spec, chunk_index)
    system, y0 = build_case_inputs(spec, params)
    out, hist = _solve_classify(system, y0, spec.data["run"])
    res = {k: np.asarray(v)[:n_valid].astype(OUTPUTS[k][0]) for k, v in out.items()}
    for name, v in params.items():
        res[name] = np.asarray(v, dtype=np.float64)[:n_valid]
    if hist is not None:
        res["history"] = np.asarray(hist)[:n_valid]
    res["chunk_index"] = np.int64(chunk_index)
    return res


# ---------------------------------------------------------------------------
# Store
# ---------------------------------------------------------------------------


def _variables(spec: SweepSpec):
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
    v["chunk_done"] = (
        ("chunk",),
        (spec.n_chunks,),
        "int8",
        (1,),
        {"description": "1 = chunk finished"},
    )
    return v


def _attrs(spec: SweepSpec):
    return {
        "format": STORE_FORMAT,
        "parajax_version": _version(),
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


def _create_store(spec: SweepSpec, path: str) -> None:
    """Create an empty store atomically: built in a temporary directory and
    renamed into place, so a kill during creation leaves no half store."""
    import dask.array as da
    import xarray as xr

    tmp = f"{path}.creating-{os.getpid()}"
    if os.path.exists(tmp):
        shutil.rmtree(tmp)
    data_vars = {}
    encoding = {}
    for name, (dims, shape, dt, chunks, attrs) in _variables(spec).items():
        data_vars[name] = xr.Variable(dims, da.zeros(shape, dtype=dt, chunks=chunks), attrs=attrs)
        encoding[name] = {"chunks": chunks}
        if dt.startswith("int"):
            encoding[name]["_FillValue"] = None
    coords = {}
    run = spec.data["run"]
    if run["history"]:
        coords["time"] = ("time", _save_times(run)[0])
    ds = xr.Dataset(data_vars, coords=coords, attrs=_attrs(spec))
    ds.to_zarr(tmp, mode="w", compute=False, encoding=encoding, consolidated=False, zarr_format=3)
    os.replace(tmp, path) if not os.path.exists(path) else None
    if os.path.exists(tmp):  # someone created `path` meanwhile
        shutil.rmtree(tmp)


def _refuse(path, why):
    raise ValueError(f"store {path!r} {why}")


def _check_store(spec: SweepSpec, path: str):
    """Open an existing store for writing; refuse it if it is not a parajax
    sweep store, is damaged, or was made from another spec or version."""
    import zarr

    try:
        group = zarr.open_group(path, mode="r+")
        attrs = dict(group.attrs)
    except Exception as exc:  # noqa: BLE001 - any failure means unusable
        _refuse(
            path,
            f"is not a readable Zarr store ({type(exc).__name__}: {exc}); "
            "delete it or choose another --out",
        )
    if attrs.get("format") != STORE_FORMAT:
        _refuse(
            path,
            f"is not a parajax sweep store (format {attrs.get('format')!r}, "
            f"expected {STORE_FORMAT!r}); delete it or choose another --out",
        )
    stored = attrs.get("spec")
    if stored != spec.to_json():
        try:
            old = json.loads(stored)
            diff = sorted(k for k in set(old) | set(spec.data) if old.get(k) != spec.data.get(k))
        except Exception:  # noqa: BLE001
            diff = ["spec"]
        _refuse(
            path,
            f"was made from a different spec (differs in: {', '.join(diff)}); "
            "use a new --out, or the spec it was made from",
        )
    if attrs.get("parajax_version") != _version():
        _refuse(
            path,
            f"was made by parajax {attrs.get('parajax_version')}, this is "
            f"{_version()}; results would not be reproducible, so it is not resumed",
        )
    arrays = {}
    for name, (dims, shape, dt, chunks, _) in _variables(spec).items():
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
    try:
        done = np.asarray(arrays["chunk_done"][:])
    except Exception as exc:  # noqa: BLE001
        _refuse(path, f"is damaged: chunk_done cannot be read ({type(exc).__name__}: {exc})")
    if not np.all((done == 0) | (done == 1)):
        _refuse(path, "is damaged: chunk_done holds values other than 0 and 1")
    return arrays, done.astype(bool)


def _write_chunk(spec: SweepSpec, arrays, res) -> None:
    ci = int(res["chunk_index"])
    a = ci * spec.chunk_size
    n = next(iter(v for k, v in res.items() if k != "chunk_index")).shape[0]
    for name, arr in arrays.items():
        if name == "chunk_done":
            continue
        arr[a : a + n] = res[name]
    # the flag goes last: a chunk is done only once all its data is on disk
    arrays["chunk_done"][ci] = 1


def _clean_partials(path: str) -> None:
    # zarr's atomic writes leave `*.partial` temporaries when killed mid-write
    for root, _, files in os.walk(path):
        for f in files:
            if f.endswith(".partial"):
                try:
                    os.remove(os.path.join(root, f))
                except OSError:
                    pass


def open_sweep(store: str):
    """The Dataset of a sweep store (lazy; see `sweep`)."""
    import xarray as xr

    try:
        ds = xr.open_zarr(store, consolidated=False)
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"store {store!r} cannot be opened as a sweep store: {exc}") from None
    if ds.attrs.get("format") != STORE_FORMAT:
        raise ValueError(f"store {store!r} is not a parajax sweep store")
    return ds


# ---------------------------------------------------------------------------
# Executors
# ---------------------------------------------------------------------------


def _one_host_device(flags: str) -> str:
    """XLA_FLAGS with the host device count set to 1."""
    kept = [f for f in flags.split() if "xla_force_host_platform_device_count" not in f]
    return " ".join(kept + ["--xla_force_host_platform_device_count=1"])


class _ProcessPool:
    """`n` worker processes (`_worker_main` in a fresh interpreter), each
    solving one chunk at a time. Tasks and results travel as length-prefixed
    pickles over the workers' stdin/stdout. Unlike multiprocessing's spawn,
    the workers never re-import the caller's ``__main__``, so a plain script
    calling `sweep` needs no ``if __name__ == "__main__"`` guard; and they
    exit by themselves when this process dies (their stdin closes)."""

    def __init__(self, n: int):
        import subprocess
        import sys

        import jax

        env = dict(os.environ)
        cache = jax.config.jax_compilation_cache_dir
        if cache:
            env["PARAJAX_CACHE_DIR"] = cache
        # the workers are the parallelism: one JAX device (one core) each
        env["XLA_FLAGS"] = _one_host_device(env.get("XLA_FLAGS", ""))
        self.procs = [
            subprocess.Popen(
                [sys.executable, "-c", "from parajax._sweep import _worker_main; _worker_main()"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                env=env,
            )
            for _ in range(n)
        ]

    def map_unordered(self, fn_args):
        import queue
        import threading

        tasks: queue.Queue = queue.Queue()
        results: queue.Queue = queue.Queue()
        for a in fn_args:
            tasks.put(a)

        def serve(proc):
            while True:
                try:
                    a = tasks.get_nowait()
                except queue.Empty:
                    return
                try:
                    _send(proc.stdin, a)
                    results.put(_recv(proc.stdout))
                except Exception as exc:  # noqa: BLE001 - a dead worker
                    results.put(("error", f"worker process failed: {exc!r}"))
                    return

        threads = [threading.Thread(target=serve, args=(p,), daemon=True) for p in self.procs]
        for t in threads:
            t.start()
        for _ in range(len(fn_args)):
            status, payload = results.get()
            if status == "error":
                raise RuntimeError(f"sweep chunk failed in a worker process:\n{payload}")
            yield payload

    def close(self):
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


def _worker_main() -> None:  # pragma: no cover - runs in the worker processes
    import sys
    import traceback

    # The protocol owns the real stdout; anything printed goes to stderr.
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    inp = sys.stdin.buffer
    import jax

    import parajax  # noqa: F401  (float64)

    cache = os.environ.get("PARAJAX_CACHE_DIR")
    if cache:
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    while True:
        try:
            spec_json, ci = _recv(inp)
        except EOFError:
            return
        try:
            msg = ("ok", _run_chunk(spec_json, ci))
        except Exception:  # noqa: BLE001
            msg = ("error", traceback.format_exc())
        _send(out, msg)


def _local_results(spec_json, todo, workers):
    if workers <= 1:
        for ci in todo:
            yield _run_chunk(spec_json, ci)
        return
    pool = _ProcessPool(workers)
    try:
        yield from pool.map_unordered([(spec_json, ci) for ci in todo])
    finally:
        pool.close()


def _dask_results(spec_json, todo, scheduler, dask_workers):
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(
            n_workers=dask_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            env={"XLA_FLAGS": _one_host_device(os.environ.get("XLA_FLAGS", ""))},
        )
        client = Client(cluster)
    try:
        nworkers = max(len(client.scheduler_info().get("workers", {})), 1)
        tag = str(abs(hash(spec_json)) % 10**12)
        it = iter(todo)

        def submit(ci):
            # Only the client writes the store; workers return arrays. A
            # worker lost mid-chunk makes the scheduler rerun that chunk
            # elsewhere; `retries` also covers exceptions raised in a worker.
            return client.submit(
                _run_chunk, spec_json, ci, key=f"parajax-chunk-{tag}-{ci}", retries=3, pure=False
            )

        futs = [submit(ci) for ci, _ in zip(it, range(2 * nworkers + 1))]
        ac = as_completed(futs)
        for fut in ac:
            res = fut.result()
            fut.release()
            nxt = next(it, None)
            if nxt is not None:
                ac.add(submit(nxt))
            yield res
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def default_workers() -> int:
    """Worker processes of the local executor: one per core."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # pragma: no cover
        return max(os.cpu_count() or 1, 1)


def sweep(
    spec,
    store: str,
    *,
    resume: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    dask_workers: int | None = None,
    progress: bool = True,
    max_chunks: int | None = None,
):
    """Run a sweep into a Zarr store, chunk by chunk.

    Arguments:
        spec: a dict, a TOML path or a `SweepSpec` (see the module docs).
        store: directory of the Zarr store.
        resume: continue an unfinished store made from the same spec. A
            finished store is left as it is (nothing runs) either way.
        workers: local worker processes (1 runs in this process; default:
            one per core when at least 8 chunks are left, else 1).
        scheduler: address of a Dask scheduler (``tcp://HOST:PORT``).
        dask_workers: start a Dask `LocalCluster` with this many worker
            processes (one thread each).
        progress: show a tqdm bar (cases done, rate, time left).
        max_chunks: stop after this many chunks (for tests and benchmarks).

    Returns:
        the store's xarray Dataset (lazy).

    Raises:
        ValueError: bad spec; existing store made from another spec or
            version, damaged, not a sweep store; an unfinished store without
            `resume`.
    """
    from tqdm.auto import tqdm

    spec = load_spec(spec)
    store = os.fspath(store)
    if scheduler and dask_workers:
        raise ValueError("give either scheduler or dask_workers, not both")
    if dask_workers is not None and int(dask_workers) < 1:
        raise ValueError(f"dask_workers must be >= 1, got {dask_workers}")
    if workers is not None and int(workers) < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if os.path.exists(store):
        arrays, done = _check_store(spec, store)
        if not done.all() and not resume:
            raise ValueError(
                f"store {store!r} holds an unfinished sweep ({int(done.sum())}/{done.size} "
                "chunks done); pass resume=True (--resume) to continue it"
            )
        _clean_partials(store)
    else:
        _create_store(spec, store)
        arrays, done = _check_store(spec, store)
    todo = [int(c) for c in np.flatnonzero(~done)]
    if max_chunks is not None:
        todo = todo[: int(max_chunks)]
    if todo:
        spec_json = spec.to_json()
        sizes = np.minimum(
            spec.chunk_size, spec.n_cases - spec.chunk_size * np.arange(spec.n_chunks)
        )
        n_done = int(sizes[done].sum())
        bar = tqdm(
            total=spec.n_cases,
            initial=n_done,
            unit="case",
            desc="sweep",
            disable=not progress,
            smoothing=0.1,
        )
        if scheduler or dask_workers:
            results = _dask_results(spec_json, todo, scheduler, dask_workers)
        else:
            if workers is None:
                # Each worker process pays its own import and compilation
                # (~10-15 s on this machine), so small sweeps stay in-process.
                w = default_workers() if len(todo) >= 8 else 1
            else:
                w = int(workers)
            results = _local_results(spec_json, todo, min(w, len(todo)))
        try:
            for res in results:
                _write_chunk(spec, arrays, res)
                bar.update(int(res["motion"].shape[0]))
        finally:
            bar.close()
    return open_sweep(store)
