"""Every function-local (lazy) import of ligfit, in one place, with its reason.

An import inside a function is deliberate only when it keeps a heavy or optional library out
of a process that does not need it: the command line's start-up (``ligfit --help`` loads no
numpy, scipy, pandas, matplotlib, Jinja2 or openpyxl; tests/test_startup.py), matplotlib
until a figure is drawn, the worker processes' start-up (ligfit.core.parallel), and optional
extras.  An import inside a function must never hide an import circle.
tests/test_outputs.py checks that every function-local import is listed here, and that
every entry listed is still used.

``LAZY_IMPORTS[importer]`` maps each module imported lazily by ``importer`` to the reason.
"""

from __future__ import annotations

_CLI = "command-line start-up: --help and --version load no numerical library"
_MPL = "matplotlib (and Pillow) load when a figure is drawn, not when ligfit.output is imported"
_HELPER = "worker-process start-up: a spawned worker imports ligfit.core.parallel first"
_FIGS = "tables and the report without figures load no matplotlib"
_OPTIONAL = "an optional or seldom-needed library, loaded when that feature is used"
_SCIPY = "a scipy submodule loaded only by the feature that needs it (start-up of ligfit demo)"

LAZY_IMPORTS: dict[str, dict[str, str]] = {
    "ligfit.cli": {m: _CLI for m in (
        "ligfit.core.threads",)},
    "ligfit.cli.commands.analyze": {m: _CLI for m in (
        "ligfit.datasets.demo", "ligfit.output.tables", "ligfit.output.write",
        "ligfit.core.parallel", "ligfit.pipeline", "ligfit.stats.repeated")},
    "ligfit.cli.commands.docs": {m: _CLI for m in (
        "ligfit.docs", "ligfit.io.fitfile", "ligfit.io.fitschema", "ligfit.io.sheet",
        "ligfit.models", "ligfit.output.folder")},
    "ligfit.cli.commands.export": {m: _CLI for m in (
        "ligfit.export.opensim", "ligfit.fitting", "ligfit.predict.extrapolation")},
    "ligfit.cli.commands.fit": {m: _CLI for m in (
        "ligfit.fitting", "ligfit.fitting.population", "ligfit.models",
        "ligfit.properties.table", "ligfit.report.text")},
    "ligfit.cli.commands.inspect": {m: _CLI for m in (
        "ligfit.io", "ligfit.io.inspection")},
    "ligfit.cli.commands.plan": {m: _CLI for m in (
        "ligfit.fitting", "ligfit.io", "ligfit.predict.extrapolation", "ligfit.predict.plan")},
    "ligfit.cli.commands.predict": {m: _CLI for m in (
        "ligfit.fitting", "ligfit.io", "ligfit.io.write", "ligfit.predict.prediction")},
    "ligfit.cli.commands.properties": {m: _CLI for m in (
        "ligfit.io", "ligfit.io.write", "ligfit.properties.table")},
    "ligfit.cli.commands.review": {m: _CLI for m in (
        "ligfit.io.write", "ligfit.output.review")},
    "ligfit.cli.commands.stats": {m: _CLI for m in (
        "ligfit.output.tables", "ligfit.output.write", "ligfit.stats.step")},
    "ligfit.cli.commands.validate": {m: _CLI for m in (
        "ligfit.fitting", "ligfit.io", "ligfit.output.validation", "ligfit.output.write",
        "ligfit.predict.validation")},
    "ligfit.cli.common": {m: _CLI for m in (
        "ligfit.core.parallel", "ligfit.core.settings",
        "ligfit.io", "ligfit.io.inputs", "ligfit.io.sheet", "ligfit.pipeline",
        "ligfit.predict.prediction", "ligfit.properties.table", "ligfit.stats.groups")},
    "ligfit.core.neutral": {"pandas.api.types": _CLI + " (ligfit.core.neutral is one of its "
                                                         "imports)"},
    "ligfit.output.figures.style": {m: _MPL for m in (
        "matplotlib", "matplotlib.pyplot", "matplotlib.ticker")},
    "ligfit.output.figures.render": {m: _MPL for m in ("matplotlib", "PIL")},
    "ligfit.output.figures.specimen": {m: _MPL for m in ("matplotlib", "matplotlib.ticker")},
    "ligfit.output.figures.plots": {m: _MPL for m in ("matplotlib.lines",
                                                      "matplotlib.patches")},
    "ligfit.output.figures.registry": {"matplotlib": _MPL},
    "ligfit.output.validation": {"ligfit.output.figures": _FIGS},
    "ligfit.output.write": {"ligfit.output.validation": _FIGS,
                            "ligfit.output.repeated_figures": _FIGS},
    "ligfit.output.folder": {"pwd": "POSIX only: pwd does not exist on Windows"},
    "ligfit.stats.related": {"statsmodels.api": _OPTIONAL + " (an import of about 1 s)"},
    "ligfit.core.parallel": {**{m: _HELPER for m in (
        "multiprocessing", "gc", "importlib", "signal", "threading", "concurrent.futures",
        "ligfit.core.threads", "ligfit.core.errors", "ligfit.core.progress")},
        "distributed": _OPTIONAL + " (the optional extra ligfit[dask])"},
    "ligfit.core.progress": {"tqdm": _OPTIONAL + " (progress bars; none without it)"},
    "ligfit.core.threads": {m: "BLAS thread limits: numpy, scipy's BLAS and threadpoolctl load "
                          "only when a command limits threads" for m in (
                              "numpy", "scipy.linalg", "threadpoolctl")},
    "ligfit.export.opensim": {"opensim": _OPTIONAL},
    "ligfit.io.xlsx": {m: _OPTIONAL for m in (
        "openpyxl", "openpyxl.utils.cell", "openpyxl.utils.datetime")},
    "ligfit.io.tdms": {"nptdms": _OPTIONAL + " (the optional extra ligfit[tdms])"},
    "ligfit.properties.linear_region": {"scipy.ndimage": _SCIPY},
    "ligfit.stats.groups": {"scikit_posthocs": _OPTIONAL, "scipy.special": _SCIPY},
    "ligfit.core.derivative": {"scipy.signal": _SCIPY},
    "ligfit.io.protocol": {"scipy.signal": _SCIPY},
    "ligfit.models.qlv": {"scipy.special": _SCIPY},
    "ligfit.datasets.demo": {"scipy.optimize": _SCIPY},
    "ligfit.properties.protocols": {"scipy.optimize": _SCIPY},
}
