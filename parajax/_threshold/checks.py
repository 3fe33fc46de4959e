"""Argument checks shared by the threshold search, its gradient and the
minimal seed: directions, modes, components and the search options
(docs/sweeps.md)."""

from __future__ import annotations

import math

import numpy as np

COMPONENTS = ("pitch", "lateral", "p", "q")
MODES = {"pitch": 1, "coning": 2}  # mode -> target Motion code

# the defaults of `find_threshold` that the minimal seed's own solves share
SOLVE_DEFAULTS = {
    "n_scan": 20,
    "n_late": 61,
    "rtol": 1e-8,
    "atol": 1e-10,
    "max_steps": 200_000,
    "max_t1": None,
}


def parse_direction(direction) -> np.ndarray:
    """A unit 4-vector over (pitch, lateral, p, q) from a name ("pitch",
    "-pitch", "lateral", ...), a dict {"pitch": -1, "lateral": 0.2} or a
    sequence of 4 numbers."""
    if isinstance(direction, str):
        name = direction.strip()
        sign = -1.0 if name.startswith("-") else 1.0
        name = name.lstrip("+-")
        if name not in COMPONENTS:
            raise ValueError(
                f"direction {direction!r}: unknown component; use one of {', '.join(COMPONENTS)} "
                "(optionally signed, e.g. -pitch), a dict or 4 numbers"
            )
        v = np.zeros(4)
        v[COMPONENTS.index(name)] = sign
        return v
    if isinstance(direction, dict):
        bad = sorted(set(direction) - set(COMPONENTS))
        if bad:
            raise ValueError(f"direction: unknown component(s) {bad}; allowed {list(COMPONENTS)}")
        v = np.array([float(direction.get(c, 0.0)) for c in COMPONENTS])
    else:
        v = np.asarray(direction, dtype=float).reshape(-1)
        if v.shape != (4,):
            raise ValueError(f"direction must have 4 components {COMPONENTS}, got shape {v.shape}")
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n == 0:
        raise ValueError(f"direction must be a finite non-zero vector, got {v}")
    return v / n


def check_mode(mode) -> int:
    """The target Motion code of `mode` ("pitch" or "coning")."""
    if mode not in MODES:
        raise ValueError(f"mode must be 'pitch' or 'coning', got {mode!r}")
    return MODES[mode]


def check_components(components) -> list[int]:
    """Indices into COMPONENTS of 2+ distinct component names."""
    comps = list(components)
    bad = [c for c in comps if c not in COMPONENTS]
    if bad or len(comps) < 2 or len(set(comps)) != len(comps):
        raise ValueError(
            f"components must be 2+ distinct names from {list(COMPONENTS)}, got {components!r}"
        )
    return [COMPONENTS.index(c) for c in comps]


def search_opts(
    t1, max_deg, horizon, xtol_deg, n_scan, n_late, rtol, atol, max_steps, max_t1=None, **more
) -> dict:
    """Validate the search arguments shared by the threshold functions and
    return the solve options (ValueError names the bad argument)."""
    checks = [("t1", t1), ("max_deg", max_deg), ("horizon", horizon), ("xtol_deg", xtol_deg)]
    for name, val in checks + list(more.items()):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be a positive number, got {val!r}")
    if max_t1 is not None and not (
        isinstance(max_t1, (int, float)) and math.isfinite(max_t1) and max_t1 >= t1
    ):
        raise ValueError(f"max_t1 must be a number >= t1 = {t1:g}, got {max_t1!r}")
    if max_deg > 180:
        raise ValueError(f"max_deg must be <= 180, got {max_deg}")
    if int(n_scan) < 2:
        raise ValueError(f"n_scan must be >= 2, got {n_scan}")
    if int(n_late) < 2:
        raise ValueError(f"n_late must be >= 2, got {n_late}")
    return {
        "t1": float(t1),
        "n_late": int(n_late),
        # save points of a classification's late window (`with_system`)
        "n_classify": int(n_late),
        "rtol": rtol,
        "atol": atol,
        "max_steps": int(max_steps),
        "max_t1": None if max_t1 is None else float(max_t1),
    }


def with_system(opts: dict, system) -> dict:
    """`opts` with the classification's late window sampled finely enough
    for `system`'s fastest linear oscillation (`late_samples`; the F_T
    functional keeps `n_late`)."""
    from .._horizon import late_samples

    return {**opts, "n_classify": late_samples(system, opts["t1"], opts["n_late"])}
