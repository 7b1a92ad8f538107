"""The outcome of a fit: :class:`FitResult`, its report and its FIT.json form."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputFileError, LigfitError
from ..io.write import atomic_write_text
from ..models.base import Model, get_model
from ..simulate import ConstantCrosshead, Simulation, simulate
from .curves import FitCurve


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
    population: dict[str, Any] = field(default_factory=dict)
    specimens: list[dict[str, Any]] = field(default_factory=list)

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

    def band(self, fraction: float = 0.9, strain_rate_per_s: float | None = None,
             max_strain: float = 0.3, **kwargs: Any) -> tuple[Any, Any, Any]:
        """(elongation_mm, force_low_N, force_high_N): the band holding ``fraction`` of new
        specimens (population fits only); see :func:`ligfit.fitting.population_band`."""
        from .population import population_band

        return population_band(self, fraction, strain_rate_per_s=strain_rate_per_s,
                               max_strain=max_strain, **kwargs)

    def validate(self, study: Any, **kwargs: Any) -> Any:
        """Predict every curve of an independent study and compare (see
        :func:`ligfit.fitting.validate_study`)."""
        from .independent import validate_study

        return validate_study(self, study, **kwargs)

    # --- output ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model.name, "parameters": self.parameters,
                "correlation": self.correlation, "goodness": self.goodness,
                "curves": self.curves, "settings": self.settings, "success": self.success,
                "message": self.message, "nfev": self.nfev, "aic": self.aic, "bic": self.bic,
                "condition_number": self.condition_number, "warnings": self.warnings,
                "well_determined": self.combinations, "ligfit_version": _version(),
                **({"population": self.population} if self.population else {}),
                **({"specimens": self.specimens} if self.specimens else {})}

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
                   warnings=d.get("warnings", []), combinations=d.get("well_determined", []),
                   population=d.get("population") or {}, specimens=d.get("specimens") or [])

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
    from .. import __version__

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
