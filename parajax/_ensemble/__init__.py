"""Fast batched integration of large ensembles: `simulate_ensemble` has the
semantics and return type of `simulate` (the solve contract of
`parajax._solve`) but runs a purpose-built Tsit5.

lanes, lane_worker: the CPU integrator, SIMD lanes compiled by numba from
parajax/_equations.py; kernel, vector_fields: the JAX kernel on a
structure-of-arrays state (GPUs, and models written in jax.numpy only);
driver: the choice between them, sorting, chunking and devices. Techniques
and measurements: benchmarks/README.md.
"""

from .driver import ACCEL_CHUNK as ACCEL_CHUNK
from .driver import CPU_CHUNK as CPU_CHUNK
from .driver import bucket_size as bucket_size
from .driver import disturbance_size as disturbance_size
from .driver import simulate_ensemble as simulate_ensemble

__all__ = ["bucket_size", "simulate_ensemble"]
