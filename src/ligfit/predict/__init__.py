"""Prediction from a fitted model: ``forecast`` (a fit's force–elongation at a rate or a
loading history), ``extrapolation`` (the one rule of when a prediction extrapolates),
``prediction`` (prediction tables, per-specimen predictions), ``band`` (population bands of
new specimens), ``validation`` (predicting independent specimens and comparing),
``plan`` (specimens needed for a rate effect).

Each takes a fit result (:class:`ligfit.fitting.FitResult`) as its first argument; the
result itself imports none of them.
"""

from __future__ import annotations

from .band import population_band
from .extrapolation import extrapolation, extrapolation_notes
from .forecast import loading, predict
from .plan import plan
from .prediction import predict_specimen, prediction_table
from .validation import ValidationResult, validate_study

__all__ = ["ValidationResult", "extrapolation", "extrapolation_notes", "loading", "plan",
           "population_band", "predict", "predict_specimen", "prediction_table",
           "validate_study"]
