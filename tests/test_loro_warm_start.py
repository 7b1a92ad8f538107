"""Leave-one-rate-out refits started from the all-rates optimum (warm start)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ligfit.datasets import demo_study_path
from ligfit.fitting import fit, leave_one_rate_out, validation
from ligfit.io import load_study
from ligfit.properties import analyze_study, study_settings


@pytest.mark.slow
def test_warm_started_qlv_leave_one_rate_out_matches_the_cold_start_in_fewer_evaluations(
        monkeypatch):
    # the bundled SYNTHETIC demo study; QLV is the model whose cold refits are slowest
    st = load_study(demo_study_path())
    an = analyze_study(st, study_settings(st))
    nfev: list[int] = []

    def counted_fit(*args, **kwargs):
        r = fit(*args, **kwargs)
        nfev.append(r.nfev)
        return r

    monkeypatch.setattr(validation, "fit", counted_fit)
    cold = leave_one_rate_out(st, "qlv", analyses=an)
    cold_nfev, nfev[:] = sum(nfev), []
    everything = fit(st, "qlv", analyses=an, n_starts=3)
    warm = leave_one_rate_out(st, "qlv", analyses=an, initial=everything)
    warm_nfev = sum(nfev)
    pd.testing.assert_series_equal(cold["held_out_group"], warm["held_out_group"])
    # the same optimum: held-out error to 1e-4, training R² to 1e-6
    np.testing.assert_allclose(warm["nrmse"], cold["nrmse"], atol=1e-4, rtol=0)
    np.testing.assert_allclose(warm["train_r2"], cold["train_r2"], atol=1e-6, rtol=0)
    assert warm_nfev < cold_nfev / 2, (warm_nfev, cold_nfev)


def test_a_fixed_parameter_is_not_overwritten_by_the_warm_start():
    st = load_study(demo_study_path())
    an = analyze_study(st, study_settings(st))
    start = {"alpha": 1.0, "beta": 3.0, "K_MPa": 500.0, "eta_MPa_s": 50.0}
    lo = leave_one_rate_out(st, analyses=an, initial=start, fixed={"beta": 2.0},
                            max_points_per_curve=100)
    assert (lo["fit_beta"] == 2.0).all()
