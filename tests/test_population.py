"""Population fit (shared alpha, beta; per-specimen K, eta) and prediction bands, on a
seeded SYNTHETIC population with a known log-normal spread."""

from __future__ import annotations

import numpy as np
import pytest

import ligfit
from ligfit.core.errors import FitError
from tests.synthetic import POP_LOG_SD, POP_MEDIAN, population_curves, population_draw

START = dict(alpha=0.1, beta=2.0, K_MPa=100.0, eta_MPa_s=30.0)


@pytest.fixture(scope="module")
def pop():
    curves, truth = population_curves(seed=1)  # 18 SYNTHETIC specimens at 3 rates
    return ligfit.fit(curves, initial=START, max_strain=0.2, population=True), truth


def test_population_log_sd_within_25_percent_of_truth(pop):
    r, truth = pop
    for name in ("K_MPa", "eta_MPa_s"):
        p = r.population["parameters"][name]
        # against the generating distribution (18 draws: sampling SE of an SD ≈ 17 %)
        assert p["log_sd"] == pytest.approx(POP_LOG_SD[name], rel=0.25), name
        # against the SD of the 18 values actually drawn: isolates the fitting error
        drawn = np.std([np.log(getattr(m, name)) for m in truth], ddof=1)
        assert p["log_sd"] == pytest.approx(drawn, rel=0.03), name
        assert p["log_sd_ci95"][0] < POP_LOG_SD[name] < p["log_sd_ci95"][1]
        assert p["median_ci95"][0] < POP_MEDIAN[name] < p["median_ci95"][1]


def test_population_recovers_shared_shape_and_each_specimen(pop):
    r, truth = pop
    assert r.values()["alpha"] == pytest.approx(0.06, rel=0.01)
    assert r.values()["beta"] == pytest.approx(2.5, rel=0.01)
    assert len(r.specimens) == 18
    for s, m in zip(r.specimens, truth, strict=True):
        assert s["parameters"]["K_MPa"]["value"] == pytest.approx(m.K_MPa, rel=0.01)
        assert s["parameters"]["eta_MPa_s"]["value"] == pytest.approx(m.eta_MPa_s, rel=0.1)


def test_band_at_a_new_rate_holds_about_90_percent_of_new_specimens(pop):
    r, _ = pop
    x, lo, hi = r.band(0.9, 0.1, max_strain=0.2, area_mm2=70.0, length_mm=32.0)
    assert np.all(lo <= hi)
    rng = np.random.default_rng(123)
    F = []
    for _ in range(200):  # 200 new SYNTHETIC specimens at 0.1 1/s, force at 20 % strain
        sim = ligfit.simulate(population_draw(rng), ligfit.ConstantCrosshead(0.1, 0.2, n=301),
                              area_mm2=70.0, length_mm=32.0)
        F.append(sim.force_N[-1])
    inside = np.mean((np.array(F) >= lo[-1]) & (np.array(F) <= hi[-1]))
    assert 0.80 <= inside <= 0.97


def test_a_band_at_an_extrapolated_rate_says_so_and_inside_does_not(pop):
    import warnings

    from ligfit.core.errors import ExtrapolationWarning

    r, _ = pop
    top = max(r.settings.fitted_rates_per_s)
    with pytest.warns(ExtrapolationWarning, match="population band outside"):
        r.band(0.9, 10 * top, max_strain=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r.band(0.9, top, max_strain=0.2)  # a fitted rate: no warning


def test_population_survives_fit_json_and_bands_need_it(pop, tmp_path):
    r, _ = pop
    path = tmp_path / "FIT.json"
    r.to_json(path)
    back = ligfit.FitResult.from_json(path)
    assert back.population["parameters"]["K_MPa"]["log_sd"] == \
        r.population["parameters"]["K_MPa"]["log_sd"]
    assert [s["specimen"] for s in back.specimens] == [s["specimen"] for s in r.specimens]
    a = r.band(0.9, 0.1, max_strain=0.2, seed=5)
    b = back.band(0.9, 0.1, max_strain=0.2, seed=5)
    np.testing.assert_allclose(a[1], b[1], rtol=1e-9)
    plain = ligfit.fit(population_curves(seed=1)[0][:6], initial=START, max_strain=0.2)
    with pytest.raises(FitError, match="population"):
        plain.band(0.9, 0.1)


@pytest.mark.slow
def test_analyze_with_population_fit_writes_band_columns(tmp_path):
    from ligfit.datasets.synthetic import single_ramp_record, write_study
    from ligfit.pipeline import run

    rng = np.random.default_rng(4)
    specs = []
    for r in (0.003, 0.03, 0.3):
        for k in range(3):  # 9 SYNTHETIC specimens from the log-normal population
            rec = single_ramp_record(population_draw(rng), rate_per_s=r, failure_strain=0.25,
                                     length_mm=float(rng.uniform(28, 34)),
                                     area_mm2=float(rng.uniform(45, 90)), sample_hz=100.0,
                                     noise_N=0.5, seed=int(rng.integers(1 << 30)))
            specs.append({"specimen": f"P{r:g}-{k}", "record": rec, "strain_rate_per_s": r})
    write_study(tmp_path, specs, "population analyze test")
    manifest = tmp_path / "study.toml"
    manifest.write_text("# SYNTHETIC\n[study]\nsheet = \"specimens.csv\"\nsynthetic = true\n\n"
                        "[fit]\nmax_strain = 0.2\npopulation = true\nband = 0.8\n")
    from ligfit.core.errors import ExtrapolationWarning

    # analyze predicts 0.1 and 1 1/s; 1 1/s is beyond 2 x the top fitted rate 0.3
    with pytest.warns(ExtrapolationWarning, match="population band outside"):
        o = run(manifest, compare=False)
    assert o.fit.population["n_specimens"] == 9 and o.band == 0.8
    p = o.predictions
    inside = p["force_N"].between(p["force_low_N"] - 1e-9, p["force_high_N"] + 1e-9)
    assert inside.all()  # the median specimen lies inside its band
    assert (p.loc[p["elongation_mm"] > 1, "force_high_N"]
            > p.loc[p["elongation_mm"] > 1, "force_low_N"]).all()


def test_a_band_on_an_undetermined_spread_says_so():
    from types import SimpleNamespace

    from ligfit.fitting.population import MAX_BAND_RATIO, band_caveats

    x = np.linspace(0.0, 9.0, 4)
    lo = np.array([0.0, 20.0, 40.0, 60.0])
    fine = SimpleNamespace(warnings=["an unrelated note"])
    assert band_caveats(fine, x, lo, 3.0 * lo) == []  # a 3x band: a spread ligaments have
    hi = lo * np.array([1.0, 2.0, 2.0, 2000.0])  # 60-120 000 N at 9 mm: a factor of 2000
    undetermined = SimpleNamespace(warnings=[
        "K_MPa: the per-specimen estimates are too uncertain to describe the spread "
        "(estimation error 5.5e+03 vs observed log-SD 4.4); the log-SD is not meaningful"])
    out = band_caveats(undetermined, x, lo, hi)
    assert len(out) == 2 and "K_MPa" in out[0] and "not meaningful" in out[0]
    assert "factor of 2e+03 (60-1.2e+05 N at 9 mm)" in out[1]
    assert 2000.0 > MAX_BAND_RATIO
