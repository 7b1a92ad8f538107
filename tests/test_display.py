"""Rich display in Jupyter (issue 40): ``_repr_html_`` and a short ``__repr__`` of a study,
a fit result, a prediction and a validation record.

The HTML is parsed back (standard library :mod:`html.parser`) and its cells compared with
the object's own numbers: each parameter's value and both ends of its 95 % interval, the
specimens' geometry, the per-rate NRMSE of a validation. Data: the bundled SYNTHETIC demo.
"""

from __future__ import annotations

from dataclasses import replace
from html.parser import HTMLParser

import pytest

import ligfit
from ligfit.datasets import demo_study_path
from ligfit.predict import predict, validate_study


class _Tables(HTMLParser):
    """Every table of an HTML text as lists of rows of cell texts."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: object) -> None:
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell))
            self._cell = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)


def tables(html: str) -> list[list[list[str]]]:
    p = _Tables()
    p.feed(html)
    return p.tables


def _end(text: str) -> float | None:
    return None if text == "open" else float(text)


@pytest.fixture(scope="module")
def demo():
    study = ligfit.load_study(demo_study_path())
    held = replace(study, specimens=tuple(s for s in study if s.strain_rate_per_s == 0.03))
    train = replace(study, specimens=tuple(s for s in study if s.strain_rate_per_s != 0.03))
    res = ligfit.fit(train, influence=False)
    return study, held, res


def test_fit_html_shows_each_parameter_with_its_interval(demo):
    _, _, res = demo
    html = res._repr_html_()
    head, *rows = tables(html)[0]
    assert head[:5] == ["parameter", "value", "unit", "std. error", "95 % interval"]
    assert [r[0] for r in rows] == list(res.parameters)
    for name, value, unit, _se, ci, *_ in rows:
        p = res.parameters[name]
        assert float(value) == pytest.approx(p.value, rel=1e-3)  # 4 significant digits
        assert unit == p.unit
        lo, hi = (_end(x) for x in ci.strip("[]").split(", "))
        for shown, true in ((lo, p.ci95[0]), (hi, p.ci95[1])):
            assert (shown is None) == (true is None)
            if true is not None:
                assert shown == pytest.approx(true, rel=1e-3)
                assert lo is None or lo <= p.value * (1 + 1e-3)
    good = tables(html)[1]
    assert float(good[1][good[0].index("R²")]) == pytest.approx(res.goodness["r2"], rel=1e-3)
    # the identifiability statement and every warning are shown, escaped
    assert res.identifiability["statement"].replace("<", "&lt;") in html
    assert f"{len(res.warnings)} warnings" in html
    assert "SYNTHETIC" in html


def test_fit_repr_is_one_line_with_values_and_intervals(demo):
    _, _, res = demo
    text = repr(res)
    assert "\n" not in text and len(text) < 400
    for name, p in res.parameters.items():
        assert f"{name} = {p.value:.4g} [{p.ci95[0]:.4g}, {p.ci95[1]:.4g}]" in text


def test_study_html_lists_every_specimen_with_its_geometry(demo):
    study, _, _ = demo
    head, *rows = tables(study._repr_html_())[0]
    assert len(rows) == len(study) == 18
    for r, s in zip(rows, study, strict=True):
        assert r[0] == s.id
        assert float(r[head.index("L0 (mm)")]) == pytest.approx(s.length_mm, rel=1e-3)
        assert float(r[head.index("A (mm²)")]) == pytest.approx(s.area_mm2, rel=1e-3)
        assert int(r[head.index("samples")]) == len(s.curve.force_N)
    assert "SYNTHETIC" in study._repr_html_()


def test_study_html_escapes_ids_from_files(demo):
    study, _, _ = demo
    odd = replace(study.specimens[0], id="<script>alert(1)</script>")
    html = replace(study, specimens=(odd,))._repr_html_()
    assert "<script>" not in html and "&lt;script&gt;" in html


def test_prediction_html_and_repr(demo):
    _, _, res = demo
    sim = predict(res, 0.03, max_strain=0.2)
    facts = tables(sim._repr_html_())[0]
    row = dict(zip(facts[0], facts[1], strict=True))
    assert float(row["peak force (N)"]) == pytest.approx(sim.force_N.max(), rel=1e-3)
    assert float(row["max elongation (mm)"]) == pytest.approx(sim.elongation_mm.max(),
                                                               rel=1e-3)
    # 0.03 1/s lies between the fitted 0.003 and 0.3: not an extrapolation
    assert row["extrapolated"] == "False"
    params = tables(sim._repr_html_())[1]
    for name, shown in zip(params[0], params[1], strict=True):
        assert float(shown) == pytest.approx(res.parameters[name].value, rel=1e-3)
    assert "EXTRAPOLATED" not in repr(sim) and "\n" not in repr(sim)
    with pytest.warns(Warning):
        far = predict(res, 30.0, max_strain=0.2)
    assert "EXTRAPOLATED" in repr(far)


def test_validation_html_has_one_row_per_rate_with_its_nrmse(demo):
    _, held, res = demo
    val = validate_study(res, held)
    html = val._repr_html_()
    head, *rows = tables(html)[0]
    assert len(rows) == len(val.per_rate) == 1
    got = float(rows[0][head.index("mean NRMSE")])
    assert got == pytest.approx(val.per_rate["nrmse_mean"].iloc[0], rel=1e-3)
    # mean NRMSE of the table is the mean of the per-curve NRMSE (independent of per_rate)
    assert got == pytest.approx(val.table["nrmse"].mean(), rel=1e-3)
    assert val.verdict[:60].replace("<", "&lt;") in html
    assert repr(val).startswith(f"ValidationResult({len(held)} curves at 1 rate,")
