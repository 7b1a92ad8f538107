"""FIT.json's fields declared once: name, type, allowed values or range, unit, meaning.

The declaration is used three ways, so that a value ligfit writes is one it reads:

* the writer: :class:`ligfit.fitting.FitParameter` writes exactly
  :data:`PARAMETER_FIELDS` (``tests/test_fit_schema.py`` holds the two to the same names),
  an interval's ``scale`` is one of :data:`SCALES` (what
  :func:`ligfit.fitting.uncertainty.interval_scale` returns), and
  :func:`ligfit.io.fitfile.write_fit_json` checks its mapping with the reader's checks
  before it writes;
* the reader: :func:`ligfit.io.fitfile.check_fit` checks every declared field with
  :func:`ligfit.core.fields.check_fields` (type, range, allowed values, named by field);
* other tools: :func:`fit_json_schema` is a JSON Schema (draft 2020-12) of FIT.json built
  from the same tables, printed by ``ligfit docs --schema fit``.

Each field is a :class:`ligfit.core.fields.Field` (the overrides file and
``ligfit-outputs.json`` declare theirs the same way).  The sections of FIT.json whose checks
need more than one field at a time (a population's matrices of matching sizes, the
model's parameter domains, ``settings.options``) keep their own checks in
:mod:`.fitfile`, and the schema describes them as far as JSON Schema can.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..core.constants import MAX_AREA_MM2, MAX_LENGTH_MM, MAX_STRAIN_LIMIT
from ..core.fields import MAX_WHOLE, Field, field_schema, object_schema

#: the scales an asymptotic interval is built on (``parameters.<name>.scale``): ``linear``
#: value ± t·SE, ``log`` for a positive parameter (value ×/÷ exp(t·SE/value)), ``logit``
#: for one bounded on both sides within a unit span (QLV's g1, g2)
SCALES = ("linear", "log", "logit")
#: ``parameters.<name>.at_bound``: the side of the search bounds a value sits on
BOUND_SIDES = ("lower", "upper")
#: the fit modes FIT.json's ``settings.mode`` records
MODES = ("specimen", "paper")

#: one fitted (or fixed) parameter: ``parameters.<name>`` (and, without the last five,
#: ``specimens[i].parameters.<name>``); the unit of a value is the parameter's ``unit``
PARAMETER_FIELDS: tuple[Field, ...] = (
    Field("value", "number", "the fitted (or fixed) value, in the parameter's unit",
          required=True),
    Field("stderr", "number", "asymptotic standard error (null: not finite)", null=True,
          low=0.0),
    Field("ci95", "interval", "the reported 95 % interval (ci_method says which); an end "
          "null where the data do not bound the parameter", null=True),
    Field("unit", "text", "the parameter's unit (names carry it: K_MPa)"),
    Field("fixed", "flag", "held at its value, not fitted"),
    Field("at_bound", "choice", "the search bound the value sits on, or null",
          null=True, choices=BOUND_SIDES),
    Field("scale", "choice", "the scale the asymptotic interval is built on", null=True,
          choices=SCALES),
    Field("ci_method", "text", "how ci95 was computed (asymptotic, profile, fixed, ...)"),
    Field("asymptotic_ci95", "interval", "asymptotic 95 % interval on the scale",
          null=True),
    Field("profile_ci95", "interval", "profile-likelihood 95 % interval", null=True),
    Field("bootstrap_ci95", "interval", "bootstrap 95 % interval", null=True),
    Field("bootstrap_stderr", "number", "bootstrap standard error", null=True, low=0.0),
    Field("robust_ci95", "interval", "cluster-robust (specimen sandwich) 95 % interval",
          null=True),
    Field("white_ci95", "interval", "the white-noise interval, kept when ci95 is a robust "
          "one", null=True),
    Field("white_stderr", "number", "the white-noise standard error", null=True, low=0.0),
    Field("white_ci_method", "text", "how white_ci95 was computed", null=True),
    Field("bootstrap_method", "text", "how bootstrap_ci95 was computed (percentile, ...)",
          null=True),
    Field("bootstrap_studentized_ci95", "interval", "bootstrap-t 95 % interval (studentized "
          "on the cluster-robust standard error)", null=True),
)
#: the parameter fields of one specimen of a population fit (``specimens[i].parameters``):
#: no whole-fit interval (asymptotic, profile, bootstrap, robust, white)
_WHOLE_FIT_ONLY = ("asymptotic_ci95", "profile_ci95", "bootstrap_ci95", "bootstrap_stderr",
                   "robust_ci95", "white_ci95", "white_stderr", "bootstrap_studentized_ci95")
SPECIMEN_PARAMETER_FIELDS = tuple(f for f in PARAMETER_FIELDS
                                  if f.name not in _WHOLE_FIT_ONLY)

#: goodness of fit (``goodness``, every ``curves[i]`` and ``specimens[i]``)
GOODNESS_FIELDS: tuple[Field, ...] = (
    Field("r2", "number", "coefficient of determination (null: not finite)", null=True),
    Field("rmse_N", "number", "root-mean-square residual", unit="N", null=True, low=0.0),
    Field("nrmse", "number", "RMSE over the force range", null=True, low=0.0),
    Field("n", "whole", "samples fitted", low=0.0, high=MAX_WHOLE),
    Field("residual_lag1_median", "number", "median over curves of the lag-1 "
          "autocorrelation of the residuals", null=True, low=-1 - 1e-9, high=1 + 1e-9),
    Field("specimen_scatter_ratio", "number", "between-specimen over within-curve residual "
          "variance (1: specimens agree with the shared curve)", null=True, low=0.0),
)

#: one fitted curve (``curves[i]``), besides its goodness
CURVE_FIELDS: tuple[Field, ...] = (
    Field("specimen", "text", "the specimen's id", required=True),
    Field("strain_rate_per_s", "number", "the curve's strain rate", unit="1/s",
          required=True, low=0.0, low_open=True),
    Field("origin_mm", "number", "the elongation origin in the export's frame", unit="mm",
          null=True),
    Field("origin_stderr_mm", "number", "its standard error (origin = fit)", unit="mm",
          null=True),
    Field("group", "text", "the specimen's group"),
    Field("rate_definition", "text", "how the rate was defined (measured, crosshead)"),
    Field("residual_lag1", "number", "lag-1 autocorrelation of the curve's residuals",
          null=True, low=-1 - 1e-9, high=1 + 1e-9),
    Field("effective_n", "number", "samples worth of independent information (n reduced "
          "for residual correlation)", null=True, low=0.0),
)

#: the single-valued fields of ``settings`` (the rest: :mod:`.fitfile`)
SETTINGS_FIELDS: tuple[Field, ...] = (
    Field("max_strain", "number", "engineering-strain cut-off ΔL/L0 of the fitted samples",
          null=True, low=0.0, low_open=True, high=MAX_STRAIN_LIMIT),
    Field("reference_area_mm2", "number", "area of a prediction that gives none",
          unit="mm²", required=True, low=0.0, low_open=True, high=MAX_AREA_MM2),
    Field("reference_length_mm", "number", "length of a prediction that gives none",
          unit="mm", required=True, low=0.0, low_open=True, high=MAX_LENGTH_MM),
    Field("mode", "text", f"fit mode ({', '.join(MODES)})"),
    Field("origin", "text", "elongation origin: recorded, preload:N or fit"),
    Field("rate_definition", "text", "measured, crosshead, nominal or mixed", null=True),
    Field("optimizer", "text", "how the least squares ran", null=True),
    Field("intervals", "text", "which interval ci95 reports", null=True),
    Field("strain_measure", "text", "strain measure of the fit", null=True),
    Field("samples", "text", "which samples were fitted", null=True),
    Field("data", "text", "the data's provenance (SYNTHETIC, measured)", null=True),
    Field("population", "flag", "a population (mixed-effects) fit"),
    Field("rates_per_s", "numbers", "the distinct fitted strain rates", unit="1/s",
          low=0.0, low_open=True),
)

#: the run of the optimiser (top level)
RUN_FIELDS: tuple[Field, ...] = (
    Field("success", "flag", "the optimiser converged"),
    Field("nfev", "whole", "function evaluations", low=0.0, high=MAX_WHOLE),
    Field("aic", "number", "Akaike information criterion", null=True),
    Field("bic", "number", "Bayesian information criterion", null=True),
    Field("condition_number", "number", "of the scaled Jacobian", null=True),
)


def fit_json_schema(model_names: Sequence[str], format_version: int) -> dict[str, Any]:
    """A JSON Schema (draft 2020-12) of FIT.json, from the declarations of this module.

    Parameters
    ----------
    model_names
        The registered models (``model``'s allowed values).
    format_version
        The largest ``format_version`` this ligfit reads.
    """
    goodness = object_schema(GOODNESS_FIELDS, "goodness of fit")
    curve = object_schema((*CURVE_FIELDS, *GOODNESS_FIELDS), "one fitted curve")
    specimen_param = object_schema(SPECIMEN_PARAMETER_FIELDS)
    matrix = {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://ligfit.invalid/schema/fit.json",
        "title": "ligfit FIT.json",
        "description": "A fit written by 'ligfit fit' (ligfit docs file-formats). Keys not "
                       "listed are allowed (a newer ligfit may add some) and ignored. Checks "
                       "JSON Schema cannot express (each parameter inside its model's "
                       "domain, matrices of matching sizes, settings.options) are made by "
                       "ligfit when it reads the file.",
        "type": "object",
        "required": ["model", "parameters", "settings"],
        "properties": {
            "format_version": {"type": "integer", "minimum": 1, "maximum": format_version,
                               "description": "the FIT.json layout (absent: 1)"},
            "model": {"enum": list(model_names), "description": "the fitted model"},
            "ligfit_version": {"type": "string"},
            "message": {"type": "string", "description": "the optimiser's message"},
            "parameters": {"type": "object", "description": "parameter name -> estimate",
                           "additionalProperties": object_schema(PARAMETER_FIELDS)},
            "correlation": {"type": "object", "additionalProperties": {
                "type": "object", "additionalProperties": {
                    "anyOf": [{"type": "number", "minimum": -1.000001, "maximum": 1.000001},
                              {"type": "null"}]}}},
            "goodness": goodness,
            "curves": {"type": "array", "items": curve},
            "settings": object_schema(SETTINGS_FIELDS, "the conditions of the fit"),
            **{f.name: field_schema(f) for f in RUN_FIELDS},
            "warnings": {"type": "array", "items": {"type": "string"}},
            "identifiability": {"type": "object"},
            "well_determined": {"type": "array", "items": {"type": "object"}},
            "population": {"type": "object", "properties": {
                "log_mean": {"type": "array", "items": {"type": "number"}},
                "log_covariance": matrix, "log_mean_covariance": matrix,
                "n_specimens": {"type": "integer", "minimum": 2}}},
            "specimens": {"type": "array", "items": {
                "type": "object", "required": ["specimen"],
                "properties": {"specimen": {"type": "string"},
                               "parameters": {"type": "object",
                                              "additionalProperties": specimen_param},
                               **goodness["properties"]}}},
        },
    }


__all__ = ["BOUND_SIDES", "CURVE_FIELDS", "GOODNESS_FIELDS", "MODES", "PARAMETER_FIELDS",
           "RUN_FIELDS", "SCALES", "SETTINGS_FIELDS", "SPECIMEN_PARAMETER_FIELDS",
           "fit_json_schema"]
