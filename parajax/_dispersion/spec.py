"""The dispersion spec: a system config, a release point, a wind and the
random draws of a Monte Carlo descent study (docs/dispersion.md, "The
dispersion spec").

`load_dispersion` reads a TOML file (or a dict) into a `DispersionSpec`:
every key checked with a one-line ``FILE:LINE: key 'x': message``, each
random variable's support checked against the range of the quantity it
draws. `DispersionSpec.draw` gives the members' values, reproducibly from
the seed and independently of how the run is chunked.
"""

from __future__ import annotations

import json
import math
import os
import zlib
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._toml import TomlKeyError, placed_in, read_toml, show_value, suggest

__all__ = [
    "DispersionSpec",
    "DispersionSpecError",
    "load_dispersion",
    "RANDOM_KEYS",
    "MAX_SAMPLES",
]

#: the most members a spec may ask for
MAX_SAMPLES = 10**7


class DispersionSpecError(TomlKeyError):
    """A bad dispersion spec: ``FILE:LINE: key 'x': message`` on one line."""


def _err(key, message, line_key=None) -> DispersionSpecError:
    return DispersionSpecError(None, 0, key, message, line_key)


@dataclass(frozen=True)
class _Range:
    lo: float
    hi: float
    lo_open: bool
    unit: str
    what: str

    def ok(self, v: float) -> bool:
        above = v > self.lo if self.lo_open else v >= self.lo
        return bool(above and v <= self.hi)

    def text(self) -> str:
        def f(x):
            return "inf" if x == math.inf else f"{x:g}"

        b = "(" if self.lo_open else "["
        e = ")" if self.hi == math.inf else "]"
        return f"{b}{f(self.lo)}, {f(self.hi)}{e} {self.unit}".rstrip()


_INF = math.inf
#: the quantities a [random.NAME] table may draw, with their allowed range
RANDOM_KEYS: dict[str, _Range] = {
    # descend_batch's member keys (parajax._wind.descent_batch.MEMBER_KEYS)
    "canopy_mass": _Range(0.0, _INF, False, "kg", "canopy mass m_c"),
    "payload_mass": _Range(0.0, _INF, True, "kg", "payload mass m_p"),
    "diameter": _Range(0.0, _INF, True, "m", "nominal canopy diameter D0"),
    "line_length": _Range(0.0, _INF, True, "m", "line length L"),
    "C_T0": _Range(0.0, _INF, True, "", "weight coefficient"),
    "V0": _Range(0.0, _INF, True, "m/s", "glide speed at the release altitude"),
    "B_m": _Range(0.0, _INF, False, "", "apparent-mass coefficient"),
    "B_i": _Range(0.0, _INF, False, "", "apparent-inertia coefficient"),
    "C_Na": _Range(-10.0, 10.0, False, "per rad", "normal-force slope at alpha0"),
    "C_Ta": _Range(-10.0, 10.0, False, "per rad", "tangent-force slope at alpha0"),
    # the release
    "pitch_deg": _Range(-180.0, 180.0, False, "deg", "release pitch displacement"),
    "lateral_deg": _Range(-180.0, 180.0, False, "deg", "release lateral displacement"),
    "heading_deg": _Range(-360.0, 360.0, False, "deg", "azimuth of the glide at release"),
    "release_east": _Range(-1e5, 1e5, False, "m", "release position error, east"),
    "release_north": _Range(-1e5, 1e5, False, "m", "release position error, north"),
    # the wind, per member
    "wind_scale": _Range(0.0, 10.0, False, "", "factor on the wind speed"),
    "wind_direction_deg": _Range(-180.0, 180.0, False, "deg", "turn of the wind, clockwise"),
    "wind_east": _Range(-150.0, 150.0, False, "m/s", "wind added at every level, east"),
    "wind_north": _Range(-150.0, 150.0, False, "m/s", "wind added at every level, north"),
    # the turbulence, per member
    "turbulence_scale": _Range(0.0, 10.0, False, "", "factor on the turbulence intensity"),
}
MEMBER_KEYS = (
    "canopy_mass",
    "payload_mass",
    "diameter",
    "line_length",
    "C_T0",
    "V0",
    "B_m",
    "B_i",
    "C_Na",
    "C_Ta",
)

_TOP = ("name", "description", "system", "samples", "seed", "chunk_size", "max_time",
        "release", "target", "wind", "atmosphere", "turbulence", "random")  # fmt: skip
_RELEASE = ("latitude", "longitude", "altitude", "ground_altitude", "heading_deg", "airspeed",
            "forward_travel_time")  # fmt: skip
_TARGET = ("latitude", "longitude")
_WIND = ("file", "files", "speed", "direction_deg", "speed_scale", "outside", "lat", "lon", "time",
         "layer_std", "layer_correlation")  # fmt: skip


def _number(key, x, lo=-_INF, hi=_INF, *, lo_open=False, unit="", integer=False):
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise _err(key, f"expected a number, got {show_value(x)}")
    if integer and not float(x).is_integer():
        raise _err(key, f"must be an integer, got {show_value(x)}")
    try:
        v = float(x)
    except OverflowError:
        raise _err(key, f"out of range, got {show_value(x)}") from None
    r = _Range(lo, hi, lo_open, unit, "")
    if not (math.isfinite(v) and r.ok(v)):
        raise _err(key, f"must be in {r.text()}, got {show_value(x)}")
    return int(x) if integer else v


def _digest(path: str) -> str:
    import hashlib

    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _table(key, value) -> dict:
    if not isinstance(value, Mapping):
        raise _err(key, f"expected a table, got {show_value(value)}")
    return dict(value)


def _check_keys(where, table, allowed, required=()):
    for k in table:
        if k not in allowed:
            raise _err(f"{where}.{k}" if where else k, "unknown key" + suggest(str(k), allowed))
    for k in required:
        if k not in table:
            raise _err(f"{where}.{k}" if where else k, "missing required key", line_key=where)


def _random(table) -> dict:
    """The canonical [random] table, each support inside its quantity's range."""
    from .._sweep._axes import SweepSpecError, parse_random
    from .._sweep._cases import draw_extremes

    def check(where, name):
        if name not in RANDOM_KEYS:
            raise _err(
                where, "not a quantity a dispersion draws" + suggest(name, list(RANDOM_KEYS))
            )

    try:
        rand = parse_random(_table("random", table), None, check, {})
    except SweepSpecError as exc:
        raise _err(exc.key, exc.message, exc.line_key) from None
    if "V0" in rand and "C_T0" in rand:
        raise _err("random.C_T0", "give V0 or C_T0, not both (each replaces the other)")
    for name, d in rand.items():
        r = RANDOM_KEYS[name]
        lo, hi = draw_extremes(d)
        for bound, v in (("low", lo), ("high", hi)):
            if not r.ok(float(v)):
                if d["dist"] == "normal" and bound not in d:
                    msg = (
                        f"a normal {r.what} reaches {v:.6g}, outside {r.text()}: give the "
                        f"truncation {bound} = ... inside the range"
                    )
                else:
                    msg = f"{r.what} must be in {r.text()}, got {bound} = {v:g}"
                key = f"random.{name}." + (bound if bound in d else "values")
                raise _err(key if d["dist"] != "normal" or bound in d else f"random.{name}", msg)
    return rand


#: the scale length of isotropic turbulence above 2000 ft in MIL-F-8785C
#: (section 3.7.2): 1750 ft
MIL_SCALE_M = 1750 * 0.3048


def _turbulence(t) -> dict:
    """The canonical [turbulence] table: isotropic Dryden air per member."""
    _check_keys("turbulence", t, ("intensity", "scale", "step"), ("intensity",))
    return {
        "intensity": _number("turbulence.intensity", t["intensity"], 0, 20, unit="m/s"),
        "scale": _number(
            "turbulence.scale", t.get("scale", MIL_SCALE_M), 0, 1e5, lo_open=True, unit="m"
        ),
        "step": _number("turbulence.step", t.get("step", 0.25), 0.01, 10, unit="s"),
    }


class DispersionSpec:
    """A checked dispersion spec (see `load_dispersion`).

    Attributes:
        data: the canonical spec (plain JSON types; paths absolute).
        config: the `ConfigData` of the system it names.
        samples, seed, chunk_size: the members, the seed of their draws and
            the members per compiled solve.
    """

    def __init__(self, data: Mapping, base_dir: str = "."):
        from .._config_data import read_system

        data = dict(data)
        _check_keys("", data, _TOP, ("system", "release", "samples"))
        out: dict = {}
        for k in ("name", "description"):
            if k in data:
                if not isinstance(data[k], str):
                    raise _err(k, f"expected a string, got {show_value(data[k])}")
                out[k] = data[k]
        system = data["system"]
        if not isinstance(system, str):
            raise _err("system", f"expected the path of a config file, got {show_value(system)}")
        self.config = read_system(system, base_dir=base_dir, error=DispersionSpecError)
        if self.config.dimensionless:
            raise _err(
                "system", "a dispersion needs a config in physical units, not [system] groups"
            )
        out["system"] = os.path.abspath(self.config.path)
        out["samples"] = _number("samples", data["samples"], 1, MAX_SAMPLES, integer=True)
        out["seed"] = _number("seed", data.get("seed", 0), 0, 2**63 - 1, integer=True)
        out["chunk_size"] = _number(
            "chunk_size", data.get("chunk_size", 128), 1, 2**16, integer=True
        )
        if "max_time" in data:
            out["max_time"] = _number(
                "max_time", data["max_time"], 0.0, 1e6, lo_open=True, unit="s"
            )

        rel = _table("release", data["release"])
        _check_keys("release", rel, _RELEASE, ("latitude", "longitude", "altitude"))
        release = {
            "latitude": _number("release.latitude", rel["latitude"], -90, 90, unit="deg"),
            "longitude": _number("release.longitude", rel["longitude"], -180, 180, unit="deg"),
            "altitude": _number("release.altitude", rel["altitude"], -5000, 86000, unit="m"),
            "ground_altitude": _number(
                "release.ground_altitude", rel.get("ground_altitude", 0.0), -5000, 86000, unit="m"
            ),
            "heading_deg": _number(
                "release.heading_deg", rel.get("heading_deg", 0.0), -360, 360, unit="deg"
            ),
        }
        release["airspeed"] = _number(
            "release.airspeed", rel.get("airspeed", 0.0), 0, 300, unit="m/s"
        )
        release["forward_travel_time"] = _number(
            "release.forward_travel_time", rel.get("forward_travel_time", 0.0), 0, 60, unit="s"
        )
        if release["ground_altitude"] >= release["altitude"]:
            raise _err(
                "release.ground_altitude",
                f"must be below release.altitude = {release['altitude']:g} m, "
                f"got {release['ground_altitude']:g}",
            )
        out["release"] = release
        if "target" in data:
            tgt = _table("target", data["target"])
            _check_keys("target", tgt, _TARGET, _TARGET)
            out["target"] = {
                "latitude": _number("target.latitude", tgt["latitude"], -90, 90, unit="deg"),
                "longitude": _number("target.longitude", tgt["longitude"], -180, 180, unit="deg"),
            }
        out["wind"] = self._wind(_table("wind", data.get("wind", {})), base_dir)
        self.profiles = self._profiles(out["wind"], release)
        self.profile = self.profiles[0] if "file" in out["wind"] else None
        out["atmosphere"] = self._atmosphere(_table("atmosphere", data.get("atmosphere", {})))
        if "turbulence" in data:
            out["turbulence"] = _turbulence(_table("turbulence", data["turbulence"]))
        # what the files held: a resumed run refuses a config or profile changed since
        out["digests"] = {"system": _digest(out["system"])}
        if "file" in out["wind"]:
            out["digests"]["wind"] = _digest(out["wind"]["file"])
        if "files" in out["wind"]:
            out["digests"]["wind_files"] = [_digest(f) for f in out["wind"]["files"]]
        out["random"] = _random(data.get("random", {}))
        self.data = out
        self.samples = out["samples"]
        self.seed = out["seed"]
        self.chunk_size = min(out["chunk_size"], self.samples)

    @staticmethod
    def _profiles(wind, release) -> list:
        """The `WindProfile` of ``wind.file``, or of each of ``wind.files``
        (an empty list without either), each checked to cover the descent
        unless ``outside = "hold"``."""
        from .readers import read_profile

        key = "file" if "file" in wind else "files" if "files" in wind else None
        if key is None:
            return []
        kw = {k: wind[k] for k in ("lat", "lon", "time") if k in wind}
        out = []
        for path in [wind["file"]] if key == "file" else wind["files"]:
            try:
                prof = read_profile(path, **kw)
                prof.to_table_wind(
                    release["altitude"], release["ground_altitude"], outside=wind["outside"]
                )
            except ValueError as exc:
                raise _err(f"wind.{key}", str(exc).splitlines()[0]) from None
            out.append(prof)
        return out

    def _atmosphere(self, atm) -> dict:
        """The canonical [atmosphere] table: where the density comes from."""
        _check_keys("atmosphere", atm, ("density",))
        density = atm.get("density", "standard")
        if density not in ("standard", "profile"):
            raise _err(
                "atmosphere.density", f'must be "standard" or "profile", got {show_value(density)}'
            )
        if density == "profile":
            from .profiles import profile_density

            if self.profile is None:
                raise _err(
                    "atmosphere.density",
                    '"profile" needs one wind.file with the air\'s density (the members of an '
                    "ensemble share one atmosphere)",
                )
            try:
                profile_density(self.profile)
            except ValueError as exc:
                raise _err("atmosphere.density", str(exc)) from None
        return {"density": density}

    def atmosphere(self):
        """`descend`'s `atmosphere`: the profile's density (`ProfileDensity`)
        where ``atmosphere.density = "profile"``, else None (the 1976 standard)."""
        if self.data["atmosphere"]["density"] != "profile":
            return None
        from .profiles import profile_density

        return profile_density(self.profile)

    @staticmethod
    def _wind(w, base_dir) -> dict:
        _check_keys("wind", w, _WIND)
        if "file" in w and ("speed" in w or "direction_deg" in w):
            raise _err(
                "wind.speed", "give a profile file or a uniform speed/direction_deg, not both"
            )
        out: dict = {}
        if "files" in w:
            if "file" in w or "speed" in w or "direction_deg" in w:
                raise _err("wind.files", "give an ensemble of profiles, or one file, or a speed")
            fs = w["files"]
            if not isinstance(fs, list) or not 2 <= len(fs) <= 10_000:
                raise _err(
                    "wind.files",
                    f"expected a list of 2 to 10000 profile paths, got {show_value(fs)}",
                )
            paths = []
            for f in fs:
                if not isinstance(f, str) or not f:
                    raise _err("wind.files", f"expected the path of a profile, got {show_value(f)}")
                path = f if os.path.isabs(f) else os.path.join(base_dir, f)
                if not os.path.isfile(path):
                    raise _err(
                        "wind.files", f"wind profile {f!r} does not exist (looked for at {path})"
                    )
                paths.append(os.path.abspath(path))
            out["files"] = paths
        if "file" in w:
            f = w["file"]
            if not isinstance(f, str) or not f:
                raise _err("wind.file", f"expected the path of a wind profile, got {show_value(f)}")
            path = f if os.path.isabs(f) else os.path.join(base_dir, f)
            if not os.path.isfile(path):
                raise _err("wind.file", f"wind profile {f!r} does not exist (looked for at {path})")
            out["file"] = os.path.abspath(path)
            for k in ("lat", "lon"):
                if k in w:
                    out[k] = _number(f"wind.{k}", w[k])
            if "time" in w:
                if not isinstance(w["time"], str):
                    raise _err(
                        "wind.time", f"expected a date and time string, got {show_value(w['time'])}"
                    )
                out["time"] = w["time"]
        elif ("lat" in w or "lon" in w or "time" in w) and "files" not in w:
            key = next(k for k in ("lat", "lon", "time") if k in w)
            raise _err(f"wind.{key}", "applies to a netCDF wind.file only")
        if "files" in w:
            for k in ("lat", "lon"):
                if k in w:
                    out[k] = _number(f"wind.{k}", w[k])
            if "time" in w:
                out["time"] = str(w["time"])
        if "speed" in w or "direction_deg" in w:
            for k in ("speed", "direction_deg"):
                if k not in w:
                    raise _err(
                        f"wind.{k}",
                        "missing required key (a uniform wind gives speed and direction_deg)",
                        line_key="wind",
                    )
            out["speed"] = _number("wind.speed", w["speed"], 0, 150, unit="m/s")
            out["direction_deg"] = _number(
                "wind.direction_deg", w["direction_deg"], 0, 360, unit="deg"
            )
        out["speed_scale"] = _number("wind.speed_scale", w.get("speed_scale", 1.0), 0, 10)
        outside = w.get("outside", "raise")
        if outside not in ("raise", "hold"):
            raise _err("wind.outside", f'must be "raise" or "hold", got {show_value(outside)}')
        out["outside"] = outside
        if "layer_std" in w or "layer_correlation" in w:
            out["layer_std"] = _number("wind.layer_std", w.get("layer_std", 0.0), 0, 50, unit="m/s")
            out["layer_correlation"] = _number(
                "wind.layer_correlation", w.get("layer_correlation", 300.0), 0, 1e5,
                lo_open=True, unit="m",
            )  # fmt: skip
        return out

    @classmethod
    def from_json(cls, text: str) -> DispersionSpec:
        """The spec of `to_json`'s text (a worker's copy of a run's spec);
        a ValueError where the config or wind file changed since."""
        data = json.loads(text)
        digests = data.pop("digests", {})
        spec = cls(data)
        if spec.data["digests"] != digests:
            changed = ", ".join(k for k in digests if spec.data["digests"].get(k) != digests[k])
            raise ValueError(f"the run's {changed} file changed since the run began")
        return spec

    # -- what the run needs ------------------------------------------------
    def to_json(self) -> str:
        """The canonical spec as JSON (a store records it; resume compares it)."""
        return json.dumps(self.data, sort_keys=True)

    def physical(self) -> dict:
        """The config's `System.from_physical` keyword arguments."""
        return self.config.physical()

    def draw(self, start: int = 0, stop: int | None = None) -> dict[str, np.ndarray]:
        """The random values of members start..stop-1: name -> array.

        Each variable has its own generator, seeded by the spec's seed and its
        name, and the whole sequence is drawn, so a member's values do not
        depend on the chunks nor on the other variables of the spec."""
        from scipy.stats import truncnorm

        stop = self.samples if stop is None else stop
        out = {}
        for name, d in self.data["random"].items():
            rng = np.random.default_rng([self.seed, zlib.crc32(name.encode())])
            kind = d["dist"]
            if kind == "choice":
                v = np.asarray(d["values"], float)[rng.integers(0, len(d["values"]), stop)]
            else:
                u = rng.random(stop)
                if kind == "uniform":
                    v = d["low"] + (d["high"] - d["low"]) * u
                elif kind == "loguniform":
                    lo, hi = math.log(d["low"]), math.log(d["high"])
                    v = np.exp(lo + (hi - lo) * u)
                else:  # normal, truncated at low/high where given
                    a = (d.get("low", -_INF) - d["mean"]) / d["std"]
                    b = (d.get("high", _INF) - d["mean"]) / d["std"]
                    # u in (0, 1): the inverse CDF never reaches an infinite tail
                    v = d["mean"] + d["std"] * truncnorm.ppf(u + 2.0**-54, a, b)
            out[name] = np.asarray(v[start:stop], dtype=float)
        return out


def load_dispersion(spec) -> DispersionSpec:
    """A `DispersionSpec` from a TOML file path or a dict (paths in a dict
    are relative to the current directory)."""
    if isinstance(spec, DispersionSpec):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        path = os.fspath(spec)
        if path == "" or not os.path.lexists(path):
            raise DispersionSpecError(path, 0, None, "dispersion spec does not exist")
        text, data = read_toml(path, what="dispersion spec", error=DispersionSpecError)
        with placed_in(path, text):
            return DispersionSpec(data, base_dir=os.path.dirname(path) or ".")
    if not isinstance(spec, Mapping):
        raise ValueError(f"a dispersion spec is a TOML path or a dict, got {type(spec).__name__}")
    return DispersionSpec(spec)
