"""Design studies on the mechanism model (docs/model.md §2): parameter sweeps, bounded
geometry optimisation, normalised sensitivities and least-squares identification of
soil-contact parameters from measurements. Parameters are named by their docs/model.md §2.6
path (:mod:`tillvib.design.paths`); the metrics are in :mod:`tillvib.design.metrics`."""

from tillvib.design.identify import IdentificationResult, Measurement, identify
from tillvib.design.metrics import METRICS, linear_metrics
from tillvib.design.optimize import OptimizationResult, optimize
from tillvib.design.sensitivity import SensitivityResult, sensitivity
from tillvib.design.sweep import SweepTable, sweep
from tillvib.paths import get_param, numeric_paths, with_params

__all__ = [
    "METRICS",
    "IdentificationResult",
    "Measurement",
    "OptimizationResult",
    "SensitivityResult",
    "SweepTable",
    "get_param",
    "identify",
    "linear_metrics",
    "numeric_paths",
    "optimize",
    "sensitivity",
    "sweep",
    "with_params",
]
