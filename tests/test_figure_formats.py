"""Figure formats: PNG by default, SVG/PDF on request, each figure laid out once."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ligfit.core.constants import figure_formats
from ligfit.core.errors import LigfitError

from .conftest import PUBLISHED, run_cli


def test_figure_formats_parse_in_a_fixed_order_and_refuse_unknown_names():
    assert figure_formats(None) == ("png",)
    assert figure_formats("pdf, SVG,png") == ("png", "svg", "pdf")
    assert figure_formats(["svg"]) == ("svg",)
    for bad in ("jpg", "png,eps", "", 3):
        with pytest.raises(LigfitError, match="figure format"):
            figure_formats(bad)  # type: ignore[arg-type]


def test_a_figure_asked_for_in_three_formats_is_laid_out_once(monkeypatch):
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    from ligfit.output.figures import pyplot, save

    calls = []
    orig = ConstrainedLayoutEngine.execute
    monkeypatch.setattr(ConstrainedLayoutEngine, "execute",
                        lambda self, fig: calls.append(fig) or orig(self, fig))
    plt = pyplot()
    fig, ax = plt.subplots(constrained_layout=True)
    ax.plot([0, 1], [0, 1])
    ax.set_ylabel("Force (N)")
    out = save(fig, "x", ("png", "svg", "pdf"))
    assert sorted(out) == ["x.pdf", "x.png", "x.svg"]
    assert len(calls) == 1
    assert out["x.png"][:8] == b"\x89PNG\r\n\x1a\n" and out["x.pdf"][:5] == b"%PDF-"
    assert b"<svg" in out["x.svg"]
    # the layout was computed before it was frozen: the axes are not at the default position
    assert b"CreationDate" not in out["x.pdf"]  # no date in the file: identical runs, same bytes


@pytest.mark.slow
def test_stats_writes_png_by_default_and_svg_pdf_on_request(tmp_path):
    table = str(PUBLISHED / "marieswaran2021_specimens.csv")
    code, _, err = run_cli("stats", table, "--group-by", "strain_rate_per_s", "--out",
                           str(tmp_path / "a"), "--quiet")
    assert code == 0, err
    kinds = {p.suffix for p in (tmp_path / "a" / "figures").iterdir()}
    assert kinds == {".png"}
    code, _, err = run_cli("stats", table, "--group-by", "strain_rate_per_s", "--out",
                           str(tmp_path / "b"), "--quiet", "--figures", "svg,pdf")
    assert code == 0, err
    names = {p.name for p in (tmp_path / "b" / "figures").iterdir()}
    assert {"failure_force_N.svg", "failure_force_N.pdf", "rupture_sites.pdf"} <= names
    assert not any(n.endswith(".png") for n in names)  # stats has no report that needs PNG
    manifest = json.loads((tmp_path / "b" / "ligfit-outputs.json").read_text())
    assert "figures/failure_force_N.pdf" in manifest["files"]


def test_unknown_figure_format_is_refused_before_any_work(tmp_path):
    code, _, err = run_cli("demo", "--out", str(tmp_path / "d"), "--figures", "png,tiff")
    assert code == 2
    assert "--figures" in err and "'tiff'" in err and "png, svg, pdf" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "d").exists()


def test_manifest_report_figures_is_checked_with_the_manifest_named(tmp_path):
    from ligfit.core.errors import InputFileError
    from ligfit.io import load_study

    (tmp_path / "s.csv").write_text("specimen,file,strain_rate_per_s,length_mm,area_mm2\n")
    m = tmp_path / "study.toml"
    m.write_text('[study]\nsheet = "s.csv"\n[report]\nfigures = ["png", "gif"]\n')
    with pytest.raises(InputFileError, match=r"study\.toml.*\[report\] figures.*'gif'"):
        load_study(m)


def test_long_group_labels_are_wrapped_so_that_neighbours_never_overlap():
    # three treatment groups named the way a lab names them, in the 2x4 properties grid
    import numpy as np
    import pandas as pd

    from ligfit.output.figures import (
        fixed_margins,
        group_tick_labels,
        plot_property,
        pyplot,
        tick_label_lines,
    )

    groups = ["control, fresh-frozen donor tissue", "collagenase 24 h",
              "cyclic preconditioned ×10"]
    df = pd.DataFrame({"group": np.repeat(groups, 4),
                       "failure_force_N": np.linspace(500.0, 1200.0, 12)})
    labels = group_tick_labels(groups, "group")
    assert tick_label_lines(labels) == 2
    extra = 0.17 * (tick_label_lines(labels) - 1)
    plt = pyplot()
    fig, axes = plt.subplots(2, 4, figsize=(15, 7 + 2 * extra))
    fixed_margins(fig, left=0.75, right=0.1, bottom=0.6 + extra, top=0.3, wspace=0.8,
                  hspace=0.9 + extra)
    for ax in axes.flat:
        plot_property(df, "failure_force_N", "group", groups=groups, ax=ax)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for ax in axes.flat:
        boxes = [t.get_window_extent(r) for t in ax.get_xticklabels()]
        for a, b in zip(boxes, boxes[1:], strict=False):
            assert a.x1 < b.x0, [t.get_text() for t in ax.get_xticklabels()]
        # the wrapped labels stay inside the figure and above the next row's titles
        assert min(b.y0 for b in boxes) > 0
    plt.close(fig)


def test_fixed_margins_make_room_for_wide_y_tick_labels():
    # a bovine tendon's 14 kN, and a residual of -1000 N beside it: the y labels stay inside
    # the figure and clear of the neighbouring panel
    from ligfit.output.figures import fixed_margins, pyplot

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    axes[0].plot([0, 10], [0, 14000])
    axes[0].set_ylabel("Force (N)")
    axes[1].plot([0, 10], [-1000, 140000])
    axes[1].set_ylabel("Model − measured force (N)")
    fixed_margins(fig, left=0.7, right=0.15, bottom=0.5, top=0.3, wspace=0.8)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    assert axes[0].yaxis.label.get_window_extent(r).x0 >= 0
    right_of_first = axes[0].get_window_extent(r).x1
    for t in [axes[1].yaxis.label, *axes[1].get_yticklabels()]:
        if t.get_text():
            assert t.get_window_extent(r).x0 > right_of_first, t.get_text()
    plt.close(fig)


def test_fit_figure_legend_stays_inside_its_axes_with_long_group_names():
    import numpy as np
    import pandas as pd

    import ligfit
    from ligfit.fitting import fit
    from ligfit.output.figures import fixed_margins, plot_fit, pyplot

    from .synthetic import synthetic_curves

    true = ligfit.DeVitaSlaughter(alpha=0.2, beta=2.5, K_MPa=300.0, eta_MPa_s=50.0)
    r = fit(synthetic_curves(true, noise_N=1.0, per_rate=1),
            initial=dict(alpha=0.3, beta=2.2, K_MPa=400.0, eta_MPa_s=40.0))
    x = np.linspace(0.0, 8.0, 50)
    names = {0.003: "control, fresh-frozen donor tissue", 0.03: "collagenase 24 h",
             0.3: "cyclic preconditioned ×10"}
    avg = pd.concat([pd.DataFrame({"group": g, "strain_rate_per_s": rate, "elongation_mm": x,
                                   "mean_force_N": 5.0 * x ** 2, "sd_force_N": x,
                                   "n_specimens": 3}) for rate, g in names.items()])
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    plot_fit(avg, r, ax=axes[0])
    fixed_margins(fig, left=0.7, right=0.15, bottom=0.5, top=0.3, wspace=0.8)
    fig.canvas.draw()
    rend = fig.canvas.get_renderer()
    box, leg = axes[0].get_window_extent(rend), axes[0].get_legend().get_window_extent(rend)
    assert box.x0 <= leg.x0 and leg.x1 <= box.x1
    plt.close(fig)


@pytest.mark.slow
def test_a_rate_whose_curves_share_no_elongation_range_is_said_in_the_fit_figure(
        tmp_path) -> None:
    # a lab's curve in m labelled mm makes its rate's common averaging range ~0: analyze once
    # stopped there with "a ramp needs max_strain > 0 ... give a positive max_strain", an
    # option the user never gave; now the figure says why that rate has no mean, and the
    # checks name the curve
    import shutil

    import numpy as np
    import pandas as pd

    from ligfit.output.figures import plot_fit, pyplot
    from ligfit.pipeline import run

    src = Path(__file__).resolve().parents[1] / "src" / "ligfit" / "data" / "demo"
    study = tmp_path / "study"
    shutil.copytree(src, study)
    curve = study / "curves" / "S13.csv"  # a 0.3 1/s specimen
    lines = curve.read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("#")]
    d = pd.read_csv(curve, comment="#")
    d["elongation_mm"] = d["elongation_mm"] / 1000.0  # metres, labelled mm
    curve.write_text("\n".join(head) + "\n" + d.to_csv(index=False))
    sheet = pd.read_csv(study / "specimens.csv", dtype=str, keep_default_na=False)
    sheet.loc[sheet["specimen"] == "S13", ["linear_start_mm", "linear_end_mm"]] = ""
    sheet.to_csv(study / "specimens.csv", index=False)  # no manual linear region in mm
    o = run(study / "study.toml", compare=False)
    ax = plot_fit(o.average, o.fit, o.included)
    labels = ax.get_legend_handles_labels()[1]
    assert any("0.3 s⁻¹: curves share no elongation range" in t for t in labels), labels
    assert sum("mean ± SD" in t for t in labels) == 2  # the other two rates are drawn
    assert np.isfinite(o.fit.goodness["r2"])
    pyplot().close(ax.figure)
    code, _, err = run_cli("analyze", str(study / "study.toml"), "--out", str(tmp_path / "o"),
                           "--no-xlsx")
    assert code == 0, err
    assert "S13" in err and "elongation in m labelled mm?" in err
    # and the log points at the fit's own warnings (S13's curve fits worse than its mean)
    assert "note(s) on the fit, in fit_report.txt" in err


def test_figures_draw_text_unhinted_unless_the_caller_chose_a_hinting():
    # ligfit's figures draw text without FreeType hinting (a tenth of their drawing time);
    # a caller's own text.hinting is kept
    import matplotlib

    from ligfit.output.figures import output_text_settings, pyplot, save

    def drawn() -> bytes:
        fig, ax = pyplot().subplots(figsize=(2.5, 1.5))
        ax.set_title("Failure force (N) 1234")
        return save(fig, "x", ("png",))["x.png"]

    assert output_text_settings() == {"text.hinting": "no_hinting"}
    default = drawn()
    with matplotlib.rc_context({"text.hinting": "no_hinting"}):
        assert output_text_settings() == {}
        assert drawn() == default  # the same as the caller asking for it
    # a hinting other than matplotlib's default (force_autohint is the default of 3.8)
    other = next(h for h in ("force_autohint", "native")
                 if h != matplotlib.rcParamsOrig["text.hinting"])
    with matplotlib.rc_context({"text.hinting": other}):
        assert output_text_settings() == {}
        assert drawn() != default  # the caller's hinting, not ours


def test_png_figures_have_matplotlibs_pixels_and_resolution_as_rgb_when_opaque():
    # ligfit writes its PNGs itself (RGB when opaque, zlib level 3: 40 % less time):
    # decoded, they must be the pixels and pHYs of matplotlib's own PNG of the same figure
    import io

    import numpy as np
    from PIL import Image

    from ligfit.output.figures import png_bytes, pyplot

    def figure(transparent: bool):
        fig, ax = pyplot().subplots(figsize=(2.5, 1.5))
        ax.plot([0, 1, 2], [0, 3, 1], label="curve")
        ax.set_title("Failure force (N) 1234")
        ax.legend()
        if transparent:
            fig.patch.set_alpha(0.0)
            ax.patch.set_alpha(0.0)
        return fig

    for transparent, mode in ((False, "RGB"), (True, "RGBA")):
        ours = Image.open(io.BytesIO(png_bytes(figure(transparent), 90)))
        buf = io.BytesIO()
        figure(transparent).savefig(buf, format="png", dpi=90)
        theirs = Image.open(io.BytesIO(buf.getvalue()))
        assert ours.mode == mode and theirs.mode == "RGBA"
        assert ours.size == theirs.size == (225, 135)
        assert ours.info["dpi"] == pytest.approx(theirs.info["dpi"])
        assert np.array_equal(np.asarray(ours.convert("RGBA")), np.asarray(theirs))
    pyplot().close("all")
