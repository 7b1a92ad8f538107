"""Predictions that know their data: one prediction table, its rows marked where they
extrapolate (the rule: :mod:`ligfit.predict.extrapolation`).

A prediction row is ``extrapolated`` when its rate or its strain is.  :func:`prediction_table`
builds the table of ``predictions.csv`` (``analyze``) and of ``ligfit predict`` from it.
Default prediction rates (:func:`default_prediction_rates`) come from the study: its rates,
the geometric midpoints between neighbours, and one decade above the top rate (an
extrapolation, marked as such).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..core.constants import DEFAULT_MAX_STRAIN
from ..core.errors import BandWarning
from ..io.curve import history_from_raw
from ..io.readers import read_curve
from ..models.loading import Measured
from ..properties.table import geometry_off
from .band import population_band
from .extrapolation import extrapolation, fitted_rates, strain_limits
from .forecast import predict

#: default prediction rates closer than this factor are one rate (issue 42: a one-rate
#: study whose measured rates scatter by a few per cent drew 14 near-identical curves)
MERGE_FACTOR = 1.5


def default_prediction_rates(tested: Sequence[float]) -> tuple[float, ...]:
    """The study's rates, the geometric midpoints between neighbours, and one decade above
    the top rate (1/s), each rounded to 3 significant digits.

    Rates within a factor :data:`MERGE_FACTOR` of the first of their run are one rate, their
    geometric mean; a midpoint is added only between rates more than a factor
    ``MERGE_FACTOR``² apart (so that it lies at least that factor from both)."""
    r = sorted(float(x) for x in tested if float(x) > 0)
    if not r:
        return ()
    runs: list[list[float]] = []
    for x in r:
        if runs and x < MERGE_FACTOR * runs[-1][0]:
            runs[-1].append(x)
        else:
            runs.append([x])
    merged = [float(f"{math.exp(sum(map(math.log, run)) / len(run)):.3g}") for run in runs]
    merged = sorted(set(merged))
    mids = [float(f"{math.sqrt(a * b):.3g}") for a, b in zip(merged[:-1], merged[1:],
                                                            strict=True)
            if b > MERGE_FACTOR ** 2 * a]
    return tuple(sorted(set(merged) | set(mids) | {float(f"{10 * merged[-1]:.3g}")}))


def predict_frame(result: Any, strain_rate_per_s: float | None, max_strain: float, *,
                  area_mm2: float | None = None, length_mm: float | None = None,
                  protocol: Any = None, n: int = 301, band: float | None = None,
                  reraise: bool = False) -> tuple[pd.DataFrame, Any, list[str]]:
    """One prediction as rows of the prediction table, with ``extrapolated`` per row.

    Parameters
    ----------
    result : FitResult
    strain_rate_per_s : float or None
        Nominal rate (1/s) at constant crosshead speed; None with a ``protocol``.
    max_strain : float
        Engineering strain to predict to (a constant-crosshead ramp).
    area_mm2, length_mm : float, optional
        Geometry; default the fit's reference geometry.
    protocol : LoadingProtocol, optional
        A loading history instead of the ramp (its fastest rate is judged).
    n : int
        Samples of the ramp.
    band : float, optional
        Population fits: add ``force_low_N``, ``force_high_N`` holding this fraction.
    reraise : bool
        Warnings of the band other than :class:`~ligfit.core.errors.BandWarning` are raised
        again (as ``analyze`` does) instead of returned as notes.

    Returns
    -------
    (frame, simulation, notes)
        ``notes``: every warning of the prediction and its band, in words.
    """
    A = area_mm2 if area_mm2 is not None else result.settings.reference_area_mm2
    L = length_mm if length_mm is not None else result.settings.reference_length_mm
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # returned as notes
        sim = predict(result, strain_rate_per_s, max_strain, area_mm2=A, length_mm=L,
                             protocol=protocol, n=n)
    notes = list(sim.meta.get("warnings", []))
    rates = np.asarray(sim.log_strain_rate_per_s, float)
    rate = strain_rate_per_s if strain_rate_per_s else (
        float(rates[rates > 0].max()) if np.any(rates > 0) else None)
    ext = extrapolation(result, rate, None)
    strain = np.asarray(sim.elongation_mm, float) / L
    frame = pd.DataFrame({"strain_rate_per_s": strain_rate_per_s if strain_rate_per_s
                          else np.nan,
                          "elongation_mm": sim.elongation_mm, "force_N": sim.force_N,
                          "time_s": sim.time_s,
                          "log_strain_rate_per_s": sim.log_strain_rate_per_s,
                          "extrapolated": ext.rows(strain)})
    if band is not None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            _, lo, hi = population_band(result, band, strain_rate_per_s, max_strain, area_mm2=A,
                                    length_mm=L, protocol=protocol, n=n)
        for w in caught:  # the band's caveats are notes; the rest on, as raised
            if issubclass(w.category, BandWarning) or not reraise:
                notes.append(f"band: {w.message}")
            else:
                warnings.warn(w.message, w.category, stacklevel=2)
        frame["force_low_N"], frame["force_high_N"] = lo, hi
    return frame, sim, notes


def prediction_table(result: Any, rates: Sequence[float], max_strain: float | None = None, *,
                     band: float | None = None, n: int = 301
                     ) -> tuple[pd.DataFrame, list[str]]:
    """Predictions at the fitted rates and ``rates`` (1/s), at the fit's reference geometry
    under constant crosshead speed: the table of ``predictions.csv``.

    Each rate's curve runs to ``max_strain`` when given, else stops at the largest strain
    measured at its nearest fitted rate (:func:`extrapolation`); rows beyond it, or at a
    rate outside the fitted ones, are ``extrapolated``; ``tested`` marks the fitted rates.

    Returns
    -------
    (table, notes)
        ``notes`` start with "prediction at R 1/s:" (and one note when FIT.json does not
        record the strain reached per rate).
    """
    tested = fitted_rates(result)
    frames, notes = [], []
    _, old = strain_limits(result)
    if old:
        notes.append(f"predictions: {old}")
    fit_ms = float(result.settings.max_strain or DEFAULT_MAX_STRAIN)
    for r in sorted(set(tested) | {float(x) for x in rates}):
        ext = extrapolation(result, r, None)
        end = max_strain if max_strain is not None else (
            ext.strain_limit if math.isfinite(ext.strain_limit) else fit_ms)
        frame, _, w = predict_frame(result, r, end, n=n, band=band, reraise=True)
        frame.insert(5, "tested", r in tested)
        frames.append(frame)
        notes.extend(f"prediction at {r:g} 1/s: {m}" for m in w)
    return pd.concat(frames, ignore_index=True), notes


def geometry_warnings(result: Any, area_mm2: float | None, length_mm: float | None,
                      names: tuple[str, str] = ("area_mm2", "length_mm")) -> list[str]:
    """Warnings for a given geometry more than 4x off the fitted specimens' averages (the
    fit's reference geometry): metres typed as millimetres, cm² as mm².

    Forces scale with the area and the rate and strain with the length, so such a
    prediction looks plausible and is not.

    Parameters
    ----------
    result : FitResult
    area_mm2, length_mm : float or None
        The geometry asked for (mm², mm); None: not given (no warning).
    names : (str, str)
        How the messages name the two values (the command line: ``--area-mm2``,
        ``--length-mm``).

    Returns
    -------
    list of str
    """
    out = []
    for opt, v, key, unit in ((names[0], area_mm2, "reference_area_mm2", "mm²"),
                              (names[1], length_mm, "reference_length_mm", "mm")):
        note = geometry_off(opt, v, float(getattr(result.settings, key) or 0.0), unit,
                            "the fitted specimens' average") if v is not None else None
        if note:
            out.append(f"{note} The prediction scales with it")
    return out


#: The columns a prediction table starts with (the order of ``ligfit predict``'s CURVE.csv).
CURVE_COLUMNS = ("strain_rate_per_s", "time_s", "elongation_mm", "force_N")


@dataclass(frozen=True)
class SpecimenPrediction:
    """One prediction of :func:`predict_specimen`: the curve, its geometry and its caveats.

    Attributes
    ----------
    table : DataFrame
        The predicted curve: ``strain_rate_per_s`` (1/s; NaN for a history),
        ``time_s``, ``elongation_mm``, ``force_N``, then ``log_strain_rate_per_s``,
        ``extrapolated`` (per row, :func:`extrapolation`) and, with a band,
        ``force_low_N`` / ``force_high_N``.
    simulation : Simulation
        What :meth:`FitResult.predict` returned (``protocol`` names the loading).
    area_mm2, length_mm : float
        The geometry predicted for (mm², mm).
    defaulted : list of str
        The names of the geometry values not given, for which the fit's reference
        geometry (the fitted study's averages) was used.
    warnings : list of str
        The simulation's warnings, the geometry's (:func:`geometry_warnings`), a history
        that never stretches the specimen, and the band's notes (``band: ...``).
    old_fit : str
        A note when FIT.json does not record the strain reached per rate
        (:func:`strain_limits`); empty otherwise.
    synthetic : bool
        The fit is of SYNTHETIC data.
    max_strain : float
        Engineering strain of the ramp (fraction).
    band : float or None
        The band's fraction of specimens (population fits).
    """

    table: pd.DataFrame
    simulation: Any
    area_mm2: float
    length_mm: float
    defaulted: list[str]
    warnings: list[str]
    old_fit: str
    synthetic: bool
    max_strain: float
    band: float | None = None

    def record(self, model: str) -> dict[str, Any]:
        """What the prediction used, as ``ligfit predict`` writes it beside CURVE.csv
        (``CURVE.csv.json``, after the version, command and fit file)."""
        return {"model": model, "protocol": self.simulation.protocol,
                "area_mm2": self.area_mm2, "length_mm": self.length_mm,
                "max_strain": self.max_strain,
                "geometry": ("the fit's reference geometry (not given)" if self.defaulted
                             else "given on the command line"),
                "defaulted": self.defaulted,
                "extrapolated": bool(self.table["extrapolated"].any()),
                "warnings": list(self.warnings),
                **({"band": self.band} if self.band is not None else {}),
                **({"data": "SYNTHETIC"} if self.synthetic else {})}


def predict_specimen(result: Any, strain_rate_per_s: float | None = None,
                     max_strain: float = DEFAULT_MAX_STRAIN, *,
                     area_mm2: float | None = None, length_mm: float | None = None,
                     history: str | Path | None = None, n: int = 301,
                     band: float | None = None,
                     names: tuple[str, str] = ("area_mm2", "length_mm")
                     ) -> SpecimenPrediction:
    """The force-elongation curve of a specimen predicted by a fit (``ligfit predict``).

    Parameters
    ----------
    result : FitResult
    strain_rate_per_s : float, optional
        Nominal strain rate (1/s) of a ramp at constant crosshead speed; not needed with a
        ``history``.
    max_strain : float
        Engineering strain (fraction) the ramp runs to.
    area_mm2, length_mm : float, optional
        The specimen's cross-sectional area (mm²) and resting length (mm); default the
        fit's reference geometry (listed in :attr:`SpecimenPrediction.defaulted`).
    history : path, optional
        A loading history to predict instead of the ramp: a CSV of time (s) and
        elongation (mm) (:func:`ligfit.io.read_curve` with ``history=True``).
    n : int
        Samples of the ramp.
    band : float, optional
        Population fits: the fraction of specimens the band ``force_low_N`` to
        ``force_high_N`` holds.
    names : (str, str)
        How the geometry warnings name the area and the length (the command line:
        ``--area-mm2``, ``--length-mm``).

    Returns
    -------
    SpecimenPrediction
        Rows are marked ``extrapolated`` by the one rule of :func:`extrapolation`, as in
        :func:`prediction_table`.
    """
    proto = None
    if history is not None:
        # time and elongation (no force needed), every row finite, time increasing
        proto = Measured(*history_from_raw(read_curve(history, history=True)))
    area = area_mm2 if area_mm2 is not None else result.settings.reference_area_mm2
    length = length_mm if length_mm is not None else result.settings.reference_length_mm
    defaulted = [nm for nm, v in zip(names, (area_mm2, length_mm), strict=True) if v is None]
    df, sim, pred_notes = predict_frame(result, strain_rate_per_s, max_strain, area_mm2=area,
                                        length_mm=length, protocol=proto, n=n, band=band)
    band_notes = [w for w in pred_notes if w.startswith("band: ")]
    df = df[list(CURVE_COLUMNS) + [c for c in df.columns if c not in CURVE_COLUMNS]]
    notes = geometry_warnings(result, area_mm2, length_mm, names)
    if len(sim.elongation_mm) and float(np.max(sim.elongation_mm)) <= 0:
        notes.append("the history never stretches the specimen beyond its resting "
                     "length (elongation <= 0 throughout): every force is 0 (check "
                     "the sign of the elongation column)")
    _, old_fit = strain_limits(result)
    return SpecimenPrediction(
        table=df, simulation=sim, area_mm2=area, length_mm=length, defaulted=defaulted,
        warnings=list(sim.meta.get("warnings", [])) + notes + band_notes, old_fit=old_fit,
        synthetic=result.settings.synthetic, max_strain=max_strain,
        band=band)
