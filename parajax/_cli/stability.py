"""`parajax stability` (glide-point criteria) and `parajax charts` (Figs. 3-5)."""

from __future__ import annotations

import math

from .common import CLIError, add_system_args, emit_json, system_from_args


def register(sub) -> None:
    # COMMANDS lists this module under both names; add each parser once.
    if "stability" not in sub.choices:
        _register_stability(sub)
    if "charts" not in sub.choices:
        _register_charts(sub)


def _register_stability(sub) -> None:
    p = sub.add_parser(
        "stability",
        help="glide-point linear stability: C_Na(min) (Eqs. 24, 29), eigenvalues, sensitivities",
    )
    add_system_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _register_charts(sub) -> None:
    c = sub.add_parser("charts", help="write the design charts Figs. 3-5 as PNG (and CSV)")
    c.add_argument("--out", required=True, help="output directory")
    c.set_defaults(func=run_charts)


def _pairs(z):
    """Complex values as {"re": ..., "im": ...}; a signed zero prints as 0.0."""
    import numpy as np

    z = np.asarray(z)
    return [{"re": float(v.real) + 0.0, "im": float(v.imag) + 0.0} for v in z]


def stability_report(system) -> dict:
    """The numbers `parajax stability` prints, for one (unbatched) System."""
    import numpy as np

    from .. import _linear as L

    if system.batch_shape != ():
        raise CLIError("stability expects a single system, not a batch")
    lin = L.linearize(system)
    C_Na = float(system.aero.C_Na)
    cmin = float(L.cna_min(system))
    try:
        sens = {k: float(v) for k, v in L.sensitivities(system).items()}
    except ValueError:
        sens = {}
    stable_closed = C_Na > cmin
    stable_jac = bool(lin.stable)
    return {
        "C_Na": C_Na,
        "cna_min": cmin,
        "cna_min_conservative": float(L.cna_min_conservative(system)),
        "margin": C_Na - cmin,
        "routh_margin": float(L.routh_margin(system)),
        "stable": stable_closed,
        "stable_jacobian": stable_jac,
        "quartic_coefficients": [float(x) for x in np.asarray(L.quartic_coefficients(system))],
        "cubic_coefficients": [float(x) for x in np.asarray(L.cubic_coefficients(system))],
        "longitudinal_eigenvalues": _pairs(lin.longitudinal_eigenvalues),
        "lateral_eigenvalues": _pairs(lin.lateral_eigenvalues),
        "quartic_roots": _pairs(L.quartic_roots(system)),
        "dominant_period": float(lin.dominant_period),
        "dominant_damping": float(lin.dominant_damping),
        "lateral_period": float(lin.lateral_period),
        "sensitivities": sens,
    }


def run(args) -> int:
    system = system_from_args(args)
    out = stability_report(system)
    if args.json:
        emit_json(out)
        return 0
    print(f"{'C_Na':>22}: {out['C_Na']:.6g}")
    print(f"{'C_Na(min) Eq. 24':>22}: {out['cna_min']:.6g}")
    print(f"{'C_Na(min) Eq. 29':>22}: {out['cna_min_conservative']:.6g}")
    print(f"{'stable':>22}: {out['stable']} (Jacobian: {out['stable_jacobian']})")
    print(f"{'Routh margin Eq. 22':>22}: {out['routh_margin']:.6g}")
    for name in ("longitudinal_eigenvalues", "lateral_eigenvalues"):
        txt = ", ".join(f"{z['re']:+.5g}{z['im']:+.5g}j" for z in out[name])
        print(f"{name.replace('_', ' '):>22}: {txt}")
    period = out["dominant_period"]
    print(f"{'dominant period T*':>22}: " + (f"{period:.6g}" if math.isfinite(period) else "inf"))
    print(f"{'dominant damping':>22}: {out['dominant_damping']:.6g}  (amplitude ~ exp(-rate t*))")
    print(f"{'lateral period (Eq.30)':>22}: {out['lateral_period']:.6g}")
    for k, v in out["sensitivities"].items():
        unit = " per rad" if k == "alpha0" else ""
        print(f"{'dC_Na(min)/d' + k:>22}: {v:+.6g}{unit}")
    return 0


def run_charts(args) -> int:
    from .._paper.charts import write_charts

    try:
        files = write_charts(args.out)
    except OSError as exc:
        raise CLIError(f"--out {args.out!r}: {exc.strerror or exc}") from None
    for f in files:
        print(f)
    return 0
