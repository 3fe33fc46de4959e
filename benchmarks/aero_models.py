"""simulate_ensemble's two backends on each aero model and with per-member
parameters: the benchmark's workload (N = 4096 disturbances of the basic
system to t* = 200, rtol 1e-6, atol 1e-8), the table sampled from Eq. 32
at 31 angles, the linear model's range from 2 deg. Best of 2 interleaved
rounds, traj/s, all cores.

    python benchmarks/aero_models.py
"""

import json
import math
import time

import numpy as np

import parajax as pj

s = pj.presets.white_wolf()
rng = np.random.default_rng(0)
N = 4096
pitch, lat = np.radians(rng.uniform(-40, 40, (2, N)))
a = np.radians(np.linspace(0.0, 90.0, 31))
tab = pj.TabulatedAero(
    a, np.asarray(s.aero.C_N(a)), float(s.C_T0) + np.asarray(s.aero.delta_C_T(a))
)
lin = pj.LinearAero(
    s.aero.alpha0, s.aero.C_Na, s.aero.C_Ta, alpha_range=(math.radians(2.0), math.pi / 2)
)
systems = {
    "polynomial": s,
    "polynomial, per-member C_Na and k": pj.System(
        rng.uniform(0.9, 1.1, N) * float(s.k),
        s.i,
        s.r_c,
        s.r_ch,
        s.C_T0,
        pj.PolynomialAero(s.aero.alpha0, rng.uniform(0.5, 0.6, N), s.aero.C_Ta),
    ),
    "linear": pj.System(s.k, s.i, s.r_c, s.r_ch, s.C_T0, lin),
    "table (31 rows)": pj.System(s.k, s.i, s.r_c, s.r_ch, s.C_T0, tab),
}
kw = dict(ts=np.array([200.0]), rtol=1e-6, atol=1e-8)
res = {}
for name, sy in systems.items():
    y0 = pj.disturb(sy, pitch, lat)
    for be in ("numba", "jax"):
        pj.simulate_ensemble(sy, y0, 20.0, ts=np.array([20.0]), rtol=1e-6, atol=1e-8, backend=be)
for rep in range(2):
    for name, sy in systems.items():
        y0 = pj.disturb(sy, pitch, lat)
        for be in ("numba", "jax"):
            t = time.perf_counter()
            tr = pj.simulate_ensemble(sy, y0, 200.0, backend=be, **kw)
            dt = time.perf_counter() - t
            res.setdefault((name, be), []).append(N / dt)
print(json.dumps({f"{name} / {be}": round(max(v)) for (name, be), v in res.items()}))
