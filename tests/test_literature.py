"""The bundled ACL literature table: rows, units, sources, user rows, and the figure."""

from __future__ import annotations

import pandas as pd
import pytest

from ligfit.core.errors import LigfitError
from ligfit.datasets.literature import LITERATURE_CSV, load_literature, nearest_groups

from .conftest import FIXTURES


def test_every_row_loads_with_reference_rate_and_units():
    d = load_literature()
    shared = pd.read_csv(FIXTURES / "literature" / "acl_tensile_literature.csv")
    assert len(d) == len(shared) == 16  # rows of Table 4 with numbers (see its README)
    assert d["reference"].notna().all() and d["study"].notna().all()
    assert (d["strain_rate_per_s"] > 0).all()
    unit_cols = [c for c in d.columns if c.endswith(("_N", "_mm", "_N_per_mm", "_Nmm", "_MPa",
                                                     "_mJ_per_mm3"))]
    assert "failure_force_N" in unit_cols and "stiffness_N_per_mm" in unit_cols
    # a value transcribed from the table: Noyes & Grood 1976 young, 1730 ± 660 N
    ng = d[(d["study"] == "Noyes & Grood 1976") & (d["age_group"] == "young")].iloc[0]
    assert (ng["failure_force_N"], ng["failure_force_spread_N"]) == (1730, 660)
    assert LITERATURE_CSV.with_suffix(".md").exists()  # its notes travel with it


def test_user_rows_merge_and_bad_rows_are_refused(tmp_path):
    extra = pd.DataFrame([{"study": "My lab 2026", "reference": "unpublished", "species": "porcine",
                           "sample_type": "FATC", "strain_rate_per_s": 1.0,
                           "failure_force_N": 1500}])
    d = load_literature(extra)
    assert len(d) == 17 and d.iloc[-1]["source"] == "user"
    p = tmp_path / "bad.csv"
    extra.drop(columns=["reference"]).to_csv(p, index=False)
    with pytest.raises(LigfitError, match="reference"):
        load_literature(p)
    extra.assign(strain_rate_per_s=-1).to_csv(p, index=False)
    with pytest.raises(LigfitError, match="row 2"):
        load_literature(p)


def test_nearest_groups_prefers_sample_type_then_rate():
    near = nearest_groups(load_literature(), 0.1, "FATC", 3, exclude_study="Marieswaran")
    assert (near["sample_type"] == "FATC").all()
    assert near.iloc[0]["study"] == "Woo et al. 1991"  # tested at exactly 0.1 1/s


def test_literature_figure_is_drawn_for_the_demo(demo_dir):
    png = demo_dir / "figures" / "literature.png"
    assert png.stat().st_size > 20000
    from matplotlib.image import imread

    img = imread(png)
    assert img.shape[0] > 400 and img.std() > 0.05  # not blank


def test_manifest_literature_rows_reach_the_report(tmp_path):
    from ligfit.datasets import demo_study_path
    from ligfit.pipeline import run

    demo = demo_study_path().parent
    rows = tmp_path / "mine.csv"
    pd.DataFrame([{"study": "My lab 2026", "reference": "unpublished", "species": "human",
                   "sample_type": "FATC", "strain_rate_per_s": 0.1, "age_group": "young",
                   "failure_force_N": 1800.0}]).to_csv(rows, index=False)
    m = tmp_path / "study.toml"
    m.write_text(f'[study]\nsheet = "{demo / "specimens.csv"}"\ntissue = "ACL"\n'
                 f'[report]\nliterature = "mine.csv"\n')
    out = run(m, compare=False)
    assert "My lab 2026" in set(out.literature["study"])


def test_literature_figure_labels_rates_in_plain_decimals():
    # strain rates as papers write them (0.01, 0.1, 1 s⁻¹), not 10⁻² in mathtext
    from ligfit.output.figures import plot_literature, pyplot

    ax = plot_literature(load_literature(), "failure_force_N")
    fig = ax.figure
    fig.canvas.draw()
    lo, hi = ax.get_xlim()
    shown = [(t.get_position()[0], t.get_text()) for t in ax.get_xticklabels()
             if lo <= t.get_position()[0] <= hi]
    assert shown, "no labelled ticks inside the axis"
    for x, text in shown:
        assert "$" not in text and float(text) == pytest.approx(x, rel=1e-9)
    # the decades of the published rates (0.0006-1 1/s in Table 4) are all labelled
    assert {"0.01", "0.1", "1"} <= {t for _, t in shown}
    assert not any(t.get_text() for t in ax.xaxis.get_minorticklabels())
    pyplot().close(fig)
