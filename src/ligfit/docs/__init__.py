"""The user guides, installed with the package (``ligfit docs`` prints them).

``model.md`` (properties, the models, fitting), ``statistics.md`` (SPSS conventions) and
``file-formats.md`` (every input and output) ship as package data, so the guides that help
texts and messages point to are on every machine ligfit is installed on.
"""

from __future__ import annotations

from pathlib import Path

from ..core.errors import LigfitError

#: guide name -> what it covers
GUIDES = {"model": "properties, the constitutive models, fitting and prediction",
          "statistics": "group statistics and their SPSS conventions",
          "file-formats": "every input (sheet, manifest, exports) and output file"}


#: where the documentation site is: the guides above are its user-guide pages' sources
SITE = ("the documentation site (user guide with these guides, API reference, gallery, "
        "notebook tutorial) is built from the source's docs/ folder: "
        "python -m sphinx -W -b html docs docs/_build/html")


def guide_path(name: str) -> Path:
    """Installed path of guide ``name`` (a key of :data:`GUIDES`)."""
    if name not in GUIDES:
        raise LigfitError(f"no guide named {name!r}; the guides are {', '.join(GUIDES)}")
    return Path(__file__).with_name(f"{name}.md")
