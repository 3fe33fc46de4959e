import os

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

from parajax import System  # noqa: E402,F401  (a public name turns on float64 first)
