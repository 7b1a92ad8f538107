"""The full computation behind ``ligfit analyze`` and ``ligfit demo``.

:func:`run` turns a study into a frozen :class:`AnalysisOutput`, one step per function
(read, analyse, group tests, repeated measures, fit, predictions, validation); it writes
nothing. Rendering and writing are the job of :mod:`ligfit.output`.  ``ligfit stats``
(:func:`run_stats`, :class:`StatsOutput`) lives in :mod:`ligfit.stats.step`, its names
re-exported here.  One concept (the computation of an analysis, in its order), hence its
length.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from .core.constants import COMPARED_MODELS
from .core.errors import InputFileError, LigfitError
from .core.findings import Finding, classify, merged, relative_finding
from .core.parallel import Pool, shareable
from .core.settings import ANALYZE_FIT_DEFAULTS, RunSettings, layered
from .datasets.literature import load_literature
from .fitting import average_curves, fit_study, leave_one_rate_out, loro_verdict
from .fitting.validation import comparison_rows, comparison_table, distinct_rates
from .io.study import SpecimenProblemError, Study, load_study
from .models import get_model
from .predict.prediction import default_prediction_rates, prediction_table
from .predict.validation import validate_study
from .properties.curve_analysis import PROPERTY_COLUMNS, CurveAnalysis
from .properties.points import ForceSpikeWarning, NoFailureDropWarning
from .properties.protocols import cycles_table
from .properties.table import (
    analysis_notes,
    analyze_specimen,
    analyze_study,
    geometry_outliers,
    properties_table,
    study_settings,
)
from .report.curve_notes import fit_curve_notes
from .stats.groups import (
    describe,
    group_label,
    group_sanity,
    group_statistics,
    rupture_sites,
)
from .stats.repeated import ramp_table, repeats_message, study_repeated

if TYPE_CHECKING:  # annotations only (issue 38: the import chain)
    from .core.settings import FitSettings, ReportSettings
    from .fitting import FitResult

#: no longer the default (issue 28): the study's rates, their midpoints and a decade above
#: (:func:`ligfit.predict.prediction.default_prediction_rates`); kept for callers that import it
DEFAULT_PREDICTION_RATES = (0.1, 1.0)


@dataclass(frozen=True, kw_only=True)
class AnalysisOutput:
    """Everything ``analyze`` computed for one study (nothing rendered, nothing written).

    Tables are pandas DataFrames in the units of ``ligfit/docs/file-formats.md``; ``analyses`` holds
    the per-specimen curve analyses the figures draw from.
    """

    study: Study
    analyses: tuple[CurveAnalysis, ...]
    properties: pd.DataFrame
    summary: pd.DataFrame
    kruskal: pd.DataFrame
    pairwise: pd.DataFrame
    sites: pd.DataFrame
    site_tests: dict[str, float]
    fit: FitResult
    fit_paper: FitResult | None
    average: pd.DataFrame
    predictions: pd.DataFrame
    loro: pd.DataFrame
    comparison: pd.DataFrame
    prediction_rates: tuple[float, ...]
    literature: pd.DataFrame | None = None
    validation: Any = None  # ligfit.predict.validation.ValidationResult, with [study] validation
    band: float | None = None  # prediction band fraction of a population fit ([fit] population)
    #: fit notes for the report: leave-one-rate-out verdict, prediction extrapolation warnings
    fit_notes: tuple[str, ...] = ()
    #: every warning of the run, study-level first, then per specimen (``"S3: ..."``)
    checks: tuple[str, ...] = ()
    #: every finding of the run as records (:func:`run_findings`; ``findings.csv``)
    findings: tuple[Finding, ...] = ()
    #: one row per ramp of the ``ramps`` records (``ramps.csv``; empty without such records)
    ramps: pd.DataFrame | None = None
    #: repeated-measures tables (:mod:`ligfit.stats.repeated`); None when no specimen repeats
    friedman: pd.DataFrame | None = None
    wilcoxon: pd.DataFrame | None = None
    mixed_model: pd.DataFrame | None = None
    #: what the repeated-measures analysis compared, and why independent tests were skipped
    repeated_notes: tuple[str, ...] = ()
    #: one row per load-unload cycle of load-unload and cyclic records (``cycles.csv``)
    cycles: pd.DataFrame | None = None
    #: the effective settings by section (:func:`effective_settings`)
    settings: RunSettings = field(default_factory=RunSettings)

    @property
    def included(self) -> Study:
        """The specimens that statistics, average curves and fits used."""
        return self.study.included()

    @property
    def included_analyses(self) -> tuple[CurveAnalysis, ...]:
        """The analyses of :attr:`included`, in the same order."""
        return tuple(a for sp, a in zip(self.study.specimens, self.analyses, strict=True)
                     if not sp.excluded)


def specimen_warnings(study: Study, analyses: Sequence[CurveAnalysis]) -> dict[str, list[str]]:
    """Warnings of each specimen (exclusion, analysis, import, manual values), by id.

    An excluded specimen's reason comes first, once: an analysis warning that repeats it
    (a specimen that could not be analysed is excluded with that problem as its reason) is
    not listed again."""
    out: dict[str, list[str]] = {}
    unread = {sid for sid, _ in study.failures}
    for sp, a in zip(study.specimens, analyses, strict=True):
        w = analysis_notes(sp, a)
        if sp.excluded:
            reason = sp.exclude_reason
            w = [x for x in w if x not in reason and reason not in x]
            w.insert(0, reason if reason.startswith("could not be") else
                     f"could not be read: {reason}" if sp.id in unread else
                     f"excluded: {reason}")
        if w:
            out[sp.id] = w
    return out


def study_checks(study: Study) -> list[str]:
    """Study-level notes and the group-sanity warnings of the included specimens."""
    kept = study.included()
    return list(study.notes) + group_sanity([s.group for s in kept.specimens],
                                            study.group_column)


def run_checks(study: Study, analyses: Sequence[CurveAnalysis]) -> list[str]:
    """Study-level notes, group-sanity warnings and every specimen's warnings, as sentences."""
    return study_checks(study) + [f"{sid}: {w}" for sid, ws in
                                  specimen_warnings(study, analyses).items() for w in ws]


def _mentioned(text: str, labels: Sequence[tuple[str, str]]) -> tuple[str, ...]:
    """The specimens whose label (id or group) stands as a word of ``text``."""
    return tuple(sid for sid, lab in labels
                 if re.search(rf"(?<![\w.]){re.escape(lab)}(?![\w.])", text))


def run_findings(study: Study, analyses: Sequence[CurveAnalysis],
                 result: FitResult | None = None) -> tuple[Finding, ...]:
    """Every finding of a run, collected once (:mod:`ligfit.core.findings`): the study's
    notes (the specimens they name), the group-sanity warnings (the specimens of the groups
    they name), each specimen's warnings (its exclusion once) and the fit's R² < 0 notes;
    identical findings merged, problems first, paths relative to the study's folder."""
    base = Path(study.source).resolve().parent if study.source else None
    ids = [(sp.id, sp.id) for sp in study.specimens]
    kept = study.included()
    groups = [(sp.id, group_label(sp.group, study.group_column)) for sp in kept.specimens]
    found = [classify(n, _mentioned(n, ids)) for n in study.notes]
    found += [classify(n, _mentioned(n, groups))
              for n in group_sanity([s.group for s in kept.specimens], study.group_column)]
    warned = specimen_warnings(study, analyses)
    for sp in study.specimens:
        for w in warned.get(sp.id, []) + fit_curve_notes(sp.id, result):
            found.append(classify(w, (sp.id,)))
    order = [sp.id for sp in study.specimens]
    return tuple(merged((relative_finding(f, base) for f in found), order))


#: a study of more specimens than this says when a long step starts (fit, leave-one-rate-out)
LARGE_STUDY = 100
#: samples of all curves together that one of the analysis' fits uses at most: a study of
#: more curves than budget / 500 has each curve thinned evenly to budget / n samples (at
#: least :data:`MIN_POINTS_PER_CURVE`; FIT.json ``settings.samples`` says how many)
FIT_SAMPLE_BUDGET = 200_000
MIN_POINTS_PER_CURVE = 50


def points_per_curve(n_curves: int, default: int) -> int:
    """Samples per curve of a fit of ``n_curves`` curves: ``default`` within
    :data:`FIT_SAMPLE_BUDGET`, fewer beyond it (a 2 000-specimen study: 100)."""
    if n_curves * default <= FIT_SAMPLE_BUDGET:
        return default
    return max(MIN_POINTS_PER_CURVE, FIT_SAMPLE_BUDGET // max(n_curves, 1))


def _no_analysis(reason: str) -> CurveAnalysis:
    """The analysis of a specimen that could not be analysed: every value NaN."""
    nan = float("nan")
    return CurveAnalysis(failure_force_N=nan, failure_elongation_mm=nan,
                         stiffness_N_per_mm=nan, energy_to_failure_Nmm=nan,
                         failure_stress_MPa=nan, failure_strain=nan, youngs_modulus_MPa=nan,
                         strain_energy_density_mJ_per_mm3=nan, linear_start_mm=nan,
                         linear_end_mm=nan, linear_r2=nan, linear_method="none", toe_end_mm=nan,
                         yield_elongation_mm=nan, yield_force_N=nan, zero_offset_mm=nan,
                         zero_index=0, failure_index=0, has_failure_drop=False,
                         warnings=(reason,))


def analyze_keeping_going(full: Study, progress: bool = False, keep_going: bool = False
                          ) -> tuple[list[CurveAnalysis], Study]:
    """Analyse every specimen; collect every problem before any is reported.

    Returns the analyses and the study; with ``keep_going`` a specimen that could not be
    read (``Study.failures`` from :func:`~ligfit.io.load_study`) or analysed is excluded with
    its problem as the reason and has an all-NaN analysis.  Without it, any problem raises
    :class:`~ligfit.io.study.SpecimenProblemError` listing them all, one line each.
    """
    settings = study_settings(full)
    first: LigfitError | None = None
    if not full.failures:
        try:
            return analyze_study(full, settings, progress=progress), full
        except LigfitError as exc:
            first = exc  # analyse the others too, then report every problem together
    unread = dict(full.failures)
    problems = list(full.failures)
    analyses: list[CurveAnalysis] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NoFailureDropWarning)
        warnings.simplefilter("ignore", ForceSpikeWarning)
        for sp in full.specimens:
            if sp.id in unread:
                analyses.append(_no_analysis(sp.exclude_reason))
                continue
            try:
                analyses.append(analyze_specimen(sp, settings))
            except LigfitError as exc:
                problems.append((sp.id, str(exc)))
                analyses.append(_no_analysis(f"could not be analysed: {exc}"))
    if not keep_going:
        if len(problems) == 1 and first is not None:
            raise first  # one problem: as itself
        raise SpecimenProblemError(full.source, problems, analysed=True)
    failed = {sid for sid, _ in problems if sid not in unread}
    full = replace(full.with_exclusions({sid: f"could not be analysed: {msg}"
                                         for sid, msg in problems if sid in failed}),
                   failures=tuple(problems))
    return [replace(a, warnings=a.warnings + tuple(w)) if w else a
            for a, w in zip(analyses, geometry_outliers(full), strict=True)], full


Say = Callable[[str], None]


def _read_study(study: Study | str | Path, progress: bool, say: Say) -> Study:
    """The study of :func:`run`, read (every specimen, problems kept for
    :func:`analyze_keeping_going`) unless given loaded; a literature table for a tissue
    other than the ACL is refused before any work."""
    full = study if isinstance(study, Study) else load_study(study, progress=progress,
                                                              keep_going=True)
    say(f"read {len(full)} specimens from {full.source}")
    report_settings = full.report_settings
    if report_settings.literature and full.tissue.upper() != "ACL":
        raise InputFileError(full.source, "[report] literature adds rows to the ACL literature "
                             "table, which the report shows for tissue = \"ACL\" only; this "
                             f"study's tissue is '{full.tissue}' (the rows would be ignored)",
                             "set [study] tissue = \"ACL\" or drop literature")
    return full


def _included_part(full: Study, all_analyses: Sequence[CurveAnalysis],
                   all_props: pd.DataFrame, say: Say
                   ) -> tuple[Study, list[CurveAnalysis], pd.DataFrame]:
    """The included specimens, their analyses and their rows of the properties table:
    excluded specimens are analysed and shown, but statistics, averages and fits use the
    rest.  Raises :class:`LigfitError` when every specimen is excluded."""
    st = full.included()
    if not len(st):
        raise LigfitError(f"{full.source}: every specimen is excluded; keep at least one "
                          "(empty or 'no' in the exclude column)")
    if len(st) < len(full):
        say(f"left out {len(full) - len(st)} excluded specimen(s): "
            + ", ".join(s.id for s in full.excluded_specimens))
    analyses = [a for sp, a in zip(full.specimens, all_analyses, strict=True) if not sp.excluded]
    props = all_props[~all_props["excluded"].astype(bool)].reset_index(drop=True)
    return st, analyses, props


def _no_independent_tests() -> tuple[pd.DataFrame, pd.DataFrame]:
    """Empty Kruskal–Wallis and pairwise Mann–Whitney tables (their columns only)."""
    return (pd.DataFrame(columns=["property", "H", "df", "p"]),
            pd.DataFrame(columns=["property", "group_a", "group_b", "U", "p", "method"]))


def _group_tests(props: pd.DataFrame, st: Study, mwu: str, correction: str, say: Say
                 ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Descriptives per group and property, Kruskal–Wallis and pairwise Mann–Whitney tests
    of the included specimens (``summary``, ``kruskal``, ``pairwise``); one group:
    descriptives only, the test tables empty."""
    gcol = st.group_column
    cols = [c for c in PROPERTY_COLUMNS if c in props.columns]
    if len(st.groups) >= 2:
        summary, kw, pw = group_statistics(props, gcol, cols, mwu=mwu, correction=correction,
                                           order=st.groups)
        n_asym = int(pw["note"].astype(str).str.startswith("exact p not computed").sum())
        say("computed group statistics" + (
            f"; {n_asym} pairwise Mann-Whitney test(s) asymptotic, not exact (groups too "
            "large for the exact distribution: see pairwise.csv method)" if n_asym else ""))
        return summary, kw, pw
    # one group: descriptives only, nothing to compare
    summary = pd.DataFrame([{"property": c, "group": st.groups[0],
                             **describe(props[c].to_numpy(float))} for c in cols])
    kw, pw = _no_independent_tests()
    say("one group only: descriptives written, no between-group tests")
    return summary, kw, pw


def _repeated_measures(props: pd.DataFrame, ramps: pd.DataFrame, gcol: str, correction: str,
                       independent: bool, say: Say
                       ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, list[str], bool]:
    """The repeated-measures tests (:func:`ligfit.stats.repeated.study_repeated`): Friedman,
    Wilcoxon and mixed-model tables, their notes, and whether the independent tests must be
    dropped (a subject in several groups is pseudo-replication, unless ``independent``)."""
    fr, wx, mm, repeats, rm_notes = study_repeated(props, ramps, gcol, correction=correction)
    drop_independent = bool(repeats) and not independent
    if drop_independent:  # pseudo-replication: the repeated tests replace them
        rm_notes.append(repeats_message(repeats, "subject", gcol) + "; not computed "
                        "(--independent computes them anyway)")
    elif repeats:
        rm_notes.append(repeats_message(repeats, "subject", gcol) + "; computed anyway, "
                        "as --independent asked")
    for n in rm_notes:
        say(n)
    return fr, wx, mm, rm_notes, drop_independent


def _study_sites(props: pd.DataFrame, st: Study) -> tuple[pd.DataFrame, dict[str, float]]:
    """Rupture-site counts per group and their test (empty with fewer than two groups or no
    site recorded)."""
    has_sites = props["rupture_site"].astype(str).str.strip().ne("").any()
    return rupture_sites(props, st.group_column) if has_sites and len(st.groups) >= 2 \
        else (pd.DataFrame(), {})


def _fit_settings(st: Study, model: str | None, max_strain: float | None,
                  say: Say) -> FitSettings:
    """The effective fit settings: built-in default < manifest < command line
    (:func:`ligfit.core.settings.layered`); an unknown model name is refused before any fit."""
    fs = layered(ANALYZE_FIT_DEFAULTS, st.fit, {"model": model, "max_strain": max_strain},
                 manifest_where=f"{st.source} [fit]")
    get_model(fs.model)  # an unknown model name: refused before any fit
    say(f"fit settings: {fs.summary()}")
    return fs


def _main_fit(st: Study, fs: FitSettings, analyses: Sequence[CurveAnalysis],
              paper_fit: Any, say: Say) -> tuple[FitResult, FitResult | None]:
    """The main fit and the paper-mode fit (the pool's task ``paper_fit``, or the main fit
    itself when ``[fit] mode = "paper"``; None with one group)."""
    if len(st) > LARGE_STUDY:  # minutes, not seconds: say so before, not only after
        say(f"fitting {fs.model} to {len(st)} specimens ...")
    res = fit_study(st, fs, analyses=analyses,
                    max_points_per_curve=points_per_curve(len(st), 500))
    res_paper = paper_fit.result() if paper_fit is not None else (
        res if fs.mode == "paper" and len(st.groups) > 1 else None)
    r2 = res.goodness["r2"]
    down = res.robust.get("down_weighted") or {}
    r2_kept = (res.robust.get("goodness_full_weight") or {}).get("r2", float("nan"))
    say(f"fitted {fs.model}: R² {r2:.3f}"
        + (" (below 0: the model fits the study worse than its mean force)" if r2 < 0 else "")
        + ("; robust fit: down-weighted " + ", ".join(f"{k} (weight {v:.2f})"
                                                      for k, v in down.items())
           + f", R² {r2_kept:.3f} on the full-weight curves" if down else "")
        + (f"; {len(res.warnings)} note(s) on the fit, in fit_report.txt and the report"
           if res.warnings else ""))
    return res, res_paper


def _too_few_rates_note(rates_distinct: Sequence[float]) -> str:
    """Why leave-one-rate-out and the model comparison did not run (fewer than 3 rates)."""
    n_rates = len(rates_distinct)
    return (f"leave-one-rate-out and the model comparison did not run: the study has "
            f"{n_rates} distinct strain rate{'s' if n_rates != 1 else ''} ("
            + ", ".join(f"{r:g}" for r in rates_distinct)
            + " 1/s; rates within 10 % of each other or from one crosshead speed count as "
            "one) and they need at least "
            "3 (two to fit, one to hold out)")


def _rate_validation(st: Study, fs: FitSettings, analyses: Sequence[CurveAnalysis],
                     res: FitResult, n_rates: int, pool: Pool, compared: list[Any] | None,
                     others: Sequence[str], say: Say) -> tuple[pd.DataFrame, pd.DataFrame, str]:
    """Leave-one-rate-out of the main model, the comparison of :data:`COMPARED_MODELS`
    (the other models' rows from the pool's tasks ``compared``; the main fit and its
    validation reused: same R²) and the verdict on both."""
    mname, ms, origin = fs.model, fs.max_strain, str(fs.origin)
    comparison = pd.DataFrame()
    # every refit starts from the all-rates optimum (warm start: same held-out error)
    if len(st) > LARGE_STUDY:
        say(f"leave-one-rate-out: refitting {mname} without each of {n_rates} rates, "
            "and comparing models ...")
    loro = leave_one_rate_out(st, mname, analyses=analyses, max_strain=ms, mode=fs.mode,
                              max_points_per_curve=points_per_curve(len(st), 200),
                              origin=origin, initial=res)
    if compared is not None:  # the main fit and its validation are reused: same R²
        rows = {m: r for m, (r,) in zip(others, pool.gather(compared), strict=True)}
        if mname in COMPARED_MODELS:
            rows[mname] = comparison_rows(st, [mname], loro_done={mname: loro},
                                          fits_done={mname: res})[0]
        comparison = comparison_table([rows[m] for m in COMPARED_MODELS if m in rows])
    verdict = loro_verdict(loro, comparison if len(comparison) else None)
    return loro, comparison, verdict


def _submit_side_fits(st: Study, fs: FitSettings, analyses: Sequence[CurveAnalysis],
                      pool: Pool, others: Sequence[str], compare: bool
                      ) -> tuple[list[Any] | None, Any]:
    """Give the pool the fits that do not need the main fit: one comparison task per model
    of ``others`` (when ``compare``) and the paper-mode fit (with two or more groups, unless
    ``[fit] mode = "paper"`` makes the main fit the paper-mode one: then there is one fit).
    Returns the tasks (None where not submitted)."""
    ms, origin = fs.max_strain, str(fs.origin)
    compared = [pool.submit(comparison_rows, st, [m], analyses=analyses, max_strain=ms,
                              mode=fs.mode, max_points_per_curve=points_per_curve(len(st), 500),
                              origin=origin, n_starts=fs.starts)
                for m in others] if compare else None
    # [fit] mode = "paper" makes the main fit the paper-mode one (then there is one fit)
    paper_fit = pool.submit(fit_study, st, fs.replace(mode="paper", population=False,
                                                        per_specimen=False),
                              analyses=analyses) \
        if len(st.groups) > 1 and fs.mode != "paper" else None
    return compared, paper_fit


def _predictions(res: FitResult, asked: Sequence[float] | None, max_strain: float | None,
                 band: float | None, say: Say
                 ) -> tuple[tuple[float, ...], pd.DataFrame, list[str]]:
    """The prediction rates (1/s: those ``asked``, else
    :func:`ligfit.predict.prediction.default_prediction_rates` of the fitted ones), the predictions
    table and its notes (extrapolation warnings, each also said).

    Each rate's curve stops at the strain measured at its nearest fitted rate, unless
    ``max_strain`` (fraction, ``--max-strain``) asks for more (rows beyond the data are then
    marked extrapolated)."""
    tested = res.settings.fitted_rates_per_s
    rates = tuple(asked or default_prediction_rates(tested))
    predictions, notes = prediction_table(res, rates, max_strain, band=band)
    for n in notes:
        say(n)
    return rates, predictions, notes


def _independent_validation(st: Study, res: FitResult, progress: bool, say: Say) -> Any:
    """The fit validated on the independent specimens of ``[study] validation`` (None
    without)."""
    if not st.validation:
        return None
    validation = validate_study(res, load_study(st.validation, progress=progress))
    say(f"validated on {len(validation.table)} independent curves ({st.validation})")
    return validation


def run(study: Study | str | Path, *, mwu: str = "exact", correction: str = "none",
        model: str | None = None, max_strain: float | None = None,
        prediction_rates: tuple[float, ...] | None = None, compare: bool = True,
        progress: bool = False, log: Callable[[str], None] | None = None,
        pool: Pool | None = None, independent: bool = False,
        keep_going: bool = False) -> AnalysisOutput:
    """Properties, statistics, fit, predictions and validation for one study.

    Parameters
    ----------
    study : Study or path
        A loaded study, or a specimen sheet (CSV/XLSX) or TOML manifest.
    mwu, correction : str
        Mann–Whitney p method (``exact`` or ``asymptotic``) and multiple-comparison correction.
    model : str, optional
        Registered model name (default: the manifest's, else ``devita-slaughter``).
    max_strain : float, optional
        Engineering-strain cut-off of the fit (fraction; default the manifest's, else
        :data:`~ligfit.core.constants.DEFAULT_MAX_STRAIN`).
    prediction_rates : tuple of float, optional
        Nominal strain rates (1/s) to predict beside the tested ones.
    compare : bool
        Also compare the models of :data:`COMPARED_MODELS` by leave-one-rate-out.
    progress : bool
        Show progress bars.
    log : callable, optional
        Receives one line per finished step.
    independent : bool
        Run Kruskal–Wallis and Mann–Whitney even when a ``subject`` appears in several
        groups (by default they are replaced by the repeated-measures tests).
    pool : Pool, optional
        Worker processes or a Dask cluster (:func:`ligfit.core.parallel.pool`) for the
        paper-mode fit, the comparison models and a bootstrap, which then run beside the
        main fit.  Workers compute with one BLAS thread: the result is bit-identical to a
        run without them when the caller does the same (as the command line does).
    keep_going : bool
        A specimen that cannot be read or analysed is marked excluded with its problem as the
        reason (``Study.failures`` lists them) and the rest are analysed.  Default: every
        specimen is read and analysed, then all problems are raised together
        (:class:`~ligfit.io.study.SpecimenProblemError`).

    Returns
    -------
    AnalysisOutput
    """
    say = log or (lambda msg: None)
    full = _read_study(study, progress, say)
    report_settings = full.report_settings
    settings = study_settings(full)
    all_analyses, full = analyze_keeping_going(full, progress=progress, keep_going=keep_going)
    if full.failures:
        say(f"kept going: {len(full.failures)} specimen(s) excluded: "
            + ", ".join(sid for sid, _ in full.failures))
    all_props = properties_table(full, analyses=all_analyses)
    say("computed per-specimen properties")
    ramps = ramp_table(full, all_analyses, strains=settings.ramp_strains)
    st, analyses, props = _included_part(full, all_analyses, all_props, say)
    gcol = st.group_column
    summary, kw, pw = _group_tests(props, st, mwu, correction, say)
    fr, wx, mm, rm_notes, drop_independent = _repeated_measures(props, ramps, gcol, correction,
                                                                independent, say)
    if drop_independent:
        kw, pw = _no_independent_tests()
    sites, site_tests = _study_sites(props, st)
    fs = _fit_settings(st, model, max_strain, say)
    mname, ms, origin = fs.model, fs.max_strain, str(fs.origin)
    band = fs.band if fs.population else None
    # the paper-mode fit and the comparison models do not need the main fit: the pool
    # fits them beside it, one task per model, the longest (QLV) first; this process takes
    # back those no worker has begun (the paper-mode fit first, after its main fit)
    pool = pool if pool is not None and shareable(st) else Pool()
    others = [m for m in COMPARED_MODELS if m != mname]
    # validation runs over distinct rates (not groups) whenever at least three are present
    rates_distinct = distinct_rates(st, analyses, ms, origin)
    loro_ok = len(rates_distinct) >= 3
    compared, paper_fit = _submit_side_fits(st, fs, analyses, pool, others,
                                            compare and loro_ok)
    res, res_paper = _main_fit(st, fs, analyses, paper_fit, say)
    avg = average_curves(st, analyses, ms, length_mm=None if res_paper is None else
                         res_paper.settings.reference_length_mm, origin=origin)
    rates, predictions, notes = _predictions(res, prediction_rates or
                                             report_settings.prediction_rates_per_s,
                                             max_strain, band, say)
    lit = load_literature(report_settings.literature) if st.tissue.upper() == "ACL" else None
    loro, comparison = pd.DataFrame(), pd.DataFrame()
    if not loro_ok:
        verdict = _too_few_rates_note(rates_distinct)
    else:
        loro, comparison, verdict = _rate_validation(st, fs, analyses, res, len(rates_distinct),
                                                     pool, compared, others, say)
    notes.insert(0, verdict)
    say(verdict)
    validation = _independent_validation(st, res, progress, say)
    return AnalysisOutput(study=full, analyses=tuple(all_analyses), properties=all_props,
                          summary=summary, kruskal=kw, pairwise=pw, sites=sites,
                          site_tests=site_tests, fit=res, fit_paper=res_paper, average=avg,
                          predictions=predictions, loro=loro, comparison=comparison,
                          prediction_rates=rates, literature=lit, fit_notes=tuple(notes),
                          validation=validation, band=band,
                          checks=tuple(run_checks(full, all_analyses)),
                          findings=run_findings(full, all_analyses, res), ramps=ramps,
                          friedman=fr if len(fr) else None, wilcoxon=wx if len(wx) else None,
                          mixed_model=mm if len(mm) else None,
                          repeated_notes=tuple(rm_notes),
                          cycles=cycles_table(full),
                          settings=effective_settings(full, fs, report_settings.replace(
                              prediction_rates_per_s=rates)))


def effective_settings(study: Study, fit_settings: FitSettings,
                       report: ReportSettings | None = None) -> RunSettings:
    """Every setting a run used, by manifest section (``ligfit-outputs.json``)."""
    return RunSettings(study=study.study_settings, import_=study.import_settings,
                       analysis=study.analysis_settings, fit=fit_settings,
                       report=report or study.report_settings)






