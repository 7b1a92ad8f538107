"""The outcome of a fit: :class:`FitResult` (frozen), its report, predictions and FIT.json.

In the spirit of lmfit's ``Parameter`` and ``ModelResult.dumps``: every parameter is a typed
:class:`FitParameter`; :meth:`FitResult.to_json` and :meth:`FitResult.from_json` round-trip
every field (the fitted data arrays excepted), and ``from_json`` refuses a file it cannot
trust (missing, non-numeric or out-of-domain parameter, unknown model) instead of filling in
a default.
"""

from __future__ import annotations

import math
import warnings as _warnings
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..constants import DEFAULT_MAX_STRAIN
from ..errors import ExtrapolationWarning, LigfitError
from ..io.fitfile import FORMAT_VERSION, check_fit, fit_json_text, read_fit_json, write_fit_json
from ..models.base import Model, get_model
from ..prediction import extrapolation
from ..simulate import ConstantCrosshead, Simulation, simulate
from .conditions import FitConditions
from .curves import FitCurve
from .independent import validate_study
from .noise import significant_drop
from .population import per_specimen_table, population_band, population_report

#: a prediction beyond the fitted rate range by more than this factor is an extrapolation
#: (:data:`ligfit.prediction.RATE_FACTOR`, the one rule)
RATE_EXTRAPOLATION_FACTOR = 2.0


@dataclass(frozen=True)
class FitParameter:
    """One fitted (or fixed) parameter.

    ``ci95`` is the reported 95 % interval (``ci_method`` says which: asymptotic on the
    ``scale`` of the parameter's domain, or profile likelihood); an end is ``None`` when the
    data do not bound the parameter on that side within its domain.  Mapping-style access
    (``p["value"]``, ``p.get("fixed")``) is kept for the report templates.
    """

    value: float
    stderr: float
    ci95: list[float | None]
    unit: str
    fixed: bool = False
    at_bound: str | None = None
    scale: str = "linear"
    ci_method: str = "asymptotic"
    asymptotic_ci95: list[float | None] | None = None
    profile_ci95: list[float | None] | None = None
    bootstrap_ci95: list[float | None] | None = None
    bootstrap_stderr: float | None = None

    def __getitem__(self, key: str) -> Any:
        if key not in self.keys():
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key: str, default: Any = None) -> Any:
        v = getattr(self, key, None)
        return default if v is None else v

    def keys(self) -> list[str]:
        return [f.name for f in fields(self)]

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and getattr(self, key, None) is not None

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.keys()}


def _num(v: Any) -> float:
    """A JSON number (None = NaN); refuses strings and booleans."""
    if v is None:
        return float("nan")
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise TypeError(f"{v!r} is not a number")
    return float(v)


def _ends(v: Any) -> list[float | None] | None:
    if v is None:
        return None
    if not isinstance(v, list) or len(v) != 2:
        raise TypeError(f"an interval must be [low, high]; found {v!r}")
    return [None if e is None else _num(e) for e in v]


def _parameter(raw: dict[str, Any], unit: str) -> FitParameter:
    """One checked FIT.json parameter (:func:`ligfit.io.fitfile.check_fit`) as a record."""
    v = _num(raw["value"])
    kw: dict[str, Any] = {"value": v, "stderr": _num(raw.get("stderr", 0.0)),
                          "ci95": _ends(raw.get("ci95")) or [v, v],
                          "unit": str(raw.get("unit", unit)),
                          "fixed": bool(raw.get("fixed", False))}
    kw.update({k: str(raw[k]) for k in ("at_bound", "scale", "ci_method")
               if raw.get(k) is not None})
    kw.update({k: _ends(raw.get(k)) for k in ("asymptotic_ci95", "profile_ci95",
                                               "bootstrap_ci95")})
    if raw.get("bootstrap_stderr") is not None:
        kw["bootstrap_stderr"] = _num(raw["bootstrap_stderr"])
    return FitParameter(**kw)


def format_relative(rel: float) -> str:
    """A relative error a person can read: '3.1 %', '> 1000 %', 'n/a'."""
    if not math.isfinite(rel):
        return "n/a"
    if rel > 10:
        return "> 1000 %"
    return f"{rel * 100:.2g} %" if rel < 0.01 else f"{rel * 100:.1f} %"


def _fmt_ci(ci: list[float | None] | None) -> str:
    if not ci:
        return "[–]"
    lo = "open" if ci[0] is None else f"{ci[0]:.4g}"
    hi = "open" if ci[1] is None else f"{ci[1]:.4g}"
    return f"[{lo}, {hi}]"


@dataclass(frozen=True)
class FitResult:
    """Outcome of a global fit: the fitted model, its uncertainty and goodness of fit.

    ``curves[i]`` holds per-curve goodness on exactly the samples the fit used (``n``),
    ``origin_mm`` (the elongation origin in the export's frame) and, with ``origin='fit'``,
    ``origin_stderr_mm``.  ``identifiability`` is the statement built from the singular
    values of the scaled Jacobian (:mod:`.uncertainty`).
    """

    model: Model
    parameters: dict[str, FitParameter]
    correlation: dict[str, dict[str, float]]
    goodness: dict[str, float]
    curves: list[dict[str, Any]]
    settings: FitConditions
    success: bool = True
    message: str = ""
    nfev: int = 0
    aic: float = float("nan")
    bic: float = float("nan")
    condition_number: float = float("nan")
    warnings: list[str] = field(default_factory=list)
    combinations: list[dict[str, Any]] = field(default_factory=list)
    identifiability: dict[str, Any] = field(default_factory=dict)
    data: list[FitCurve] = field(default_factory=list, repr=False, compare=False)
    population: dict[str, Any] = field(default_factory=dict)
    specimens: list[dict[str, Any]] = field(default_factory=list)

    def __post_init__(self) -> None:
        # plain mappings (as older code and hand-made results give) become FitParameter
        conv = {}
        for k, p in self.parameters.items():
            if isinstance(p, FitParameter):
                conv[k] = p
            else:
                known = {f.name for f in fields(FitParameter)}
                conv[k] = FitParameter(**{a: b for a, b in dict(p).items() if a in known})
        object.__setattr__(self, "parameters", conv)
        object.__setattr__(self, "settings", FitConditions.coerce(self.settings))

    @property
    def model_name(self) -> str:
        return self.model.name

    def values(self) -> dict[str, float]:
        return self.model.values()

    # --- prediction --------------------------------------------------------------
    def extrapolation(self, strain_rate_per_s: float | None = None,
                      max_strain: float | None = None) -> list[str]:
        """Why a prediction at this rate (1/s) and strain would be an extrapolation (or []):
        the one rule of :mod:`ligfit.prediction` (a rate more than a factor 2 outside the
        fitted rates; a strain beyond the largest measured at the nearest fitted rate)."""
        return extrapolation(self, strain_rate_per_s, max_strain).notes

    def loading(self, strain_rate_per_s: float | None, max_strain: float, *,
                area_mm2: float | None = None, length_mm: float | None = None,
                protocol: Any = None, n: int = 301, what: str = "predict"
                ) -> tuple[float, float, Any]:
        """Area (mm²), length (mm) and loading protocol of a prediction.

        Area and length default to the fit's reference geometry; without a protocol, a
        constant crosshead ramp at the nominal ``strain_rate_per_s`` to ``max_strain``.
        ``what`` names the caller in the error for a missing or non-positive rate.
        """
        A = area_mm2 if area_mm2 is not None else self.settings.reference_area_mm2
        L = length_mm if length_mm is not None else self.settings.reference_length_mm
        if protocol is None:
            if strain_rate_per_s is None or not strain_rate_per_s > 0:
                raise LigfitError(f"{what} needs a positive strain_rate_per_s or a protocol")
            protocol = ConstantCrosshead(strain_rate_per_s, max_strain=max_strain, n=n)
        return A, L, protocol

    def predict(self, strain_rate_per_s: float | None = None,
                max_strain: float = DEFAULT_MAX_STRAIN, *,
                area_mm2: float | None = None, length_mm: float | None = None,
                protocol: Any = None, n: int = 301) -> Simulation:
        """Force-elongation at a nominal rate (constant crosshead speed) or any protocol.

        Area and length default to the fit's reference geometry.  A prediction outside the
        fitted rates (factor > 2) or strains issues an :class:`ExtrapolationWarning` and
        sets ``meta["extrapolated"] = True``; ``meta["warnings"]`` lists every note
        (also a positive force that decreases with elongation along a ramp).
        """
        A, L, protocol = self.loading(strain_rate_per_s, max_strain, area_mm2=area_mm2,
                                      length_mm=length_mm, protocol=protocol, n=n)
        sim = simulate(self.model, protocol, area_mm2=A, length_mm=L)
        eng = sim.elongation_mm / L
        if strain_rate_per_s is None:
            pos = sim.log_strain_rate_per_s[sim.log_strain_rate_per_s > 0]
            rate = float(pos.max()) if len(pos) else None
        else:
            rate = float(strain_rate_per_s)
        notes = self.extrapolation(rate, float(eng.max()) if len(eng) else None)
        extrapolated = bool(notes)
        F = sim.force_N
        # once per curve, and only a fall larger than the noise the history puts into it
        drop = significant_drop(sim.elongation_mm, F)
        if drop is not None:
            j, i, noise = drop
            # along a measured history that slows down, the rate-dependent part of the force
            # falls with the rate: that is the history, not a softening material
            r = np.asarray(sim.log_strain_rate_per_s, float)
            slowing = r.size > i and r[i] < 0.8 * float(np.max(r[: i + 1]))
            why = ("the history's strain rate falls there (to "
                   f"{r[i] / max(float(np.max(r[: i + 1])), 1e-300):.0%} of its peak), and the "
                   "rate-dependent part of the force with it" if slowing else
                   "the fitted parameters give a softening curve there")
            notes.append(f"the predicted force decreases with elongation along the loading "
                         f"ramp from {sim.elongation_mm[j]:.3g} mm to "
                         f"{sim.elongation_mm[i]:.3g} mm ({F[j]:.4g} N to {F[i]:.4g} N, "
                         f"a fall of {F[j] - F[i]:.3g} N against a noise of {noise:.2g} N): "
                         f"{why}")
        for msg in notes:
            _warnings.warn(msg, ExtrapolationWarning if msg.startswith("extrapolation")
                           else UserWarning, stacklevel=2)
        sim.meta["extrapolated"] = extrapolated
        sim.meta["warnings"] = notes
        return sim

    def band(self, fraction: float = 0.9, strain_rate_per_s: float | None = None,
             max_strain: float = DEFAULT_MAX_STRAIN, **kwargs: Any) -> tuple[Any, Any, Any]:
        """(elongation_mm, force_low_N, force_high_N): the band holding ``fraction`` of new
        specimens (population fits only); see :func:`ligfit.fitting.population_band`."""
        return population_band(self, fraction, strain_rate_per_s=strain_rate_per_s,
                               max_strain=max_strain, **kwargs)

    def validate(self, study: Any, **kwargs: Any) -> Any:
        """Predict every curve of an independent study and compare (see
        :func:`ligfit.fitting.validate_study`)."""
        return validate_study(self, study, **kwargs)

    # --- output ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model.name,
                "parameters": {k: p.to_dict() for k, p in self.parameters.items()},
                "correlation": self.correlation, "goodness": self.goodness,
                "curves": self.curves, "settings": self.settings.to_dict(),
                "success": self.success,
                "message": self.message, "nfev": self.nfev, "aic": self.aic, "bic": self.bic,
                "condition_number": self.condition_number, "warnings": self.warnings,
                "identifiability": self.identifiability,
                "well_determined": self.combinations, "ligfit_version": _version(),
                "format_version": FORMAT_VERSION,
                **({"population": self.population} if self.population else {}),
                **({"specimens": self.specimens} if self.specimens else {})}

    def to_json(self, path: Path | str | None = None) -> str:
        """FIT.json text of :meth:`to_dict`, written atomically to ``path`` if given
        (:func:`ligfit.io.fitfile.write_fit_json`)."""
        d = self.to_dict()
        return fit_json_text(d) if path is None else write_fit_json(d, path)

    @classmethod
    def from_json(cls, path: Path | str) -> FitResult:
        """Rebuild a result from FIT.json; refuses anything it would have to guess.

        Read bounded and checked field by field first
        (:func:`ligfit.io.fitfile.read_fit_json`).
        """
        return cls._from_checked(read_fit_json(path))

    @classmethod
    def from_dict(cls, d: Any, source: Path | str = "FIT.json") -> FitResult:
        """The result of a FIT.json mapping, checked field by field first
        (:func:`ligfit.io.fitfile.check_fit`: unknown model, a missing, non-numeric or
        out-of-domain parameter, a bad setting is one :class:`InputFileError`)."""
        return cls._from_checked(check_fit(d, source))

    @classmethod
    def _from_checked(cls, d: dict[str, Any]) -> FitResult:
        mcls = get_model(str(d["model"]))
        params = {q.name: _parameter(d["parameters"][q.name], q.unit)
                  for q in mcls.parameter_table}
        return cls(model=mcls(**{k: p.value for k, p in params.items()}), parameters=params,
                   correlation=d.get("correlation") or {},
                   goodness={k: (float("nan") if v is None else v)
                             for k, v in (d.get("goodness") or {}).items()},
                   curves=list(d.get("curves") or []),
                   settings=FitConditions.from_dict(d["settings"]),
                   success=bool(d.get("success", True)), message=str(d.get("message", "")),
                   nfev=int(d.get("nfev") or 0), aic=_num(d.get("aic")),
                   bic=_num(d.get("bic")), condition_number=_num(d.get("condition_number")),
                   warnings=[str(w) for w in d.get("warnings") or []],
                   combinations=list(d.get("well_determined") or []),
                   identifiability=dict(d.get("identifiability") or {}),
                   population=dict(d.get("population") or {}),
                   specimens=list(d.get("specimens") or []))

    def report(self) -> str:
        """A plain-text fit report (parameters, intervals, identifiability, goodness, warnings)."""
        s = self.settings
        lines = [f"[[Model]] {self.model.name}  ({self.model.reference})",
                 "[[Fit statistics]]",
                 f"    data: {'SYNTHETIC, ' if s.synthetic else ''}"
                 f"{len(self.curves)} curves, {self.goodness.get('n', '?')} points, "
                 f"max strain {s.max_strain}, mode {s.mode}, rate "
                 f"{s.rate_definition}, origin {s.origin}",
                 f"    samples used: {s.samples or 'as prepared'}",
                 f"    converged: {self.success} ({self.message}); function evals {self.nfev}",
                 f"    R² {self.goodness.get('r2', float('nan')):.4f}   RMSE "
                 f"{self.goodness.get('rmse_N', float('nan')):.3g} N   NRMSE "
                 f"{self.goodness.get('nrmse', float('nan')):.3g}   AIC {self.aic:.1f}   "
                 f"BIC {self.bic:.1f}",
                 "[[Parameters]]  value ± stderr (relative) [95 % interval]"]
        for name, p in self.parameters.items():
            if p.fixed:
                lines.append(f"    {name:<18} {p.value:.6g} {p.unit}  (fixed)")
                continue
            rel = abs(p.stderr / p.value) if p.value else float("nan")
            line = (f"    {name:<18} {p.value:.6g} ± {p.stderr:.3g} ({format_relative(rel)}) "
                    f"{_fmt_ci(p.ci95)} {p.unit} ({p.ci_method}")
            line += f", {p.scale} scale)" if p.ci_method == "asymptotic" else ")"
            if p.bootstrap_ci95:
                line += f"  bootstrap {_fmt_ci(p.bootstrap_ci95)}"
            if p.at_bound:
                line += f"  AT {p.at_bound.upper()} BOUND"
            lines.append(line)
        ident = self.identifiability.get("statement")
        if ident:
            lines.append("[[Identifiability]]")
            lines.append(f"    {ident}")
        if self.combinations:
            lines.append("[[Best determined]]")
            for c in self.combinations:
                lines.append(f"    {c['expression']} = {c['value']:.6g} ± {c['stderr']:.3g} "
                             f"({format_relative(c['relative_stderr'])})")
        lines.append("[[Correlations]] (|r| > 0.5)")
        seen = set()
        for a, row in self.correlation.items():
            for b, r in row.items():
                if a != b and (b, a) not in seen and r is not None and abs(r) > 0.5:
                    seen.add((a, b))
                    lines.append(f"    C({a}, {b}) = {r:+.4f}")
        if self.warnings:
            lines.append("[[Warnings]]")
            lines.extend(f"    {w}" for w in self.warnings)
        lines.append("[[Curves]]  (goodness on the samples used, export elongation frame)")
        for c in self.curves:
            org = c.get("origin_mm")
            o = "" if org is None else f"  origin {org:.3g} mm"
            if c.get("origin_stderr_mm") is not None:
                o += f" ± {c['origin_stderr_mm']:.2g}"
            r2 = c.get("r2")
            r2s = "n/a" if r2 is None or not math.isfinite(r2) else f"{r2:.4f}"
            lines.append(f"    {c['specimen']:<14} rate {c['strain_rate_per_s']:<7g} "
                         f"n {c.get('n', '?'):<5} R² {r2s}  RMSE {c['rmse_N']:.3g} N  NRMSE "
                         f"{c['nrmse']:.3g}{o}")
        if self.population or self.settings.per_specimen:
            lines.append(population_report(self) if self.population
                         else per_specimen_table(self))
        return "\n".join(lines)


def _version() -> str:
    return __version__
