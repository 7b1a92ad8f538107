"""Global multi-rate fitting of a constitutive model, prediction and validation
(ligfit/docs/model.md, "Fitting and prediction").

``curves`` prepares curves (elongation origin, per-specimen and per-(group, rate) average
curves), ``problem`` holds the least-squares problem, ``prepare`` checks a fit's options
(:class:`~.prepare.FitOptions`) and builds its problem and starts, ``core`` the fit (solve,
summary, follow-up fits), ``uncertainty`` the intervals and profile likelihood,
``identifiability`` the statement from the singular values, ``bootstrap`` the specimen
bootstrap, ``population`` the population fit (its joint problem ``population_problem``, its
band of new specimens ``band``), ``independent`` the validation on independent specimens,
``result`` the frozen :class:`FitResult`,
``conditions`` its typed :class:`FitConditions` (``result.settings``; FIT.json itself is read,
checked and written by :mod:`ligfit.io.fitfile`), ``forecast`` its predictions,
``text_report`` its plain-text report, ``validation`` leave-one-rate-out and
model comparison.
"""

from __future__ import annotations

from .conditions import BootstrapRecord, FitConditions
from .core import check_settings, fit, fit_per_specimen, fit_study
from .curves import FitCurve, average_curves, paper_curves, parse_origin, prepare_curves
from .population import fit_population
from .result import FitParameter, FitResult
from .uncertainty import CORRELATION_WARN, domain_interval, interval
from .validation import compare_models, fit_per_group, leave_one_rate_out, loro_verdict

__all__ = ["CORRELATION_WARN", "BootstrapRecord", "FitConditions", "FitCurve", "FitParameter",
           "FitResult", "average_curves", "check_settings", "compare_models", "domain_interval",
           "fit", "fit_per_group", "fit_per_specimen", "fit_population", "fit_study",
           "interval", "leave_one_rate_out", "loro_verdict", "paper_curves", "parse_origin",
           "prepare_curves"]
