import os

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

import parajax  # noqa: E402,F401  (enables float64 before any test builds arrays)
