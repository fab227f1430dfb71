"""tillvib: vertical oscillations and depth deviation of towed tillage and seeding
implements on two support rollers.

The numerics live in the Rust extension :mod:`tillvib._core`; this package is the thin
Python layer on top: the paper's model (:mod:`tillvib.paper`), the mechanism model,
field profiles, simulation, statistics, plots and the ``tillvib`` command line.
"""

from tillvib import paper  # the paper layer (MODEL.md §1)
from tillvib._core import (
    ConvergenceError,
    IntegrationError,
    ParameterError,
    TillvibError,
    UnstableError,
    __version__,
)
from tillvib.design import identify, optimize, sensitivity, sweep  # design studies
from tillvib.errors import ModelWarning
from tillvib.field import Field  # profile (MODEL.md §3)
from tillvib.implement import Implement
from tillvib.montecarlo import MonteCarloResult, monte_carlo  # montecarlo (MODEL.md §2.7)

# engine (MODEL.md §2.5, §2.7)
from tillvib.simulate import BatchResult, Trace, batch, simd, simulate

__all__ = [
    "BatchResult",
    "ConvergenceError",
    "Field",
    "Implement",
    "IntegrationError",
    "ModelWarning",
    "MonteCarloResult",
    "ParameterError",
    "TillvibError",
    "Trace",
    "UnstableError",
    "__version__",
    "batch",
    "identify",
    "monte_carlo",
    "optimize",
    "paper",
    "sensitivity",
    "simd",
    "simulate",
    "sweep",
]
