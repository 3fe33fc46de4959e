"""`parajax simulate`: one disturbed trajectory, its final motion, optional CSV/PNG."""

from __future__ import annotations

import math
import os

import numpy as np

from ._cli_common import CLIError, add_system_args, emit_json, system_from_args


def register(sub) -> None:
    p = sub.add_parser("simulate", help="simulate one disturbance and classify the final motion")
    add_system_args(p)
    p.add_argument("--pitch", type=float, default=0.0, help="pitch displacement theta, deg")
    p.add_argument("--lateral", type=float, default=0.0, help="lateral displacement phi, deg")
    p.add_argument("--p", type=float, default=0.0, help="initial roll rate p (dimensionless)")
    p.add_argument("--q", type=float, default=0.0, help="initial pitch rate q (dimensionless)")
    p.add_argument("--t1", type=float, default=300.0, help="final time t* (default 300)")
    p.add_argument("--rtol", type=float, default=1e-8)
    p.add_argument("--atol", type=float, default=1e-10)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", default=None, help="write history.csv and history.png here")
    p.set_defaults(func=run)


def run(args) -> int:
    import parajax as pj

    if not math.isfinite(args.t1) or args.t1 <= 0:
        raise CLIError(f"--t1 must be a positive number of time units, got {args.t1}")
    for name in ("pitch", "lateral"):
        val = getattr(args, name)
        if not math.isfinite(val) or abs(val) > 180:
            raise CLIError(f"--{name} must be in [-180, 180] degrees, got {val}")
    for name in ("p", "q"):
        val = getattr(args, name)
        if not math.isfinite(val):  # a NaN rate would "tumble" at t = 0
            raise CLIError(f"--{name} must be a finite number, got {val}")
    for name in ("rtol", "atol"):
        val = getattr(args, name)
        if not (math.isfinite(val) and 0 < val < 1):
            raise CLIError(f"--{name} must be in (0, 1), got {val}")
    system = system_from_args(args)
    y0 = pj.disturb(
        system, math.radians(args.pitch), math.radians(args.lateral), p=args.p, q=args.q
    )
    traj = pj.simulate(system, y0, args.t1, rtol=args.rtol, atol=args.atol)
    s = pj.classify(traj)
    out = {
        "motion": pj.Motion(int(s.motion)).name,
        "glide_sign": int(s.glide_sign),
        "pitch_amplitude_deg": math.degrees(float(s.pitch_amplitude)),
        "lateral_amplitude_deg": math.degrees(float(s.lateral_amplitude)),
        "coning_angle_deg": math.degrees(float(s.coning_angle)),
        "coning_rate": float(s.coning_rate),
        "alpha_min_deg": math.degrees(float(s.alpha_min)),
        "alpha_max_deg": math.degrees(float(s.alpha_max)),
        "result": pj.Result(int(s.result)).name,
        "t_end": float(traj.t_end),
        "num_steps": int(traj.num_steps),
    }
    if args.out:
        out["files"] = write_history(traj, args.out)
    if args.json:
        emit_json(out)
    else:
        for k, v in out.items():
            print(f"{k:>22}: {v:.6g}" if isinstance(v, float) else f"{k:>22}: {v}")
    return 0


def write_history(traj, outdir: str) -> list[str]:
    """CSV of the time history and a PNG of theta, phi, alpha against t* (Figs. 6-9).

    The PNG has an SVG twin, history.svg, beside it; the returned list is
    [history.csv, history.png].
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ._figures import COLORS, LABELS, SYMBOLS, place_legend, save_figure, style

    os.makedirs(outdir, exist_ok=True)
    mask = np.asarray(traj.valid)
    cols = {
        "t": np.asarray(traj.ts),
        "u": traj.u,
        "v": traj.v,
        "w": traj.w,
        "p": traj.p,
        "q": traj.q,
        "theta_deg": np.degrees(traj.theta),
        "phi_deg": np.degrees(traj.phi),
        "psi_deg": np.degrees(traj.psi),
        "x": traj.x,
        "y": traj.y,
        "z": traj.z,
        "alpha_deg": np.degrees(traj.alpha),
        "Vc": traj.Vc,
        "beta_deg": np.degrees(traj.coning_angle),
    }
    data = np.column_stack([np.asarray(v)[mask] for v in cols.values()])
    csv_path = os.path.join(outdir, "history.csv")
    np.savetxt(csv_path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
    png_path = os.path.join(outdir, "history.png")
    names = list(cols)
    t = data[:, 0]
    with style():
        fig, ax = plt.subplots(figsize=(7.0, 3.6))
        for q in ("theta", "phi", "alpha"):
            ax.plot(
                t,
                data[:, names.index(f"{q}_deg")],
                color=COLORS[q],
                lw=1.0 if q == "alpha" else 1.3,
                label=SYMBOLS[q],
            )
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel(LABELS["t"])
        ax.set_ylabel(LABELS["angle"])
        if t.size:
            ax.set_xlim(t[0], t[-1])
        system = traj.system
        desc = []
        for name, sym in (("C_Na", r"$C_{N\alpha}$"), ("alpha0", r"$\alpha_0$")):
            # C_Na lives on the aero model, alpha0 on both
            src = getattr(system, name, None)
            if src is None:
                src = getattr(getattr(system, "aero", None), name, None)
            try:
                v = float(np.asarray(src))
            except (TypeError, ValueError):
                continue
            desc.append(f"{sym} = " + (f"{np.degrees(v):g}°" if name == "alpha0" else f"{v:g}"))
        start = ""
        if data.shape[0]:
            th0, ph0 = data[0, names.index("theta_deg")], data[0, names.index("phi_deg")]
            start = rf"from $\theta$ = {th0:+.3g}°, $\phi$ = {ph0:+.3g}°"
        ax.set_title(
            "Time history of the attitude and the canopy angle of attack\n"
            + ", ".join(x for x in [*desc, start] if x)
        )
        fig.tight_layout()
        place_legend(ax)
        save_figure(fig, png_path)
        plt.close(fig)
    return [csv_path, png_path]
