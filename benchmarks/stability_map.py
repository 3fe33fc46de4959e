"""Stability map of >= 1e5 systems (mass ratio x C_Na) in one vmapped call.

Systems: practical parameters (Eq. 27) V0^2/gL = D0/L = 1, C_T0 = 0.7, solid
canopy (B_m, B_i = apparent_mass(0)), alpha0 = 25 deg, C_Ta = -0.1; grid of
m_c/m_p in [0, 2] x C_Na in [0.01, 1].

Measured, all in this run:
* closed form: C_Na > cna_min (Eq. 24), one jitted vmap over the whole grid;
* Jacobian: all Re(eig) < 0 of the autodiff longitudinal block, one jitted
  vmap of `linearize` over the whole grid (and its agreement with the closed
  form, away from the boundary);
* baseline: a Python loop of single-system jitted `cna_min` calls over a
  subset, extrapolated per system; the speed-up is the ratio of per-system
  times.

Prints one JSON line. Usage: python benchmarks/stability_map.py [--n-mass 400 --n-cna 250]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import parajax as pj


def build(mass_ratio, C_Na):
    B_m, B_i = pj.apparent_mass(0.0)
    aero = pj.PolynomialAero(
        jnp.full_like(C_Na, math.radians(25.0)), C_Na, jnp.full_like(C_Na, -0.1)
    )
    return pj.System.from_practical(1.0, 1.0, mass_ratio, 0.7, B_m, B_i, aero)


def closed_one(mr, cna):
    s = build(mr, cna)
    return cna > pj.cna_min(s), pj.cna_min(s)


def jac_one(mr, cna):
    lin = pj.linearize(build(mr, cna))
    return lin.stable, jnp.max(lin.longitudinal_eigenvalues.real)


def timed(fn, *args, repeat=3):
    out = jax.block_until_ready(fn(*args))  # compile + first run
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return out, best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n-mass", type=int, default=400)
    ap.add_argument("--n-cna", type=int, default=250)
    ap.add_argument("--n-loop", type=int, default=300, help="systems in the Python-loop baseline")
    args = ap.parse_args()
    mr, cna = np.meshgrid(np.linspace(0.0, 2.0, args.n_mass), np.linspace(0.01, 1.0, args.n_cna))
    mr, cna = jnp.asarray(mr.ravel()), jnp.asarray(cna.ravel())
    n = mr.size

    closed = eqx.filter_jit(jax.vmap(closed_one))
    jac = eqx.filter_jit(jax.vmap(jac_one))
    (st_c, cmin), t_closed = timed(closed, mr, cna)
    (st_j, maxre), t_jac = timed(jac, mr, cna, repeat=1)
    st_c, st_j, cmin = np.asarray(st_c), np.asarray(st_j), np.asarray(cmin)
    # agreement away from the boundary (|C_Na - cna_min| > 1e-9)
    far = np.abs(np.asarray(cna) - cmin) > 1e-9
    agree = float(np.mean(st_c[far] == st_j[far]))

    single = jax.jit(lambda m, c: pj.cna_min(build(m, c)))
    jax.block_until_ready(single(mr[0], cna[0]))
    k = min(args.n_loop, n)
    t0 = time.perf_counter()
    loop = [float(single(mr[j], cna[j])) for j in range(k)]
    t_loop = time.perf_counter() - t0
    np.testing.assert_allclose(loop, cmin[:k], rtol=1e-12)
    per_loop = t_loop / k
    per_closed = t_closed / n
    print(
        json.dumps(
            {
                "benchmark": "stability_map",
                "n_systems": int(n),
                "grid": [args.n_mass, args.n_cna],
                "device": jax.devices()[0].platform,
                "closed_form_s": t_closed,
                "jacobian_s": t_jac,
                "python_loop_subset": k,
                "python_loop_s": t_loop,
                "python_loop_per_system_s": per_loop,
                "closed_form_per_system_s": per_closed,
                "speedup_closed_vs_loop": per_loop / per_closed,
                "speedup_jacobian_vs_loop": per_loop / (t_jac / n),
                "stable_fraction": float(st_c.mean()),
                "closed_vs_jacobian_agreement": agree,
                "max_re_at_stable_min": float(np.max(np.asarray(maxre)[st_c])),
            }
        )
    )


if __name__ == "__main__":
    main()
