"""Sphinx configuration of the ligfit documentation site.

Built with ``python -m sphinx -W -b html docs docs/_build/html`` (warnings are errors;
``tests/test_docs.py`` runs exactly this).  Three things are made at build time, never
copied by hand:

- the API reference: one page per public name of ``ligfit.__all__`` and of each stage
  package's ``__all__`` (:func:`api_pages`, written to ``api/generated/``);
- the settings page: :func:`ligfit.core.settings.ranges_markdown` (``_generated/ranges.md``);
- the gallery: ``gallery/make_gallery.py`` draws every figure kind from the demo study.
"""

from __future__ import annotations

import importlib
import inspect
import os
import runpy
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))

import ligfit  # noqa: E402
from ligfit.core.settings import ranges_markdown  # noqa: E402

project = "ligfit"
author = "ligfit developers"
copyright = "ligfit developers, BSD-3-Clause"  # noqa: A001
release = version = ligfit.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "myst_nb",  # Markdown pages (MyST) and the executed notebook tutorial
]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "_generated", "jupyter_execute", "**.ipynb_checkpoints", "tools"]
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

# the tutorial is executed at every build (a notebook that no longer runs fails the build);
# LIGFIT_DOCS_EXECUTE=off skips it for a quick look at the prose
nb_execution_mode = os.environ.get("LIGFIT_DOCS_EXECUTE", "force")
nb_execution_timeout = 300
nb_execution_raise_on_error = True
nb_merge_streams = True

autodoc_default_options = {"members": False}
autodoc_typehints = "none"  # the numpydoc Parameters section says the types
autosummary_generate = False  # the pages are written by api_pages below
numpydoc_show_class_members = False
numpydoc_validation_checks: set[str] = set()

html_theme = "furo"
html_title = f"ligfit {release}"
html_static_path: list[str] = []
html_last_updated_fmt = None

#: the stage packages whose ``__all__`` the API reference covers, in data-flow order
STAGES = ("io", "properties", "stats", "models", "fitting", "predict", "report", "export",
          "datasets", "cli")


def public_names() -> dict[str, list[str]]:
    """Package -> its public names (``ligfit`` and each stage package's ``__all__``)."""
    out = {"ligfit": [n for n in ligfit.__all__ if n != "__version__"]}
    for stage in STAGES:
        mod = importlib.import_module(f"ligfit.{stage}")
        out[f"ligfit.{stage}"] = list(getattr(mod, "__all__", []))
    return out


def _canonical(name: str) -> str | None:
    """The stage page a top-level name is the same object as (``ligfit.fit`` ->
    ``ligfit.fitting.fit``), or None when no stage exports it."""
    obj = getattr(ligfit, name)
    for stage in STAGES:
        mod = importlib.import_module(f"ligfit.{stage}")
        if name in getattr(mod, "__all__", []) and getattr(mod, name) is obj:
            return f"ligfit.{stage}.{name}"
    return None


def _directive(full: str) -> str:
    mod, _, name = full.rpartition(".")
    obj = getattr(importlib.import_module(mod), name)
    if inspect.isclass(obj):
        return f".. autoclass:: {full}\n   :members:\n   :undoc-members: false\n"
    if callable(obj):
        return f".. autofunction:: {full}\n"
    return f".. autodata:: {full}\n   :no-value:\n"


def api_pages(out: Path) -> list[str]:
    """Write one reST page per public name and an index per package; return the names."""
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("*.rst"):
        old.unlink()
    written: list[str] = []
    for pkg, names in public_names().items():
        for name in names:
            full = f"{pkg}.{name}"
            title = f"``{full}``"
            body = [title, "=" * len(title), ""]
            same = _canonical(name) if pkg == "ligfit" else None
            if same:
                body += [f".. currentmodule:: {pkg}", "",
                         f"``{full}`` is ``{same}``, documented on its stage's page: "
                         f":doc:`{same}`.", ""]
            else:
                body += [f".. currentmodule:: {pkg}", "", _directive(full)]
            (out / f"{full}.rst").write_text("\n".join(body) + "\n", encoding="utf-8")
            written.append(full)
        pkg_doc = importlib.import_module(pkg).__doc__ or ""
        first = pkg_doc.strip().split("\n\n")[0].replace("\n", " ") if pkg_doc else ""
        title = f"``{pkg}``"
        index = [title, "=" * len(title), "", first, "",
                 ".. toctree::", "   :hidden:", "   :maxdepth: 1", ""]
        index += [f"   {pkg}.{n}" for n in names]
        # a table of the names with the first line of each docstring, linking the pages
        index += ["", ".. list-table::", "   :widths: 35 65", ""]
        for n in names:
            doc = inspect.getdoc(getattr(importlib.import_module(pkg), n)) or ""
            line = doc.strip().split("\n\n")[0].replace("\n", " ") if doc else ""
            if not callable(getattr(importlib.import_module(pkg), n)):
                line = ""  # a constant: its value's docstring is its type's
            line = line.replace("*", "\\*").replace("|", "\\|")
            index += [f"   * - :doc:`{pkg}.{n} <{pkg}.{n}>`", f"     - {line}"]
        (out / f"{pkg}.index.rst").write_text("\n".join(index) + "\n", encoding="utf-8")
    return written


def generate(_app: object = None) -> None:
    api_pages(HERE / "api" / "generated")
    gen = HERE / "_generated"
    gen.mkdir(exist_ok=True)
    (gen / "ranges.md").write_text(ranges_markdown(), encoding="utf-8")
    runpy.run_path(str(HERE / "gallery" / "make_gallery.py"), run_name="__main__")


def setup(app: object) -> None:
    app.connect("builder-inited", generate)  # type: ignore[attr-defined]
