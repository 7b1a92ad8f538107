"""Validation of a fit: per-rate fits, leave-one-rate-out and model comparison."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..io.study import Study
from ..properties import CurveAnalysis, analyze_study
from .core import fit
from .curves import paper_curves, prepare_curves
from .problem import _goodness
from .result import FitResult


def fit_per_group(study: Study, model: str = "exponential", **kwargs: Any
                  ) -> dict[str, FitResult]:
    """Fit separately at each rate group (Danto & Woo 1993 practice)."""
    res = analyze_study(study)
    curves = prepare_curves(study, res, kwargs.pop("max_strain", 0.3), kwargs.pop("rate", "auto"))
    return {g: fit([c for c in curves if c.group == g], model, **kwargs) for g in study.groups}


def leave_one_rate_out(study: Study, model: str = "devita-slaughter", *,
                       analyses: Sequence[CurveAnalysis] | None = None, max_strain: float = 0.3,
                       mode: str = "specimen", max_points_per_curve: int | None = 500,
                       **kwargs: Any) -> pd.DataFrame:
    """Fit all rates but one, predict the held-out rate's curves, report the error."""
    res = list(analyses) if analyses is not None else analyze_study(study)
    curves = (paper_curves(study, res, max_strain) if mode == "paper"
              else prepare_curves(study, res, max_strain,
                                  max_points_per_curve=max_points_per_curve))
    rows = []
    groups = list(dict.fromkeys(c.group for c in curves))
    for g in groups:
        train = [c for c in curves if c.group != g]
        test = [c for c in curves if c.group == g]
        if not train:
            continue
        r = fit(train, model, max_strain=max_strain, **kwargs)
        y = np.concatenate([c.force_N for c in test])
        yhat = np.concatenate([c.area_mm2 * r.model.stress_along_MPa(c.time_s, c.log_strain,
                                                                     c.log_strain_rate_per_s)
                               for c in test])
        gd = _goodness(y, yhat)
        rows.append({"model": r.model.name, "held_out_group": g,
                     "held_out_rate_per_s": float(np.mean([c.strain_rate_per_s for c in test])),
                     "n_curves": len(test), "r2": gd["r2"], "rmse_N": gd["rmse_N"],
                     "nrmse": gd["nrmse"], "train_r2": r.goodness["r2"],
                     **{f"fit_{k}": v for k, v in r.values().items()}})
    return pd.DataFrame(rows)


def compare_models(study: Study, models: Sequence[str] | None = None, *,
                   analyses: Sequence[CurveAnalysis] | None = None, max_strain: float = 0.3,
                   mode: str = "specimen", max_points_per_curve: int | None = 500,
                   loro_done: Mapping[str, pd.DataFrame] | None = None) -> pd.DataFrame:
    """Fit every model to all rates and by leave-one-rate-out: AIC, BIC and held-out error.

    All models see the same thinned data, so their AIC/BIC are comparable.  ``loro_done``
    maps a model name to a leave-one-rate-out table already computed with these settings.
    """
    from ..models.base import REGISTRY

    res = list(analyses) if analyses is not None else analyze_study(study)
    rows = []
    for name in models or list(REGISTRY):
        r = fit(study, name, analyses=res, max_strain=max_strain, mode=mode,
                max_points_per_curve=max_points_per_curve)
        lo = (loro_done or {}).get(name)
        if lo is None:
            lo = leave_one_rate_out(study, name, analyses=res, max_strain=max_strain,
                                    mode=mode, max_points_per_curve=max_points_per_curve)
        rows.append({"model": name, "n_parameters": len(r.model.parameter_table),
                     "aic": r.aic, "bic": r.bic, "r2": r.goodness["r2"],
                     "rmse_N": r.goodness["rmse_N"],
                     "held_out_nrmse_mean": float(lo["nrmse"].mean()),
                     "held_out_rmse_N_mean": float(lo["rmse_N"].mean())})
    return pd.DataFrame(rows).sort_values("aic", ignore_index=True)
