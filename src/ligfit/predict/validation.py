"""Validation on independent specimens (the reference study's Fig. 6d): predict every curve
of a study that the fit has not seen, along its own measured history and geometry, and
compare with what was measured.

Each curve is prepared exactly as the fit prepared its own data (same cut-off, rate
definition), then predicted with the fitted model.  Per curve: R², RMSE, NRMSE (RMSE over
the measured force range), the force error (predicted − measured, N) at 10, 20 and 30 %
strain where the curve reaches them and at its cut-off, and whether it is an extrapolation
(``extrapolated``: the one rule of :mod:`ligfit.predict.prediction`, rate and strain reached).  Per
rate: the means, and the mean *bias* (mean predicted − measured force over mean measured
force).

The verdict, in words, follows a fixed rule:

* every rate's mean NRMSE ≤ ``GOOD_NRMSE`` → the fit predicts the independent specimens;
* else, when the bias of two rates differs by more than ``RATE_BIAS_SPREAD`` (a fraction of
  the force) and by more than twice the standard error of that difference (the scatter of
  the curves' own biases) → a **rate-dependent error**: the fitted rate dependence does not
  match;
* else → errors that do not differ between rates beyond that scatter: level or shape, not
  the rate effect.

Before any of these, the design (:mod:`.design`): rates within 10 % of each other or from one
crosshead speed are one rate, every bias is given with its n, and with fewer than 2 curves at
a rate (or 3 in all) the verdict is "too few curves for a verdict".
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..core.constants import DEFAULT_MAX_STRAIN
from ..core.errors import ExtrapolationWarning, FitError
from ..core.settings import VALIDATION_STRAINS
from ..fitting.curves import prepare_curves
from ..fitting.design import MIN_CURVES_PER_RATE, design_of
from ..fitting.problem import goodness_of_fit
from .extrapolation import RATE_FACTOR, extrapolation
from .forecast import predict

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..fitting.curves import FitCurve
    from ..fitting.design import Design
    from ..fitting.record import FitRecord

if TYPE_CHECKING:  # pragma: no cover
    from ..io.study import Study

GOOD_NRMSE = 0.05
RATE_BIAS_SPREAD = 0.05
STRAINS = VALIDATION_STRAINS  # declared with the other settings
COLUMNS = ["specimen", "strain_rate_per_s", "n", "r2", "rmse_N", "nrmse", "extrapolated"]


def _err_col(s: float) -> str:
    return f"force_error_N_at_strain_{s:g}"


@dataclass(frozen=True)
class ValidationResult:
    """Per-curve table, per-rate summary, verdict and figure data of a validation."""

    table: pd.DataFrame
    per_rate: pd.DataFrame
    verdict: str
    fitted_rates_per_s: list[float]
    max_strain: float
    average: pd.DataFrame = field(repr=False, default_factory=pd.DataFrame)
    predicted: pd.DataFrame = field(repr=False, default_factory=pd.DataFrame)
    history: pd.DataFrame = field(repr=False, default_factory=pd.DataFrame)
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        def rows(df: pd.DataFrame) -> list[dict[str, Any]]:
            return [{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                     for k, v in r.items()} for r in df.to_dict("records")]

        return {"curves": rows(self.table), "per_rate": rows(self.per_rate),
                "verdict": self.verdict, "fitted_rates_per_s": self.fitted_rates_per_s,
                "max_strain": self.max_strain, "warnings": self.warnings,
                "rules": {"good_nrmse": GOOD_NRMSE, "rate_bias_spread": RATE_BIAS_SPREAD,
                          "rate_dependent": "bias difference > rate_bias_spread and > 2 SE",
                          "bias": "mean(predicted - measured) / mean(measured) per rate",
                          "extrapolated": "rate more than a factor 2 outside the fitted "
                                          "rates, or strain beyond the largest measured at "
                                          "the nearest fitted rate (ligfit.predict.prediction)"}}


def validate_study(result: FitRecord, study: Study, *, max_strain: float | None = None,
                   strains: tuple[float, ...] = STRAINS) -> ValidationResult:
    """Predict every curve of an independent ``study`` with ``result`` and compare.

    Parameters
    ----------
    result : FitRecord
        A fit (from :func:`ligfit.fit` or ``FIT.json``).
    study : Study
        Independent specimens (own geometry, rates and measured histories).
    max_strain : float, optional
        Cut-off (engineering strain); default the fit's own.
    strains : tuple of float
        Strains at which the force error is reported.

    Returns
    -------
    ValidationResult
    """
    cut = float(max_strain if max_strain is not None
                else result.settings.max_strain or DEFAULT_MAX_STRAIN)
    study, notes = _independent(result, study)
    origin = str(result.settings.origin)
    if origin == "fit":
        notes.append("the fit estimated a slack per fitted specimen (origin 'fit'), which does "
                     "not carry over to new specimens: their elongation is used as recorded")
        origin = "recorded"
    curves = prepare_curves(study, max_strain=cut, rate=result.settings.rate_option or "auto",
                            max_points_per_curve=None, origin=origin,
                            history=result.model.has_memory)
    fitted = result.settings.fitted_rates_per_s
    if not curves:
        raise FitError("the validation study has no curves")
    m = result.model
    preds = [c.area_mm2 * m.stress_along_MPa(c.time_s, c.log_strain, c.log_strain_rate_per_s)
             for c in curves]
    table = pd.DataFrame([_curve_row(result, c, yhat, cut, strains)
                          for c, yhat in zip(curves, preds, strict=True)])
    table = table[COLUMNS + [k for k in table.columns if k not in COLUMNS]]
    # curves are grouped by distinct rate (design.design_of): rates within 10 % of each
    # other or from one crosshead speed are one rate (the ramps of multi-ramp records
    # differ in the last digits; one speed on specimens of several lengths gives several
    # nominal rates that differ only by length)
    design = design_of(curves)
    per_rate = _per_rate(table, curves, design, strains)
    note = _extrapolation_note(result, per_rate, fitted)
    if note:
        notes.append(note)
    fit_design = (result.identifiability or {}).get("design") or {}
    if fit_design.get("n_rates") == 1 and result.model.rate_parameters:
        notes.append("the fit rests on one distinct rate (rates within 10 % or from one "
                     "crosshead speed), so its rate dependence ("
                     f"{', '.join(result.model.rate_parameters)}) is not determined by "
                     "rate: a prediction at another rate tests a guess")
    carried = _carried_by_one_curve(table, curves, per_rate, design, strains)
    if carried:
        notes.append(carried)
    verdict = _verdict(per_rate, notes, design)
    avg, pred, hist = _figure_data(result, curves, preds, cut)
    return ValidationResult(table=table, per_rate=per_rate, verdict=verdict,
                            fitted_rates_per_s=fitted, max_strain=cut, average=avg,
                            predicted=pred, history=hist, warnings=notes)


def _independent(result: FitRecord, study: Study) -> tuple[Study, list[str]]:
    """The included specimens of ``study`` and notes: which were left out (excluded), and
    which carry the ids of specimens ``result`` was fitted to (not independent).

    Raises
    ------
    FitError
        Every specimen is excluded.
    """
    notes = []
    kept = study.included()  # excluded specimens are shown nowhere in a validation's numbers
    if not len(kept):
        raise FitError("every specimen of the validation study is excluded; keep at least one")
    if len(kept) < len(study):
        notes.append(f"left out {len(study) - len(kept)} excluded specimen(s): "
                     + ", ".join(sp.id for sp in study.excluded_specimens))
    fitted_ids = {str(c.get("specimen")) for c in result.curves}
    same = [sp.id for sp in kept.specimens if sp.id in fitted_ids]
    if same:
        notes.append(f"not independent: specimen(s) {', '.join(same)} have the ids of "
                     f"specimens the fit was made from ({len(same)} of {len(kept)}); if they "
                     "are the same specimens this only re-measures the fit: validate on "
                     "specimens that were not fitted")
    return kept, notes


def _curve_row(result: FitRecord, c: FitCurve, yhat: np.ndarray, cut: float,
               strains: tuple[float, ...]) -> dict[str, Any]:
    """One curve's row: goodness of the prediction ``yhat`` (N), whether it extrapolates,
    its bias (N), and the force errors (predicted − measured, N) at ``strains`` and at the
    cut-off ``cut`` (engineering strain)."""
    g = goodness_of_fit(c.force_N, yhat)
    rate = float(c.strain_rate_per_s)
    # the one extrapolation rule (ligfit.predict.prediction): the rate, or the strain reached
    reach = float(np.max(c.elongation_mm)) / c.length_mm if len(c.elongation_mm) else 0.0
    ext = extrapolation(result, rate, reach)
    row: dict[str, Any] = {"specimen": c.specimen if c.ramp is None
                           else f"{c.specimen} ramp {c.ramp + 1}", "group": c.group,
                           "strain_rate_per_s": rate, "n": g["n"], "r2": g["r2"],
                           "rmse_N": g["rmse_N"], "nrmse": g["nrmse"],
                           "extrapolated": ext.rate_outside or bool(ext.beyond(reach)),
                           "bias_N": float(np.mean(yhat - c.force_N)),
                           "mean_force_N": float(np.mean(c.force_N))}
    row.update(_force_errors(c, yhat, cut, strains))
    row["force_error_N_at_cutoff"] = float(yhat[-1] - c.force_N[-1])
    row["strain_at_cutoff"] = float(c.elongation_mm[-1] / c.length_mm)
    return row


def _force_errors(c: FitCurve, yhat: np.ndarray, cut: float, strains: tuple[float, ...]
                  ) -> dict[str, float]:
    """Predicted − measured force (N) at each of ``strains`` the curve reaches within the
    cut-off ``cut``, NaN at the others."""
    order = np.argsort(c.elongation_mm, kind="stable")
    xs = c.elongation_mm[order]
    # a curve cut at 30 % ends on the last (kept) sample below it (0.29998): the strain
    # at the cut-off is on the curve to within its last step
    last_step = float(xs[-1] - xs[-2]) if xs.size > 1 else 0.0
    out = {}
    for s in strains:
        target = s * c.length_mm
        if s <= cut + 1e-12 and xs[0] <= target <= xs[-1] + last_step:
            out[_err_col(s)] = float(np.interp(target, xs, yhat[order])
                                     - np.interp(target, xs, c.force_N[order]))
        else:
            out[_err_col(s)] = float("nan")
    return out


def _per_rate(table: pd.DataFrame, curves: list[FitCurve], design: Design,
              strains: tuple[float, ...]) -> pd.DataFrame:
    """Per distinct rate of ``design``: curves, mean and worst NRMSE, mean R² and RMSE (N),
    bias fraction with its standard error, whether any curve extrapolates, mean force
    errors (N)."""
    rate_key = pd.Series([design.rates[design.rate_index(float(c.strain_rate_per_s))].rate_per_s
                          for c in curves], index=table.index)
    rel_bias = table["bias_N"] / table["mean_force_N"]
    per = []
    for rate, d in table.groupby(rate_key, sort=True):
        rb = rel_bias.loc[d.index]
        per.append({"strain_rate_per_s": float(rate),
                    "rates_per_s": design.rates[design.rate_index(float(rate))].label,
                    "n_curves": len(d),
                    "nrmse_mean": float(d["nrmse"].mean()), "nrmse_max": float(d["nrmse"].max()),
                    "r2_mean": float(d["r2"].mean()), "rmse_N_mean": float(d["rmse_N"].mean()),
                    "bias_fraction": float(d["bias_N"].sum() / d["mean_force_N"].sum()),
                    "bias_fraction_se": (float(rb.std(ddof=1) / np.sqrt(len(rb)))
                                         if len(rb) > 1 else float("nan")),
                    "extrapolated": bool(d["extrapolated"].any()),
                    **{_err_col(s) + "_mean": float(d[_err_col(s)].mean()) for s in strains},
                    "force_error_N_at_cutoff_mean": float(d["force_error_N_at_cutoff"].mean())})
    return pd.DataFrame(per)


def _extrapolation_note(result: FitRecord, per_rate: pd.DataFrame, fitted: list[float]
                        ) -> str:
    """Which rates lie outside the ``fitted`` rates (1/s) by more than the factor of the one
    rule (:mod:`ligfit.predict.prediction`), and at which the curves reach strains beyond those
    measured ('' when none extrapolates)."""
    ext = per_rate.loc[per_rate["extrapolated"], "strain_rate_per_s"].tolist()
    if not ext:
        return ""
    lo, hi = (min(fitted), max(fitted)) if fitted else (float("nan"), float("nan"))
    far = [r for r in ext if extrapolation(result, r).rate_outside]  # the one rule
    deep = [r for r in ext if r not in far]
    parts = []
    if far:
        parts.append(f"rates {', '.join(f'{r:g}' for r in far)} 1/s lie outside the "
                     f"fitted rates ({lo:g}–{hi:g} 1/s) by more than a factor "
                     f"{RATE_FACTOR:g}")
    if deep:
        parts.append(f"curves at {', '.join(f'{r:g}' for r in deep)} 1/s reach strains "
                     "beyond the largest measured at the nearest fitted rate")
    return "extrapolation: " + "; ".join(parts)


def _rate_dependent(per_rate: pd.DataFrame) -> bool:
    """Whether two rates' biases differ by more than ``RATE_BIAS_SPREAD`` and by more than
    twice the standard error of their difference (between-curve scatter), for some pair."""
    b = per_rate["bias_fraction"].to_numpy(float)
    se = np.nan_to_num(per_rate["bias_fraction_se"].to_numpy(float), nan=0.0)
    for i in range(len(b)):
        for j in range(i + 1, len(b)):
            diff = abs(b[i] - b[j])
            if diff > RATE_BIAS_SPREAD and diff > 2.0 * float(np.hypot(se[i], se[j])):
                return True
    return False


def _verdict_kind(per_rate: pd.DataFrame, design: Design | None) -> str:
    """Which of the rule's verdicts ``per_rate`` gets: 'too few', 'predicts',
    'rate-dependent' or 'level or shape' (module docstring)."""
    if design is not None and design.too_few_for_verdict():
        return "too few"
    if float(per_rate["nrmse_mean"].max()) <= GOOD_NRMSE:
        return "predicts"
    if len(per_rate) > 1 and _rate_dependent(per_rate):
        return "rate-dependent"
    return "level or shape"


#: the verdict's words by kind (for the note on a verdict one curve carries)
_KIND_WORDS = {"predicts": "the fit predicts the independent specimens",
               "rate-dependent": "a rate-dependent error",
               "level or shape": "errors of level or shape, not of the rate effect"}


def _carried_by_one_curve(table: pd.DataFrame, curves: list[FitCurve], per_rate: pd.DataFrame,
                          design: Design, strains: tuple[float, ...]) -> str:
    """A note naming the curves without any one of which the verdict would change ('' when
    none does): each curve left out in turn, the rule applied to the others (a leave-out
    with too few curves for a verdict does not count)."""
    kind = _verdict_kind(per_rate, design)
    if kind == "too few" or len(curves) < 4:
        return ""
    changed = []
    for i, c in enumerate(curves):
        rest = [k for k in range(len(curves)) if k != i]
        sub_curves = [curves[k] for k in rest]
        sub_design = design_of(sub_curves)
        sub = _per_rate(table.iloc[rest], sub_curves, sub_design, strains)
        other = _verdict_kind(sub, sub_design)
        if other not in (kind, "too few"):
            changed.append(f"{c.specimen} ({c.strain_rate_per_s:g} 1/s, NRMSE "
                           f"{float(table['nrmse'].iloc[i]):.3f}; without it: "
                           f"{_KIND_WORDS[other]})")
    if not changed:
        return ""
    return ("the verdict rests on one curve: " + "; ".join(changed[:5])
            + (f" and {len(changed) - 5} more" if len(changed) > 5 else "")
            + "; check that curve (its QA figure, area, length, units) before reading the "
            "verdict")


def _verdict(per_rate: pd.DataFrame, notes: list[str], design: Design | None = None) -> str:
    worst = float(per_rate["nrmse_mean"].max())
    labels = (per_rate["rates_per_s"] if "rates_per_s" in per_rate else
              per_rate["strain_rate_per_s"].map(lambda r: f"{r:g} 1/s"))
    biases = ", ".join(f"{b:+.1%} at {r} (n = {n})" for r, b, n in
                       zip(labels, per_rate["bias_fraction"], per_rate["n_curves"],
                           strict=True))
    few = design.too_few_for_verdict() if design is not None else ""
    if few:
        text = (f"Too few curves for a verdict: {few}; with fewer than "
                f"{MIN_CURVES_PER_RATE} curves per rate the difference between rates cannot "
                "be told from the scatter between specimens (bias "
                f"{biases}; worst mean NRMSE {worst:.3f}).")
    elif worst <= GOOD_NRMSE:
        text = (f"The fit predicts the independent specimens: mean NRMSE ≤ {worst:.2g} at every "
                f"rate (criterion {GOOD_NRMSE}); bias {biases}.")
    elif len(per_rate) > 1 and _rate_dependent(per_rate):
        text = (f"Rate-dependent error: the prediction bias changes with the strain rate "
                f"({biases}), so the fitted rate dependence does not match these specimens "
                f"(worst mean NRMSE {worst:.3f}).")
    else:
        text = (f"The prediction errors do not differ between rates beyond the scatter of the "
                f"curves (bias {biases}; worst mean NRMSE {worst:.3f}): the force level or "
                "curve shape differs from these specimens, not the rate effect "
                "(between-specimen scatter can do this; see a population fit).")
    if notes:
        text += " " + " ".join(w[0].upper() + w[1:] + "." for w in notes)
    return text


def _figure_data(result: FitRecord, curves: list[FitCurve], preds: list[np.ndarray],
                 cut: float) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Figure data: for loading ramps, measured mean ± SD per distinct rate (:mod:`.design`) on a
    common elongation grid and the curve predicted at that rate for the rate's mean area and
    length (constant crosshead speed); for whole histories (relaxation, multi-ramp records
    of models with memory), measured and predicted force against time per curve."""
    ramps = [(c, p) for c, p in zip(curves, preds, strict=True)
             if c.protocol == "ramp" or c.ramp is not None]
    hist = [(c, p) for c, p in zip(curves, preds, strict=True)
            if not (c.protocol == "ramp" or c.ramp is not None)]
    avg_rows, pred_rows = [], []
    by_rate: dict[float, list[FitCurve]] = {}
    design = design_of([c for c, _ in ramps])  # one distinct rate per panel, as the table
    for c, _ in ramps:
        by_rate.setdefault(design.rates[design.rate_index(float(c.strain_rate_per_s))]
                           .rate_per_s, []).append(c)
    for rate, cs in sorted(by_rate.items()):
        L = float(np.mean([c.length_mm for c in cs]))
        A = float(np.mean([c.area_mm2 for c in cs]))
        grid = np.linspace(0.0, cut * L, 200)
        stack = np.full((len(cs), grid.size), np.nan)
        for i, c in enumerate(cs):
            order = np.argsort(c.elongation_mm, kind="stable")
            x, F = c.elongation_mm[order], c.force_N[order]
            inside = (grid >= x[0]) & (grid <= x[-1])
            stack[i, inside] = np.interp(grid[inside], x, F)
        cnt = np.isfinite(stack).sum(axis=0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # columns without any curve
            mean = np.nanmean(stack, axis=0)
            sd = np.where(cnt > 1, np.nanstd(stack, axis=0, ddof=1), np.nan)
        label = f"{rate:g}"
        avg_rows.append(pd.DataFrame({"group": label, "strain_rate_per_s": rate,
                                      "elongation_mm": grid, "mean_force_N": mean,
                                      "sd_force_N": sd, "n_specimens": cnt}))
        with warnings.catch_warnings():  # the verdict already names extrapolated rates
            warnings.simplefilter("ignore", ExtrapolationWarning)
            reach = max(float(c.elongation_mm.max()) / c.length_mm for c in cs)
            sim = predict(result, rate, min(cut, reach), area_mm2=A, length_mm=L)
        pred_rows.append(pd.DataFrame({"group": label, "strain_rate_per_s": rate,
                                       "elongation_mm": sim.elongation_mm,
                                       "force_N": sim.force_N}))
    history = pd.concat([pd.DataFrame({"specimen": c.specimen, "time_s": c.time_s,
                                       "force_N": c.force_N, "predicted_force_N": p})
                         for c, p in hist], ignore_index=True) if hist else pd.DataFrame()
    cols = ["group", "strain_rate_per_s", "elongation_mm"]
    return (pd.concat(avg_rows, ignore_index=True) if avg_rows else
            pd.DataFrame(columns=cols + ["mean_force_N", "sd_force_N", "n_specimens"]),
            pd.concat(pred_rows, ignore_index=True) if pred_rows else
            pd.DataFrame(columns=cols + ["force_N"]), history)
