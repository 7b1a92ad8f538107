"""What a fit was asked and the conditions it ran under: :class:`FitConditions` (frozen).

A :class:`~ligfit.fitting.FitResult` carries one as ``result.settings``. It holds the
reference geometry a prediction uses, the rates and strains the data reached (which decide
what is an extrapolation), how the samples were chosen, how intervals were computed, and the
effective :class:`~ligfit.core.settings.FitSettings` (``options``) of a run from the command line
or a manifest.  Code reads its typed attributes (``result.settings.max_strain``); FIT.json
stores :meth:`FitConditions.to_dict` under ``"settings"`` with the keys ligfit has always
written, so files of 0.1.x and of today load alike.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from ..core.settings import FitSettings, Origin

#: the label a study marked SYNTHETIC gives its fits (``settings.data``)
SYNTHETIC = "SYNTHETIC"


def _pairs(v: Any) -> tuple[tuple[float, float], ...] | None:
    if v is None:
        return None
    return tuple((float(r), float(s)) for r, s in v)


@dataclass(frozen=True)
class BootstrapRecord:
    """How the bootstrap intervals of a fit were made (``settings.bootstrap``).

    ``resamples`` refits were run with ``seed``; ``converged`` of them converged; ``scheme``
    says what was resampled (specimens within each cell, or within each distinct rate).
    """

    resamples: int
    converged: int
    seed: int
    scheme: str

    def to_dict(self) -> dict[str, Any]:
        return {"resamples": self.resamples, "converged": self.converged, "seed": self.seed,
                "scheme": self.scheme}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> BootstrapRecord:
        return cls(resamples=int(d["resamples"]), converged=int(d["converged"]),
                   seed=int(d["seed"]), scheme=str(d["scheme"]))


@dataclass(frozen=True)
class FitConditions:
    """The conditions of one fit (FIT.json ``settings``); every field typed, none guessed.

    Attributes
    ----------
    reference_area_mm2, reference_length_mm : float
        Geometry of a prediction that gives none (the fitted specimens' means; in paper
        mode the length of the average curves).
    max_strain : float or None
        Engineering-strain cut-off ΔL/L0 of the fitted samples (None: not recorded).
    mode : {"specimen", "paper"}
    origin : Origin
        The elongation origin (``recorded``, ``preload:N`` or ``fit``).
    rate_definition : str or None
        ``measured``, ``crosshead``, ``nominal`` or ``mixed``: how the fitted curves' rates
        were defined.
    rate_option : str or None
        The ``rate`` option asked for (``auto``, ``measured``, ``crosshead``).
    weights : str, mapping or None
        ``curve``, ``point`` or weights per group.
    fixed : tuple of str
        Parameters held at a value.
    optimizer, intervals, strain_measure, samples : str or None
        How the fit was done, in words.
    rates_per_s : tuple of float or None
        The distinct fitted strain rates (1/s); None only for a result built in Python, not
        by a fit (then no rate is judged an extrapolation).
    strain_reached_by_rate : tuple of (rate_per_s, strain) or None
        The largest engineering strain the fitted samples reached at each rate.
    slack_bound_fraction : float or None
        ``origin = fit``: the slack's bound as a fraction of the resting length.
    bootstrap : BootstrapRecord or None
    population : bool
        The result is a population (mixed-effects) fit.
    per_specimen : mapping or None
        ``{"n_specimens": n, "spread": {name: {mean, sd, cv, ..., undetermined_specimens}}}``
        of a per-specimen fit.
    data : str or None
        ``"SYNTHETIC"`` for a fit of a synthetic study.
    options : FitSettings or None
        The effective settings of a run (built-in default < manifest < command line).
    extra : mapping
        Keys a newer ligfit wrote that this one does not know, kept for a faithful rewrite.
    """

    reference_area_mm2: float
    reference_length_mm: float
    max_strain: float | None = None
    mode: str = "specimen"
    origin: Origin = field(default_factory=Origin)
    rate_definition: str | None = None
    rate_option: str | None = None
    weights: str | dict[str, float] | None = None
    fixed: tuple[str, ...] | dict[str, float] = ()
    optimizer: str | None = None
    intervals: str | None = None
    strain_measure: str | None = None
    samples: str | None = None
    rates_per_s: tuple[float, ...] | None = None
    strain_reached_by_rate: tuple[tuple[float, float], ...] | None = None
    slack_bound_fraction: float | None = None
    bootstrap: BootstrapRecord | None = None
    population: bool = False
    per_specimen: dict[str, Any] | None = None
    data: str | None = None
    options: FitSettings | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # a hand-made record may give plain values: one normal form for every reader
        object.__setattr__(self, "origin", Origin.parse(self.origin))
        if self.rates_per_s is not None:
            object.__setattr__(self, "rates_per_s",
                               tuple(sorted({float(r) for r in self.rates_per_s})))
        object.__setattr__(self, "strain_reached_by_rate",
                           _pairs(self.strain_reached_by_rate))
        if not isinstance(self.fixed, dict):
            object.__setattr__(self, "fixed", tuple(self.fixed))
        if isinstance(self.bootstrap, Mapping):
            object.__setattr__(self, "bootstrap", BootstrapRecord.from_dict(self.bootstrap))
        if isinstance(self.options, Mapping):
            object.__setattr__(self, "options", FitSettings.from_dict(self.options))

    @property
    def synthetic(self) -> bool:
        """The fitted study was marked SYNTHETIC (its outputs must say so)."""
        return self.data == SYNTHETIC

    @property
    def fitted_rates_per_s(self) -> list[float]:
        """The fitted rates (1/s), ascending; [] when none were recorded."""
        return list(self.rates_per_s or ())

    def replace(self, **changes: Any) -> FitConditions:
        """A copy with ``changes`` (field names) applied."""
        known = {f.name for f in fields(self)}
        bad = sorted(set(changes) - known)
        if bad:
            raise TypeError(f"FitConditions has no field {', '.join(bad)}; fields: "
                            f"{', '.join(sorted(known))}")
        return type(self)(**{**{f.name: getattr(self, f.name) for f in fields(self)},
                             **changes})

    # --- FIT.json ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The FIT.json ``settings`` object: the keys of a fit, in the order ligfit writes
        them; a field that does not apply (None) is left out."""
        d: dict[str, Any] = {"max_strain": self.max_strain, "mode": self.mode,
                             "origin": str(self.origin),
                             "rate_definition": self.rate_definition,
                             "rate_option": self.rate_option, "weights": self.weights,
                             "fixed": (list(self.fixed) if not isinstance(self.fixed, dict)
                                       else dict(self.fixed)),
                             "optimizer": self.optimizer, "intervals": self.intervals,
                             "strain_measure": self.strain_measure, "samples": self.samples,
                             "reference_area_mm2": self.reference_area_mm2,
                             "reference_length_mm": self.reference_length_mm,
                             "rates_per_s": (None if self.rates_per_s is None
                                             else list(self.rates_per_s)),
                             "strain_reached_by_rate": (
                                 None if self.strain_reached_by_rate is None
                                 else [list(p) for p in self.strain_reached_by_rate]),
                             "slack_bound_fraction": self.slack_bound_fraction,
                             "bootstrap": (None if self.bootstrap is None
                                           else self.bootstrap.to_dict()),
                             "population": True if self.population else None,
                             "per_specimen": self.per_specimen, "data": self.data,
                             "options": None if self.options is None else self.options.to_dict()}
        return {**{k: v for k, v in d.items() if v is not None}, **self.extra}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FitConditions:
        """The record of a FIT.json ``settings`` object (checked first by
        :func:`ligfit.io.fitfile.check_fit`); unknown keys go to ``extra``."""
        known = {f.name for f in fields(cls)} - {"extra"}
        kw = {k: v for k, v in d.items() if k in known and v is not None}
        extra = {k: v for k, v in d.items() if k not in known}
        if "population" in kw:
            kw["population"] = bool(kw["population"])
        if "per_specimen" in kw:
            kw["per_specimen"] = dict(kw["per_specimen"])
        if isinstance(kw.get("weights"), Mapping):
            kw["weights"] = dict(kw["weights"])
        return cls(**kw, extra=extra)

    @classmethod
    def coerce(cls, v: FitConditions | Mapping[str, Any]) -> FitConditions:
        """``v`` itself, or the record of a plain mapping (a hand-made result)."""
        return v if isinstance(v, FitConditions) else cls.from_dict(v)


__all__ = ["SYNTHETIC", "BootstrapRecord", "FitConditions"]
