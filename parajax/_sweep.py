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
    max_t1 = 1200.0     # optional: extend unsettled cases up to this t*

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
alpha range, t_end, the solver step count and ``t_settled`` (the horizon
at which the motion was classified; NaN where it is still ``unsettled``:
``[run] max_t1`` extends those cases, see `simulate_until_settled`); ``chunk_done`` and
``chunk_digest`` (dimension ``chunk``) say which chunks are finished and
what their rows hash to. Each Zarr chunk of the store is exactly one sweep
chunk; a chunk's rows are written first, its digest next and its flag last,
so a process killed at any moment leaves every flagged chunk complete.
`sweep(..., resume=True)` and `verify_sweep` check every finished chunk
against its digest and recompute the unflagged and damaged ones (see
`parajax._sweep_store`). Sizes are checked from the spec before anything is
allocated (`MAX_CASES`, `MAX_CHUNK_SIZE`, `MAX_CHUNK_FLOATS`,
`MAX_STORE_BYTES`; docs/sweeps.md gives the reasons).
"""

from __future__ import annotations

import copy
import functools
import json
import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from . import _sweep_store
from ._sweep_exec import SweepError, default_workers
from ._sweep_store import STORE_FORMAT, open_sweep

__all__ = [
    "sweep",
    "verify_sweep",
    "load_spec",
    "open_sweep",
    "SweepSpec",
    "SweepError",
    "STORE_FORMAT",
    "MAX_CASES",
    "MAX_CHUNK_SIZE",
    "MAX_CHUNK_FLOATS",
    "MAX_STORE_BYTES",
    "default_workers",
]

#: the most cases a sweep may hold (checked from the spec, before any allocation)
MAX_CASES = 10**8
#: the most cases per chunk (a chunk is one vmapped solve held in memory)
MAX_CHUNK_SIZE = 2**16
#: the most saved state values of one chunk, chunk_size * n_saved * 12 (1 GiB of float64)
MAX_CHUNK_FLOATS = 2**27
#: the largest store a spec may describe (time histories included)
MAX_STORE_BYTES = 2**40
#: run.max_t1 at most this many times run.t1 (each doubling of the horizon is one more solve)
MAX_T1_FACTOR = 2**10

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
    "t_settled": ("float64", "horizon t* at which the motion was classified; NaN = unsettled"),
}

#: optional run keys (absent = off; not part of the canonical spec when absent)
RUN_OPTIONAL = ("max_t1",)


def _version() -> str:
    from . import __version__

    return __version__


# ---------------------------------------------------------------------------
# Spec
# ---------------------------------------------------------------------------


def _short(x) -> str:
    """repr of a user value, cut short (a 400-digit integer stays one short line)."""
    if isinstance(x, int) and not isinstance(x, bool) and abs(x) >= 10**20:
        return f"an integer of {len(str(abs(x))) if abs(x) < 10**4000 else 'over 4000'} digits"
    r = repr(x)
    return r if len(r) <= 60 else r[:57] + "..."


def _num(where: str, x, *, integer: bool = False, positive: bool = False):
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ValueError(f"{where} must be a number, got {_short(x)}")
    if isinstance(x, int) and abs(x) > 2**63:
        raise ValueError(f"{where} is out of range, got {_short(x)}")
    if integer and (not float(x).is_integer()):
        raise ValueError(f"{where} must be an integer, got {_short(x)}")
    if not math.isfinite(float(x)):
        raise ValueError(f"{where} must be finite, got {_short(x)}")
    x = int(x) if integer else float(x)
    if positive and x <= 0:
        raise ValueError(f"{where} must be > 0, got {_short(x)}")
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
        if samples > MAX_CASES:
            raise ValueError(f"samples must be <= {MAX_CASES} (the case limit), got {samples}")

        for key in ("system", "disturbance", "run", "grid", "random"):
            if not isinstance(spec.get(key, {}), Mapping):
                raise ValueError(f"{key} must be a table, got {_short(spec[key])}")
        if not isinstance(spec.get("name", ""), str):
            raise ValueError(f"name must be a string, got {_short(spec['name'])}")
        system = dict(spec.get("system", {}))
        constructor = system.pop("constructor", "preset")
        if not isinstance(constructor, str) or constructor not in SYSTEM_KEYS:
            raise ValueError(
                f"system.constructor must be one of {sorted(SYSTEM_KEYS)}, "
                f"got {_short(constructor)}"
            )
        preset = system.pop("preset", "white-wolf")
        from . import presets

        if not isinstance(preset, str) or preset not in presets.PRESETS:
            raise ValueError(
                f"system.preset: unknown preset {_short(preset)}; "
                f"choose one of {sorted(presets.PRESETS)}"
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
            if key not in RUN_DEFAULTS and key not in RUN_OPTIONAL:
                allowed = ", ".join([*RUN_DEFAULTS, *RUN_OPTIONAL])
                raise ValueError(f"run.{key}: unknown; allowed: {allowed}")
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
        if "max_t1" in run:
            if not run["max_t1"] >= run["t1"]:
                raise ValueError(
                    f"run.max_t1 must be >= run.t1 = {run['t1']:g}, got {run['max_t1']:g}"
                )
            if run["max_t1"] > MAX_T1_FACTOR * run["t1"]:
                raise ValueError(
                    f"run.max_t1 must be <= {MAX_T1_FACTOR} x run.t1 = "
                    f"{MAX_T1_FACTOR * run['t1']:g}, got {run['max_t1']:g}"
                )
            if run["history"]:
                raise ValueError(
                    "run.max_t1 cannot be combined with run.history = true "
                    "(the history would cover [0, t1] only); drop one of them"
                )
            if run["n_late"] < 4:
                raise ValueError(f"run.n_late must be >= 4 with run.max_t1, got {run['n_late']}")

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
                if len(vals) > MAX_CASES:
                    raise ValueError(
                        f"grid.{name}.values has {len(vals)} values; at most {MAX_CASES}"
                    )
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
                if grid[name]["num"] > MAX_CASES:
                    raise ValueError(
                        f"grid.{name}.num must be <= {MAX_CASES} (the case limit), "
                        f"got {grid[name]['num']}"
                    )
        rand = {}
        for name, d in dict(spec.get("random", {})).items():
            self._check_name(f"random.{name}", name, names_ok, constructor)
            if name in grid:
                raise ValueError(f"random.{name}: {name} is already a grid axis")
            if not isinstance(d, Mapping) or "dist" not in d:
                raise ValueError(f"random.{name} must be a table with a dist key")
            d = dict(d)
            dist = d.pop("dist")
            if not isinstance(dist, str) or dist not in DISTS:
                raise ValueError(
                    f"random.{name}.dist must be one of {sorted(DISTS)}, got {_short(dist)}"
                )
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
        # Sizes from the spec alone, before any array is made.
        counts = [len(a["values"]) if "values" in a else a["num"] for a in grid.values()]
        n_cases = math.prod(counts) * samples
        if n_cases > MAX_CASES:
            shape = " x ".join(map(str, counts + [samples]))
            raise ValueError(
                f"the sweep has {n_cases} cases (grid x samples = {shape}); "
                f"the limit is {MAX_CASES} cases"
            )
        # a chunk larger than the sweep would only solve padding
        chunk_size = min(chunk_size, n_cases)
        if chunk_size > MAX_CHUNK_SIZE:
            raise ValueError(f"chunk_size must be <= {MAX_CHUNK_SIZE}, got {chunk_size}")
        n_saved = run["n_history"] if run["history"] else run["n_late"]
        if chunk_size * n_saved * 12 > MAX_CHUNK_FLOATS:
            key = "run.n_history" if run["history"] else "run.n_late"
            raise ValueError(
                f"chunk_size x {key} = {chunk_size} x {n_saved} saved states per chunk is over "
                f"the limit of {MAX_CHUNK_FLOATS // 12} (1 GiB); lower chunk_size or {key}"
            )
        if run["history"] and n_cases * run["n_history"] * 12 * 8 > MAX_STORE_BYTES:
            raise ValueError(
                f"the time histories of {n_cases} cases x run.n_history = {run['n_history']} "
                f"would take {n_cases * run['n_history'] * 96 / 2**40:.1f} TiB; "
                "the limit is 1 TiB"
            )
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
        self.n_cases = n_cases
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
    """A `SweepSpec` from a dict, a TOML file path, or a SweepSpec.

    A path is checked before it is read (`parajax._files.read_input_text`):
    a device, FIFO, directory or oversized file is refused at once."""
    import tomllib

    from ._files import InputFileError, parse_toml, read_input_text

    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        path = os.fspath(spec)
        if path != "" and not os.path.lexists(path):
            raise ValueError(f"spec file {path!r} does not exist")
        text = read_input_text(path, what="sweep spec")
        try:
            data = parse_toml(text, path=path, what="sweep spec")
        except InputFileError:
            raise
        except (tomllib.TOMLDecodeError, ValueError) as exc:
            # ValueError: e.g. an integer of more digits than Python converts
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"spec file {path!r} is not valid TOML: {msg}") from None
        return SweepSpec(data)
    try:
        return SweepSpec(spec)
    except RecursionError:
        raise ValueError("sweep spec: values nested too deeply") from None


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
        from scipy.stats import truncnorm

        lo = (dist.get("low", -math.inf) - dist["mean"]) / dist["std"]
        hi = (dist.get("high", math.inf) - dist["mean"]) / dist["std"]
        # Inverse CDF of the truncated normal. scipy's truncnorm works in log
        # space in the tails, where 1 - Phi(9) ~ 1e-19 underflows a plain
        # inverse CDF (and jax.random.truncated_normal) to the bound itself.
        # The uniform is moved off 0 by half its spacing, so u is in (0, 1).
        u = jax.vmap(lambda k: jax.random.uniform(k, dtype=jnp.float64))(keys)
        u = np.asarray(u) + 2.0**-53
        z = truncnorm.ppf(u, lo, hi)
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


def _outputs(s, q_rms, t_end, num_steps, t_settled):
    """The per-case outputs (`OUTPUTS`) from a `MotionSummary` and the run's extras."""
    deg = 180.0 / math.pi
    return {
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
        "t_end": t_end,
        "num_steps": num_steps,
        "t_settled": t_settled,
    }


def _solve_classify(system, y0, run):
    import jax.numpy as jnp

    from ._classify import Motion, classify, simulate_until_settled
    from ._ensemble import simulate_ensemble

    if "max_t1" in run:
        # History is refused with max_t1 (SweepSpec), so only the late
        # window is saved, as below.
        r = simulate_until_settled(
            system,
            y0,
            run["t1"],
            max_t1=run["max_t1"],
            late_fraction=run["late_fraction"],
            n_late=run["n_late"],
            rtol=run["rtol"],
            atol=run["atol"],
            max_steps=run["max_steps"],
        )
        # late_state is +inf after a member stopped early
        q = r.late_state[..., 4]
        ok = jnp.isfinite(q)
        cnt = jnp.maximum(jnp.sum(ok, -1), 1)
        q_rms = jnp.sqrt(jnp.sum(jnp.where(ok, q**2, 0.0), -1) / cnt)
        q_rms = jnp.where(jnp.any(ok, -1), q_rms, jnp.nan)
        return _outputs(r.summary, q_rms, r.t_end, r.num_steps, r.t_settled), None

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
    t_end = traj.t_end[..., None]
    window = traj.valid & (traj.ts >= t_end - lf * (t_end - traj.ts[0]))
    cnt = jnp.maximum(jnp.sum(window, -1), 1)
    q_rms = jnp.sqrt(jnp.sum(jnp.where(window, traj.q**2, 0.0), -1) / cnt)
    q_rms = jnp.where(jnp.any(window, -1), q_rms, jnp.nan)
    # without settling, a case is settled at t1 or not at all
    t_settled = jnp.where(s.motion != Motion.unsettled, run["t1"], jnp.nan)
    out = _outputs(s, q_rms, traj.t_end, traj.num_steps, t_settled)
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
# Running
# ---------------------------------------------------------------------------


def _executor_args(scheduler, dask_workers, workers):
    if scheduler and dask_workers:
        raise ValueError("give either scheduler or dask_workers, not both")
    for name, val in (("dask_workers", dask_workers), ("workers", workers)):
        if val is None:
            continue
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or int(val) < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {val!r}")
    if scheduler is not None and not isinstance(scheduler, str):
        raise ValueError(f"scheduler must be an address string, got {scheduler!r}")


def _run_chunks(
    spec, store, arrays, done, todo, *, workers, scheduler, dask_workers, progress, conn=None
):
    """Compute the chunks `todo` with the chosen executor and write them.
    `conn`: a Dask (client, cluster) already connected, else one is made here."""
    from tqdm.auto import tqdm

    from ._sweep_exec import dask_close, dask_connect, dask_results, local_results

    spec_json = spec.to_json()
    cores = default_workers()
    client = cluster = None
    if conn is not None:
        client, cluster = conn
    elif scheduler or dask_workers:
        n = min(int(dask_workers), cores, len(todo)) if dask_workers else None
        client, cluster = dask_connect(scheduler, n)
    sizes = np.minimum(spec.chunk_size, spec.n_cases - spec.chunk_size * np.flatnonzero(done))
    bar = tqdm(
        total=spec.n_cases,
        initial=int(sizes.sum()),
        unit="case",
        desc="sweep",
        disable=not progress,
        smoothing=0.1,
    )
    try:
        if client is not None:
            results = dask_results(spec_json, todo, client)
        else:
            if workers is None:
                # Each worker process pays its own import and compilation
                # (~10-15 s on a 2-core machine), so small sweeps stay in-process.
                w = cores if len(todo) >= 8 else 1
            else:
                # more workers than cores or chunks only cost memory and start-up
                w = min(int(workers), cores)
            results = local_results(spec_json, todo, min(w, len(todo)))
        try:
            for res in results:
                try:
                    _sweep_store.write_chunk(spec, arrays, res)
                except OSError as exc:  # disk full, store removed under us, ...
                    raise SweepError(
                        f"cannot write chunk {int(res['chunk_index'])} to store {store!r}: "
                        f"{exc.strerror or exc}; the finished chunks are kept"
                    ) from None
                bar.update(int(res["motion"].shape[0]))
        finally:
            close = getattr(results, "close", None)
            if close is not None:
                close()
    finally:
        bar.close()
        if client is not None and conn is None:
            dask_close(client, cluster)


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
        resume: continue an unfinished store made from the same spec, and
            recompute its finished chunks that fail verification. A finished,
            intact store is left as it is (nothing runs) either way.
        workers: local worker processes (1 runs in this process; default:
            one per core when at least 8 chunks are left, else 1; at most one
            per core and per chunk left).
        scheduler: address of a Dask scheduler (``tcp://HOST:PORT``).
        dask_workers: start a Dask `LocalCluster` with this many worker
            processes (one thread each; at most one per core and per chunk left).
        progress: show a tqdm bar (cases done, rate, time left).
        max_chunks: stop after this many chunks (for tests and benchmarks).

    Returns:
        the store's xarray Dataset (lazy; see `open_sweep`).

    Raises:
        ValueError: bad spec or store path; existing store made from another
            spec or version, damaged, not a sweep store, written by another
            process; an unfinished or damaged store without `resume`.
        SweepError: a worker process kept dying, or the Dask cluster failed;
            the finished chunks are kept.
    """
    spec = load_spec(spec)
    store = os.fspath(store)
    _executor_args(scheduler, dask_workers, workers)
    _sweep_store.check_store_path(store)
    created = not os.path.exists(store)
    conn = None
    if created and (scheduler or dask_workers):
        # connect before the store is made: a wrong address leaves nothing behind
        from ._sweep_exec import dask_connect

        n = spec.n_chunks if max_chunks is None else max(min(int(max_chunks), spec.n_chunks), 1)
        conn = dask_connect(
            scheduler, min(int(dask_workers), default_workers(), n) if dask_workers else None
        )
    try:
        if created:
            _sweep_store.create_store(spec, store)
        _sweep_locked(
            spec,
            store,
            created,
            resume,
            workers,
            scheduler,
            dask_workers,
            progress,
            max_chunks,
            conn,
        )
    finally:
        if conn is not None:
            from ._sweep_exec import dask_close

            dask_close(*conn)
    return open_sweep(store, verify=False)


def _sweep_locked(
    spec, store, created, resume, workers, scheduler, dask_workers, progress, max_chunks, conn
):
    """The part of `sweep` that runs under the store's lock."""
    with _sweep_store.StoreLock(store):
        arrays, done = _sweep_store.check_store(spec, store)
        damaged = _sweep_store.verify_chunks(spec, arrays, done)
        if damaged and not resume:
            raise ValueError(
                f"store {store!r} has {len(damaged)} finished chunk(s) that fail verification "
                f"({_short_list(damaged)}); pass resume=True (--resume) to recompute them"
            )
        if not done.all() and not resume and not created:
            raise ValueError(
                f"store {store!r} holds an unfinished sweep ({int(done.sum())}/{done.size} "
                "chunks done); pass resume=True (--resume) to continue it"
            )
        for c in damaged:
            arrays["chunk_done"][c] = 0  # unflagged before anything is rewritten
        done[damaged] = False
        _sweep_store.clean_partials(store)
        todo = [int(c) for c in np.flatnonzero(~done)]
        if max_chunks is not None:
            todo = todo[: int(max_chunks)]
        if todo:
            _run_chunks(
                spec,
                store,
                arrays,
                done,
                todo,
                workers=workers,
                scheduler=scheduler,
                dask_workers=dask_workers,
                progress=progress,
                conn=conn,
            )


def verify_sweep(store: str, *, workers: int | None = 1, progress: bool = False) -> dict:
    """Check every finished chunk of a store against its digest and recompute
    the ones that fail (missing, truncated, flipped or garbage chunk files).

    The spec is the one the store records. Returns a summary dict: ``checked``
    (finished chunks checked), ``damaged`` (their indices), ``recomputed``,
    ``chunks_done`` and ``n_chunks``.
    """
    import zarr

    store = os.fspath(store)
    _sweep_store.check_store_path(store)
    if not os.path.isdir(store):
        raise ValueError(f"store {store!r} does not exist")
    try:
        stored = dict(zarr.open_group(store, mode="r").attrs)
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"store {store!r} is not a readable Zarr store ({exc})") from None
    if stored.get("format") != STORE_FORMAT:
        raise ValueError(f"store {store!r} is not a parajax sweep store")
    try:
        spec = SweepSpec(json.loads(stored["spec"]))
    except Exception as exc:  # noqa: BLE001
        raise ValueError(f"store {store!r} has a damaged spec attribute: {exc}") from None
    with _sweep_store.StoreLock(store):
        arrays, done = _sweep_store.check_store(spec, store)
        checked = int(done.sum())
        damaged = _sweep_store.verify_chunks(spec, arrays, done)
        for c in damaged:
            arrays["chunk_done"][c] = 0
        done[damaged] = False
        if damaged:
            _sweep_store.clean_partials(store)
            _run_chunks(
                spec,
                store,
                arrays,
                done,
                damaged,
                workers=workers,
                scheduler=None,
                dask_workers=None,
                progress=progress,
            )
        done_now = _sweep_store.check_store(spec, store)[1]
    return {
        "store": store,
        "checked": checked,
        "damaged": damaged,
        "recomputed": len(damaged),
        "chunks_done": int(done_now.sum()),
        "n_chunks": spec.n_chunks,
    }


def _short_list(xs, n=10) -> str:
    return ", ".join(map(str, xs[:n])) + (" ..." if len(xs) > n else "")
