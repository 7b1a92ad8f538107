"""Global multi-rate fitting of a constitutive model, prediction and validation
(ligfit/docs/model.md, "Fitting and prediction").

``curves`` prepares curves (elongation origin, per-specimen and per-(group, rate) average
curves), ``problem`` holds the least-squares problem, ``core`` the fit, ``uncertainty`` the
intervals, identifiability and bootstrap, ``result`` the frozen :class:`FitResult`,
``conditions`` its typed :class:`FitConditions` (``result.settings``; FIT.json itself is read,
checked and written by :mod:`ligfit.io.fitfile`), ``forecast`` its predictions,
``text_report`` its plain-text report, ``validation`` leave-one-rate-out and
model comparison.
"""

from __future__ import annotations

from .conditions import BootstrapRecord, FitConditions
from .core import check_settings, fit, fit_per_specimen, fit_study
from .curves import FitCurve, average_curves, paper_curves, parse_origin, prepare_curves
from .independent import ValidationResult, validate_study
from .population import fit_population, population_band
from .result import FitParameter, FitResult, format_relative
from .uncertainty import CORRELATION_WARN, domain_interval, interval
from .validation import compare_models, fit_per_group, leave_one_rate_out, loro_verdict

__all__ = ["CORRELATION_WARN", "BootstrapRecord", "FitConditions", "FitCurve", "FitParameter",
           "FitResult", "average_curves",
           "check_settings", "compare_models", "domain_interval", "fit", "fit_per_group",
           "format_relative", "interval", "leave_one_rate_out", "loro_verdict", "paper_curves",
           "parse_origin", "prepare_curves", "ValidationResult", "validate_study",
           "fit_per_specimen", "fit_study", "fit_population", "population_band"]
