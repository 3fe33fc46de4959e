"""The sweep spec: its schema, validation and canonical form (see `parajax._sweep`)."""

from __future__ import annotations

import copy
import functools
import json
import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._toml import NotANumber, finite_number
from ._cases import build_case_inputs

__all__ = [
    "SweepSpec",
    "load_spec",
    "spec_from_json",
    "save_times",
    "MAX_CASES",
    "MAX_CHUNK_SIZE",
    "MAX_CHUNK_FLOATS",
    "MAX_STORE_BYTES",
    "MAX_T1_FACTOR",
    "OUTPUTS",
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


def _short(x) -> str:
    """repr of a user value, cut short (a 400-digit integer stays one short line)."""
    if isinstance(x, int) and not isinstance(x, bool) and abs(x) >= 10**20:
        return f"an integer of {len(str(abs(x))) if abs(x) < 10**4000 else 'over 4000'} digits"
    r = repr(x)
    return r if len(r) <= 60 else r[:57] + "..."


def _num(where: str, x, *, integer: bool = False, positive: bool = False):
    try:
        finite = finite_number(x)
    except NotANumber as exc:
        if exc.reason == "type":
            raise ValueError(f"{where} must be a number, got {_short(x)}") from None
        if exc.reason == "overflow":
            raise ValueError(f"{where} is out of range, got {_short(x)}") from None
        finite = None
    if isinstance(x, int) and abs(x) > 2**63:
        raise ValueError(f"{where} is out of range, got {_short(x)}")
    if integer and (not float(x).is_integer()):
        raise ValueError(f"{where} must be an integer, got {_short(x)}")
    if finite is None:
        raise ValueError(f"{where} must be finite, got {_short(x)}")
    x = int(x) if integer else finite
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
        from .. import presets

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

    from .._files import InputFileError, parse_toml, read_input_text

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


@functools.lru_cache(maxsize=8)
def spec_from_json(spec_json: str) -> SweepSpec:
    return SweepSpec(json.loads(spec_json))


def save_times(run):
    """(save times, late fraction of them) of a run table: the late window only, or
    the whole history when ``history`` is on."""
    t1 = run["t1"]
    if run["history"]:
        return np.linspace(0.0, t1, run["n_history"]), run["late_fraction"]
    # Only the late window is saved: classification needs nothing else, and
    # it keeps the per-chunk memory at chunk_size * n_late * 12 floats.
    return np.linspace(t1 * (1.0 - run["late_fraction"]), t1, run["n_late"]), 1.0
