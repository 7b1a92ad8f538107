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

import json
import math
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as sps
from scipy.optimize import least_squares

from .errors import FitError, InputFileError, LigfitError
from .io.study import Study
from .io.write import atomic_write_text
from .models.base import Model, get_model
from .properties import CurveAnalysis, analyze_study
from .simulate import ConstantCrosshead, Simulation, simulate, smooth_derivative

CORRELATION_WARN = 0.95


@dataclass(frozen=True)
class FitCurve:
    """One curve prepared for fitting: loading part from the load-bearing zero to the cut-off."""

    specimen: str
    group: str
    strain_rate_per_s: float
    time_s: np.ndarray
    elongation_mm: np.ndarray
    force_N: np.ndarray
    log_strain_rate_per_s: np.ndarray
    area_mm2: float
    length_mm: float
    rate_definition: str
    weight: float = 1.0
    force_sd_N: np.ndarray | None = None

    @property
    def log_strain(self) -> np.ndarray:
        return np.log1p(self.elongation_mm / self.length_mm)


def _loading_part(spec: Any, a: CurveAnalysis) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    c = spec.curve
    sl = slice(a.zero_index, a.failure_index + 1)
    x = np.asarray(c.elongation_mm[sl]) - a.zero_offset_mm
    F = np.asarray(c.force_N[sl])
    t = None if c.time_s is None else np.asarray(c.time_s[sl]) - float(c.time_s[sl][0])
    return t, x, F


def _thin(n: int, max_points: int | None) -> np.ndarray:
    if max_points is None or n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(int))


def prepare_curves(study: Study, analyses: Sequence[CurveAnalysis] | None = None,
                   max_strain: float = 0.3, rate: str = "auto",
                   max_points_per_curve: int | None = 500) -> list[FitCurve]:
    """Per-specimen curves up to ``max_strain`` (engineering ΔL/L0), each with its own geometry.

    ``rate``: ``"auto"`` uses the measured elongation history when a curve has a
    time column, else constant crosshead speed; ``"measured"`` or ``"crosshead"``
    force one definition.  The rate is computed on the full record; the curve is
    then thinned to at most ``max_points_per_curve`` evenly spaced samples (None:
    keep all), which leaves the fit unchanged within noise and makes it fast.
    """
    if rate not in {"auto", "measured", "crosshead"}:
        raise FitError(f"rate must be auto, measured or crosshead; found '{rate}'")
    res = list(analyses) if analyses is not None else analyze_study(study)
    out = []
    for sp, a in zip(study.specimens, res, strict=True):
        t, x, F = _loading_part(sp, a)
        keep = x <= max_strain * sp.length_mm
        x, F = x[keep], F[keep]
        t = t[keep] if t is not None else None
        use_measured = rate == "measured" or (rate == "auto" and t is not None)
        if use_measured:
            if t is None:
                raise FitError(f"specimen {sp.id}: rate='measured' needs a time column; use "
                               "rate='crosshead'")
            order = np.argsort(t, kind="stable")
            t, x, F = t[order], x[order], F[order]
            uniq = np.concatenate([[True], np.diff(t) > 0])
            t, x, F = t[uniq], x[uniq], F[uniq]
            v = smooth_derivative(t, x)
            v = np.where(v > 0, v, sp.crosshead_mm_per_s)
            rdef = "measured"
        else:
            v = np.full(len(x), sp.crosshead_mm_per_s)
            t = x / sp.crosshead_mm_per_s
            rdef = "crosshead"
        if len(x) < 5:
            raise FitError(f"specimen {sp.id}: fewer than 5 points below {max_strain:.0%} strain;"
                           " raise max_strain")
        k = _thin(len(x), max_points_per_curve)
        out.append(FitCurve(specimen=sp.id, group=sp.group, strain_rate_per_s=sp.strain_rate_per_s,
                            time_s=t[k], elongation_mm=x[k], force_N=F[k],
                            log_strain_rate_per_s=(v / (sp.length_mm + x))[k],
                            area_mm2=sp.area_mm2, length_mm=sp.length_mm, rate_definition=rdef))
    return out


def average_curves(study: Study, analyses: Sequence[CurveAnalysis] | None = None,
                   max_strain: float = 0.3, length_mm: float = 30.0, n: int = 200
                   ) -> pd.DataFrame:
    """Mean and SD of force per group on a common elongation grid 0 … max_strain·length_mm.

    Each specimen's loading curve is interpolated on the grid within its own range;
    ``n_specimens`` says how many contribute at each point.
    """
    res = list(analyses) if analyses is not None else analyze_study(study)
    grid = np.linspace(0.0, max_strain * length_mm, n)
    rows = []
    for g in study.groups:
        stack = []
        for sp, a in zip(study.specimens, res, strict=True):
            if sp.group != g:
                continue
            _, x, F = _loading_part(sp, a)
            xm = np.maximum.accumulate(x)
            y = np.interp(grid, xm, F, right=np.nan)
            stack.append(y)
        arr = np.array(stack)  # specimens x grid, NaN beyond a specimen's own range
        ok = np.isfinite(arr)
        cnt = ok.sum(axis=0)
        mean = np.where(cnt > 0, np.where(ok, arr, 0.0).sum(axis=0) / np.maximum(cnt, 1), np.nan)
        dev2 = np.where(ok, arr - mean, 0.0) ** 2
        sd = np.where(cnt > 1, np.sqrt(dev2.sum(axis=0) / np.maximum(cnt - 1, 1)), np.nan)
        rows.append(pd.DataFrame({"group": g, "elongation_mm": grid, "mean_force_N": mean,
                                  "sd_force_N": sd, "n_specimens": cnt}))
    return pd.concat(rows, ignore_index=True)


def paper_curves(study: Study, analyses: Sequence[CurveAnalysis] | None = None,
                 max_strain: float = 0.3, length_mm: float = 30.0, n: int = 200
                 ) -> list[FitCurve]:
    """The paper's fitting data: one average curve per rate, study-average area, L0 = 30 mm."""
    avg = average_curves(study, analyses, max_strain, length_mm, n)
    area = float(np.mean([s.area_mm2 for s in study.specimens]))
    out = []
    for g, d in avg.groupby("group", sort=False):
        specs = [s for s in study.specimens if s.group == g]
        v = float(np.mean([s.crosshead_mm_per_s for s in specs]))
        d = d[d["n_specimens"] > 0]
        x = d["elongation_mm"].to_numpy()
        out.append(FitCurve(specimen=f"mean of {g}", group=str(g),
                            strain_rate_per_s=float(np.mean([s.strain_rate_per_s for s in specs])),
                            time_s=x / v, elongation_mm=x, force_N=d["mean_force_N"].to_numpy(),
                            log_strain_rate_per_s=v / (length_mm + x), area_mm2=area,
                            length_mm=length_mm, rate_definition="crosshead",
                            force_sd_N=d["sd_force_N"].to_numpy()))
    return out


# --- the fit --------------------------------------------------------------------------
class _Problem:
    """Residuals and Jacobian of a weighted multi-curve least-squares problem."""

    def __init__(self, cls: type[Model], curves: Sequence[FitCurve], free: list[str],
                 fixed: dict[str, float], weights: np.ndarray):
        self.cls, self.curves, self.free, self.fixed = cls, list(curves), free, fixed
        table = {p.name: p for p in cls.parameter_table}
        self.log = np.array([table[n].lower > 0 for n in free])
        self.t = np.concatenate([c.time_s for c in curves])
        self.e = np.concatenate([c.log_strain for c in curves])
        self.r = np.concatenate([c.log_strain_rate_per_s for c in curves])
        self.F = np.concatenate([c.force_N for c in curves])
        self.A = np.concatenate([np.full(len(c.force_N), c.area_mm2) for c in curves])
        self.bounds_idx = np.cumsum([0] + [len(c.force_N) for c in curves])
        self.w = np.concatenate([np.full(len(c.force_N), w) for c, w in zip(curves, weights,
                                                                            strict=True)])

    def to_params(self, theta: np.ndarray) -> dict[str, float]:
        with np.errstate(over="ignore"):
            vals = np.where(self.log, np.exp(theta), theta)
        return {**self.fixed, **dict(zip(self.free, vals.tolist(), strict=True))}

    def to_theta(self, params: Mapping[str, float]) -> np.ndarray:
        v = np.array([params[n] for n in self.free], float)
        return np.where(self.log, np.log(np.maximum(v, 1e-300)), v)

    def model(self, theta: np.ndarray) -> Model:
        return self.cls(**self.to_params(theta))

    def predict(self, m: Model) -> np.ndarray:
        if not m.has_memory:
            return self.A * m.nominal_stress_MPa(self.e, self.r)
        parts = []
        for c in self.curves:
            parts.append(c.area_mm2 * m.stress_history_MPa(c.time_s, c.log_strain))
        return np.concatenate(parts)

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        try:
            m = self.model(theta)
        except LigfitError:
            return np.full(len(self.F), 1e6)
        return self.w * (self.predict(m) - self.F)

    def jac_params(self, m: Model) -> np.ndarray:
        """∂(weighted residual)/∂(free parameter, natural scale)."""
        if not m.has_memory:
            g = m.stress_gradient(self.e, self.r, self.t)
            return np.column_stack([self.w * self.A * g[n] for n in self.free])
        if hasattr(m, "history_gradient"):
            parts = [c.area_mm2 * np.column_stack([gd[n] for n in self.free]) for c, gd in
                     ((c, m.history_gradient(c.time_s, c.log_strain)) for c in self.curves)]
            return self.w[:, None] * np.concatenate(parts)
        cols = []
        for n in self.free:
            v = getattr(m, n)
            p = {q.name: q for q in m.parameter_table}[n]
            h = 1e-6 * max(abs(v), 1e-6)
            hi, lo = min(v + h, p.upper), max(v - h, p.lower)
            d = (self.predict(m.with_values(**{n: hi})) - self.predict(m.with_values(**{n: lo})))
            cols.append(self.w * d / (hi - lo))
        return np.column_stack(cols)

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        try:
            m = self.model(theta)
        except LigfitError:
            return np.zeros((len(self.F), len(self.free)))
        J = self.jac_params(m)
        with np.errstate(over="ignore"):
            vals = np.where(self.log, np.exp(theta), 1.0)
        return J * vals


def interval(value: float, stderr: float, t_quantile: float, positive: bool) -> list[float]:
    """Asymptotic interval: value ± t·SE, or value ×/÷ exp(t·SE/value) for a positive parameter.

    An undetermined positive parameter gets [0, inf] (written as [0, null] in JSON).
    """
    if positive and value > 0:
        with np.errstate(over="ignore"):
            f = float(np.exp(t_quantile * stderr / value))
        return [value / f, value * f]
    return [value - t_quantile * stderr, value + t_quantile * stderr]


def _goodness(y: np.ndarray, yhat: np.ndarray) -> dict[str, float]:
    res = yhat - y
    rmse = float(np.sqrt(np.mean(res**2)))
    ss = float(np.sum((y - y.mean()) ** 2))
    rng = float(y.max() - y.min()) if len(y) else 0.0
    return {"r2": 1.0 - float(np.sum(res**2)) / ss if ss > 0 else float("nan"),
            "rmse_N": rmse, "nrmse": rmse / rng if rng > 0 else float("nan"), "n": len(y)}


@dataclass
class FitResult:
    """Outcome of a global fit: the fitted model, its uncertainty and goodness of fit.

    In the spirit of lmfit's ``ModelResult``: :meth:`report`, :meth:`to_json`,
    :meth:`predict`; :meth:`from_json` rebuilds a result from ``FIT.json``.
    """

    model: Model
    parameters: dict[str, dict[str, Any]]
    correlation: dict[str, dict[str, float]]
    goodness: dict[str, float]
    curves: list[dict[str, Any]]
    settings: dict[str, Any]
    success: bool = True
    message: str = ""
    nfev: int = 0
    aic: float = float("nan")
    bic: float = float("nan")
    condition_number: float = float("nan")
    warnings: list[str] = field(default_factory=list)
    combinations: list[dict[str, Any]] = field(default_factory=list)
    data: list[FitCurve] = field(default_factory=list, repr=False)

    @property
    def model_name(self) -> str:
        return self.model.name

    def values(self) -> dict[str, float]:
        return self.model.values()

    # --- prediction --------------------------------------------------------------
    def predict(self, strain_rate_per_s: float | None = None, max_strain: float = 0.3, *,
                area_mm2: float | None = None, length_mm: float | None = None,
                protocol: Any = None, n: int = 301) -> Simulation:
        """Force-elongation at a nominal rate (constant crosshead speed) or any protocol.

        Area and length default to the fit's reference geometry (study-average area,
        mean resting length, or the paper-mode 30 mm).
        """
        A = area_mm2 if area_mm2 is not None else self.settings["reference_area_mm2"]
        L = length_mm if length_mm is not None else self.settings["reference_length_mm"]
        if protocol is None:
            if strain_rate_per_s is None or not strain_rate_per_s > 0:
                raise LigfitError("predict needs a positive strain_rate_per_s or a protocol")
            protocol = ConstantCrosshead(strain_rate_per_s, max_strain=max_strain, n=n)
        return simulate(self.model, protocol, area_mm2=A, length_mm=L)

    # --- output ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model.name, "parameters": self.parameters,
                "correlation": self.correlation, "goodness": self.goodness,
                "curves": self.curves, "settings": self.settings, "success": self.success,
                "message": self.message, "nfev": self.nfev, "aic": self.aic, "bic": self.bic,
                "condition_number": self.condition_number, "warnings": self.warnings,
                "well_determined": self.combinations, "ligfit_version": _version()}

    def to_json(self, path: Path | str | None = None) -> str:
        text = json.dumps(_clean(self.to_dict()), indent=2, allow_nan=False)
        if path is not None:
            atomic_write_text(path, text + "\n")
        return text

    @classmethod
    def from_json(cls, path: Path | str) -> FitResult:
        p = Path(path)
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
            m = get_model(d["model"])(**{k: float(v["value"]) for k, v in
                                         d["parameters"].items()})
            settings = d["settings"]
            missing = {"reference_area_mm2", "reference_length_mm"} - set(settings)
            if missing:
                raise KeyError(", ".join(sorted(missing)))
        except FileNotFoundError:
            raise InputFileError(p, "the fit file does not exist", "run 'ligfit fit' first") \
                from None
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise InputFileError(p, "is not valid JSON", "give a FIT.json written by ligfit") \
                from None
        except (KeyError, TypeError, ValueError) as exc:
            raise InputFileError(p, f"is not a ligfit fit file (missing or bad {exc})",
                                 "give a FIT.json written by 'ligfit fit'") from None
        return cls(model=m, parameters=d["parameters"], correlation=d.get("correlation", {}),
                   goodness=d.get("goodness", {}), curves=d.get("curves", []), settings=settings,
                   success=d.get("success", True), message=d.get("message", ""),
                   warnings=d.get("warnings", []), combinations=d.get("well_determined", []))

    def report(self) -> str:
        """A plain-text fit report (parameters, intervals, correlations, goodness, warnings)."""
        s = self.settings
        lines = [f"[[Model]] {self.model.name}  ({self.model.reference})",
                 "[[Fit statistics]]",
                 f"    data: {len(self.curves)} curves, {self.goodness.get('n', '?')} points, "
                 f"max strain {s.get('max_strain')}, mode {s.get('mode')}, rate "
                 f"{s.get('rate_definition')}",
                 f"    converged: {self.success} ({self.message}); function evals {self.nfev}",
                 f"    R² {self.goodness.get('r2', float('nan')):.4f}   RMSE "
                 f"{self.goodness.get('rmse_N', float('nan')):.3g} N   NRMSE "
                 f"{self.goodness.get('nrmse', float('nan')):.3g}   AIC {self.aic:.1f}   "
                 f"BIC {self.bic:.1f}",
                 "[[Parameters]]  value ± stderr [95 % interval]"]
        for name, p in self.parameters.items():
            if p.get("fixed"):
                lines.append(f"    {name:<18} {p['value']:.6g} {p['unit']}  (fixed)")
                continue
            ci = [float("inf") if c is None else c for c in p.get("ci95") or [None, None]]
            rel = abs(p["stderr"] / p["value"]) * 100 if p["value"] else float("nan")
            line = (f"    {name:<18} {p['value']:.6g} ± {p['stderr']:.3g} ({rel:.1f} %) "
                    f"[{ci[0]:.4g}, {ci[1]:.4g}] {p['unit']}")
            if p.get("bootstrap_ci95"):
                b = p["bootstrap_ci95"]
                line += f"  bootstrap [{b[0]:.4g}, {b[1]:.4g}]"
            lines.append(line)
        lines.append("[[Correlations]] (|r| > 0.5)")
        seen = set()
        for a, row in self.correlation.items():
            for b, r in row.items():
                if a != b and (b, a) not in seen and abs(r) > 0.5:
                    seen.add((a, b))
                    lines.append(f"    C({a}, {b}) = {r:+.4f}")
        if self.combinations:
            lines.append("[[Best determined]]")
            for c in self.combinations:
                lines.append(f"    {c['expression']} = {c['value']:.6g} ± {c['stderr']:.3g} "
                             f"({c['relative_stderr'] * 100:.2g} %)")
        if self.warnings:
            lines.append("[[Warnings]]")
            lines.extend(f"    {w}" for w in self.warnings)
        lines.append("[[Curves]]")
        for c in self.curves:
            lines.append(f"    {c['specimen']:<14} rate {c['strain_rate_per_s']:<7g} "
                         f"R² {c['r2']:.4f}  RMSE {c['rmse_N']:.3g} N  NRMSE {c['nrmse']:.3g}")
        return "\n".join(lines)


def _version() -> str:
    from ._version import __version__

    return __version__


def _clean(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_clean(v) for v in o]
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def _weights(curves: Sequence[FitCurve], weights: Any) -> np.ndarray:
    """Per-point weight of each curve, so curve c carries total weight ∝ its user weight."""
    user = np.ones(len(curves))
    if isinstance(weights, Mapping):
        for i, c in enumerate(curves):
            user[i] = float(weights.get(c.specimen, weights.get(c.group, weights.get(
                f"{c.strain_rate_per_s:g}", 1.0))))
    elif weights not in (None, "curve", "point"):
        raise FitError("weights must be 'curve', 'point' or a mapping of specimen/group to "
                       "weight")
    n = np.array([len(c.force_N) for c in curves], float)
    if weights == "point":
        per_point = user
    else:
        per_point = user / n * n.sum() / user.sum()
    return np.sqrt(per_point)


def _combinations(model: Model, cov_log: np.ndarray, free: list[str],
                  max_strain: float) -> tuple[list[dict[str, Any]], list[str]]:
    out: list[dict[str, Any]] = []
    notes: list[str] = []
    vals = model.values()
    if model.name == "devita-slaughter" and {"alpha", "K_MPa", "eta_MPa_s"} <= set(vals):
        b = vals["beta"]
        frac = float(model.recruited_fraction(np.log1p(max_strain)))  # type: ignore[attr-defined]
        idx = {n: i for i, n in enumerate(free)}
        for top in ("K_MPa", "eta_MPa_s"):
            g = np.zeros(len(free))
            if top in idx:
                g[idx[top]] = 1.0
            if "alpha" in idx:
                g[idx["alpha"]] = -b
            if "beta" in idx:
                g[idx["beta"]] = -b * math.log(vals["alpha"])
            var = float(g @ cov_log @ g)
            v = vals[top] / vals["alpha"] ** b
            out.append({"expression": f"{top} / alpha^{b:.3g}", "value": v,
                        "stderr": v * math.sqrt(max(var, 0.0)),
                        "relative_stderr": math.sqrt(max(var, 0.0))})
        if frac < 0.5:  # the small-recruitment regime of SPEC §4
            notes.append(f"only {frac:.1%} of fibres are recruited at {max_strain:.0%} strain, "
                         "so the data constrain mainly K/alpha^beta and eta/alpha^beta (see "
                         "'well determined'); alpha and K are not determined separately")
    return out, notes


def fit(data: Study | Sequence[FitCurve], model: str | type[Model] = "devita-slaughter", *,
        max_strain: float = 0.3, mode: str = "specimen", rate: str = "auto",
        fixed: Mapping[str, float] | None = None, initial: Mapping[str, float] | None = None,
        bounds: Mapping[str, tuple[float, float]] | None = None, weights: Any = "curve",
        n_starts: int = 1, bootstrap: int = 0, seed: int = 0, workers: int = 2,
        analyses: Sequence[CurveAnalysis] | None = None, paper_length_mm: float = 30.0,
        max_points_per_curve: int | None = 500, max_nfev: int = 400) -> FitResult:
    """Fit one parameter set of ``model`` to curves at several strain rates at once.

    Parameters
    ----------
    data : Study or list of FitCurve
    model : str or Model class
        Registered name (``devita-slaughter``, ``qlv``, ``blankevoort``, ``exponential``).
    max_strain : float
        Engineering-strain cut-off ΔL/L0 (default 0.3, as the reference study).
    mode : {"specimen", "paper"}
        ``specimen``: every curve with its own area and length; ``paper``: the average
        curve per rate with the study-average area and L0 = 30 mm (Marieswaran 2021).
    rate : {"auto", "measured", "crosshead"}
        Strain-rate definition (see :func:`prepare_curves`).
    fixed, initial, bounds : mapping, optional
        Fixed parameter values, starting values, (lower, upper) bounds.
    weights : "curve", "point" or mapping
        ``curve`` (default): each curve has equal total weight; ``point``: every sample
        equal; a mapping of specimen, group or rate label to a relative curve weight.
    n_starts : int
        Multi-start: extra starts drawn by Latin hypercube within ×/÷10 of the start.
    bootstrap : int
        Number of specimen resamples (stratified by group) for percentile intervals.
    max_points_per_curve : int or None
        Thin each specimen curve to this many samples after computing its rate.
    max_nfev : int
        Evaluation budget per start; a fit that exhausts it says so (not converged).
    """
    cls = get_model(model) if isinstance(model, str) else model
    if not 0 < max_strain <= 5:
        raise FitError(f"max_strain must be in (0, 5]; found {max_strain}")
    if isinstance(data, Study):
        res = list(analyses) if analyses is not None else analyze_study(data)
        if mode == "paper":
            curves = paper_curves(data, res, max_strain, paper_length_mm)
        elif mode == "specimen":
            curves = prepare_curves(data, res, max_strain, rate, max_points_per_curve)
        else:
            raise FitError(f"mode must be 'specimen' or 'paper'; found '{mode}'")
    else:
        curves = list(data)
    if not curves:
        raise FitError("no curves to fit")
    fixed = dict(fixed or {})
    names = cls.parameter_names()
    for k in list(fixed) + list(initial or {}) + list(bounds or {}):
        if k not in names:
            raise FitError(f"'{k}' is not a parameter of {cls.name}; its parameters are "
                           f"{', '.join(names)}")
    free = [n for n in names if n not in fixed]
    table = {p.name: p for p in cls.parameter_table}
    start = {p.name: p.default for p in cls.parameter_table}
    start.update(initial or {})
    start.update(fixed)
    w = _weights(curves, weights)
    prob = _Problem(cls, curves, free, fixed, w)
    lo = np.array([(bounds or {}).get(n, (table[n].lower, table[n].upper))[0] for n in free])
    hi = np.array([(bounds or {}).get(n, (table[n].lower, table[n].upper))[1] for n in free])
    for n, a, b in zip(free, lo, hi, strict=True):
        if not table[n].lower <= a < b <= table[n].upper:
            raise FitError(f"bounds of {n} must satisfy {table[n].lower:g} <= low < high <= "
                           f"{table[n].upper:g}; found ({a:g}, {b:g}); narrow them")
    tlo = np.where(prob.log, np.log(np.maximum(lo, 1e-300)), lo)
    thi = np.where(prob.log, np.log(hi), hi)
    theta0 = np.clip(prob.to_theta(start), tlo + 1e-9, thi - 1e-9)
    starts = [theta0]
    if n_starts > 1:
        qmc = sps.qmc.LatinHypercube(d=len(free), seed=seed).random(n_starts - 1)
        span = np.where(prob.log, math.log(10.0), np.maximum(np.abs(theta0), 1.0))
        for row in qmc:
            starts.append(np.clip(theta0 + (2 * row - 1) * span, tlo + 1e-9, thi - 1e-9))
    best = None
    for th in starts:
        sol = least_squares(prob.residuals, th, jac=prob.jacobian, bounds=(tlo, thi),
                            method="trf", x_scale="jac", xtol=1e-10, ftol=1e-10, gtol=1e-10,
                            max_nfev=max_nfev)
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    result = _summarise(prob, best, cls, curves, free, fixed, max_strain, mode, rate, weights)
    if bootstrap:
        _bootstrap(result, prob, curves, cls, free, fixed, best.x, tlo, thi, w, bootstrap, seed,
                   workers)
    return result


def _summarise(prob: _Problem, sol: Any, cls: type[Model], curves: Sequence[FitCurve],
               free: list[str], fixed: dict[str, float], max_strain: float, mode: str,
               rate: str, weights: Any) -> FitResult:
    m = prob.model(sol.x)
    yhat = prob.predict(m)
    r = prob.w * (yhat - prob.F)
    N, k = len(r), len(free)
    dof = max(N - k, 1)
    s2 = float(r @ r) / dof
    Jp = prob.jac_params(m)
    u, sv, vt = np.linalg.svd(Jp, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    inv_sv2 = np.where(sv > sv[0] * 1e-14, 1.0 / sv**2, 0.0)
    cov = (vt.T * inv_sv2) @ vt * s2
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    tq = float(sps.t.ppf(0.975, dof))
    vals = m.values()
    table = {p.name: p for p in cls.parameter_table}
    params: dict[str, dict[str, Any]] = {}
    for name in cls.parameter_names():
        if name in fixed:
            params[name] = {"value": vals[name], "stderr": 0.0, "ci95": [vals[name]] * 2,
                            "unit": table[name].unit, "fixed": True}
        else:
            i = free.index(name)
            v = vals[name]
            params[name] = {"value": v, "stderr": float(se[i]),
                            "ci95": interval(v, float(se[i]), tq, bool(prob.log[i])),
                            "unit": table[name].unit, "fixed": False}
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    correlation = {a: {b: float(corr[i, j]) for j, b in enumerate(free)}
                   for i, a in enumerate(free)}
    warn: list[str] = []
    vals_free = np.array([vals[n] for n in free])
    rel_se = np.abs(se) / np.where(vals_free != 0, np.abs(vals_free), 1.0)
    unidentifiable = False
    for i, a in enumerate(free):
        for j in range(i + 1, k):
            r_ij = corr[i, j]
            if abs(r_ij) < CORRELATION_WARN:
                continue
            if abs(r_ij) >= 0.999 or max(rel_se[i], rel_se[j]) > 0.1:
                unidentifiable = True
                warn.append(f"{a} and {free[j]} are not separately identifiable: correlation "
                            f"{r_ij:+.3f}")
            else:
                warn.append(f"{a} and {free[j]} are strongly correlated ({r_ij:+.3f}) but each "
                            f"is determined (relative SE {rel_se[i]:.1%}, {rel_se[j]:.1%})")
    if cond > 1e8:
        unidentifiable = True
        warn.append(f"the Jacobian is ill-conditioned (condition number {cond:.2g})")
    scale = np.where(prob.log, vals_free, 1.0)
    cov_log = cov / np.outer(scale, scale)
    combos, notes = _combinations(m, cov_log, free, max_strain) if unidentifiable else ([], [])
    warn.extend(notes)
    if not sol.success:
        warn.append(f"the optimiser did not converge: {sol.message}")
    for p_name in free:
        p = table[p_name]
        v = vals[p_name]
        if np.isclose(v, p.lower, rtol=1e-6) or np.isclose(v, p.upper, rtol=1e-6):
            warn.append(f"{p_name} is at its bound ({v:g}); its interval is not meaningful")
    curve_rows = []
    for c, a, b in zip(curves, prob.bounds_idx[:-1], prob.bounds_idx[1:], strict=True):
        g = _goodness(prob.F[a:b], yhat[a:b])
        curve_rows.append({"specimen": c.specimen, "group": c.group,
                           "strain_rate_per_s": c.strain_rate_per_s, **g,
                           "rate_definition": c.rate_definition})
    good = _goodness(prob.F, yhat)
    rss = float(r @ r)
    aic = N * math.log(rss / N) + 2 * k if rss > 0 else float("-inf")
    bic = N * math.log(rss / N) + k * math.log(N) if rss > 0 else float("-inf")
    rdefs = sorted({c.rate_definition for c in curves})
    settings = {"max_strain": max_strain, "mode": mode,
                "rate_definition": rdefs[0] if len(rdefs) == 1 else "mixed",
                "rate_option": rate, "weights": weights if isinstance(weights, str) else
                dict(weights), "fixed": sorted(fixed), "optimizer": "scipy least_squares (trf)",
                "strain_measure": "log strain ln(1 + dL/L0); cut-off on dL/L0",
                "reference_area_mm2": float(np.mean([c.area_mm2 for c in curves])),
                "reference_length_mm": float(np.mean([c.length_mm for c in curves])),
                "rates_per_s": sorted({float(c.strain_rate_per_s) for c in curves})}
    return FitResult(model=m, parameters=params, correlation=correlation, goodness=good,
                     curves=curve_rows, settings=settings, success=bool(sol.success),
                     message=str(sol.message), nfev=int(sol.nfev), aic=aic, bic=bic,
                     condition_number=cond, warnings=warn, combinations=combos,
                     data=list(curves))


def _refit(args: tuple[Any, ...]) -> np.ndarray:
    cls, curves, free, fixed, theta, tlo, thi, w = args
    prob = _Problem(cls, curves, free, fixed, w)
    sol = least_squares(prob.residuals, theta, jac=prob.jacobian, bounds=(tlo, thi),
                        method="trf", x_scale="jac", max_nfev=500)
    return np.array([prob.to_params(sol.x)[n] for n in free])


def _bootstrap(result: FitResult, prob: _Problem, curves: Sequence[FitCurve], cls: type[Model],
               free: list[str], fixed: dict[str, float], theta: np.ndarray, tlo: np.ndarray,
               thi: np.ndarray, w: np.ndarray, B: int, seed: int, workers: int) -> None:
    rng = np.random.default_rng(seed)
    by_group: dict[str, list[int]] = {}
    for i, c in enumerate(curves):
        by_group.setdefault(c.group, []).append(i)
    jobs = []
    for _ in range(B):
        idx = np.concatenate([rng.choice(v, size=len(v), replace=True)
                              for v in by_group.values()])
        jobs.append((cls, [curves[i] for i in idx], free, fixed, theta, tlo, thi, w[idx]))
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            draws = np.array(list(ex.map(_refit, jobs, chunksize=max(1, B // (4 * workers)))))
    else:
        draws = np.array([_refit(j) for j in jobs])
    for i, n in enumerate(free):
        lo, hi = np.percentile(draws[:, i], [2.5, 97.5])
        result.parameters[n]["bootstrap_ci95"] = [float(lo), float(hi)]
        result.parameters[n]["bootstrap_stderr"] = float(np.std(draws[:, i], ddof=1))
    result.settings["bootstrap"] = {"resamples": B, "seed": seed,
                                    "scheme": "specimens resampled within each group"}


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
    from .models.base import REGISTRY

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

