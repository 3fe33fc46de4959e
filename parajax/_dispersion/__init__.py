"""The data and output layer of Monte Carlo descents: measured wind profiles
in (`profiles`, `readers`), landing statistics (`ellipses`), geodesy (`geo`)
and GIS files out (`export`), the spec of a Monte Carlo run (`spec`) and
the run itself (`run`, `plot`); docs/dispersion.md."""

from .carp import Carp, find_release, release_for
from .ellipses import Ellipse, LandingStats, Ring, fit_ring, landing_stats
from .export import Landings, landing_features, write_geojson, write_kml
from .geo import earth_axes, east_north, from_latlon, to_latlon
from .profiles import ProfileDensity, WindProfile, profile_density
from .readers import read_csv, read_netcdf, read_profile, read_wyoming
from .run import Dispersion, run_dispersion
from .spec import DispersionSpec, DispersionSpecError, load_dispersion

__all__ = [
    "WindProfile",
    "ProfileDensity",
    "profile_density",
    "read_wyoming",
    "read_csv",
    "read_netcdf",
    "read_profile",
    "Ellipse",
    "Ring",
    "LandingStats",
    "landing_stats",
    "fit_ring",
    "to_latlon",
    "from_latlon",
    "earth_axes",
    "east_north",
    "Landings",
    "landing_features",
    "write_geojson",
    "write_kml",
    "DispersionSpec",
    "DispersionSpecError",
    "load_dispersion",
    "Dispersion",
    "run_dispersion",
    "Carp",
    "find_release",
    "release_for",
]
