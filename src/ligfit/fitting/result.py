"""The outcome of a fit: :class:`FitResult` (frozen), its report, predictions and FIT.json.

In the spirit of lmfit's ``Parameter`` and ``ModelResult.dumps``: every parameter is a typed
:class:`FitParameter`; :meth:`FitResult.to_json` and :meth:`FitResult.from_json` round-trip
every field (the fitted data arrays excepted), and ``from_json`` refuses a file it cannot
trust (missing, non-numeric or out-of-domain parameter, unknown model) instead of filling in
a default.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._version import __version__
from ..io.fitfile import FORMAT_VERSION, check_fit, fit_json_text, read_fit_json, write_fit_json
from ..io.fitschema import PARAMETER_FIELDS
from ..models.base import get_model
from .conditions import FitConditions

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from ..models.base import Model
    from .curves import FitCurve

#: a prediction beyond the fitted rate range by more than this factor is an extrapolation
#: (:data:`ligfit.predict.prediction.RATE_FACTOR`, the one rule)
RATE_EXTRAPOLATION_FACTOR = 2.0


@dataclass(frozen=True)
class FitParameter:
    """One fitted (or fixed) parameter.

    ``ci95`` is the reported 95 % interval (``ci_method`` says which: for a fit over
    several specimens the cluster-robust one by specimen, ``robust_ci95``; else asymptotic
    on the ``scale`` of the parameter's domain, or profile likelihood); ``stderr`` is the
    standard error it stands on.  ``white_ci95``, ``white_stderr`` and ``white_ci_method``
    are the white-noise interval (independent samples) where ``ci95`` is another; an end is
    ``None`` when the data do not bound the parameter on that side within its domain.
    ``bootstrap_ci95`` is the bootstrap's percentile interval (``bootstrap_method``),
    ``bootstrap_studentized_ci95`` the bootstrap-t one where there are cluster-robust
    standard errors.  Mapping-style access (``p["value"]``, ``p.get("fixed")``) is kept
    for the report templates.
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
    robust_ci95: list[float | None] | None = None
    white_ci95: list[float | None] | None = None
    white_stderr: float | None = None
    white_ci_method: str | None = None
    bootstrap_method: str | None = None
    bootstrap_studentized_ci95: list[float | None] | None = None

    def __getitem__(self, key: str) -> Any:
        if key not in self.keys():
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key: str, default: Any = None) -> Any:
        v = getattr(self, key, None)
        return default if v is None else v

    def keys(self) -> list[str]:
        """The FIT.json fields of a parameter, as declared (:data:`~ligfit.io.fitschema.
        PARAMETER_FIELDS`, the order ligfit writes them)."""
        return [f.name for f in PARAMETER_FIELDS]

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
    kw.update({k: str(raw[k]) for k in ("at_bound", "scale", "ci_method", "white_ci_method",
                                        "bootstrap_method")
               if raw.get(k) is not None})
    kw.update({k: _ends(raw.get(k)) for k in ("asymptotic_ci95", "profile_ci95",
                                               "bootstrap_ci95", "robust_ci95",
                                               "white_ci95", "bootstrap_studentized_ci95")})
    for k in ("bootstrap_stderr", "white_stderr"):
        if raw.get(k) is not None:
            kw[k] = _num(raw[k])
    return FitParameter(**kw)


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
    #: one row per specimen: the fit without it (:mod:`.influence`); [] when not computed
    influence: list[dict[str, Any]] = field(default_factory=list)
    #: the specimen-level robust refit when it down-weighted a specimen: its weights and
    #: the least-squares fit it replaced (:mod:`.influence`); {} otherwise
    robust: dict[str, Any] = field(default_factory=dict)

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
                **({"specimens": self.specimens} if self.specimens else {}),
                **({"influence": self.influence} if self.influence else {}),
                **({"robust": self.robust} if self.robust else {})}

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
                   specimens=list(d.get("specimens") or []),
                   influence=list(d.get("influence") or []),
                   robust=dict(d.get("robust") or {}))


def _version() -> str:
    return __version__


__all__ = ["FitParameter", "FitResult"]
