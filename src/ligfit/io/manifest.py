"""The TOML study manifest: its sections and keys, checked before any curve is read.

:func:`read_manifest` parses the manifest and refuses an unknown section or key, a
value of the wrong type or range (through the settings records of :mod:`ligfit.core.settings`)
and a key that would be ignored; the paths it names (validation study, literature file)
are resolved relative to the manifest.  A value nested more than :data:`MAX_NESTING` levels
deep (arrays in arrays, tables in tables) is refused before and after parsing: Python's
TOML parser recurses once per level and no manifest key takes more than a few.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..core.constants import figure_formats
from ..core.errors import InputFileError, LigfitError
from ..core.settings import (
    SECTIONS,
    AnalysisSettings,
    FitSettings,
    ImportSettings,
    ReportSettings,
    StudySettings,
)
from ..core.toml import parse_manifest_text
from . import guard

#: the keys of each manifest section: the fields of its settings record (ligfit.core.settings)
_MANIFEST_KEYS: dict[str, tuple[str, ...]] = {
    "study": StudySettings.keys(),
    "import": ImportSettings.keys(),
    # overrides: an overrides file applied by load_study (not an analysis parameter)
    "analysis": (*AnalysisSettings.keys(), "overrides"),
    "fit": FitSettings.MANIFEST_KEYS,
    "report": ReportSettings.keys(),
}


#: the largest manifest read (MiB): settings typed by hand (the demo's is 1 kB)
MAX_MANIFEST_MB = 1.0


def _parse(path: Path) -> dict[str, Any]:
    """The manifest parsed, refused as invalid TOML or nested too deep (naming the line or
    the key)."""
    size = guard.check_path(path, "manifest").st_size
    if size > MAX_MANIFEST_MB * guard.MB:
        raise InputFileError(path, f"is {size / guard.MB:.1f} MB, more than the "
                             f"{MAX_MANIFEST_MB:g} MB a manifest of settings may be",
                             "check that this is the study's manifest; data belong in the "
                             "sheet and the curve files it names")
    try:
        text = guard.read_bytes(path, "manifest", text=True, max_mb=MAX_MANIFEST_MB,
                                setting=None).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(path, f"is not valid TOML ({exc})", "fix the manifest syntax") \
            from None
    return parse_manifest_text(text, path)


def read_manifest(path: Path) -> dict[str, Any]:
    """The sections of a study manifest as a dict, every key and value checked.

    Raises
    ------
    InputFileError
        For invalid TOML, a manifest over :data:`MAX_MANIFEST_MB`, values nested more than
        :data:`MAX_NESTING` deep, an unknown section or key, a wrong value, no ``[study]
        sheet``, or a ``[fit] band`` without ``population = true`` (it would be ignored).
    """
    data = _parse(path)
    for section, value in data.items():
        if section not in _MANIFEST_KEYS:
            raise InputFileError(path, f"unknown section [{section}]",
                                 f"use only {', '.join('[' + k + ']' for k in _MANIFEST_KEYS)}")
        for key in value:
            if key not in _MANIFEST_KEYS[section]:
                raise InputFileError(path, f"unknown key '{key}' in [{section}]",
                                     f"use one of {', '.join(sorted(_MANIFEST_KEYS[section]))}")
    if "figures" in data.get("report", {}):
        try:
            figure_formats(data["report"]["figures"], "[report] figures")
        except LigfitError as exc:
            raise InputFileError(path, str(exc), 'write e.g. figures = ["png", "svg"]') \
                from None
    if "sheet" not in data.get("study", {}):
        raise InputFileError(path, "[study] has no 'sheet'",
                             "add sheet = \"specimens.csv\" (relative to the manifest)")
    for section, record in SECTIONS.items():  # types and ranges, before any curve is read
        values = {k: v for k, v in data.get(section, {}).items() if k != "overrides"}
        record.from_mapping(values, f"{path} [{section}]")
    fit = data.get("fit", {})
    if "band" in fit and fit.get("population") is not True:
        raise InputFileError(path, f"[fit] band = {fit['band']!r} is the prediction band of a "
                             "population fit, and there is none (it would be ignored)",
                             "add population = true, or drop band")
    return data


def validation_path(manifest: Path, value: Any) -> str:
    """``[study] validation``: a sheet or manifest of independent specimens, relative to
    the manifest; checked to exist here, read when the analysis validates the fit."""
    if value in (None, ""):
        return ""
    path = (manifest.parent / str(value)).resolve()
    if path == manifest.resolve():
        raise InputFileError(manifest, "[study] validation names this study itself",
                             "give a study of other, independent specimens")
    if not path.is_file():
        raise InputFileError(manifest, f"[study] validation study '{value}' does not exist",
                             "fix the path (relative to the manifest)")
    return str(path)


def report_options(manifest: Path, opts: dict[str, Any]) -> dict[str, Any]:
    """``[report]`` with its figure formats normalised and its literature file resolved
    (relative to the manifest; refused when it does not exist)."""
    out = dict(opts)
    if "figures" in out:  # checked by _read_manifest, before any curve was read
        out["figures"] = figure_formats(out["figures"])
    if "literature" in out:  # extra literature rows, relative to the manifest
        lit = (manifest.parent / str(out["literature"])).resolve()
        if not lit.is_file():
            raise InputFileError(manifest, f"[report] literature file '{out['literature']}' "
                                 "does not exist", "fix the path (relative to the manifest)")
        out["literature"] = str(lit)
    return out
