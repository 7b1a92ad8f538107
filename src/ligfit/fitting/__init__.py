"""Global multi-rate fitting of a constitutive model, prediction and validation (SPEC §5).

One set of parameters is fitted to curves at several strain rates at once with
:func:`scipy.optimize.least_squares` (trust-region reflective, bounds, the model's
analytic Jacobian where it has one).  Positive parameters are optimised on a log
scale.  Residuals are weighted so that each curve counts equally by default
(a 0.003 1/s curve has ~100× more samples than a 0.3 1/s curve at 100 Hz).

Uncertainty: asymptotic standard errors from the Jacobian, scaled by the residual
variance; 95 % intervals use Student's t, on the log scale for parameters that must be
positive (so they never cross zero) and on the natural scale otherwise.  Residuals along
one curve are strongly autocorrelated (a curve is one specimen), so these are optimistic;
``bootstrap=B`` resamples specimens within each rate and refits, which is the honest
interval for between-specimen variation.
"""

from __future__ import annotations

from .core import fit
from .curves import FitCurve, average_curves, paper_curves, prepare_curves
from .result import FitResult
from .uncertainty import CORRELATION_WARN, interval
from .validation import compare_models, fit_per_group, leave_one_rate_out

__all__ = ["CORRELATION_WARN", "FitCurve", "FitResult", "average_curves", "compare_models",
           "fit", "fit_per_group", "interval", "leave_one_rate_out", "paper_curves",
           "prepare_curves"]
