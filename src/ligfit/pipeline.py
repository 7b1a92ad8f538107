"""The full computation behind ``ligfit analyze``, ``ligfit demo`` and ``ligfit stats``.

:func:`run` turns a study into a frozen :class:`AnalysisOutput` and :func:`run_stats` turns a
per-specimen table into a frozen :class:`StatsOutput`; neither writes anything. Rendering and
writing are the job of :mod:`ligfit.output`.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from itertools import combinations
from pathlib import Path
from typing import Any

import pandas as pd

from .constants import COMPARED_MODELS
from .datasets.literature import load_literature
from .errors import InputFileError, LigfitError
from .fitting import (
    FitResult,
    average_curves,
    fit_study,
    leave_one_rate_out,
    loro_verdict,
)
from .fitting.validation import comparison_rows, comparison_table, distinct_rates
from .io import guard
from .io.study import SpecimenProblemError, Study, load_study, marked_synthetic, missing_group
from .models import get_model
from .neutral import csv_unprefixed_frame
from .parallel import Helper, shareable
from .prediction import default_prediction_rates, prediction_table
from .properties import (
    PROPERTY_COLUMNS,
    CurveAnalysis,
    NoFailureDropWarning,
    analysis_notes,
    analyze_specimen,
    analyze_study,
    geometry_outliers,
    properties_table,
    study_settings,
)
from .protocol_properties import cycles_table
from .repeated import ramp_table, refuse_repeats, repeats_message, study_repeated
from .settings import (
    ANALYZE_FIT_DEFAULTS,
    FitSettings,
    ReportSettings,
    layered,
)
from .stats import (
    describe,
    dunn,
    group_labels,
    group_order,
    group_sanity,
    group_statistics,
    rupture_sites,
)

#: no longer the default (issue 28): the study's rates, their midpoints and a decade above
#: (:func:`ligfit.prediction.default_prediction_rates`); kept for callers that import it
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
    validation: Any = None  # ligfit.fitting.independent.ValidationResult, with [study] validation
    band: float | None = None  # prediction band fraction of a population fit ([fit] population)
    #: fit notes for the report: leave-one-rate-out verdict, prediction extrapolation warnings
    fit_notes: tuple[str, ...] = ()
    #: every warning of the run, study-level first, then per specimen (``"S3: ..."``)
    checks: tuple[str, ...] = ()
    #: one row per ramp of the ``ramps`` records (``ramps.csv``; empty without such records)
    ramps: pd.DataFrame | None = None
    #: repeated-measures tables (:mod:`ligfit.repeated`); None when no specimen repeats
    friedman: pd.DataFrame | None = None
    wilcoxon: pd.DataFrame | None = None
    mixed_model: pd.DataFrame | None = None
    #: what the repeated-measures analysis compared, and why independent tests were skipped
    repeated_notes: tuple[str, ...] = ()
    #: one row per load-unload cycle of load-unload and cyclic records (``cycles.csv``)
    cycles: pd.DataFrame | None = None
    #: the effective settings by section (:func:`effective_settings`)
    settings: dict[str, Any] = field(default_factory=dict)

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
    """Warnings of each specimen (exclusion, analysis, import, manual values), by id."""
    out: dict[str, list[str]] = {}
    for sp, a in zip(study.specimens, analyses, strict=True):
        w = analysis_notes(sp, a)
        if sp.excluded:
            w.insert(0, f"excluded: {sp.exclude_reason}")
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


@dataclass(frozen=True, kw_only=True)
class StatsOutput:
    """Everything ``stats`` computed for one per-specimen table."""

    table: pd.DataFrame
    group_by: str
    groups: tuple[str, ...]
    summary: pd.DataFrame
    kruskal: pd.DataFrame
    pairwise: pd.DataFrame
    dunn: pd.DataFrame
    sites: pd.DataFrame | None
    #: the table's ``data`` column says SYNTHETIC (ligfit's generated studies): figures marked
    synthetic: bool = False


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


def run(study: Study | str | Path, *, mwu: str = "exact", correction: str = "none",
        model: str | None = None, max_strain: float | None = None,
        prediction_rates: tuple[float, ...] | None = None, compare: bool = True,
        progress: bool = False, log: Callable[[str], None] | None = None,
        helper: Helper | None = None, independent: bool = False,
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
        :data:`~ligfit.constants.DEFAULT_MAX_STRAIN`).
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
    helper : Helper, optional
        A helper process (:func:`ligfit.parallel.helper`) for the paper-mode fit and the
        comparison models, which then run beside the main fit.  The helper computes with
        one BLAS thread: the result is bit-identical to a run without it when the caller
        does the same (as the command line does).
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
    full = study if isinstance(study, Study) else load_study(study, progress=progress,
                                                              keep_going=True)
    say(f"read {len(full)} specimens from {full.source}")
    report_settings = full.report_settings
    if report_settings.literature and full.tissue.upper() != "ACL":
        raise InputFileError(full.source, "[report] literature adds rows to the ACL literature "
                             "table, which the report shows for tissue = \"ACL\" only; this "
                             f"study's tissue is '{full.tissue}' (the rows would be ignored)",
                             "set [study] tissue = \"ACL\" or drop literature")
    settings = study_settings(full)
    all_analyses, full = analyze_keeping_going(full, progress=progress, keep_going=keep_going)
    if full.failures:
        say(f"kept going: {len(full.failures)} specimen(s) excluded: "
            + ", ".join(sid for sid, _ in full.failures))
    all_props = properties_table(full, analyses=all_analyses)
    say("computed per-specimen properties")
    ramps = ramp_table(full, all_analyses, strains=settings.ramp_strains)
    # excluded specimens are analysed and shown, but statistics, averages and fits use the rest
    st = full.included()
    if not len(st):
        raise LigfitError(f"{full.source}: every specimen is excluded; keep at least one "
                          "(empty or 'no' in the exclude column)")
    if len(st) < len(full):
        say(f"left out {len(full) - len(st)} excluded specimen(s): "
            + ", ".join(s.id for s in full.excluded_specimens))
    analyses = [a for sp, a in zip(full.specimens, all_analyses, strict=True) if not sp.excluded]
    props = all_props[~all_props["excluded"].astype(bool)].reset_index(drop=True)
    gcol = st.group_column
    cols = [c for c in PROPERTY_COLUMNS if c in props.columns]
    if len(st.groups) >= 2:
        summary, kw, pw = group_statistics(props, gcol, cols, mwu=mwu, correction=correction,
                                           order=st.groups)
        n_asym = int(pw["note"].astype(str).str.startswith("exact p not computed").sum())
        say("computed group statistics" + (
            f"; {n_asym} pairwise Mann-Whitney test(s) asymptotic, not exact (groups too "
            "large for the exact distribution: see pairwise.csv method)" if n_asym else ""))
    else:  # one group: descriptives only, nothing to compare
        summary = pd.DataFrame([{"property": c, "group": st.groups[0],
                                 **describe(props[c].to_numpy(float))} for c in cols])
        kw = pd.DataFrame(columns=["property", "H", "df", "p"])
        pw = pd.DataFrame(columns=["property", "group_a", "group_b", "U", "p", "method"])
        say("one group only: descriptives written, no between-group tests")
    fr, wx, mm, repeats, rm_notes = study_repeated(props, ramps, gcol, correction=correction)
    if repeats and not independent:  # pseudo-replication: the repeated tests replace them
        kw = pd.DataFrame(columns=["property", "H", "df", "p"])
        pw = pd.DataFrame(columns=["property", "group_a", "group_b", "U", "p", "method"])
        rm_notes.append(repeats_message(repeats, "subject", gcol) + "; not computed "
                        "(--independent computes them anyway)")
    elif repeats:
        rm_notes.append(repeats_message(repeats, "subject", gcol) + "; computed anyway, "
                        "as --independent asked")
    for n in rm_notes:
        say(n)
    has_sites = props["rupture_site"].astype(str).str.strip().ne("").any()
    sites, site_tests = rupture_sites(props, gcol) if has_sites and len(st.groups) >= 2 \
        else (pd.DataFrame(), {})
    # built-in default < manifest < command line (ligfit.settings.layered)
    fs = layered(ANALYZE_FIT_DEFAULTS, st.fit, {"model": model, "max_strain": max_strain},
                 manifest_where=f"{st.source} [fit]")
    get_model(fs.model)  # an unknown model name: refused before any fit
    say(f"fit settings: {fs.summary()}")
    mname, ms, origin = fs.model, fs.max_strain, str(fs.origin)
    band = fs.band if fs.population else None
    # the paper-mode fit and the comparison models do not need the main fit: the helper
    # fits them beside it, one task per model, the longest (QLV) first; this process takes
    # back those the helper has not begun (the paper-mode fit first, after its main fit)
    helper = helper if helper is not None and shareable(st) else Helper()
    others = [m for m in COMPARED_MODELS if m != mname]
    # validation runs over distinct rates (not groups) whenever at least three are present
    rates_distinct = distinct_rates(st, analyses, ms, origin)
    n_rates = len(rates_distinct)
    loro_ok = n_rates >= 3
    compared = [helper.submit(comparison_rows, st, [m], analyses=analyses, max_strain=ms,
                              mode=fs.mode, max_points_per_curve=points_per_curve(len(st), 500),
                              origin=origin, n_starts=fs.starts)
                for m in others] if compare and loro_ok else None
    # [fit] mode = "paper" makes the main fit the paper-mode one (then there is one fit)
    paper_fit = helper.submit(fit_study, st, fs.replace(mode="paper", population=False,
                                                        per_specimen=False),
                              analyses=analyses) \
        if len(st.groups) > 1 and fs.mode != "paper" else None
    if len(st) > LARGE_STUDY:  # minutes, not seconds: say so before, not only after
        say(f"fitting {mname} to {len(st)} specimens ...")
    res = fit_study(st, fs, analyses=analyses,
                    max_points_per_curve=points_per_curve(len(st), 500))
    res_paper = paper_fit.result() if paper_fit is not None else (
        res if fs.mode == "paper" and len(st.groups) > 1 else None)
    r2 = res.goodness["r2"]
    say(f"fitted {mname}: R² {r2:.3f}"
        + (" (below 0: the model fits the study worse than its mean force)" if r2 < 0 else "")
        + (f"; {len(res.warnings)} note(s) on the fit, in fit_report.txt and the report"
           if res.warnings else ""))
    avg = average_curves(st, analyses, ms, length_mm=None if res_paper is None else
                         res_paper.settings.reference_length_mm, origin=origin)
    tested = sorted({float(r) for r in res.settings.fitted_rates_per_s})
    rates = tuple(prediction_rates or report_settings.prediction_rates_per_s
                  or default_prediction_rates(tested))
    # each rate's curve stops at the strain measured at its nearest fitted rate, unless
    # --max-strain asks for more (rows beyond the data are then marked extrapolated)
    predictions, notes = prediction_table(res, rates, max_strain, band=band)
    for n in notes:
        say(n)
    lit = load_literature(report_settings.literature) if st.tissue.upper() == "ACL" else None
    loro, comparison = pd.DataFrame(), pd.DataFrame()
    if not loro_ok:
        why = (f"leave-one-rate-out and the model comparison did not run: the study has "
               f"{n_rates} distinct strain rate{'s' if n_rates != 1 else ''} ("
               + ", ".join(f"{r:g}" for r in rates_distinct)
               + " 1/s; rates within 10 % of each other or from one crosshead speed count as "
               "one) and they need at least "
               "3 (two to fit, one to hold out)")
        notes.insert(0, why)
        say(why)
    else:
        # every refit starts from the all-rates optimum (warm start: same held-out error)
        if len(st) > LARGE_STUDY:
            say(f"leave-one-rate-out: refitting {mname} without each of {n_rates} rates, "
                "and comparing models ...")
        loro = leave_one_rate_out(st, mname, analyses=analyses, max_strain=ms, mode=fs.mode,
                                  max_points_per_curve=points_per_curve(len(st), 200),
                                  origin=origin, initial=res)
        if compared is not None:  # the main fit and its validation are reused: same R²
            rows = {m: r for m, (r,) in zip(others, helper.gather(compared), strict=True)}
            if mname in COMPARED_MODELS:
                rows[mname] = comparison_rows(st, [mname], loro_done={mname: loro},
                                              fits_done={mname: res})[0]
            comparison = comparison_table([rows[m] for m in COMPARED_MODELS if m in rows])
        verdict = loro_verdict(loro, comparison if len(comparison) else None)
        notes.insert(0, verdict)
        say(verdict)
    validation = None
    if st.validation:
        validation = res.validate(load_study(st.validation, progress=progress))
        say(f"validated on {len(validation.table)} independent curves ({st.validation})")
    return AnalysisOutput(study=full, analyses=tuple(all_analyses), properties=all_props,
                          summary=summary, kruskal=kw, pairwise=pw, sites=sites,
                          site_tests=site_tests, fit=res, fit_paper=res_paper, average=avg,
                          predictions=predictions, loro=loro, comparison=comparison,
                          prediction_rates=rates, literature=lit, fit_notes=tuple(notes),
                          validation=validation, band=band,
                          checks=tuple(run_checks(full, all_analyses)), ramps=ramps,
                          friedman=fr if len(fr) else None, wilcoxon=wx if len(wx) else None,
                          mixed_model=mm if len(mm) else None,
                          repeated_notes=tuple(rm_notes),
                          cycles=cycles_table(full),
                          settings=effective_settings(full, fs, report_settings.replace(
                              prediction_rates_per_s=rates)))


def effective_settings(study: Study, fit_settings: FitSettings,
                       report: ReportSettings | None = None) -> dict[str, Any]:
    """Every setting a run used, by manifest section (dict forms; ``ligfit-outputs.json``)."""
    return {"study": study.study_settings.to_dict(), "import": study.import_settings.to_dict(),
            "analysis": study.analysis_settings.to_dict(), "fit": fit_settings.to_dict(),
            "report": (report or study.report_settings).to_dict()}


def read_table(path: str | Path) -> pd.DataFrame:
    """A per-specimen CSV table, with a ligfit error for a missing or unreadable file."""
    raw = guard.read_bytes(path, "per-specimen table", text=True)  # what it is, bounded
    guard.check_columns(raw, path)
    try:
        return csv_unprefixed_frame(pd.read_csv(io.BytesIO(raw)))  # '=x as ligfit writes it
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"is not a readable CSV ({exc.__class__.__name__})",
                             "give a per-specimen CSV table with a header row") from None


def run_stats(df: pd.DataFrame, group_by: str, *, mwu: str = "exact",
              correction: str = "none", labels: dict[str, str] | None = None,
              source: str | Path | None = None, independent: bool = False) -> StatsOutput:
    """Group statistics, Dunn's test and rupture sites of any per-specimen table.

    Parameters
    ----------
    df : DataFrame
        One row per specimen.
    group_by : str
        The grouping column.
    mwu, correction : str
        As in :func:`run`.
    labels : dict, optional
        Group value -> label used in every output.
    source : path-like, optional
        The table's file, named in errors (:func:`stats_table`).
    independent : bool
        Test rows in which one specimen (``subject``, or a repeated ``specimen``) appears in
        several groups as if independent; without it such a table is refused
        (:class:`ligfit.repeated.RepeatedMeasuresError`).
    """
    df, _ = stats_table(df, group_by, source)
    if not independent:
        refuse_repeats(df, group_by, source)
    if labels:
        df = df.copy()
        df[group_by] = group_labels(df[group_by]).map(lambda g: labels.get(g, g))
    s, kw, pw = group_statistics(df, group_by, mwu=mwu, correction=correction)
    dunn_rows = []
    for prop in dict.fromkeys(s["property"]):
        if not kw.loc[kw["property"] == prop, "H"].notna().any():
            continue  # no Kruskal-Wallis test, no post-hoc test
        m = dunn(df, group_by, prop, correction)
        for ga, gb in combinations(m.index, 2):
            dunn_rows.append({"property": prop, "group_a": ga, "group_b": gb,
                              "p": float(m.loc[ga, gb]), "correction": correction})
    tab = None
    if "rupture_site" in df.columns and group_by != "rupture_site":
        tab, _ = rupture_sites(df, group_by)
        if tab.empty:  # the column is there but no site was recorded
            tab = None
    groups = tuple(group_order(group_labels(df[group_by]).tolist()))
    synthetic = "data" in df.columns and marked_synthetic(df["data"].tolist())
    return StatsOutput(table=df, group_by=group_by, groups=groups, summary=s, kruskal=kw,
                       pairwise=pw, dunn=pd.DataFrame(dunn_rows), sites=tab,
                       synthetic=synthetic)


def stats_table(df: pd.DataFrame, group_by: str, source: str | Path | None = None
                ) -> tuple[pd.DataFrame, list[str]]:
    """The rows of a per-specimen table that statistics use, and warnings about its groups.

    Rows marked ``excluded`` (a properties.csv column) are left out, as ``analyze`` does.

    Parameters
    ----------
    df : DataFrame
        One row per specimen, as :func:`read_table` read it (row 1 of the file is the
        header, so the first specimen is row 2).
    group_by : str
        The grouping column.
    source : path-like, optional
        The table's file, named in errors.

    Raises
    ------
    InputFileError or LigfitError
        When the column is missing, or a row left in the statistics has no group (an empty
        cell would be a nameless group of its own).
    """
    notes = []
    if group_by not in df.columns:
        raise LigfitError(f"group-by column '{group_by}' is not in the table (columns: "
                          f"{', '.join(map(str, df.columns))}); name an existing column")
    ex = pd.Series(False, index=df.index)
    if "excluded" in df.columns:
        ex = df["excluded"].astype(str).str.strip().str.lower().isin({"true", "1", "yes"})
    blank = df[group_by].map(missing_group) & ~ex  # excluded rows are in no statistic
    if blank.any():
        rows = [int(i) + 2 for i in df.index[blank]]
        who = (f"specimen '{df.loc[blank, 'specimen'].iloc[0]}'" if "specimen" in df.columns
               else "a row")
        problem = (f"{who} has an empty {group_by} cell (every row in the statistics needs a "
                   "group" + (f"; {len(rows)} rows have none" if len(rows) > 1 else "") + ")")
        it, them = ("its", "the row") if len(rows) == 1 else ("their", "the rows")
        fix = f"fill in {it} {group_by}, delete {them}, or mark {them} excluded (excluded = True)"
        where = f"row{'s' if len(rows) > 1 else ''} {', '.join(map(str, rows))}, column {group_by}"
        if source is not None:
            raise InputFileError(source, problem, fix, where)
        raise LigfitError(f"{where}: {problem}; {fix}")
    if ex.any():
        ids = (", ".join(df.loc[ex, "specimen"].astype(str)) if "specimen" in df.columns
               else f"{int(ex.sum())} rows")
        notes.append(f"left out {int(ex.sum())} excluded specimen(s): {ids}")
        df = df[~ex].reset_index(drop=True)
    notes += group_sanity(df[group_by].tolist(), group_by)
    return df, notes
