"""Validation of a fit: per-rate fits, leave-one-rate-out, model comparison, verdicts in words."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..core.constants import DEFAULT_MAX_STRAIN
from ..models.base import REGISTRY
from .core import fit
from .curves import paper_curves, prepare_curves
from .design import MIN_CURVES_PER_RATE, MIN_CURVES_TOTAL, design_of
from .problem import goodness_of_fit
from .result import FitResult

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..io.study import Study
    from ..properties.curve_analysis import CurveAnalysis
    from .curves import FitCurve

#: a held-out rate whose NRMSE (RMSE / force range) exceeds this is "not predicted"
LORO_NRMSE_FAIL = 0.10


def fit_per_group(study: Study, model: str = "exponential", *,
                  analyses: Sequence[CurveAnalysis | None] | None = None, **kwargs: Any
                  ) -> dict[str, FitResult]:
    """Fit separately at each rate group (Danto & Woo 1993 practice)."""
    curves = prepare_curves(study, analyses, kwargs.pop("max_strain", DEFAULT_MAX_STRAIN),
                            kwargs.pop("rate", "auto"),
                            origin=kwargs.pop("origin", "recorded"))
    return {g: fit([c for c in curves if c.group == g], model, **{"influence": False, **kwargs})
            for g in study.groups}


def leave_one_rate_out(study: Study, model: str = "devita-slaughter", *,
                       analyses: Sequence[CurveAnalysis | None] | None = None,
                       max_strain: float = DEFAULT_MAX_STRAIN, mode: str = "specimen",
                       max_points_per_curve: int | None = 500, origin: str = "recorded",
                       initial: Mapping[str, float] | FitResult | None = None,
                       **kwargs: Any) -> pd.DataFrame:
    """Fit all rates but one, predict the held-out rate's curves, report the error.

    With ``origin='fit'`` the held-out curves are predicted from their recorded origin
    (their slack is not known without fitting them).

    Parameters
    ----------
    initial : mapping or FitResult, optional
        Start of every refit: parameter name -> value in its unit, or a fit whose values are
        used.  Passing the all-rates optimum (a warm start) makes each refit converge in a
        few iterations (QLV on the demo: about 5× faster) with the same held-out error; the
        default starts from the model's default parameters (a cold start).
    **kwargs
        Passed to :func:`~ligfit.fitting.fit` (``fixed``, ``bounds``, ``n_starts``, ...).
    """
    if isinstance(initial, FitResult):
        initial = initial.values()
    if initial is not None:
        kwargs["initial"] = {k: float(v) for k, v in initial.items()
                             if k not in (kwargs.get("fixed") or {})}
    held = "recorded" if origin == "fit" else origin
    if mode == "paper":
        curves = paper_curves(study, analyses, max_strain, origin=held)
    else:
        curves = prepare_curves(study, analyses, max_strain,
                                max_points_per_curve=max_points_per_curve, origin=held)
    rows = []
    # held out by distinct rate (the design check's: within 10 % or one crosshead speed),
    # not by group: a group tested at several rates keeps its other rates in training
    design = design_of(curves)
    key = [design.rate_index(float(c.strain_rate_per_s)) for c in curves]
    for rk in sorted(set(key)):
        train = [c for c, k in zip(curves, key, strict=True) if k != rk]
        test = [c for c, k in zip(curves, key, strict=True) if k == rk]
        if not train:
            continue
        names = list(dict.fromkeys(c.group for c in test))
        g = names[0] if len(names) == 1 else f"{design.rates[rk].rate_per_s:g}"
        rows.append(_held_out_row(fit(train, model, max_strain=max_strain,
                                      **{"influence": False, **kwargs}), test, g))
    return pd.DataFrame(rows)


def _held_out_row(r: FitResult, test: Sequence[FitCurve], group: str) -> dict[str, Any]:
    """A leave-one-rate-out row: the fit ``r`` of the other rates predicting the held-out
    curves ``test`` (labelled ``group``): R², RMSE (N), NRMSE, the training R², the fitted
    values."""
    y = np.concatenate([c.force_N for c in test])
    yhat = np.concatenate([c.area_mm2 * r.model.stress_along_MPa(c.time_s, c.log_strain,
                                                                 c.log_strain_rate_per_s)
                           for c in test])
    gd = goodness_of_fit(y, yhat)
    return {"model": r.model.name, "held_out_group": group,
            "held_out_rate_per_s": float(np.mean([c.strain_rate_per_s for c in test])),
            "n_curves": len(test),
            "n_specimens": int(sum(c.n_specimens for c in test)),
            "r2": gd["r2"], "rmse_N": gd["rmse_N"],
            "nrmse": gd["nrmse"], "train_r2": r.goodness["r2"],
            **{f"fit_{k}": v for k, v in r.values().items()}}


def distinct_rates(study: Study, analyses: Sequence[CurveAnalysis | None] | None = None,
                   max_strain: float = 0.3, origin: str = "recorded") -> list[float]:
    """The distinct rates (1/s) of a study's included specimens, as the design check
    (:func:`ligfit.fitting.design.design_of`) merges them: within 10 % or from one crosshead
    speed; a ``ramps`` record contributes each of its ramps."""
    st = study.included()
    if analyses is not None and len(analyses) == len(study.specimens) != len(st.specimens):
        analyses = [a for sp, a in zip(study.specimens, analyses, strict=True)
                    if not sp.excluded]
    curves = prepare_curves(st, analyses, max_strain, max_points_per_curve=50,
                            origin="recorded" if origin == "fit" else origin)
    return [r.rate_per_s for r in design_of(curves).rates]


def loro_verdict(loro: pd.DataFrame, comparison: pd.DataFrame | None = None) -> str:
    """Leave-one-rate-out in words: which held-out rates the model fails, and better models.

    A held-out rate is failed when its NRMSE exceeds :data:`LORO_NRMSE_FAIL` or its R² is
    below 0; a model with fewer parameters whose mean held-out NRMSE is lower is named.
    Every held-out rate is given with its n; a held-out rate with fewer than 2 curves is
    "too few curves for a verdict" (and the whole verdict is, when every held-out rate is,
    or fewer than 3 curves are held out in all).
    """
    if loro is None or not len(loro):
        return ""
    name = str(loro["model"].iloc[0])
    bad = []
    # n: specimens behind a held-out rate (a paper-mode average curve stands for several)
    col = next((c for c in ("n_specimens", "n_curves") if c in loro.columns), None)
    counts = [int(v) for v in loro[col]] if col else [MIN_CURVES_TOTAL] * len(loro)
    total = sum(counts)
    few = [f"{r.held_out_group} (n = {k})" for r, k in zip(loro.itertuples(), counts,
                                                           strict=True)
           if k < MIN_CURVES_PER_RATE]
    for r, k in zip(loro.itertuples(), counts, strict=True):
        r2 = float(r.r2)
        n = f", n = {k}" if col else ""
        if (math.isfinite(r2) and r2 < 0) or float(r.nrmse) > LORO_NRMSE_FAIL:
            bad.append(f"{r.held_out_group} (NRMSE {float(r.nrmse):.3f}, R² {r2:.3f}{n})")
    if total < MIN_CURVES_TOTAL or (few and len(few) == len(loro)):
        return (f"leave-one-rate-out: too few curves for a verdict on {name} ("
                + (f"{total} held-out curves in all" if total < MIN_CURVES_TOTAL else
                   "one curve at every held-out rate: " + ", ".join(few))
                + f"; at least {MIN_CURVES_PER_RATE} per rate and {MIN_CURVES_TOTAL} in all); "
                f"held-out NRMSE at most {float(loro['nrmse'].max()):.3f}")
    if bad:
        text = (f"leave-one-rate-out: {name} fails to predict the held-out rate(s) "
                f"{'; '.join(bad)} (threshold NRMSE {LORO_NRMSE_FAIL:g} or R² < 0)")
    else:
        text = (f"leave-one-rate-out: {name} predicts every held-out rate (NRMSE at most "
                f"{float(loro['nrmse'].max()):.3f} <= {LORO_NRMSE_FAIL:g}, R² >= 0)")
    if few:
        text += (f"; too few curves for a verdict at {', '.join(few)} (fewer than "
                 f"{MIN_CURVES_PER_RATE} per rate)")
    return text + _simpler_models(comparison, name)


def _simpler_models(comparison: pd.DataFrame | None, name: str) -> str:
    """The models of ``comparison`` with fewer parameters than ``name`` and a lower mean
    held-out NRMSE, as a clause ('' when none or no comparison)."""
    if comparison is None or not len(comparison) or name not in set(comparison["model"]):
        return ""
    me = comparison[comparison["model"] == name].iloc[0]
    better = comparison[(comparison["n_parameters"] < me["n_parameters"])
                        & (comparison["held_out_nrmse_mean"] < me["held_out_nrmse_mean"])]
    if not len(better):
        return ""
    names = ", ".join(f"{b.model} ({b.n_parameters} parameters, mean held-out NRMSE "
                      f"{b.held_out_nrmse_mean:.3f})" for b in better.itertuples())
    return (f"; simpler model(s) predict the held-out rates better than {name} (mean "
            f"NRMSE {me['held_out_nrmse_mean']:.3f}): {names}")


def compare_models(study: Study, models: Sequence[str] | None = None, *,
                   analyses: Sequence[CurveAnalysis | None] | None = None,
                   max_strain: float = DEFAULT_MAX_STRAIN, mode: str = "specimen",
                   max_points_per_curve: int | None = 500,
                   loro_done: Mapping[str, pd.DataFrame] | None = None,
                   fits_done: Mapping[str, FitResult] | None = None,
                   origin: str = "recorded", n_starts: int = 1) -> pd.DataFrame:
    """Fit every model to all rates and by leave-one-rate-out: AIC, BIC and held-out error.

    All models see the same samples, so their AIC/BIC are comparable.  ``fits_done`` and
    ``loro_done`` map a model name to a fit / leave-one-rate-out table already computed with
    these settings (the comparison then reports exactly that fit's R²).
    """
    rows = comparison_rows(study, models, analyses=analyses, max_strain=max_strain, mode=mode,
                           max_points_per_curve=max_points_per_curve, loro_done=loro_done,
                           fits_done=fits_done, origin=origin, n_starts=n_starts)
    return comparison_table(rows)


def comparison_table(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """The rows of :func:`comparison_rows` as the comparison table, lowest AIC first."""
    return pd.DataFrame(list(rows)).sort_values("aic", ignore_index=True)


def comparison_rows(study: Study, models: Sequence[str] | None = None, *,
                    analyses: Sequence[CurveAnalysis | None] | None = None,
                    max_strain: float = DEFAULT_MAX_STRAIN, mode: str = "specimen",
                    max_points_per_curve: int | None = 500,
                    loro_done: Mapping[str, pd.DataFrame] | None = None,
                    fits_done: Mapping[str, FitResult] | None = None,
                    origin: str = "recorded", n_starts: int = 1) -> list[dict[str, Any]]:
    """One row of :func:`compare_models` per model, in the order given (same arguments)."""
    rows = []
    for name in models or list(REGISTRY):
        r = (fits_done or {}).get(name)
        if r is None:
            r = fit(study, name, analyses=analyses, max_strain=max_strain, mode=mode,
                    max_points_per_curve=max_points_per_curve, origin=origin,
                    n_starts=n_starts, influence=False)
        lo = (loro_done or {}).get(name)
        if lo is None:
            # each refit starts from the all-rates optimum (warm start)
            lo = leave_one_rate_out(study, name, analyses=analyses, max_strain=max_strain,
                                    mode=mode, max_points_per_curve=max_points_per_curve,
                                    origin=origin, initial=r)
        rows.append({"model": name, "n_parameters": len(r.model.parameter_table),
                     "aic": r.aic, "bic": r.bic, "r2": r.goodness["r2"],
                     "rmse_N": r.goodness["rmse_N"],
                     "held_out_nrmse_mean": float(lo["nrmse"].mean()),
                     "held_out_rmse_N_mean": float(lo["rmse_N"].mean())})
    return rows
