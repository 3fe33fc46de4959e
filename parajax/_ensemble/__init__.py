"""Fast batched integration of large ensembles: `simulate_ensemble` has the
semantics and return type of `simulate` (the solve contract of
`parajax._solve`) but runs a purpose-built Tsit5 on a structure-of-arrays
state, chunked, sorted, padded and split over devices.

vector_fields: the lane vector fields; kernel: the lane integrator;
driver: chunking and devices. Techniques and measurements:
benchmarks/README.md.
"""

from .driver import ACCEL_CHUNK as ACCEL_CHUNK
from .driver import CPU_CHUNK as CPU_CHUNK
from .driver import bucket_size as bucket_size
from .driver import disturbance_size as disturbance_size
from .driver import simulate_ensemble as simulate_ensemble

__all__ = ["bucket_size", "simulate_ensemble"]
