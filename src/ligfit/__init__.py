"""ligfit: tensile properties, SPSS-identical group statistics and rate-dependent fits for
ligaments and tendons."""

from __future__ import annotations

from ._version import __version__
from .errors import LigfitError
from .fitting import FitResult, average_curves, fit
from .io import Curve, Specimen, Study, load_study, read_curve
from .models import QLV, Blankevoort, DeVitaSlaughter, Exponential, QLVFung, get_model
from .properties import AnalysisSettings, CurveAnalysis, analyze_curve, properties_table
from .simulate import (
                       ConstantCrosshead,
                       ConstantLogRate,
                       LandingPulse,
                       Measured,
                       Simulation,
                       simulate,
)

__all__ = ["QLV", "AnalysisSettings", "Blankevoort", "ConstantCrosshead", "ConstantLogRate",
           "Curve", "CurveAnalysis", "DeVitaSlaughter", "Exponential", "FitResult",
           "LandingPulse", "LigfitError", "Measured", "QLVFung", "Simulation", "Specimen", "Study",
           "__version__", "analyze_curve", "average_curves", "fit", "get_model", "load_study",
           "properties_table", "read_curve", "simulate"]
