"""Flight in moving air: wind fields and the air-relative model (docs/wind.md)."""

from .models import AbstractWind as AbstractWind
from .models import CombinedWind as CombinedWind
from .models import Gust as Gust
from .models import PowerLawWind as PowerLawWind
from .models import TableWind as TableWind
from .models import UniformWind as UniformWind
from .turbulence import DrydenTurbulence as DrydenTurbulence
from .turbulence import TurbulentFlight as TurbulentFlight
from .turbulence import dryden_psd as dryden_psd
from .turbulence import sample_turbulence as sample_turbulence
from .turbulence import simulate_turbulence as simulate_turbulence
