"""Flight in moving air: wind fields and the air-relative model (docs/wind.md)."""

from .models import AbstractWind as AbstractWind
from .models import CombinedWind as CombinedWind
from .models import Gust as Gust
from .models import PowerLawWind as PowerLawWind
from .models import TableWind as TableWind
from .models import UniformWind as UniformWind
