"""Shared test helpers: pytree comparison and the bridge to the reference.

The bridge converts between parajax's objects and the independent reference
of `tests/reference.py` *only through plain numbers*: parameters are read off
a System's fields, and states are compared in convention-independent terms
(body velocities and rates, Euler angles, the body->earth rotation matrix,
earth-axis position).
"""

from __future__ import annotations

import collections
import contextlib
import math
import os

import equinox as eqx
import jax
import jax.monitoring
import jax.numpy as jnp
import jaxtyping
import numpy as np
import reference as ref

import parajax as pj


@contextlib.contextmanager
def unchecked():
    """The block runs without the suite's run-time annotation checks: for a call
    that passes a wrong type or shape on purpose, to reach parajax's own check
    (the one a user without a type checker meets)."""
    before = jaxtyping.config.jaxtyping_disable
    jaxtyping.config.update("jaxtyping_disable", True)
    try:
        yield
    finally:
        jaxtyping.config.update("jaxtyping_disable", before)


# Reference states are [u, v, w, p, q, theta, phi, psi, x, y, z].
REF_NAMES = ("u", "v", "w", "p", "q", "theta", "phi", "psi", "x", "y", "z")


def tree_allclose(a, b, *, rtol=1e-12, atol=0.0) -> bool:
    """True if two pytrees have the same structure and allclose array leaves."""
    la, ta = jax.tree_util.tree_flatten(eqx.filter(a, eqx.is_array))
    lb, tb = jax.tree_util.tree_flatten(eqx.filter(b, eqx.is_array))
    if ta != tb:
        return False
    return all(
        np.shape(x) == np.shape(y)
        and np.allclose(np.asarray(x), np.asarray(y), rtol=rtol, atol=atol, equal_nan=True)
        for x, y in zip(la, lb)
    )


def ref_system(system: pj.System, index=()) -> ref.RefSystem:
    """The reference's parameters for one member of a (polynomial-aero) System."""
    shape = system.batch_shape

    def get(x):
        return float(np.broadcast_to(np.asarray(x), shape)[index])

    a = system.aero
    return ref.RefSystem(
        k=get(system.k),
        i=get(system.i),
        r_c=get(system.r_c),
        r_ch=get(system.r_ch),
        C_T0=get(system.C_T0),
        alpha0=get(a.alpha0),
        C_Na=get(a.C_Na),
        C_Ta=get(a.C_Ta),
    )


def wrap(angle):
    """Wrap to (-pi, pi]."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def pj_as_ref(traj: pj.Trajectory, index=(), t_index=-1) -> np.ndarray:
    """One saved parajax state as the reference's 11 numbers (Euler angles
    derived from the quaternion by parajax)."""
    cols = [getattr(traj, n)[index][..., t_index] for n in REF_NAMES]
    return np.array([float(c) for c in cols])


def state_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Componentwise error of two reference-layout states, relative to
    max(|b|, 1): every variable is dimensionless with natural scale 1 (V0,
    V0/L, radians, L), so this is the relative error for large values and the
    absolute error for values near zero. psi is compared modulo 2 pi (the
    reference integrates it unbounded; the quaternion reports it wrapped)."""
    d = np.asarray(a, float) - np.asarray(b, float)
    d[7] = wrap(d[7])
    return np.abs(d) / np.maximum(np.abs(b), 1.0)


def random_params(n: int, seed: int):
    """n random parameter sets (Eq. 6 groups, Eq. 32 aero) and disturbances.

    Ranges cover practical parachutes: glide-stable and glide-unstable
    C_Na, light and heavy canopies, small to large attitude disturbances
    in every direction (psi included) and non-zero initial rates.
    """
    rng = np.random.default_rng(seed)
    par = {
        "k": rng.uniform(0.5, 3.0, n),
        "i": rng.uniform(0.3, 3.0, n),
        "r_c": rng.uniform(0.02, 0.5, n),
        "r_ch": rng.uniform(0.0, 0.3, n),
        "C_T0": rng.uniform(0.5, 1.0, n),
        "alpha0": np.radians(rng.uniform(10.0, 35.0, n)),
        "C_Na": rng.uniform(0.1, 1.0, n),
        "C_Ta": rng.uniform(-0.4, 0.0, n),
    }
    dist = {
        "pitch": np.radians(rng.uniform(-15.0, 15.0, n)),
        "lateral": np.radians(rng.uniform(-30.0, 30.0, n)),
        "p": rng.uniform(-0.1, 0.1, n),
        "q": rng.uniform(-0.1, 0.1, n),
        "psi": rng.uniform(-math.pi, math.pi, n),
    }
    return par, dist


def paper_params(C_Na: float, **disturbance):
    """One parameter set of Eq. 31 (with the given C_Na) and one disturbance,
    in the layout of `random_params` (arrays of length 1)."""
    s = ref.basic(C_Na)
    par = {k: np.array([getattr(s, k)]) for k in ref.RefSystem.__dataclass_fields__}
    dist = {k: np.array([float(disturbance.get(k, 0.0))]) for k in DIST_KEYS}
    return par, dist


DIST_KEYS = ("pitch", "lateral", "p", "q", "psi")


def concat_params(*sets):
    """Concatenate several (par, dist) pairs into one batch."""
    par = {k: np.concatenate([s[0][k] for s in sets]) for k in sets[0][0]}
    dist = {k: np.concatenate([s[1][k] for s in sets]) for k in DIST_KEYS}
    return par, dist


def make_batch(par, dist):
    """A batched parajax System and (n, 12) initial state, and the matching
    reference systems and reference initial states (built independently)."""
    n = len(par["k"])
    system = pj.System(
        par["k"],
        par["i"],
        par["r_c"],
        par["r_ch"],
        par["C_T0"],
        pj.PolynomialAero(par["alpha0"], par["C_Na"], par["C_Ta"]),
    )
    y0 = pj.disturb(
        system, dist["pitch"], dist["lateral"], p=dist["p"], q=dist["q"], psi=dist["psi"]
    )
    refs = [ref.RefSystem(**{k: float(v[j]) for k, v in par.items()}) for j in range(n)]
    ref_y0 = [
        ref.initial_state(
            refs[j],
            float(dist["pitch"][j]),
            float(dist["lateral"][j]),
            p=float(dist["p"][j]),
            q=float(dist["q"][j]),
            psi=float(dist["psi"][j]),
        )
        for j in range(n)
    ]
    return system, y0, refs, ref_y0


def random_cases(n: int, seed: int):
    """`make_batch(*random_params(n, seed))`."""
    return make_batch(*random_params(n, seed))


def euler_from_pj_state(y) -> tuple[float, float, float]:
    """(theta, phi, psi) of a parajax state via parajax's conversion."""
    psi, theta, phi = pj.quat_to_euler(jnp.asarray(y)[5:9])
    return float(theta), float(phi), float(psi)


def run_cli(argv):
    """Run the `parajax` command in this process: (exit code, stdout, stderr).

    argparse's exits (usage errors, --help) are returned as codes, never raised.
    """
    import contextlib
    import io

    from parajax._cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue(), err.getvalue()


# -- sweeps -----------------------------------------------------------------


def grid_sweep_spec(*, run, chunk_size, n_pitch, pitch_stop, lateral, **extra) -> dict:
    """A sweep spec: `n_pitch` pitch angles from -40 deg to `pitch_stop` by the
    `lateral` angles (deg), with the run table `run`; `extra` adds or replaces
    top-level keys."""
    spec = {
        "chunk_size": chunk_size,
        "run": dict(run),
        "grid": {
            "pitch_deg": {"start": -40.0, "stop": pitch_stop, "num": n_pitch},
            "lateral_deg": {"values": list(lateral)},
        },
    }
    spec.update(extra)
    return spec


def sweep_spec_toml(spec: dict) -> str:
    """The TOML text of a sweep spec dict (scalars, then tables, then axes)."""
    import json

    lines = [f"{key} = {spec[key]}" for key in ("chunk_size", "seed", "samples") if key in spec]
    tables = [(t, spec[t]) for t in ("system", "disturbance", "run") if spec.get(t)]
    tables += [
        (f"{t}.{name}", d) for t in ("grid", "random") for name, d in spec.get(t, {}).items()
    ]
    for name, body in tables:
        lines.append(f"[{name}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in body.items()]
    return "\n".join(lines) + "\n"


def load_store(store):
    """A sweep store read in full without parajax (plain xarray)."""
    import xarray as xr

    return xr.open_zarr(store, consolidated=False).load()


def assert_same_store(a, b):
    """Two sweep datasets hold the same variables, values and attributes."""
    assert set(a.data_vars) == set(b.data_vars)
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    assert a.attrs == b.attrs


_CACHE_ENV = (
    "JAX_COMPILATION_CACHE_DIR",
    "PARAJAX_CACHE_DIR",
    "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS",
)


def shared_xla_cache(path: str):
    """A generator for a module fixture: one persistent XLA cache at `path` for
    this process and the worker processes it starts (subprocess CLI, local
    workers, Dask workers), so the chunk solve is compiled once instead of once
    per process. The environment and JAX's configuration are restored after."""
    old_env = {k: os.environ.get(k) for k in _CACHE_ENV}
    old_cfg = (
        jax.config.jax_compilation_cache_dir,
        jax.config.jax_persistent_cache_min_compile_time_secs,
    )
    os.environ.update(dict.fromkeys(_CACHE_ENV[:2], path))
    os.environ[_CACHE_ENV[2]] = "0"
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    try:
        yield path
    finally:
        for k, v in old_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        jax.config.update("jax_compilation_cache_dir", old_cfg[0])
        jax.config.update("jax_persistent_cache_min_compile_time_secs", old_cfg[1])


# -- compile counts ----------------------------------------------------------

TRACE_EVENT = "/jax/core/compile/jaxpr_trace_duration"


@contextlib.contextmanager
def traces():
    """Counter of jaxpr traces by function name while the block runs."""
    seen = collections.Counter()

    def listen(event, duration, **kw):
        if event == TRACE_EVENT:
            seen[kw.get("fun_name")] += 1

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        yield seen
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)


def leaves_equal(a, b) -> bool:
    """Every leaf of two Systems equal, bit for bit (and the same structure)."""
    la, ta = jax.tree.flatten(a)
    lb, tb = jax.tree.flatten(b)
    return ta == tb and all(
        np.asarray(x).dtype == np.asarray(y).dtype
        and np.array_equal(np.atleast_1d(x).view(np.uint8), np.atleast_1d(y).view(np.uint8))
        for x, y in zip(la, lb)
    )
