"""The documentation site builds with warnings as errors, has an API page for every public
name, a gallery with every figure kind, and an executed tutorial (issue 40).

The public names are read here from the packages themselves (``ligfit.__all__`` and each
stage package's ``__all__``), not from ``docs/conf.py``, so a name added to a package
without a page fails the test.
"""

from __future__ import annotations

import html
import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
STAGES = ("io", "properties", "stats", "models", "fitting", "predict", "report", "export",
          "datasets", "cli", "core", "output")

def public_names() -> list[str]:
    import ligfit

    names = [f"ligfit.{n}" for n in ligfit.__all__ if n != "__version__"]
    for stage in STAGES:
        mod = importlib.import_module(f"ligfit.{stage}")
        names += [f"ligfit.{stage}.{n}" for n in getattr(mod, "__all__", [])]
    return names


def build(out: Path) -> Path:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "LIGFIT_DOCS_EXECUTE": "force"}
    p = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                        "html", "-d", str(out / "doctrees"), str(DOCS), str(out / "html")],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-4000:]
    return out / "html"


@pytest.mark.slow
def test_site_builds_with_warnings_as_errors(tmp_path):
    """One build (each pytest-xdist worker would build its own for a fixture): warnings
    are errors, the tutorial is executed (nb_execution_mode 'force', errors raise)."""
    site = build(tmp_path)

    # every public name has an API page
    names = public_names()
    assert len(names) > 80  # ligfit (27) and ten stage packages
    missing = [n for n in names if not (site / "api" / "generated" / f"{n}.html").exists()]
    assert not missing, f"no API page for {missing}"
    # a stage name's page holds its docstring: fit's first line, from the function itself
    from ligfit.fitting import fit

    first = fit.__doc__.strip().splitlines()[0].split("``")[0]
    assert first in (site / "api" / "generated" / "ligfit.fitting.fit.html").read_text()
    # a top-level alias names the stage page it is
    alias = (site / "api" / "generated" / "ligfit.fit.html").read_text()
    assert "ligfit.fitting.fit.html" in alias

    # the gallery holds every figure kind
    from ligfit.output.figures import SUMMARY_REGISTRY

    page = (site / "gallery" / "index.html").read_text()
    for kind in [r.name for r in SUMMARY_REGISTRY] + ["specimen", "validation"]:
        assert f"images/{kind}.png" in page, kind
        assert (site / "_images" / f"{kind}.png").stat().st_size > 10_000, kind

    # the settings page is the settings layer: each setting and its range
    from ligfit.core.settings import setting_ranges

    page = (site / "reference" / "settings.html").read_text()
    text = " ".join(html.unescape(re.sub(r"<[^>]+>", " ", page)).replace("’", "'").split())
    rows = setting_ranges()
    assert len(rows) > 20
    for _where, name, rng, _doc in rows:
        assert " ".join(name.split()) in text, name
        assert " ".join(re.sub(r"[`*]", "", rng).split())[:40] in text, (name, rng)

    # the executed tutorial shows the fit's HTML display and an inline figure
    page = (site / "tutorials" / "tutorial.html").read_text()
    assert "ligfit-fit" in page and "<img" in page


def test_tutorial_notebook_has_no_committed_outputs():
    import nbformat

    nb = nbformat.read(DOCS / "tutorials" / "tutorial.ipynb", as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)


@pytest.mark.slow
def test_tutorial_executes_with_nbclient(tmp_path, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(DOCS / "tutorials" / "tutorial.ipynb", as_version=4)
    old = os.environ.get("PYTHONPATH", "")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (str(ROOT / "src"), old) if p))
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    outs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outs if o.output_type == "error"]
    html = [o["data"]["text/html"] for o in outs if "text/html" in o.get("data", {})]
    assert any("ligfit-fit" in h for h in html)  # the fit's rich display
    assert any("image/png" in o.get("data", {}) for o in outs)  # the figure inline


def test_readme_is_a_front_page_whose_links_exist():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text)
    local = [x for x in links if not x.startswith("http")]
    assert len(local) > 15
    assert not [x for x in local if not (ROOT / x).exists()]


@pytest.mark.slow
def test_readme_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert len(code.splitlines()) <= 32
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102
    from ligfit.fitting import FitResult

    back = FitResult.from_json(tmp_path / "FIT.json")
    assert back.values() == namespace["res"].values()  # type: ignore[attr-defined]
    assert (tmp_path / "pred.csv").stat().st_size > 1000
