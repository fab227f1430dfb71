"""tillvib: vertical oscillations and depth deviation of towed tillage and seeding
implements on two support rollers.

The numerics live in the Rust extension :mod:`tillvib._core`; this package is the thin
Python layer on top: the paper's model (:mod:`tillvib.paper`), the mechanism model,
field profiles, simulation, statistics, plots and the ``tillvib`` command line.
"""

from tillvib import paper  # the paper layer (docs/model.md §1)
from tillvib._core import (
    ConvergenceError,
    IntegrationError,
    ParameterError,
    SoilVariability,  # soil that varies along the row (docs/model.md §3.8)
    TillvibError,
    UnstableError,
    __version__,
)
from tillvib.campaign import Campaign  # one campaign description (docs/montecarlo.md)
from tillvib.compare import Comparison, compare  # paired comparisons (common random numbers)
from tillvib.design import identify, optimize, sensitivity, sweep  # design studies
from tillvib.errors import EstimatorWarning, ModelWarning
from tillvib.field import Field  # profile (docs/model.md §3)
from tillvib.implement import Implement
from tillvib.montecarlo import MonteCarloResult, monte_carlo  # montecarlo (docs/model.md §2.7)

# engine (docs/model.md §2.5, §2.7)
from tillvib.simulate import BatchResult, Trace, batch, simd, simulate

__all__ = [
    "BatchResult",
    "Campaign",
    "Comparison",
    "ConvergenceError",
    "EstimatorWarning",
    "Field",
    "Implement",
    "IntegrationError",
    "ModelWarning",
    "MonteCarloResult",
    "ParameterError",
    "SoilVariability",
    "TillvibError",
    "Trace",
    "UnstableError",
    "__version__",
    "batch",
    "compare",
    "identify",
    "monte_carlo",
    "optimize",
    "paper",
    "sensitivity",
    "simd",
    "simulate",
    "sweep",
]
