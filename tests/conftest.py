import gc
import os

import jax
import matplotlib
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

from parajax import System  # noqa: E402,F401  (a public name turns on float64 first)


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's compiled programs after each test module, so that the suite's
    memory stays that of one module, not of all the programs compiled so far."""
    yield
    jax.clear_caches()
    gc.collect()
