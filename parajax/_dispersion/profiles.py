"""A measured wind profile: wind against altitude above mean sea level, with
the air's temperature, pressure or density where the data has them, and its
conversion to the library's `TableWind` (docs/dispersion.md, "Wind profiles").

Directions are meteorological: the direction the wind blows FROM, in degrees
clockwise from north. The wind vector (east, north) is the direction the air
moves TOWARD: east = -speed sin(direction), north = -speed cos(direction).
Between levels the two components (not speed and direction, whose angle
wraps at 360) are interpolated linearly in altitude.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array
from numpy.typing import ArrayLike

from .._atmosphere import R_AIR
from .._wind.models import TableWind
from .geo import earth_axes

__all__ = ["WindProfile", "LIMITS", "check_column", "ProfileDensity", "profile_density"]

#: (lo, hi, unit) allowed for each quantity of a profile
LIMITS: dict[str, tuple[float, float, str]] = {
    "altitude": (-500.0, 50_000.0, "m"),
    "speed": (0.0, 150.0, "m/s"),
    "direction": (0.0, 360.0, "deg"),
    "temperature": (150.0, 350.0, "K"),
    "pressure": (0.0, 110_000.0, "Pa"),
    "air_density": (0.0, 2.0, "kg/m^3"),
}
#: quantities whose lower bound is excluded (a zero pressure or density has no gas)
_OPEN_LO = {"pressure", "air_density"}


def check_column(name: str, values: ArrayLike, quantity: str, where: str = "") -> np.ndarray:
    """`values` as a float array, or a one-line ValueError naming the column
    `name`, the allowed range of `quantity` (a key of `LIMITS`) and the first
    bad level; `where` (a file name) starts the message."""
    lo, hi, unit = LIMITS[quantity]
    v = np.array(values, dtype=float)  # a copy: the profile freezes its arrays
    pre = f"{where}: " if where else ""
    if v.ndim != 1:
        raise ValueError(f"{pre}{name} must be one value per level, got shape {v.shape}")
    ok = np.isfinite(v) & (v <= hi) & ((v > lo) if quantity in _OPEN_LO else (v >= lo))
    if not np.all(ok):
        i = int(np.flatnonzero(~ok)[0])
        lb = "(" if quantity in _OPEN_LO else "["
        raise ValueError(
            f"{pre}{name} must be in {lb}{lo:g}, {hi:g}] {unit}, got {v[i]:g} at level {i + 1}"
        )
    return v


@dataclasses.dataclass(frozen=True, eq=False)
class WindProfile:
    """Wind speed and direction against altitude, with optional thermodynamics.

    Attributes:
        altitude: altitudes above mean sea level, m, strictly increasing
            (-500 to 50 000 m, at least 2 levels).
        speed: wind speed, m/s (0 to 150).
        direction: the direction the wind blows from, deg clockwise from
            north (0 to 360).
        temperature: air temperature, K (150 to 350), or None.
        pressure: air pressure, Pa (0 to 110 000), or None.
        air_density: air density, kg/m^3 (0 to 2), or None.
        source: where the profile came from (a file name), for messages.
        dropped: levels of the source left out for a missing value.
        meta: what the source says about itself (station, latitude,
            longitude, time, grid point), plain Python values.
        labels: the source's column name of each attribute, so that a range
            error names the column of the file.

    Raises ValueError naming the column, its allowed range and the first bad
    level for a value outside it, and for altitudes that do not increase.
    """

    # given as anything numpy takes, stored as read-only float arrays
    altitude: ArrayLike
    speed: ArrayLike
    direction: ArrayLike
    temperature: ArrayLike | None = None
    pressure: ArrayLike | None = None
    air_density: ArrayLike | None = None
    source: str = ""
    dropped: int = 0
    meta: Mapping = dataclasses.field(default_factory=dict)
    labels: Mapping = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        label = lambda k: self.labels.get(k, k)
        n = None
        for key in ("altitude", "speed", "direction", "temperature", "pressure", "air_density"):
            value = getattr(self, key)
            if value is None:
                continue
            v = check_column(label(key), value, key, self.source)
            if n is not None and v.size != n:
                raise ValueError(
                    f"{self._pre()}{label(key)} has {v.size} levels, {label('altitude')} has {n}"
                )
            n = v.size
            v.setflags(write=False)
            object.__setattr__(self, key, v)
        if n < 2:
            raise ValueError(f"{self._pre()}a wind profile needs at least 2 levels, got {n}")
        steps = np.diff(self.altitude)
        if np.any(steps <= 0):
            i = int(np.flatnonzero(steps <= 0)[0])
            raise ValueError(
                f"{self._pre()}{label('altitude')} must increase strictly, got "
                f"{self.altitude[i + 1]:g} m at level {i + 2} after {self.altitude[i]:g} m"
            )
        object.__setattr__(self, "meta", dict(self.meta))
        object.__setattr__(self, "labels", dict(self.labels))

    def _pre(self) -> str:
        return f"{self.source}: " if self.source else ""

    @classmethod
    def from_components(
        cls, altitude: ArrayLike, east: ArrayLike, north: ArrayLike, **kwargs
    ) -> WindProfile:
        """A profile from the wind vector (east, north), m/s, toward which the
        air moves; `kwargs` are the other attributes."""
        east = np.asarray(east, dtype=float)
        north = np.asarray(north, dtype=float)
        speed = np.hypot(east, north)
        direction = np.degrees(np.arctan2(-east, -north)) % 360.0
        return cls(altitude, speed, direction, **kwargs)

    @property
    def east(self) -> np.ndarray:
        """The eastward component of the wind at the levels, m/s."""
        return -self.speed * np.sin(np.radians(self.direction))

    @property
    def north(self) -> np.ndarray:
        """The northward component of the wind at the levels, m/s."""
        return -self.speed * np.cos(np.radians(self.direction))

    @property
    def span(self) -> tuple[float, float]:
        """(lowest, highest) altitude of the profile, m."""
        return float(self.altitude[0]), float(self.altitude[-1])

    def _heights(self, h: ArrayLike, outside: str) -> np.ndarray:
        if outside not in ("raise", "hold"):
            raise ValueError(f'outside must be "raise" or "hold", got {outside!r}')
        h = np.asarray(h, dtype=float)
        if not np.all(np.isfinite(h)):
            raise ValueError("altitude must be finite")
        lo, hi = self.span
        if outside == "raise" and (np.any(h < lo) or np.any(h > hi)):
            bad = h[(h < lo) | (h > hi)].ravel()[0]
            raise ValueError(
                f"{self._pre()}altitude {bad:g} m is outside the profile's range "
                f'[{lo:g}, {hi:g}] m; pass outside="hold" to hold the end values'
            )
        return h

    def east_north(self, h: ArrayLike, outside: str = "raise") -> tuple[np.ndarray, np.ndarray]:
        """The wind vector (east, north) the air moves toward at altitude h (m
        above MSL), m/s, each component linear in altitude between levels.

        Outside the profile's range: `outside="raise"` (the default) refuses
        with a ValueError naming the altitude and the range; "hold" holds
        the end values (as `TableWind` does).
        """
        h = self._heights(h, outside)
        e = np.asarray(np.interp(h, self.altitude, self.east))
        return e, np.asarray(np.interp(h, self.altitude, self.north))

    def level_density(self) -> np.ndarray | None:
        """The air density at the levels, kg/m^3: `air_density` where given,
        else p / (R T) (the ideal gas law, R of the 1976 standard), else None."""
        if self.air_density is not None:
            return self.air_density
        if self.temperature is not None and self.pressure is not None:
            return self.pressure / (R_AIR * self.temperature)
        return None

    def density(self, h: ArrayLike, outside: str = "raise") -> np.ndarray | None:
        """The air density at altitude h (m above MSL), kg/m^3, or None when
        the profile has neither a density nor temperature and pressure.

        Between levels log(density) is linear in altitude (exact for an
        isothermal layer, where density falls exponentially); `outside` as
        for `east_north`.
        """
        rho = self.level_density()
        if rho is None:
            return None
        h = self._heights(h, outside)
        return np.asarray(np.exp(np.interp(h, self.altitude, np.log(rho))))

    def to_table_wind(
        self, altitude0: float, to_altitude: float = 0.0, outside: str = "raise"
    ) -> TableWind:
        """The profile as a `TableWind` in SI for `parajax.descend` from
        `altitude0` down to `to_altitude` (both m above MSL, the datum of
        `descend`'s altitudes).

        The table's heights are the profile's altitudes above MSL and its
        `altitude0` the release altitude, so that h = altitude0 - z1 is the
        altitude of a point. The earth axes are north-east-down: wind_x
        (x1) is the northward and wind_y (y1) the eastward component.

        `outside="raise"` refuses a descent that leaves the profile's range;
        "hold" lets `TableWind` hold the end values there.
        """
        if outside not in ("raise", "hold"):
            raise ValueError(f'outside must be "raise" or "hold", got {outside!r}')
        a0, a1 = float(altitude0), float(to_altitude)
        for name, a in (("altitude0", a0), ("to_altitude", a1)):
            if not math.isfinite(a):
                raise ValueError(f"{name} must be finite, got {a}")
        if a1 >= a0:
            raise ValueError(f"to_altitude must be below altitude0 = {a0:g} m, got {a1:g}")
        lo, hi = self.span
        if outside == "raise" and (a1 < lo or a0 > hi):
            raise ValueError(
                f"{self._pre()}the descent from {a0:g} m to {a1:g} m leaves the profile's "
                f'range [{lo:g}, {hi:g}] m; pass outside="hold" to hold the end values'
            )
        wind_x, wind_y = earth_axes(self.east, self.north)
        return TableWind(self.altitude, wind_x, wind_y, a0)

    def to_dict(self) -> dict:
        """The levels as plain lists (None for an absent quantity), with source and meta."""
        out: dict = {"source": self.source, "dropped": self.dropped, "meta": dict(self.meta)}
        for key in ("altitude", "speed", "direction", "temperature", "pressure", "air_density"):
            v = getattr(self, key)
            out[key] = None if v is None else v.tolist()
        return out


class ProfileDensity(eqx.Module):
    """The air density of a profile as `descend`'s `atmosphere`: a traceable
    function of altitude (m above MSL) -> kg/m^3.

    log(density) is linear in altitude between levels (as
    `WindProfile.density`); outside the levels the 1976 standard atmosphere's
    shape continues from the end level, scaled to meet it there.
    """

    altitude: Array
    log_density: Array

    def __call__(self, h):
        from .._atmosphere import density_jnp

        h = jnp.asarray(h, dtype=float)
        alt, lr = self.altitude, self.log_density
        inside = jnp.exp(jnp.interp(h, alt, lr))
        end = jnp.where(h < alt[0], alt[0], alt[-1])
        end_log = jnp.where(h < alt[0], lr[0], lr[-1])
        outside = density_jnp(h) * jnp.exp(end_log) / density_jnp(end)
        return jnp.where((h >= alt[0]) & (h <= alt[-1]), inside, outside)


def profile_density(profile: WindProfile) -> ProfileDensity:
    """The `ProfileDensity` of a profile; a one-line ValueError where it has
    neither an air density nor temperature and pressure."""
    rho = profile.level_density()
    if rho is None:
        raise ValueError(
            f"{profile._pre()}the profile has no air density: it needs an air_density "
            "column, or temperature and pressure"
        )
    return ProfileDensity(jnp.asarray(profile.altitude, float), jnp.asarray(np.log(rho), float))
