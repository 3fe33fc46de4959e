"""parajax: JAX-differentiable, batched parachute dynamic stability (White & Wolf 1968)."""

import os as _os
import sys as _sys

# In the `parajax` command only: equinox's runtime checks compile to host
# callbacks, and JAX never writes a computation with host callbacks to its
# persistent compilation cache, so every CLI call would recompile the solve.
# With EQX_ON_ERROR=nan the checks become NaN-fills instead; the solves run
# with throw=False and report failures as per-member result codes, so nothing
# is lost. Library users keep equinox's default (raise).
# "-m": argv[0] while `python -m parajax._cli` imports this package
_CLI = _os.path.basename(_sys.argv[0] if _sys.argv else "") in ("parajax", "_cli.py", "-m")
if _CLI:
    _os.environ.setdefault("EQX_ON_ERROR", "nan")

import jax as _jax  # noqa: E402

# Float64 physics by default: a user in a fresh session gets the accurate
# answer without touching JAX's configuration.
_jax.config.update("jax_enable_x64", True)

if _CLI:
    # The persistent compilation cache must be configured before JAX compiles
    # anything at all, so it is set here rather than in the command's main().
    from ._cli_cache import enable_compilation_cache as _enable_cache  # noqa: E402

    _enable_cache()

from . import design as design  # noqa: E402
from . import presets as presets  # noqa: E402
from ._aero import AbstractAero as AbstractAero  # noqa: E402
from ._aero import LinearAero as LinearAero  # noqa: E402
from ._aero import PolynomialAero as PolynomialAero  # noqa: E402
from ._aero import TabulatedAero as TabulatedAero  # noqa: E402
from ._animate import animate as animate  # noqa: E402
from ._animate import render_frame as render_frame  # noqa: E402
from ._basin import class_fractions as class_fractions  # noqa: E402
from ._basin import plot_basin as plot_basin  # noqa: E402
from ._classify import Motion as Motion  # noqa: E402
from ._classify import SettledRun as SettledRun  # noqa: E402
from ._classify import classify as classify  # noqa: E402
from ._classify import simulate_until_settled as simulate_until_settled  # noqa: E402
from ._config import ConfigError as ConfigError  # noqa: E402
from ._config import load_config as load_config  # noqa: E402
from ._coning import ConingSolution as ConingSolution  # noqa: E402
from ._coning import ConingStability as ConingStability  # noqa: E402
from ._coning import coning as coning  # noqa: E402
from ._coning import coning_stability as coning_stability  # noqa: E402
from ._coning import coning_state as coning_state  # noqa: E402
from ._dynamics import vector_field as vector_field  # noqa: E402
from ._ensemble import simulate_ensemble as simulate_ensemble  # noqa: E402
from ._linear import Linearization as Linearization  # noqa: E402
from ._linear import cna_min as cna_min  # noqa: E402
from ._linear import cna_min_conservative as cna_min_conservative  # noqa: E402
from ._linear import cubic_coefficients as cubic_coefficients  # noqa: E402
from ._linear import cubic_roots as cubic_roots  # noqa: E402
from ._linear import lateral_period as lateral_period  # noqa: E402
from ._linear import linearize as linearize  # noqa: E402
from ._linear import quartic_coefficients as quartic_coefficients  # noqa: E402
from ._linear import quartic_roots as quartic_roots  # noqa: E402
from ._linear import routh_margin as routh_margin  # noqa: E402
from ._linear import sensitivities as cna_min_sensitivities  # noqa: E402, F401
from ._simulate import Result as Result  # noqa: E402
from ._simulate import Trajectory as Trajectory  # noqa: E402
from ._simulate import simulate as simulate  # noqa: E402
from ._state import disturb as disturb  # noqa: E402
from ._state import euler_to_quat as euler_to_quat  # noqa: E402
from ._state import glide_state as glide_state  # noqa: E402
from ._state import quat_to_euler as quat_to_euler  # noqa: E402
from ._sweep import SweepError as SweepError  # noqa: E402
from ._sweep import open_sweep as open_sweep  # noqa: E402
from ._sweep import sweep as sweep  # noqa: E402
from ._sweep import verify_sweep as verify_sweep  # noqa: E402
from ._system import System as System  # noqa: E402
from ._system import apparent_mass as apparent_mass  # noqa: E402
from ._threshold import find_threshold as find_threshold  # noqa: E402
from ._threshold import minimal_seed as minimal_seed  # noqa: E402
from ._threshold import threshold_value_and_grad as threshold_value_and_grad  # noqa: E402
from ._version import __version__ as __version__  # noqa: E402
