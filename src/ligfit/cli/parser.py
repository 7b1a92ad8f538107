"""The argument parser of ``ligfit``: every command, option, default and help text."""

from __future__ import annotations

import argparse
from typing import Any, NoReturn

from .._version import __version__
from ..core.constants import DEFAULT_BOOTSTRAP, DEFAULT_MAX_STRAIN, MODEL_NAMES
from ..core.settings import (
    MAX_PREDICT_POINTS,
    OPTIONS,
    FitSettings,
    SettingsError,
    StatsSettings,
    option_value,
)
from .commands.analyze import cmd_analyze, cmd_demo
from .commands.docs import SCHEMAS, cmd_docs
from .commands.export import cmd_export
from .commands.fit import cmd_fit
from .commands.inspect import cmd_inspect
from .commands.plan import cmd_plan
from .commands.predict import cmd_predict
from .commands.properties import cmd_properties
from .commands.review import cmd_review
from .commands.stats import cmd_stats
from .commands.validate import cmd_validate
from .common import (
    EXIT_BAD_INPUT,
    STUDY_HELP,
)


def _option(name: str) -> Any:
    """The argparse type of the numeric option ``name``: its text parsed and checked
    against the range declared in :data:`ligfit.core.settings.OPTIONS` (the message names the
    range); the converter carries ``.range`` (tests/test_every_option.py)."""
    def conv(text: str) -> Any:
        try:
            return option_value(name, text)
        except SettingsError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    conv.range = OPTIONS[name].range  # type: ignore[attr-defined]
    conv.__name__ = name  # argparse names it in "invalid <name> value"
    return conv


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except where there is none to show."""

    def _get_help_string(self, action: argparse.Action) -> str:
        h = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS) or "%(default)" in h \
                or action.required or not action.option_strings:
            return h
        return h + " (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (exit 2), like every
    other bad input."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} -h')\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``ligfit`` argument parser (every argument has a help text with unit and default)."""
    p = _Parser(prog="ligfit", formatter_class=_Formatter, description=(
        "Tensile properties, SPSS-identical group statistics and rate-dependent constitutive "
        "fits for bone-ligament-bone tests. Units: N, mm, s, MPa; strain is a fraction "
        "(0.3 = 30 %). Documentation: `ligfit docs` (model, statistics, file-formats)."))
    p.add_argument("--version", action="version", version=f"ligfit {__version__}",
                   help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           help="what to do (ligfit COMMAND --help for its options)")
    models = ", ".join(MODEL_NAMES)

    def parser(name: str, help_: str) -> argparse.ArgumentParser:
        # a description is not %-formatted as a help text is: one % where the help says %%
        return sub.add_parser(name, help=help_, description=help_.replace("%%", "%"),
                              formatter_class=_Formatter)

    def quiet(q: argparse.ArgumentParser) -> None:
        q.add_argument("--quiet", action="store_true",
                       help="one line or none: an error, or the first warning and how "
                            "many more (no progress, tables or notes; plan: its result)")

    def compute(q: argparse.ArgumentParser) -> None:
        q.add_argument("--jobs", type=_option("--jobs"), default=None, metavar="N",
                       help="processes that compute, this one included (1 = no workers); "
                            "the files are the same for every N; default: the manifest's "
                            "[run] jobs, else LIGFIT_JOBS, else every usable core")
        q.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run the work on the Dask cluster of this scheduler (e.g. "
                            "tcp://10.0.0.5:8786; pip install 'ligfit[dask]', ligfit on "
                            "every worker); default: the manifest's [run] scheduler, else "
                            "this machine")
    def verbose(q: argparse.ArgumentParser) -> None:
        q.add_argument("--verbose", action="store_true",
                       help="print every finding under its kind (default: one line per "
                            "kind with its specimens; findings.csv lists each)")

    def strain(q: argparse.ArgumentParser, default: float | None) -> None:
        q.add_argument("--max-strain", type=_option("--max-strain"), default=default, metavar="S",
                       help="engineering-strain cut-off ΔL/L0 of the fit or curve, a fraction "
                            "(0.3 = 30 %%)" + ("" if default is not None else
                                              f"; default: the manifest's [fit] max_strain, "
                                              f"else {DEFAULT_MAX_STRAIN}"))

    def stats_opts(q: argparse.ArgumentParser) -> None:
        q.add_argument("--mwu", choices=["exact", "asymptotic"], default=StatsSettings().mwu,
                       help="pairwise Mann–Whitney p: exact = SPSS 'Exact Sig. [2*(1-tailed "
                            "Sig.)]', asymptotic = normal approximation with tie correction "
                            "(`ligfit docs statistics`)")
        q.add_argument("--independent", action="store_true",
                       help="run Kruskal-Wallis and Mann-Whitney even when one specimen "
                            "(a subject column) appears in several groups")
        q.add_argument("--correction", choices=["none", "bonferroni", "holm"],
                       default=StatsSettings().correction,
                       help="multiple-comparison correction of the pairwise p values")
        q.add_argument("--no-xlsx", action="store_true",
                       help="do not write results.xlsx (the tables as worksheets)")
        q.add_argument("--figures", default=None, metavar="png,svg,pdf",
                       help="figure formats to write, comma-separated (default png; analyze "
                            "and demo always write png, which report.html embeds; default "
                            "there: the manifest's [report] figures)")

    def study_opts(q: argparse.ArgumentParser) -> None:
        q.add_argument("--exclude", metavar="ID[,ID]", default=None,
                       help="leave these specimens out of statistics, average curves and fits "
                            "for this run (they are still analysed and shown)")
        q.add_argument("--overrides", metavar="CSV", default=None,
                       help="manual linear region, zero, failure point or exclusion per "
                            "specimen: the overrides.csv that ligfit review downloads")

    def keep_going(q: argparse.ArgumentParser) -> None:
        q.add_argument("--keep-going", action="store_true",
                       help="a specimen that cannot be read or analysed is excluded with its "
                            "problem as the reason and the rest are analysed (default: list "
                            "every problem, exit 2, write nothing)")

    def force(q: argparse.ArgumentParser) -> None:
        q.add_argument("--force", action="store_true",
                       help="replace files in --out that have the names of ligfit's outputs "
                            "but are not listed in its ligfit-outputs.json (else refused)")

    def pipeline_opts(q: argparse.ArgumentParser, default_out: str) -> None:
        q.add_argument("--out", default=default_out, metavar="DIR",
                       help="output folder, created if missing; ligfit's files of an earlier "
                            "run there are replaced, other files are kept")
        force(q)
        stats_opts(q)
        q.add_argument("--model", default=None, metavar="NAME",
                       help=f"model to fit, one of: {models}; default: the manifest's [fit] "
                            "model, else devita-slaughter")
        strain(q, None)
        q.add_argument("--predict-rates", type=_option("--predict-rates"), nargs="+", metavar="R",
                       help="nominal strain rates (1/s) to predict beside the tested ones; "
                            "default: the manifest's [report] prediction_rates_per_s, else "
                            "the tested rates, their geometric midpoints and a decade above "
                            "the top rate")
        study_opts(q)
        keep_going(q)
        compute(q)
        quiet(q)
        verbose(q)

    d = parser("demo", "full pipeline on the bundled SYNTHETIC demo study")
    pipeline_opts(d, "ligfit-demo")
    d.set_defaults(func=cmd_demo)
    an = parser("analyze", "full pipeline on a study: properties, statistics, fit, "
                "predictions, figures, results.xlsx and report.html")
    an.add_argument("study", metavar="STUDY", help=STUDY_HELP)
    pipeline_opts(an, "ligfit-out")
    an.set_defaults(func=cmd_analyze)

    s = parser("stats", "group statistics of any per-specimen table")
    s.add_argument("table", metavar="TABLE.csv",
                   help="per-specimen CSV table with a header row (e.g. properties.csv)")
    s.add_argument("--group-by", required=True, metavar="COLUMN",
                   help="the column whose values form the groups (e.g. strain_rate_per_s)")
    stats_opts(s)
    s.add_argument("--out", default="ligfit-stats", metavar="DIR",
                   help="output folder, created if missing; ligfit's files of an earlier run "
                        "there are replaced, other files are kept")
    force(s)
    s.add_argument("--no-figures", action="store_true", help="do not draw figures")
    s.add_argument("--label", action="append", metavar="GROUP=LABEL",
                   help="rename a group in the outputs, e.g. --label 0.003=A (repeatable)")
    quiet(s)
    s.set_defaults(func=cmd_stats)

    pr = parser("properties", "per-specimen properties only")
    pr.add_argument("study", metavar="STUDY", help=STUDY_HELP)
    pr.add_argument("--out", default=None, metavar="FILE.csv",
                    help="CSV file to write; default: standard output")
    study_opts(pr)
    keep_going(pr)
    quiet(pr)
    verbose(pr)
    pr.set_defaults(func=cmd_properties)

    rv = parser("review", "review.html: every specimen's curve with its picked points; drag "
                "the linear region, zero and failure point, exclude specimens, download "
                "overrides.csv")
    rv.add_argument("study", metavar="STUDY", help=STUDY_HELP)
    rv.add_argument("--out", default="ligfit-review", metavar="DIR",
                    help="folder for review.html, created if missing (other files there are "
                         "left alone)")
    study_opts(rv)
    keep_going(rv)
    quiet(rv)
    verbose(rv)
    rv.set_defaults(func=cmd_review)

    dc = parser("docs", "the user guides installed with ligfit: list them, or print one")
    dc.add_argument("name", nargs="?", default=None, metavar="NAME",
                    help="model, statistics or file-formats (default: list them with their "
                         "installed paths)")
    dc.add_argument("--schema", default=None, choices=SCHEMAS, metavar="FORMAT",
                    help="print the JSON Schema of a file ligfit writes and reads instead: "
                         "fit (FIT.json), overrides (one row of overrides.csv) or outputs "
                         "(ligfit-outputs.json), built from the declaration the reader checks")
    dc.set_defaults(func=cmd_docs)

    ins = parser("inspect", "what ligfit reads from one export (reader, encoding, channels, "
                 "units, metadata, protocol)")
    ins.add_argument("export", metavar="EXPORT", help="one testing-machine export (text, CSV "
                     "or .xlsx)")
    ins.add_argument("--format", default=None, metavar="F",
                     help="reader name; default: detected")
    ins.add_argument("--encoding", default=None, metavar="E",
                     help="text encoding; default: detected")
    ins.add_argument("--sign", default=None, metavar="SIGN",
                     help="auto, flip or none (default none: as read), or per channel, "
                     "e.g. force=flip,elongation=none")
    ins.add_argument("--manifest", default=None, metavar="STUDY.toml",
                     help="apply the manifest's [import] settings as analyze would (options "
                     "given here override them)")
    ins.add_argument("--columns", default=None, metavar="MAP",
                     help="channel=column pairs, e.g. force=Kraft,elongation=Weg")
    ins.add_argument("--units", default=None, metavar="MAP",
                     help="channel=unit pairs, e.g. force=kN")
    ins.add_argument("--block", default=None, type=_option("--block"), metavar="N",
                     help="read data block N (1-based) of a file that holds several")
    ins.add_argument("--out", default=None, metavar="CANONICAL.csv",
                     help="write time_s,elongation_mm,force_N (N, mm, s) atomically")
    ins.set_defaults(func=cmd_inspect)

    f = parser("fit", "global multi-rate fit of a model")
    f.add_argument("study", metavar="STUDY", help=STUDY_HELP)
    fd = FitSettings()  # the built-in defaults, said in the help
    f.add_argument("--model", default=None, metavar="NAME",
                   help=f"model to fit, one of: {models}; default: the manifest's [fit] "
                        f"model, else {fd.model}")
    strain(f, None)
    f.add_argument("--mode", choices=["specimen", "paper"], default=None,
                   help="specimen: every curve with its own area, length and rate; paper: "
                        "average curves per (group, rate), study-average area and length; "
                        f"default: the manifest's [fit] mode, else {fd.mode}")
    f.add_argument("--rate", choices=["auto", "measured", "crosshead"], default=None,
                   help="strain-rate definition: measured from the time column, crosshead "
                        "(nominal, constant crosshead speed), auto = measured where there is "
                        f"a time column (default {fd.rate})")
    f.add_argument("--fix", action="append", metavar="NAME=VALUE",
                   help="hold a parameter at a value in its unit (e.g. beta=2; repeatable)")
    f.add_argument("--bound", action="append", metavar="NAME=LOW:HIGH",
                   help="bounds of a parameter in its unit (e.g. alpha=0.1:5; repeatable); "
                        "default: the model's")
    f.add_argument("--weight", action="append", metavar="KEY=W",
                   help="relative weight of a specimen, group or rate (repeatable); default: "
                        "every curve weighs the same")
    f.add_argument("--origin", default=None, metavar="recorded|preload:N|fit",
                   help="elongation origin: as recorded, the first time the force reaches N "
                        "newtons, or a slack per specimen fitted with the parameters; "
                        f"default: the manifest's [fit] origin, else {fd.origin}")
    f.add_argument("--intervals", choices=["asymptotic", "profile", "auto"], default=None,
                   help="which 95 %% interval ci95 reports: asymptotic (on the domain's "
                        "scale), profile likelihood, or auto (profile for a model of at most "
                        "6 parameters); default: the manifest's [fit] intervals, else "
                        f"{fd.intervals}")
    f.add_argument("--length-mm", type=_option("--length-mm"), default=None, metavar="L",
                   help="paper mode: resting length (mm) of the average curves; default: the "
                        "manifest's [fit] length_mm, else the study's mean length")
    f.add_argument("--starts", type=_option("--starts"), default=None,
                   help=f"number of least-squares starts (multi-start; default {fd.starts})")
    f.add_argument("--bootstrap", type=_option("--bootstrap"), default=None, metavar="B",
                   nargs="?", const=DEFAULT_BOOTSTRAP,
                   help="specimen resamples for bootstrap intervals; 0 = off (default), "
                        f"else at least 20; --bootstrap alone: {DEFAULT_BOOTSTRAP}, enough "
                        "for stable ends (studentized on the cluster-robust standard error)")
    f.add_argument("--seed", type=_option("--seed"), default=None,
                   help=f"random seed of starts and bootstrap (default {fd.seed})")
    f.add_argument("--population", action="store_true", default=None,
                   help="also fit shared shape and per-specimen scale parameters (De "
                        "Vita-Slaughter: alpha, beta shared; K, eta per specimen) and their "
                        "log-normal spread, for predict --band; default: the manifest's "
                        "[fit] population")
    f.add_argument("--per-specimen", action="store_true", default=None,
                   help="also fit every specimen on its own (e.g. multi-ramp records): a "
                        "table of the parameters and their spread")
    f.add_argument("--out", default="fit.json", metavar="FIT.json",
                   help="the fit result (JSON, `ligfit docs file-formats`)")
    study_opts(f)
    keep_going(f)
    compute(f)
    quiet(f)
    verbose(f)
    f.set_defaults(func=cmd_fit)

    pd_ = parser("predict", "force-elongation at a rate or loading history")
    pd_.add_argument("fit", metavar="FIT.json", help="a fit result written by ligfit fit")
    pd_.add_argument("--strain-rate", type=_option("--strain-rate"), default=None, metavar="R",
                     help="nominal strain rate (1/s) at constant crosshead speed; needed "
                          "unless --history is given")
    strain(pd_, DEFAULT_MAX_STRAIN)
    pd_.add_argument("--area-mm2", type=_option("--area-mm2"), default=None, metavar="A",
                     help="cross-section area (mm²); default: the fit's reference area "
                          "(said on stderr)")
    pd_.add_argument("--length-mm", type=_option("--length-mm"), default=None, metavar="L",
                     help="resting length (mm); default: the fit's reference length (said on "
                          "stderr)")
    pd_.add_argument("--history", default=None, metavar="FILE",
                     help="a loading history: CSV with time (s) and elongation (mm) columns; "
                          "replaces --strain-rate")
    pd_.add_argument("--points", type=_option("--points"),
                     default=301, help="number of samples of the predicted ramp (at most "
                     f"{MAX_PREDICT_POINTS:,})")
    pd_.add_argument("--out", default=None, metavar="CURVE.csv",
                     help="CSV to write (settings beside it in CURVE.csv.json); default: "
                          "standard output")
    pd_.add_argument("--band", type=_option("--band"), default=None, metavar="F",
                     help="add force_low_N, force_high_N: the band holding fraction F (e.g. "
                          "0.9) of specimens (needs a fit --population)")
    quiet(pd_)
    pd_.set_defaults(func=cmd_predict)

    va = parser("validate", "predicted vs measured curves of independent specimens")
    va.add_argument("fit", metavar="FIT.json", help="a fit result written by ligfit fit")
    va.add_argument("study", metavar="STUDY", help=STUDY_HELP + "; specimens the fit has not "
                    "seen")
    va.add_argument("--out", default="ligfit-validation", metavar="DIR",
                    help="folder for validation.csv, validation.json, figures/validation.png")
    force(va)
    quiet(va)
    va.set_defaults(func=cmd_validate)

    ex = parser("export", "export a fitted ligament")
    exs = ex.add_subparsers(dest="target", required=True, metavar="TARGET",
                            help="export format (ligfit export TARGET --help)")
    eo = exs.add_parser("opensim", help="OpenSim .osim bone-ligament-bone model",
                        description="OpenSim .osim bone-ligament-bone model",
                        formatter_class=_Formatter)
    eo.add_argument("fit", metavar="FIT.json", help="a fit result written by ligfit fit")
    eo.add_argument("--strain-rate", type=_option("--strain-rate"), required=True, metavar="R",
                    help="nominal strain rate (1/s) of the exported force-length curve")
    eo.add_argument("--area-mm2", type=_option("--area-mm2"), required=True, metavar="A",
                    help="cross-section area of the ligament (mm²)")
    eo.add_argument("--length-mm", type=_option("--length-mm"), required=True, metavar="L",
                    help="resting length of the ligament (mm)")
    strain(eo, DEFAULT_MAX_STRAIN)
    eo.add_argument("--forces-only", action="store_true",
                    help="write only the force objects, to paste into an existing model")
    eo.add_argument("--no-blankevoort", action="store_true",
                    help="leave out the Blankevoort1991Ligament fitted to the same curve")
    eo.add_argument("--band", type=_option("--band"), default=None, metavar="F",
                    help="also write the low and high curves of the band holding fraction F "
                         "of specimens as ligaments ligament_ligfit_low/_high (appliesForce "
                         "off; needs a fit --population)")
    ref = eo.add_mutually_exclusive_group()
    ref.add_argument("--reference-strain", type=_option("--reference-strain"), default=None,
                     metavar="E",
                     help="strain of the ligament in the model's reference pose, where it is "
                          "--length-mm long: slack length = L / (1 + E) (a fraction)")
    ref.add_argument("--reference-force-N", type=_option("--reference-force-N"),
                     default=None, metavar="F",
                     help="force of the ligament in the reference pose: the slack length "
                          "from the strain at which the prediction carries F")
    eo.add_argument("--out", required=True, metavar="FILE.osim", help="the .osim file to write")
    quiet(eo)
    eo.set_defaults(func=cmd_export)

    pl = parser("plan", "specimens needed to detect a rate effect, from a population fit")
    pl.add_argument("fit", metavar="FIT.json", help="a population fit (ligfit fit --population)")
    pl.add_argument("--rates", type=_option("--rates"), required=True, metavar="R1,R2",
                    help="two or more nominal strain rates (1/s), comma-separated")
    pl.add_argument("--strain", type=_option("--strain"), required=True, metavar="E",
                    help="engineering strain (fraction) at which the force is compared")
    pl.add_argument("--power", type=_option("--power"), default=0.8, help="target power")
    pl.add_argument("--alpha", type=_option("--alpha"), default=0.05, help="significance level")
    pl.add_argument("--draws", type=_option("--draws"), default=2000,
                    help="simulated studies per n")
    pl.add_argument("--seed", type=_option("--seed"), default=0, help="random seed")
    pl.add_argument("--within-log-sd", type=_option("--within-log-sd"), default=0.0, metavar="S",
                    help="test-retest scatter: SD of the log force of one specimen tested "
                         "again at the same rate")
    pl.add_argument("--area-log-sd", type=_option("--area-log-sd"), default=0.0, metavar="S",
                    help="SD of log area between specimens")
    pl.add_argument("--out", default=None, metavar="PLAN.csv",
                    help="also write the power at every n computed")
    compute(pl)
    quiet(pl)
    pl.set_defaults(func=cmd_plan)
    return p
