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

from .._aero import PolynomialAero
from .._config import SCHEMA as CONFIG_SCHEMA
from .._config import standard_atmosphere_density
from .._config_data import ConfigData, read_system
from .._hardware import canopy_type
from .._toml import (
    Interval,
    NotANumber,
    finite_number,
    placed_in,
    read_toml,
    show_value,
    suggest,
)
from ._common import DesignSpecError, spec_error
from ._limits import MAX_SEED, MAX_STARTS, MAX_STEPS, check_optimizer_size
from ._objectives import OBJECTIVES, Weighted, has_threshold, objective_from_spec
from ._porosity import FixedCoefficients, PorosityTable
from ._problem import Problem
from ._variables import BY_KEY, VARIABLES

_TABLES = {
    "canopy": {"mass", "diameter"},
    "payload": {"mass"},
    "lines": {"mass_per_length"},
    "atmosphere": {"altitude", "density", "g"},
    "design": {"line_length", "slenderness", "porosity"},
    "constraints": {"V0_min", "V0_max"},
    "aero": {"C_T0", "alpha0_deg", "C_Na", "C_Ta", "porosity_table"},
    "objective": None,  # names checked against OBJECTIVES
    "optimizer": {"name", "learning_rate", "steps", "starts", "seed", "penalty", "outer"},
}
_TOP = {"name", "description"}
#: the tables of a spec that names a config: the config describes the
#: parachute, the spec its line mass and the design (docs/design.md)
_WITH_CONFIG = ("lines", "design", "constraints", "objective", "optimizer")
_OPTIMIZERS = ("adam", "sgd", "adabelief")


def _num(key, v, *, lo=None, lo_open=False):
    try:
        x = finite_number(v)
    except NotANumber as exc:
        if exc.reason == "type":
            raise spec_error(key, f"expected a number, got {show_value(v)}") from None
        raise spec_error(key, f"must be finite, got {show_value(v)}") from None
    if lo is not None and not Interval(lo=lo, lo_open=lo_open).ok(x):
        rel = ">" if lo_open else ">="
        raise spec_error(key, f"must be {rel} {lo:g}, got {x:g}")
    return x


def _numlist(key, v):
    if not isinstance(v, list) or len(v) < 2:
        raise spec_error(key, f"expected a list of >= 2 numbers, got {show_value(v)}")
    return [_num(key, x) for x in v]


#: keys of a config that the design varies: where their bounds go
_DESIGNED = {
    "canopy.porosity": "design.porosity = [min, max]",
    "lines.length": "design.line_length = [min, max] (m)",
}


def _check_keys(where: str, table: dict, allowed) -> None:
    for sub in table:
        if f"{where}.{sub}" in _DESIGNED:
            raise spec_error(
                f"{where}.{sub}",
                f"the design varies it: give its bounds as {_DESIGNED[f'{where}.{sub}']}",
            )
        if sub not in allowed:
            raise spec_error(f"{where}.{sub}", "unknown key" + suggest(str(sub), sorted(allowed)))


def _first_line(exc: Exception) -> str:
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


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
        DesignSpecError: (a ValueError) with a one-line message
            ``FILE:LINE: key 'table.key': message``: the line of the key (of
            its table for a missing key), and its allowed values.

    Example:
        >>> problem, objective, options = load_spec("parajax/examples/design_margin.toml")
        >>> result = optimize(problem, objective, **options)
    """
    path = os.fspath(path)
    # a regular file under the size cap, checked before reading
    text, doc = read_toml(path, what="design spec", error=DesignSpecError)
    with placed_in(path, text):
        return _from_doc(doc, os.path.dirname(path))


def _from_doc(doc: dict, base_dir: str = ".") -> tuple[Problem, Weighted, dict[str, Any]]:
    """`load_spec` of the parsed document; errors are `DesignSpecError` not yet placed."""
    if "system" in doc:
        return _with_config(doc, base_dir)
    lines = doc.get("lines")
    if "design" not in doc and ("descent" in doc or isinstance(lines, dict) and "length" in lines):
        raise spec_error(
            "design",
            "missing table [design]: this file is a system config (docs/config.md); a design "
            'spec names one with system = "FILE.toml" and gives the bounds in [design]',
            line_key="",
        )
    for key, val in doc.items():
        if key in _TOP:
            continue
        if key not in _TABLES:
            kind = "table" if isinstance(val, dict) else "key"
            raise spec_error(
                key, f"unknown {kind}" + suggest(str(key), [*sorted(_TABLES), *sorted(_TOP)])
            )
        if not isinstance(val, dict):
            raise spec_error(key, f"expected a table [{key}], got {show_value(val)}")
        if _TABLES[key] is not None:
            _check_keys(key, val, _TABLES[key])
    for need in ("canopy", "payload", "design"):
        if need not in doc:
            raise spec_error(need, f"missing table [{need}]")
    canopy, payload = doc["canopy"], doc["payload"]
    for tname, tab, key in (
        ("canopy", canopy, "mass"),
        ("canopy", canopy, "diameter"),
        ("payload", payload, "mass"),
    ):
        if key not in tab:
            raise spec_error(f"{tname}.{key}", "missing required key")
    kw = {
        "canopy_mass": _num("canopy.mass", canopy["mass"], lo=0.0),
        "diameter": _num("canopy.diameter", canopy["diameter"], lo=0.0, lo_open=True),
        "payload_mass": _num("payload.mass", payload["mass"], lo=0.0, lo_open=True),
    }
    atm = doc.get("atmosphere", {})
    for key in ("density", "g"):
        if key in atm:
            kw[key] = _num(f"atmosphere.{key}", atm[key], lo=0.0, lo_open=True)
    if "altitude" in atm:
        if "density" in atm:
            raise spec_error("atmosphere.density", "give either altitude or density, not both")
        kw["density"] = _altitude_density(atm["altitude"])
    return _finish(doc, kw, lambda: _aero(doc.get("aero", {})))


def _altitude_density(value) -> float:
    """The density (kg/m^3) of the standard atmosphere at ``atmosphere.altitude``,
    checked as a config checks it."""
    spec = CONFIG_SCHEMA["atmosphere"]["altitude"]
    alt = _num("atmosphere.altitude", value)
    if not spec.ok(alt):
        raise spec_error(
            "atmosphere.altitude", f"must be in {spec.interval()}{spec.unit}, got {alt:g}"
        )
    return standard_atmosphere_density(alt)


#: the [design] keys that name a variable by its own name
_DESIGN_NAMES = ("line_length", "slenderness", "porosity")


def _config_keys() -> set[str]:
    """The numeric ``table.key`` names of a physical config."""
    return {
        f"{t}.{k}"
        for t, keys in CONFIG_SCHEMA.items()
        if t not in ("", "system")
        for k, spec in keys.items()
        if isinstance(spec, Interval)
    }


def _config_variables(design) -> dict[str, tuple[Any, str, tuple[str, ...]]]:
    """The variables of the [design] table of a spec with a config: by their
    own names (``line_length``, ``slenderness``, ``porosity``) or by the
    config keys they vary (``lines.length = [5, 40]``, ``"payload.mass" =
    [800, 1500]``), as {variable: (bounds, spec key, line path)}."""
    if not isinstance(design, dict):
        raise spec_error("design", f"expected a table [design], got {show_value(design)}")
    out: dict[str, tuple[Any, str, tuple[str, ...]]] = {}
    for name, value in design.items():
        if isinstance(value, dict):  # a dotted key: payload.mass = [...]
            items = [(f"{name}.{k}", v, ("design", name, k)) for k, v in value.items()]
        else:
            items = [(name, value, ("design", name))]
        for key, v, where in items:
            var = key if key in _DESIGN_NAMES else BY_KEY.get(key)
            if var is None:
                if key in _config_keys():
                    message = (
                        f"a design varies {', '.join(BY_KEY)} (and D0/L as slenderness); "
                        "the config's other keys are fixed (a sweep varies any of them: "
                        "docs/sweeps.md)"
                    )
                else:
                    message = "unknown key" + suggest(str(key), [*_DESIGN_NAMES, *BY_KEY])
                raise spec_error(f"design.{key}", message, line_path=where)
            if var in out:
                first = out[var][1].removeprefix("design.")
                raise spec_error(
                    f"design.{key}", f"given twice (as {first} and as {key})", line_path=where
                )
            out[var] = (v, f"design.{key}", where)
    return out


def _with_config(doc: dict, base_dir: str) -> tuple[Problem, Weighted, dict[str, Any]]:
    """A spec whose parachute is a config (``system = "FILE"`` or ``[system.canopy]``, ...)."""
    variables = _config_variables(doc["design"]) if "design" in doc else {}
    for key, val in doc.items():
        if key in _TOP or key in ("system", "design"):
            continue
        if key in _TABLES and key not in _WITH_CONFIG:
            raise spec_error(
                key,
                f"the parachute is the config of key 'system': give its [{key}] keys there "
                "(docs/config.md)",
            )
        if key not in _TABLES:
            kind = "table" if isinstance(val, dict) else "key"
            allowed = [*_WITH_CONFIG, *sorted(_TOP), "system"]
            raise spec_error(key, f"unknown {kind}" + suggest(str(key), allowed))
        if not isinstance(val, dict):
            raise spec_error(key, f"expected a table [{key}], got {show_value(val)}")
        if _TABLES[key] is not None:
            _check_keys(key, val, _TABLES[key])
    if "design" not in doc:
        raise spec_error("design", "missing table [design]")
    config = read_system(doc["system"], base_dir=base_dir, error=DesignSpecError)
    if config.dimensionless:
        raise spec_error(
            "system",
            "a design needs a config of physical tables ([canopy], [payload], [lines], "
            "[atmosphere], [descent]); this one gives the dimensionless [system] groups",
        )
    canopy = config.data.get("canopy") or {}
    for key in ("B_m", "B_i"):
        if key in canopy:
            raise spec_error(
                "system",
                f"the design derives B_m and B_i from the porosity (apparent_mass), but the "
                f"config gives canopy.{key} ({config.where('canopy.' + key)}); remove it",
            )
    return _finish(doc, _config_problem(config, variables), variables=variables)


def _config_problem(config: ConfigData, variables) -> dict[str, Any]:
    """The `Problem` arguments that a config gives: its masses, diameter, line
    length, porosity, air and aero, with C_T0 held at the config's (given, or
    derived from its V0)."""
    phys = config.physical()
    C_T0 = phys["C_T0"] if phys["C_T0"] is not None else float(config.base.C_T0)
    data = {t: v for t, v in config.data.items() if isinstance(v, dict)}
    canopy, atm = data.get("canopy", {}), data.get("atmosphere", {})
    porosity = canopy.get("porosity")
    if porosity is None:
        ctype = canopy.get("type")
        porosity = canopy_type(ctype).typical_porosity if ctype is not None else 0.0
    kw = {
        "canopy_mass": phys["canopy_mass"],
        "payload_mass": phys["payload_mass"],
        "diameter": phys["diameter"],
        "line_length": phys["line_length"],
        "porosity": float(porosity),
        "density": phys["density"],
        "aero": FixedCoefficients(C_T0, phys["aero"]),
        "chain": "physical",
    }
    if "g" in phys:
        kw["g"] = phys["g"]
    if "altitude" in variables:
        if "density" in atm:
            # the config's density is replaced: the standard atmosphere's own
            kw["density"] = None
        else:
            # the config's density at its altitude (sea level by default) exactly
            kw["altitude"] = float(atm.get("altitude", 0.0))
    if "diameter" in variables:
        derived = [
            (key, why)
            for key, why, given in (
                ("lines.length", "its hardware", "length" in data.get("lines", {})),
                ("canopy.mass", "canopy.type", "mass" in canopy),
            )
            if not given and _VARIES[key] not in variables
        ]
        if derived:
            key, why = derived[0]
            _, spec_key, where = variables["diameter"]
            raise spec_error(
                spec_key,
                f"the config derives {key} from the diameter ({why}): give {key} in the "
                "config, or vary it too, to vary canopy.diameter",
                line_path=where,
            )
    return kw


#: the variable that replaces a config's derived value
_VARIES = {"lines.length": "line_length", "canopy.mass": "canopy_mass"}


def _finish(
    doc: dict, kw: dict, aero=None, variables=None
) -> tuple[Problem, Weighted, dict[str, Any]]:
    """The design box, the line mass, the constraints, the objective and the
    optimiser options: the same for both kinds of spec (`aero`: reads the
    porosity model, where the spec gives it; `variables`: the [design]
    variables of `_config_variables`, else the [design] table's own keys)."""
    if variables is None:
        variables = {k: (v, f"design.{k}", ("design", k)) for k, v in doc["design"].items()}
    lines = doc.get("lines", {})
    if "mass_per_length" in lines:
        kw["line_mass_per_length"] = _num("lines.mass_per_length", lines["mass_per_length"], lo=0.0)
    kw["vary"] = _box(variables, config="chain" in kw)
    cons = doc.get("constraints", {})
    for key in ("V0_min", "V0_max"):
        if key in cons:
            kw[key] = _num(f"constraints.{key}", cons[key], lo=0.0, lo_open=True)
    if "V0_min" in kw and "V0_max" in kw and kw["V0_min"] > kw["V0_max"]:
        raise spec_error(
            "constraints.V0_min",
            f"must not exceed V0_max = {kw['V0_max']:g} m/s, got {kw['V0_min']:g}",
        )
    if aero is not None:
        kw["aero"] = aero()
    try:
        problem = Problem(**kw)
    except ValueError as exc:
        raise spec_error(None, _first_line(exc), line_key="design") from None
    obj_spec = doc.get("objective", {"margin": 1.0})
    for name in obj_spec:
        if name not in OBJECTIVES:
            raise spec_error(
                f"objective.{name}", "unknown objective" + suggest(str(name), list(OBJECTIVES))
            )
    objective = objective_from_spec(obj_spec)
    return problem, objective, _options(doc.get("optimizer", {}), objective)


def _box(variables: dict, *, config: bool) -> dict[str, tuple[float, float]]:
    """The two variables of the design and their bounds, checked (porosity
    [0, 0.4] by default, beside one other variable)."""
    names = list(variables)
    if "line_length" in variables and "slenderness" in variables:
        _, key, where = variables["slenderness"]
        raise spec_error(
            key,
            "give exactly one of line_length = [min, max] (m) or slenderness = [min, max] (D0/L)",
            line_path=where,
        )
    if not set(names) - {"porosity"}:
        message = (
            "give exactly one of line_length = [min, max] (m) or slenderness = [min, max] (D0/L)"
        )
        if config:
            message += f", or two variables by their config keys ({', '.join(BY_KEY)})"
        raise spec_error("design.line_length", message)
    if len(names) > 2:
        _, key, where = variables[names[2]]
        raise spec_error(
            key,
            f"a design varies two variables; [design] gives {names[0]} and {names[1]} already",
            line_path=where,
        )
    box = {n: _bounds(n, *variables[n]) for n in names}
    if len(box) == 1:
        box["porosity"] = (0.0, 0.4)
    return box


def _bounds(name: str, value, key: str, where) -> tuple[float, float]:
    """The [min, max] bounds of variable `name`, each in the variable's range."""
    if not isinstance(value, list) or len(value) != 2:
        raise spec_error(key, f"expected [min, max], got {show_value(value)}", line_path=where)
    pair = []
    for v in value:
        try:
            pair.append(finite_number(v))
        except NotANumber as exc:
            what = "expected a number" if exc.reason == "type" else "must be finite"
            raise spec_error(key, f"{what}, got {show_value(v)}", line_path=where) from None
    iv, unit = VARIABLES[name].interval, VARIABLES[name].unit
    if iv.hi == math.inf:
        allowed = (">= " if not iv.lo_open else "> ") + f"{iv.lo:g}" + iv.unit
    else:
        allowed = f"in {iv.interval()}{iv.unit}"
    for which, b in zip(("lower", "upper"), pair):
        if not iv.ok(b):
            raise spec_error(key, f"{which} bound must be {allowed}, got {b:g}", line_path=where)
    if pair[0] > pair[1]:
        u = f" {unit}" if unit else ""
        raise spec_error(
            key,
            f"lower bound {pair[0]:g}{u} exceeds upper bound {pair[1]:g}{u}",
            line_path=where,
        )
    return (pair[0], pair[1])


def _aero(aero: dict):
    """The porosity model of the [aero] table: fixed coefficients or a porosity table."""
    if "porosity_table" not in aero:
        C_T0 = _num("aero.C_T0", aero.get("C_T0", 0.7), lo=0.0, lo_open=True)
        a0 = _num("aero.alpha0_deg", aero.get("alpha0_deg", 25.0))
        if not 0.0 < a0 < 90.0:
            raise spec_error("aero.alpha0_deg", f"must be in (0, 90), got {a0:g}")
        C_Na = _num("aero.C_Na", aero.get("C_Na", 0.552))
        C_Ta = _num("aero.C_Ta", aero.get("C_Ta", -0.1))
        try:
            return FixedCoefficients(C_T0, PolynomialAero(math.radians(a0), C_Na, C_Ta))
        except ValueError as exc:
            raise spec_error(None, _first_line(exc), line_key="aero") from None
    extra = set(aero) - {"porosity_table"}
    if extra:
        raise spec_error(
            f"aero.{sorted(extra)[0]}",
            "give either fixed coefficients or [aero.porosity_table], not both",
        )
    tab = aero["porosity_table"]
    if not isinstance(tab, dict):
        raise spec_error("aero.porosity_table", f"expected a table, got {show_value(tab)}")
    cols = ("porosity", "C_T0", "alpha0_deg", "C_Na", "C_Ta")
    _check_keys("aero.porosity_table", tab, cols)
    vals = {}
    for c in cols:
        if c not in tab:
            raise spec_error(f"aero.porosity_table.{c}", "missing required key")
        vals[c] = _numlist(f"aero.porosity_table.{c}", tab[c])
    try:
        return PorosityTable(
            vals["porosity"],
            vals["C_T0"],
            np.radians(vals["alpha0_deg"]),
            vals["C_Na"],
            vals["C_Ta"],
        )
    except ValueError as exc:
        raise spec_error(None, _first_line(exc), line_key="aero.porosity_table") from None


def _options(opt: dict, objective: Weighted) -> dict[str, Any]:
    """The keyword arguments of `optimize` that the [optimizer] table sets."""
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
                raise spec_error(
                    f"optimizer.{key}",
                    f"expected an integer in [{lo}, {hi}], got {show_value(v)}",
                )
            options[key] = int(v)
    for key in ("learning_rate", "penalty"):
        if key in opt:
            options[key] = _num(f"optimizer.{key}", opt[key], lo=0.0, lo_open=True)
    name = opt.get("name", "adam")
    if not isinstance(name, str) or name not in _OPTIMIZERS:
        raise spec_error(
            "optimizer.name",
            f"must be one of {', '.join(_OPTIMIZERS)}, got {show_value(name)}",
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
        raise spec_error(None, _first_line(exc), line_key="optimizer") from None
    if name != "adam":
        lr = options.get("learning_rate", 0.05)
        sched = optax.exponential_decay(
            lr, transition_steps=steps, decay_rate=1e-2 if host else 1e-4
        )
        options["optimizer"] = getattr(optax, name)(sched)
    return options
