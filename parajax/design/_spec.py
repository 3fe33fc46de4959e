"""The design spec loader: a TOML file -> (`Problem`, objective, optimiser options).

The tables and keys are documented in docs/design.md, "The spec file"; the
CLI `parajax design SPEC.toml` is a thin layer over `load_spec`.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import optax
import tomllib

from .._aero import PolynomialAero
from .._files import InputFileError, parse_toml, read_input_text
from .._toml import Interval, NotANumber, finite_number, key_message
from ._common import show_value
from ._limits import MAX_SEED, MAX_STARTS, MAX_STEPS, check_optimizer_size
from ._objectives import OBJECTIVES, Weighted, has_threshold, objective_from_spec
from ._porosity import FixedCoefficients, PorosityTable
from ._problem import Problem


class DesignSpecError(ValueError):
    """A design spec that cannot be used. ``str(err)`` is one line naming the path and key."""


_TABLES = {
    "canopy": {"mass", "diameter"},
    "payload": {"mass"},
    "lines": {"mass_per_length"},
    "atmosphere": {"density", "g"},
    "design": {"line_length", "slenderness", "porosity"},
    "constraints": {"V0_min", "V0_max"},
    "aero": {"C_T0", "alpha0_deg", "C_Na", "C_Ta", "porosity_table"},
    "objective": None,  # names checked against OBJECTIVES
    "optimizer": {"name", "learning_rate", "steps", "starts", "seed", "penalty", "outer"},
}
_TOP = {"name", "description"}
_OPTIMIZERS = ("adam", "sgd", "adabelief")


def _num(spec_path, key, v, *, lo=None, lo_open=False):
    try:
        x = finite_number(v)
    except NotANumber as exc:
        if exc.reason == "type":
            msg = f"expected a number, got {show_value(v)}"
        elif exc.reason == "overflow":
            msg = f"must be finite, got {show_value(v)}"
        else:
            msg = f"must be finite, got {float(v)}"
        raise DesignSpecError(key_message(spec_path, 0, key, msg)) from None
    if lo is not None and not Interval(lo=lo, lo_open=lo_open).ok(x):
        rel = ">" if lo_open else ">="
        raise DesignSpecError(key_message(spec_path, 0, key, f"must be {rel} {lo:g}, got {x:g}"))
    return x


def _pair(spec_path, key, v):
    if not isinstance(v, list) or len(v) != 2:
        raise DesignSpecError(f"{spec_path}: key '{key}': expected [min, max], got {show_value(v)}")
    return tuple(_num(spec_path, key, x) for x in v)


def _numlist(spec_path, key, v):
    if not isinstance(v, list) or len(v) < 2:
        raise DesignSpecError(
            f"{spec_path}: key '{key}': expected a list of >= 2 numbers, got {show_value(v)}"
        )
    return [_num(spec_path, key, x) for x in v]


def load_spec(path: str | os.PathLike) -> tuple[Problem, Weighted, dict[str, Any]]:
    """Read a design spec (TOML) into a problem, an objective and optimiser options.

    The tables and keys are those of `parajax design SPEC.toml`
    (docs/design.md, "The spec file"); see `parajax/examples/design_*.toml`.

    Arguments:
        path: the spec file: a regular file of at most 4 MiB (checked before
            reading).

    Returns:
        `(problem, objective, options)`: a `Problem`, a `Weighted` objective,
        and the keyword arguments of `optimize` that the spec sets (`steps`,
        `starts`, `seed`, `outer`, `learning_rate`, `penalty`, and `optimizer`
        for an optimiser other than Adam), so that
        ``optimize(problem, objective, **options)`` runs the study.

    Raises:
        DesignSpecError: (a ValueError) with a one-line message that starts
            with the path and names the table or key and its allowed values.

    Example:
        >>> problem, objective, options = load_spec("parajax/examples/design_margin.toml")
        >>> result = optimize(problem, objective, **options)
    """
    path = os.fspath(path)
    try:
        # a regular file under the size cap, checked before reading
        doc = parse_toml(read_input_text(path, what="design spec"), path=path, what="design spec")
    except InputFileError as exc:
        raise DesignSpecError(str(exc)) from None
    except tomllib.TOMLDecodeError as exc:
        raise DesignSpecError(f"{path}: TOML syntax error: {exc}") from None
    for key, val in doc.items():
        if key in _TOP:
            continue
        if key not in _TABLES:
            raise DesignSpecError(
                f"{path}: unknown table '{key}'; allowed: {', '.join(sorted(_TABLES))}"
            )
        if not isinstance(val, dict):
            raise DesignSpecError(f"{path}: '{key}' must be a table")
        allowed = _TABLES[key]
        if allowed is not None:
            for sub in val:
                if sub not in allowed:
                    raise DesignSpecError(
                        f"{path}: key '{key}.{sub}': unknown key; allowed: "
                        + ", ".join(sorted(allowed))
                    )
    for need in ("canopy", "payload", "design"):
        if need not in doc:
            raise DesignSpecError(f"{path}: missing table [{need}]")
    canopy, payload = doc["canopy"], doc["payload"]
    for tname, tab, key in (
        ("canopy", canopy, "mass"),
        ("canopy", canopy, "diameter"),
        ("payload", payload, "mass"),
    ):
        if key not in tab:
            raise DesignSpecError(f"{path}: key '{tname}.{key}': missing required key")
    design = doc["design"]
    kw = {
        "canopy_mass": _num(path, "canopy.mass", canopy["mass"], lo=0.0),
        "diameter": _num(path, "canopy.diameter", canopy["diameter"], lo=0.0, lo_open=True),
        "payload_mass": _num(path, "payload.mass", payload["mass"], lo=0.0, lo_open=True),
    }
    lines = doc.get("lines", {})
    if "mass_per_length" in lines:
        kw["line_mass_per_length"] = _num(
            path, "lines.mass_per_length", lines["mass_per_length"], lo=0.0
        )
    atm = doc.get("atmosphere", {})
    if "density" in atm:
        kw["density"] = _num(path, "atmosphere.density", atm["density"], lo=0.0, lo_open=True)
    if "g" in atm:
        kw["g"] = _num(path, "atmosphere.g", atm["g"], lo=0.0, lo_open=True)
    if ("line_length" in design) == ("slenderness" in design):
        raise DesignSpecError(
            f"{path}: table [design]: give exactly one of line_length = [min, max] (m) or "
            "slenderness = [min, max] (D0/L)"
        )
    for key in ("line_length", "slenderness"):
        if key in design:
            kw[key] = _pair(path, f"design.{key}", design[key])
    if "porosity" in design:
        kw["porosity"] = _pair(path, "design.porosity", design["porosity"])
    cons = doc.get("constraints", {})
    for key in ("V0_min", "V0_max"):
        if key in cons:
            kw[key] = _num(path, f"constraints.{key}", cons[key], lo=0.0, lo_open=True)
    aero = doc.get("aero", {})
    if "porosity_table" in aero:
        extra = set(aero) - {"porosity_table"}
        if extra:
            raise DesignSpecError(
                f"{path}: key 'aero.{sorted(extra)[0]}': give either fixed coefficients or "
                "[aero.porosity_table], not both"
            )
        tab = aero["porosity_table"]
        if not isinstance(tab, dict):
            raise DesignSpecError(
                f"{path}: 'aero.porosity_table' must be a table, got {show_value(tab)}"
            )
        cols = ("porosity", "C_T0", "alpha0_deg", "C_Na", "C_Ta")
        for c in tab:
            if c not in cols:
                raise DesignSpecError(
                    f"{path}: key 'aero.porosity_table.{c}': unknown key; allowed: "
                    + ", ".join(cols)
                )
        vals = {}
        for c in cols:
            if c not in tab:
                raise DesignSpecError(
                    f"{path}: key 'aero.porosity_table.{c}': missing required key"
                )
            vals[c] = _numlist(path, f"aero.porosity_table.{c}", tab[c])
        try:
            model = PorosityTable(
                vals["porosity"],
                vals["C_T0"],
                np.radians(vals["alpha0_deg"]),
                vals["C_Na"],
                vals["C_Ta"],
            )
        except ValueError as exc:
            msg = str(exc).splitlines()[0]
            raise DesignSpecError(f"{path}: table [aero.porosity_table]: {msg}") from None
    else:
        C_T0 = _num(path, "aero.C_T0", aero.get("C_T0", 0.7), lo=0.0, lo_open=True)
        a0 = _num(path, "aero.alpha0_deg", aero.get("alpha0_deg", 25.0))
        if not 0.0 < a0 < 90.0:
            raise DesignSpecError(f"{path}: key 'aero.alpha0_deg': must be in (0, 90), got {a0:g}")
        C_Na = _num(path, "aero.C_Na", aero.get("C_Na", 0.552))
        C_Ta = _num(path, "aero.C_Ta", aero.get("C_Ta", -0.1))
        try:
            model = FixedCoefficients(C_T0, PolynomialAero(math.radians(a0), C_Na, C_Ta))
        except ValueError as exc:
            raise DesignSpecError(f"{path}: table [aero]: {str(exc).splitlines()[0]}") from None
    kw["aero"] = model
    try:
        problem = Problem(**kw)
    except ValueError as exc:
        raise DesignSpecError(f"{path}: {str(exc).splitlines()[0]}") from None
    obj_spec = doc.get("objective", {"margin": 1.0})
    for name in obj_spec:
        if name not in OBJECTIVES and name != "pitch_threshold":
            raise DesignSpecError(
                f"{path}: key 'objective.{name}': unknown objective; allowed: "
                + ", ".join(OBJECTIVES)
            )
    try:
        objective = objective_from_spec(obj_spec)
    except ValueError as exc:
        raise DesignSpecError(f"{path}: table [objective]: {str(exc).splitlines()[0]}") from None
    opt = doc.get("optimizer", {})
    options = {}
    for key, lo, hi in (
        ("steps", 1, MAX_STEPS),
        ("starts", 1, MAX_STARTS),
        ("seed", 0, MAX_SEED),
        ("outer", 1, MAX_STEPS),
    ):
        if key in opt:
            v = opt[key]
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise DesignSpecError(
                    f"{path}: key 'optimizer.{key}': expected an integer in [{lo}, {hi}], "
                    f"got {show_value(v)}"
                )
            options[key] = int(v)
    for key in ("learning_rate", "penalty"):
        if key in opt:
            options[key] = _num(path, f"optimizer.{key}", opt[key], lo=0.0, lo_open=True)
    name = opt.get("name", "adam")
    if not isinstance(name, str) or name not in _OPTIMIZERS:
        raise DesignSpecError(
            f"{path}: key 'optimizer.name': must be one of {', '.join(_OPTIMIZERS)}, "
            f"got {show_value(name)}"
        )
    # the same defaults as `optimize`: 30 steps decaying to 1e-2 with a
    # PitchThreshold term (host loop), else 1000 steps decaying to 1e-4
    host = has_threshold(objective)
    steps = options.get("steps", 30 if host else 1000)
    # sizes from the spec, refused before anything is allocated
    try:
        check_optimizer_size(
            options.get("starts", 4 if host else 8),
            steps,
            options.get("outer", 10),
            options.get("seed", 0),
        )
    except ValueError as exc:
        raise DesignSpecError(f"{path}: table [optimizer]: {exc}") from None
    if name != "adam":
        lr = options.get("learning_rate", 0.05)
        sched = optax.exponential_decay(
            lr, transition_steps=steps, decay_rate=1e-2 if host else 1e-4
        )
        options["optimizer"] = getattr(optax, name)(sched)
    return problem, objective, options
