"""The computed air release point (CARP): where to release so that the
mean landing point is the target (docs/dispersion.md, "The release point").

The dynamics are on a flat earth and the wind depends on altitude alone,
so a member's flown displacement does not depend on where it is released:
moving the release point moves every landing by the same metres. The mean
displacement D of one dispersion therefore gives the release point
outright, as the point P with P + D = target; only the geodesy (D is in
local metres about P) needs an iteration, without another descent. A final
dispersion from P checks it and gives the miss distance.

The release heading (the glide's azimuth at release) does change the
displacement. With ``heading=True`` it is chosen so that the carrier, on
that heading, flies over the target after the release: the azimuth of
D(psi) is psi. The fixed-point step psi <- azimuth(D(psi)) contracts
towards the downwind run-in, by G / (G + |W T|) a step (the glide G against
the drift W T); from the second step on the secant through the last two
steps replaces it where its slope is that of a contraction. Each step is
one dispersion.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os

import numpy as np

from .geo import from_latlon, to_latlon
from .run import run_dispersion
from .spec import DispersionSpec, load_dispersion

__all__ = ["Carp", "find_release", "release_for"]

#: the geodesic iteration's tolerance on the landing, m
_GEODESY_TOL = 1e-4


def release_for(target: tuple[float, float], D: tuple[float, float]) -> tuple[float, float]:
    """The release point (lat, lon) whose point D (east, north; m, local
    metres about it, as `to_latlon`) is the target (lat, lon).

    A fixed-point iteration on the geodesic direct and inverse problems,
    to 0.1 mm: each step moves the release by the metres the landing
    misses by."""
    lat_t, lon_t = target
    de, dn = float(D[0]), float(D[1])
    lat, lon = (float(x) for x in to_latlon(lat_t, lon_t, -de, -dn))
    for _ in range(50):
        la, lo = to_latlon(lat, lon, de, dn)
        e, n = from_latlon(float(la), float(lo), lat_t, lon_t)
        if math.hypot(float(e), float(n)) < _GEODESY_TOL:
            break
        lat, lon = (float(x) for x in to_latlon(lat, lon, float(e), float(n)))
    return lat, lon


@dataclasses.dataclass
class Carp:
    """The result of `find_release`.

    Attributes:
        latitude, longitude: the release point, deg (WGS-84).
        heading_deg: the release heading, deg clockwise from north.
        miss_m: distance of the check run's mean landing from the target, m.
        miss_east_north: (east, north) of the mean landing from the target, m.
        displacement: the mean displacement (east, north) the release point
            was found from, m.
        steps: one dict per dispersion flown (its heading, displacement and
            the track's miss of the target), the check run last.
        descents: the member descents flown in all.
        converged: whether the heading met its tolerance (True without one).
        reason: why not, where it did not.
        dispersion: the check run (a `Dispersion`).
    """

    latitude: float
    longitude: float
    heading_deg: float
    miss_m: float
    miss_east_north: tuple[float, float]
    displacement: tuple[float, float]
    steps: list
    descents: int
    converged: bool
    reason: str
    dispersion: object

    def summary(self) -> dict:
        """Plain JSON values (without the check run's dataset)."""
        out = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name != "dispersion"
        }
        out["miss_east_north"] = list(self.miss_east_north)
        out["displacement"] = list(self.displacement)
        out["check_run"] = self.dispersion.summary()
        return out

    def describe(self) -> str:
        """The one-screen text summary."""
        lines = [
            f"release point: {self.latitude:.7f}, {self.longitude:.7f} on heading "
            f"{self.heading_deg:.2f} deg",
            f"  mean landing {self.miss_m:.3g} m from the target "
            f"({self.miss_east_north[0]:.3g} m east, {self.miss_east_north[1]:.3g} m north)",
            f"  found from the mean displacement {self.displacement[0]:.1f} m east, "
            f"{self.displacement[1]:.1f} m north; {len(self.steps)} dispersion(s), "
            f"{self.descents} descents",
        ]
        if not self.converged:
            lines.append(f"  heading not converged: {self.reason}")
        return "\n".join(lines)


def _with_release(spec: DispersionSpec, **release) -> DispersionSpec:
    data = json.loads(spec.to_json())
    data.pop("digests")
    data["release"].update(release)
    return DispersionSpec(data)


def _mean_displacement(r) -> tuple[float, float]:
    if r.stats is None:
        raise ValueError(
            f"only {int(np.asarray(r.dataset['landed']).sum())} member(s) landed: "
            "too few for a mean landing point (give a longer max_time)"
        )
    return float(r.stats.mean[0]), float(r.stats.mean[1])


def _wrap(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0


def find_release(
    spec,
    out: str | os.PathLike,
    *,
    heading: bool = False,
    heading_tol_m: float = 1.0,
    max_steps: int = 12,
    progress: bool | None = None,
) -> Carp:
    """The release point that puts the mean landing point on the spec's target.

    Arguments:
        spec: a dispersion spec with a ``[target]`` (a path, dict or spec).
        out: a directory: each dispersion flown is a run directory in it
            (``step-NN``, and ``release`` for the check), so a rerun resumes.
        heading: also choose the release heading, so that the carrier flies
            over the target after the release (the mean displacement points
            along the heading); else the spec's heading is kept.
        heading_tol_m: the target's largest distance from the carrier's
            track, m, at which the heading counts as found.
        max_steps: the most dispersions the heading may take.
        progress: bars over each dispersion's chunks (default: on a terminal).

    Returns:
        a `Carp`: the release point, the check run's miss distance and the
        descents it took.
    """
    spec = load_dispersion(spec)
    if "target" not in spec.data:
        raise ValueError("target: the release point needs a [target] (latitude, longitude)")
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    if not (math.isfinite(heading_tol_m) and heading_tol_m > 0):
        raise ValueError(f"heading_tol_m must be > 0 m, got {heading_tol_m!r}")
    rand = spec.data["random"].get("heading_deg")
    if heading and rand is not None and rand["dist"] != "normal":
        raise ValueError(
            "heading: random.heading_deg draws the glide's azimuth over a range, so the "
            "release heading does not set it; fix it (or draw it normal about 0) to choose it"
        )
    out = os.fspath(out)
    os.makedirs(out, exist_ok=True)
    tgt = spec.data["target"]
    target = (tgt["latitude"], tgt["longitude"])
    psi = spec.data["release"]["heading_deg"]
    steps, descents = [], 0
    converged, reason = True, ""
    for k in range(max_steps if heading else 1):
        run = _with_release(spec, heading_deg=psi)
        r = run_dispersion(
            run, os.path.join(out, f"step-{k:02d}"), progress=progress, outputs=False
        )
        descents += spec.samples
        D = _mean_displacement(r)
        az = math.degrees(math.atan2(D[0], D[1]))
        off = math.hypot(*D) * math.sin(math.radians(_wrap(az - psi)))
        steps.append({"heading_deg": psi, "displacement": list(D), "track_miss_m": off,
                      "gap_deg": _wrap(az - psi)})  # fmt: skip
        if not heading or abs(off) < heading_tol_m:
            break
        f = _wrap(az - psi)
        nxt = psi + f  # the fixed point's step
        if len(steps) >= 2:
            # the secant through the last two steps, where it is sane
            p0, f0 = steps[-2]["heading_deg"], steps[-2]["gap_deg"]
            slope = (f - f0) / _wrap(psi - p0) if _wrap(psi - p0) else 0.0
            if -2.0 < slope < -1e-3:
                nxt = psi - f / slope
        psi = nxt % 360.0
    else:
        converged = False
        reason = (
            f"after {max_steps} dispersions the target is {abs(off):.3g} m off the "
            f"carrier's track (tolerance {heading_tol_m:g} m)"
        )
    lat, lon = release_for(target, D)
    check = run_dispersion(
        _with_release(spec, latitude=lat, longitude=lon, heading_deg=psi),
        os.path.join(out, "release"),
        progress=progress,
    )
    descents += spec.samples
    if check.stats is None:
        raise ValueError("the check run from the release point has too few landings")
    la, lo = to_latlon(lat, lon, *check.stats.mean)
    me, mn = from_latlon(target[0], target[1], float(la), float(lo))
    steps.append({"heading_deg": psi, "displacement": list(_mean_displacement(check)),
                  "check": True})  # fmt: skip
    result = Carp(
        latitude=lat,
        longitude=lon,
        heading_deg=psi,
        miss_m=float(math.hypot(me, mn)),
        miss_east_north=(float(me), float(mn)),
        displacement=D,
        steps=steps,
        descents=descents,
        converged=converged,
        reason=reason,
        dispersion=check,
    )
    from .._json import jsonable

    tmp = os.path.join(out, "carp.json.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(jsonable(result.summary()), f, indent=1)
    os.replace(tmp, os.path.join(out, "carp.json"))
    return result
