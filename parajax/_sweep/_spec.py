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

from .._config_data import ConfigValueError, config_tables, is_config_tables
from .._files import MAX_NESTING, nesting_depth
from .._toml import (
    placed_in,
    read_toml,
    show_value,
    suggest,
)
from ._axes import (
    MAX_CASES,
    SweepSpecError,
    axis_values,
    check_keys,
    config_of,
    number,
    parse_grid,
    parse_random,
    spec_error,
    table_of,
)
from ._cases import build_case_inputs, draw_extremes
from ._units import input_units
from ._wind import WIND_KEYS, build_case_wind, has_wind, parse_wind_table

__all__ = [
    "SweepSpec",
    "SweepSpecError",
    "load_spec",
    "spec_from_json",
    "save_times",
    "MAX_CASES",
    "MAX_CHUNK_SIZE",
    "MAX_CHUNK_FLOATS",
    "MAX_STORE_BYTES",
    "MAX_STEPS",
    "MAX_T1_FACTOR",
    "OUTPUTS",
]

#: the most cases per chunk (a chunk is one vmapped solve held in memory)
MAX_CHUNK_SIZE = 2**16
#: the most saved state values of one chunk, chunk_size * n_saved * 12 (1 GiB of float64)
MAX_CHUNK_FLOATS = 2**27
#: the largest store a spec may describe (time histories included)
MAX_STORE_BYTES = 2**40
#: run.max_t1 at most this many times run.t1 (each doubling of the horizon is one more solve)
MAX_T1_FACTOR = 2**10
#: run.max_steps at most this: the solvers count steps in int32 (and store num_steps so)
MAX_STEPS = 2**31 - 1
#: integer keys of [run] -> (least, most, why the most): what the code after the
#: spec can hold. n_late and n_history are saved states of one case at least, so
#: one case alone must fit the chunk limit.
RUN_INT_LIMITS = {
    "max_steps": (1, MAX_STEPS, "steps are counted in int32"),
    "n_late": (2, MAX_CHUNK_FLOATS // 12, "one case's saved states within 1 GiB"),
    "n_history": (2, MAX_CHUNK_FLOATS // 12, "one case's saved states within 1 GiB"),
}

#: how far an untruncated normal draw can reach, in std (`draw_extremes`)
_Z_REACH = float(draw_extremes({"dist": "normal", "mean": 0.0, "std": 1.0})[1])

#: keys the practical and physical constructors share (apparent mass and aero)
_SHARED_KEYS = ("C_T0", "B_m", "B_i", "porosity", "alpha0_deg", "C_Na", "C_Ta")
SYSTEM_KEYS = {
    "preset": ("k", "i", "r_c", "r_ch", "C_T0", "alpha0_deg", "C_Na", "C_Ta"),
    "practical": ("froude", "slenderness", "mass_ratio", *_SHARED_KEYS),
    "physical": (
        "canopy_mass",
        "payload_mass",
        "diameter",
        "line_length",
        "density",
        "g",
        "V0",
        *_SHARED_KEYS,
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


#: per-case outputs: name -> (dtype, description)
OUTPUTS = {
    "motion": ("int8", "final motion, parajax.Motion code"),
    "default_horizon": (
        "float64",
        "the case's own default horizon t* (parajax.default_horizon); it is classified at run.t1",
    ),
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
    "t_settled": ("float64", "horizon t* at which the motion settled; NaN = unsettled or decaying"),
}

#: optional run keys (absent = off; not part of the canonical spec when absent)
RUN_OPTIONAL = ("max_t1",)


#: the top-level keys and tables of a spec, in the order the docs list them
_TOP_KEYS = (
    "name",
    "seed",
    "chunk_size",
    "samples",
    "system",
    "disturbance",
    "run",
    "grid",
    "random",
    "wind",
)


class SweepSpec:
    """A parsed, validated and canonicalised sweep spec (see module docs).

    Arguments:
        spec: the spec, a dict.
        base_dir: the directory a ``system = "FILE"`` config is relative to
            (the spec file's; default: the current directory).

    Attributes:
        data: the canonical spec dict (defaults filled in); `to_json()` is
            what the store records and compares on resume. A config, named
            or inline, is recorded by its tables.
        grid_axes: names of the grid axes, in order; `grid_values` their values.
        random_vars: names of the random variables, in order.
        units: the unit of each input ("m", "deg", "1", ...).
        config: the `parajax._config_data.ConfigData` of a spec that
            describes its system with a config, else None.
        n_cases, n_chunks, chunk_size, seed, samples.

    Raises `SweepSpecError` (a ValueError) naming the bad key.
    """

    def __init__(self, spec: Mapping[str, Any], *, base_dir: str | None = None):
        if not isinstance(spec, Mapping):
            raise spec_error(None, f"a sweep spec must be a table/dict, got {type(spec).__name__}")
        if nesting_depth(spec) > MAX_NESTING:  # before deepcopy, which recurses
            raise spec_error(
                None,
                f"a sweep spec: values nested too deeply (tables and arrays at most "
                f"{MAX_NESTING} levels)",
            )
        spec = copy.deepcopy(dict(spec))
        for key in spec:
            if key in config_tables() and key != "system":
                raise spec_error(
                    key,
                    "a sweep spec has no such table: this is a table of a system config "
                    '(docs/config.md); name the config with system = "FILE.toml", or give '
                    f"its tables under [system] ([system.{key}])",
                )
            if key not in _TOP_KEYS:
                raise spec_error(key, "unknown key" + suggest(str(key), list(_TOP_KEYS)))
        seed = number("seed", spec.get("seed", 0), integer=True)
        if not 0 <= seed < 2**32:
            raise spec_error("seed", f"must be in [0, 2**32), got {seed}")
        chunk_size = number("chunk_size", spec.get("chunk_size", 256), integer=True, positive=True)
        samples = number("samples", spec.get("samples", 1), integer=True, positive=True)
        if samples > MAX_CASES:
            raise spec_error("samples", f"must be <= {MAX_CASES} (the case limit), got {samples}")

        config = None
        if isinstance(spec.get("system"), str) or is_config_tables(spec.get("system")):
            config = config_of(spec["system"], base_dir)
            spec["system"] = {}
        for key in ("system", "disturbance", "run", "grid", "random", "wind"):
            table_of(key, spec.get(key, {}))
        if not isinstance(spec.get("name", ""), str):
            raise spec_error("name", f"expected a string, got {show_value(spec['name'])}")
        system = dict(spec.get("system", {}))
        if config is not None:
            system["constructor"] = "config"
        constructor = system.pop("constructor", "preset")
        if config is None and constructor == "config":
            raise spec_error(
                "system.constructor",
                'the config constructor is a system config: give system = "FILE.toml", '
                "or its tables under [system] ([system.canopy], ...)",
            )
        if constructor != "config" and (
            not isinstance(constructor, str) or constructor not in SYSTEM_KEYS
        ):
            raise spec_error(
                "system.constructor",
                f"must be one of {', '.join(sorted(SYSTEM_KEYS))}, got {show_value(constructor)}",
            )
        preset = system.pop("preset", "white-wolf")
        from .. import presets

        if config is None and (not isinstance(preset, str) or preset not in presets.PRESETS):
            raise spec_error(
                "system.preset",
                f"unknown preset {show_value(preset)}; "
                f"choose one of {', '.join(sorted(presets.PRESETS))}",
            )
        sys_keys = config.numeric_keys() if config is not None else SYSTEM_KEYS[constructor]
        for key, val in system.items():
            if key not in sys_keys:
                raise spec_error(
                    f"system.{key}",
                    f"not a parameter of the {constructor!r} constructor"
                    + suggest(str(key), list(sys_keys)),
                )
            system[key] = number(f"system.{key}", val)
        disturbance = dict(spec.get("disturbance", {}))
        check_keys("disturbance", disturbance, DISTURBANCE_KEYS)
        for key, val in disturbance.items():
            disturbance[key] = number(f"disturbance.{key}", val)

        run = dict(RUN_DEFAULTS)
        given_run = dict(spec.get("run", {}))
        check_keys("run", given_run, [*RUN_DEFAULTS, *RUN_OPTIONAL])
        for key, val in given_run.items():
            if key == "max_t1" and val == "default":
                run[key] = val  # each case settled up to its own default horizon
            elif key == "history":
                if not isinstance(val, bool):
                    raise spec_error("run.history", f"must be true or false, got {show_value(val)}")
                run[key] = val
            elif key in RUN_INT_LIMITS:
                lo, hi, why = RUN_INT_LIMITS[key]
                n = number(f"run.{key}", val, integer=True)
                if not lo <= n <= hi:
                    raise spec_error(
                        f"run.{key}",
                        f"must be an integer in [{lo}, {hi}] ({why}), got {show_value(val)}",
                    )
                run[key] = n
            else:
                run[key] = number(f"run.{key}", val, positive=True)
        if not 0 < run["late_fraction"] <= 1:
            raise spec_error(
                "run.late_fraction", f"must be in (0, 1], got {run['late_fraction']:g}"
            )
        for key in ("rtol", "atol"):
            if not run[key] < 1:
                raise spec_error(f"run.{key}", f"must be in (0, 1), got {run[key]:g}")
        if "max_t1" in run and run["max_t1"] != "default":
            if not run["max_t1"] >= run["t1"]:
                raise spec_error(
                    "run.max_t1", f"must be >= run.t1 = {run['t1']:g}, got {run['max_t1']:g}"
                )
            if run["max_t1"] > MAX_T1_FACTOR * run["t1"]:
                raise spec_error(
                    "run.max_t1",
                    f"must be <= {MAX_T1_FACTOR} x run.t1 = {MAX_T1_FACTOR * run['t1']:g}, "
                    f"got {run['max_t1']:g}",
                )
        if "max_t1" in run:
            if run["history"]:
                raise spec_error(
                    "run.max_t1",
                    "cannot be combined with run.history = true "
                    "(the history would cover [0, t1] only); drop one of them",
                )
            if run["n_late"] < 4:
                raise spec_error("run.n_late", f"must be >= 4 with run.max_t1, got {run['n_late']}")

        wind = parse_wind_table(dict(spec.get("wind", {})), spec_error, number)
        names_ok = set(sys_keys) | set(DISTURBANCE_KEYS) | set(WIND_KEYS)

        def check(where, name):
            self._check_name(where, name, names_ok, constructor, config)

        grid = parse_grid(spec.get("grid", {}), config, check)
        rand = parse_random(spec.get("random", {}), config, check, grid)
        for name in list(grid) + list(rand):
            if name in system or name in disturbance or name in wind:
                where = f"grid.{name}" if name in grid else f"random.{name}"
                raise spec_error(
                    where, f"{name} is both fixed and swept; give it in one place only"
                )

        gusty, turbulent = has_wind([*wind, *grid, *rand])
        if gusty and not turbulent and "max_t1" in run:
            raise spec_error(
                "run.max_t1",
                "cannot settle a case in a gust (the continuation past t1 assumes still air); "
                "drop run.max_t1, or fly the gust inside turbulence",
            )
        if not ({"t1", "max_t1"} & set(given_run)) and not run["history"]:
            if not (gusty and not turbulent) and run["n_late"] >= 4:
                # run.t1 left at its default, the horizon of the paper's basic
                # system: a case of a slower system is settled up to its own
                # default horizon (parajax.default_horizon)
                run["max_t1"] = "default"
        if turbulent and run["history"]:
            raise spec_error(
                "run.history",
                "cannot be combined with turbulence (the history would cover the settling "
                "in still air only); drop one of them",
            )
        for name in ("turbulence_time", "turbulence_dt", "turbulence_step"):
            if name in grid or name in rand:
                where = f"grid.{name}" if name in grid else f"random.{name}"
                raise spec_error(where, f"{name} is fixed for a sweep: give it in [wind]")
        if rand and "samples" not in spec and not grid:
            raise spec_error(
                "samples",
                "missing required key: a random sweep needs samples = N (the number of draws)",
                line_key="random",
            )
        # Sizes from the spec alone, before any array is made.
        counts = [len(a["values"]) if "values" in a else a["num"] for a in grid.values()]
        n_cases = math.prod(counts) * samples
        if n_cases > MAX_CASES:
            shape = " x ".join(map(str, counts + [samples]))
            raise spec_error(
                None,
                f"the sweep has {n_cases} cases (grid x samples = {shape}); "
                f"the limit is {MAX_CASES} cases",
                line_key="grid" if grid else "samples",
            )
        # a chunk larger than the sweep would only solve padding
        chunk_size = min(chunk_size, n_cases)
        if chunk_size > MAX_CHUNK_SIZE:
            raise spec_error("chunk_size", f"must be <= {MAX_CHUNK_SIZE}, got {chunk_size}")
        n_saved = run["n_history"] if run["history"] else run["n_late"]
        if chunk_size * n_saved * 12 > MAX_CHUNK_FLOATS:
            key = "run.n_history" if run["history"] else "run.n_late"
            raise spec_error(
                key,
                f"chunk_size x {key} = {chunk_size} x {n_saved} saved states per chunk is over "
                f"the limit of {MAX_CHUNK_FLOATS // 12} (1 GiB); lower chunk_size or {key}",
            )
        if run["history"] and n_cases * run["n_history"] * 12 * 8 > MAX_STORE_BYTES:
            raise spec_error(
                "run.n_history",
                f"the time histories of {n_cases} cases x run.n_history = {run['n_history']} "
                f"would take {n_cases * run['n_history'] * 96 / 2**40:.1f} TiB; "
                "the limit is 1 TiB",
            )
        self.data = {
            "name": str(spec.get("name", "")),
            "seed": seed,
            "chunk_size": chunk_size,
            "samples": samples,
            "system": (
                config.data
                if config is not None
                else {"constructor": constructor, "preset": preset, **dict(sorted(system.items()))}
            ),
            "disturbance": dict(sorted(disturbance.items())),
            "run": run,
            "grid": grid,
            "random": rand,
        }
        if wind:  # absent when empty: stores written without wind keep their spec
            self.data["wind"] = wind
        self.seed = seed
        self.chunk_size = chunk_size
        self.samples = samples
        self.constructor = constructor
        self.config = config
        self.grid_axes = list(grid)
        self.grid_values = {n: axis_values(a) for n, a in grid.items()}
        self.grid_shape = tuple(len(v) for v in self.grid_values.values())
        self.random_vars = list(rand)
        self.units = input_units(self.inputs)
        self.n_cases = n_cases
        self.n_chunks = -(-self.n_cases // chunk_size)
        self._validate_values()

    @staticmethod
    def _check_name(where, name, names_ok, constructor, config=None):
        if name not in names_ok:
            what = (
                "a numeric key of the config"
                if config is not None
                else f"a parameter of the {constructor!r} constructor"
            )
            raise spec_error(
                where,
                f"not {what}, a disturbance or a wind parameter"
                + suggest(str(name), sorted(names_ok)),
            )
        why = config.refuse_change(name) if config is not None else None
        if why is not None:
            raise spec_error(where, f"cannot be swept: {why}")

    @property
    def wind(self) -> dict:
        """The fixed [wind] values (empty: still air unless a wind parameter is swept)."""
        return self.data.get("wind", {})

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
        open_normal = {}
        for n, d in self.data["random"].items():
            if d["dist"] == "choice":
                probe[n] = np.asarray(d["values"])
            else:
                # every value a draw can take lies between these two (a normal
                # without a bound reaches about 8.2 std beyond its mean)
                probe[n] = draw_extremes(d)
                if d["dist"] == "normal" and not ("low" in d and "high" in d):
                    open_normal[n] = d
        # the first value: the mean of a normal (its extremes are tried below)
        first = {n: v[:1] for n, v in probe.items()}
        for n, d in self.data["random"].items():
            if d["dist"] == "normal":
                first[n] = np.clip(np.asarray([d["mean"]]), *draw_extremes(d))
        # The fixed values with the first of each swept one (an error there
        # names the parameter, which may be fixed or swept), then each swept
        # variable's extremes in turn (an error names that variable).
        tries = [(None, first)]
        for n, v in probe.items():
            params = {m: np.broadcast_to(f, v.shape) for m, f in first.items()}
            params[n] = v
            tries.append((f"grid.{n}" if n in self.grid_values else f"random.{n}", params))
        for key, params in tries:
            try:
                build_case_inputs(self, params)
                n = max([np.size(v) for v in params.values()] + [1])
                build_case_wind(self.wind, params, n)
            except ValueError as exc:
                message = str(exc).splitlines()[0]
                if key is None and isinstance(exc, ConfigValueError) and exc.key is not None:
                    # a swept config key's own value: the error is that axis's
                    key = f"grid.{exc.key}" if exc.key in self.grid_values else f"random.{exc.key}"
                name = key.split(".", 1)[1] if key else None
                if name in open_normal:
                    message += (
                        f" (a normal draws from {probe[name][0]:g} to {probe[name][1]:g}, "
                        f"within {_Z_REACH:.1f} std of its mean, unless low and high bound it); "
                        "give low and high inside the allowed range (a truncated normal)"
                    )
                raise spec_error(key, message, line_key=None if key else "system") from None


def load_spec(spec) -> SweepSpec:
    """A `SweepSpec` from a dict, a TOML file path, or a SweepSpec.

    A path is checked before it is read (`parajax._files.read_input_text`):
    a device, FIFO, directory or oversized file is refused at once. An error
    of a spec file reads ``FILE:LINE: key 'x': message``, with the line of the
    key (or of its table, for a missing key)."""
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        path = os.fspath(spec)
        if path != "" and not os.path.lexists(path):
            raise SweepSpecError(path, 0, None, "sweep spec does not exist")
        text, data = read_toml(path, what="sweep spec", error=SweepSpecError)
        with placed_in(path, text):
            return SweepSpec(data, base_dir=os.path.dirname(path))
    return SweepSpec(spec)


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
