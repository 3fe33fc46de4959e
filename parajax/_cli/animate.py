"""`parajax animate`: simulate one disturbance and render it in 3-D (GIF/MP4)."""

from __future__ import annotations

import math
import os
import shutil

from .common import PITCH_HELP, CLIError, add_system_args, emit_json, note, system_from_args


def register(sub) -> None:
    p = sub.add_parser(
        "animate",
        help="render a disturbed motion in 3-D (canopy, lines, payload) as GIF or MP4",
        description="Simulate one disturbance from the glide point and render the canopy, "
        "suspension lines and payload in 3-D, with the camera following the system centroid.",
    )
    add_system_args(p)
    p.add_argument("--pitch", type=float, default=0.0, help=PITCH_HELP)
    p.add_argument("--lateral", type=float, default=0.0, help="lateral displacement phi, deg")
    p.add_argument("--p", type=float, default=0.0, help="initial roll rate p (dimensionless)")
    p.add_argument("--q", type=float, default=0.0, help="initial pitch rate q (dimensionless)")
    p.add_argument("--t1", type=float, default=100.0, help="final time t*")
    p.add_argument("--start", type=float, default=0.0, help="t* where the animation starts")
    p.add_argument("--frames", type=int, default=120, help="number of frames")
    p.add_argument("--fps", type=int, default=15, help="frames per second")
    p.add_argument(
        "--dpi", type=int, default=80, help="resolution in dots per inch (80: 400x400 px)"
    )
    p.add_argument("--elev", type=float, default=18.0, help="camera elevation, deg")
    p.add_argument("--azim", type=float, default=-60.0, help="camera azimuth, deg")
    p.add_argument("--out", default="motion.gif", help="output .gif (or .mp4 with ffmpeg)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    import parajax as pj

    if not math.isfinite(args.t1) or args.t1 <= 0 or args.t1 > 5000:
        raise CLIError(f"--t1 must be in (0, 5000] time units, got {args.t1}")
    if not math.isfinite(args.start) or not 0 <= args.start < args.t1:
        raise CLIError(f"--start must be in [0, t1) = [0, {args.t1:g}), got {args.start}")
    for name in ("pitch", "lateral"):
        val = getattr(args, name)
        if not math.isfinite(val) or abs(val) > 180:
            raise CLIError(f"--{name} must be in [-180, 180] degrees, got {val}")
    if not 2 <= args.frames <= 2000:
        raise CLIError(f"--frames must be in [2, 2000], got {args.frames}")
    if not 1 <= args.fps <= 120:
        raise CLIError(f"--fps must be in [1, 120], got {args.fps}")
    if not 20 <= args.dpi <= 400:
        raise CLIError(f"--dpi must be in [20, 400], got {args.dpi}")
    ext = os.path.splitext(args.out)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise CLIError(f"--out must end in .gif or .mp4, got {args.out!r}")
    if ext == ".mp4" and shutil.which("ffmpeg") is None:  # before the simulation runs
        raise CLIError(f"--out {args.out!r}: writing .mp4 needs ffmpeg on PATH; write a .gif")
    parent = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(parent):
        raise CLIError(f"--out: directory {parent} does not exist")

    system = system_from_args(args)
    y0 = pj.disturb(
        system, math.radians(args.pitch), math.radians(args.lateral), p=args.p, q=args.q
    )
    # Save at least 4 points per frame in the window (and every 0.1 t*), so
    # the linear interpolation between saves is smooth.
    n = int(min(max(10 * args.t1, 4 * args.frames * args.t1 / (args.t1 - args.start)), 20000))
    import numpy as np

    note("parajax animate: solving (the first run compiles the solver, later runs reuse it)")
    traj = pj.simulate(system, y0, args.t1, ts=np.linspace(0.0, args.t1, n + 1))
    t_end = float(traj.t_end)
    if t_end <= args.start:
        raise CLIError(
            f"the simulation stopped at t* = {t_end:g} ({pj.Result(int(traj.result)).name}), "
            f"before --start {args.start:g}"
        )
    from tqdm import tqdm

    # disable=None: a bar on a terminal, silence in pipes and logs
    bar = tqdm(total=args.frames, desc="rendering", unit="frame", disable=None)

    def progress(i, n):
        bar.update(1)

    try:
        path = pj.animate(
            traj,
            args.out,
            progress=progress,
            fps=args.fps,
            frames=args.frames,
            t_start=args.start,
            t_stop=t_end,
            dpi=args.dpi,
            view=(args.elev, args.azim),
        )
    finally:
        bar.close()
    s = pj.classify(traj)
    out = {
        "path": path,
        "frames": args.frames,
        "t_start": args.start,
        "t_stop": t_end,
        "motion": pj.Motion(int(s.motion)).name,
        "result": pj.Result(int(traj.result)).name,
    }
    if args.json:
        emit_json(out)
    else:
        for k, v in out.items():
            print(f"{k:>8}: {v:.6g}" if isinstance(v, float) else f"{k:>8}: {v}")
    return 0
