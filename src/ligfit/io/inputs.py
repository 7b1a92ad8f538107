"""Every file a study reads, found before any of it is read: what no output may replace.

:func:`study_inputs` lists, for a sheet or a manifest, the manifest, the sheet it names,
every curve the sheet names (``file`` column, relative to the sheet), the manifest's
``[analysis] overrides`` file, ``[report] literature`` file and ``[study] validation``
study (with its own sheet and curves).  The command line refuses an ``--out`` that is one
of them, or a folder holding one, before any work (:func:`ligfit.cli.common.protect_inputs`).

Listing is best effort: a manifest or sheet that cannot be read ends the list where it is
(the loader then says what is wrong, as before); nothing here raises for bad input.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..core.errors import LigfitError
from .manifest import read_manifest
from .sheet import read_sheet

#: how deep ``[study] validation`` studies are followed (a validation study's validation)
_DEPTH = 2


def study_inputs(path: Path | str, _depth: int = 0) -> list[tuple[Path, str]]:
    """(file, what it is) for every file the study at ``path`` reads; see the module text.

    Parameters
    ----------
    path
        A specimen sheet (CSV, XLSX) or a TOML manifest.
    """
    p = Path(path)
    out: list[tuple[Path, str]] = []
    manifest: dict[str, Any] = {}
    sheet = p
    try:
        if p.suffix.lower() == ".toml":
            out.append((p, "the manifest"))
            manifest = read_manifest(p)
            study = manifest.get("study", {})
            sheet = p.parent / str(study["sheet"])
            out.append((sheet, f"the sheet {p.name} names"))
            for section, key, what in (("analysis", "overrides", "the overrides file"),
                                       ("report", "literature", "the literature file")):
                v = manifest.get(section, {}).get(key)
                if isinstance(v, str) and v:
                    out.append((p.parent / v, f"{what} {p.name} names"))
            v = study.get("validation")
            if isinstance(v, str) and v and _depth < _DEPTH:
                out += [(f, f"{what} (of the validation study)")
                        for f, what in study_inputs(p.parent / v, _depth + 1)]
        else:
            out.append((p, "the sheet"))
        if not sheet.is_file():
            return out
        df = read_sheet(sheet, manifest.get("study", {}).get("sheet_name"))
        if "file" in df.columns:
            for i, f in enumerate(df["file"]):
                name = str(f).strip()
                if name and not (sheet.parent / name).exists() and "#" in name:
                    name = name.rsplit("#", 1)[0]  # table.csv#COLUMN: one column of a table
                if name:
                    out.append((sheet.parent / name, f"a curve (row {i + 2} of {sheet.name})"))
    except (LigfitError, OSError, KeyError, TypeError, ValueError):
        pass  # the loader says what is wrong with the study
    return out


__all__ = ["study_inputs"]
