"""``fit(data, FitSettings(...))``: the one shape of the fit's options (issue 38) gives the
fit the keyword form gives, and refuses a keyword it would otherwise ignore."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ligfit.core.settings import FitSettings
from ligfit.fitting import FitCurve, fit
from ligfit.models import DeVitaSlaughter

TRUE = DeVitaSlaughter(alpha=0.12, beta=2.5, K_MPa=60.0, eta_MPa_s=6.0)


def _curves(seed: int = 3) -> list[FitCurve]:
    """SYNTHETIC constant-crosshead curves of the model's own force, 2 N white noise."""
    rng = np.random.default_rng(seed)
    out = []
    for rate in (0.003, 0.03, 0.3):
        for k in range(3):
            L, A = rng.uniform(27, 33), rng.uniform(40, 60)
            x = np.linspace(0, 0.3 * L, 61)[1:]
            v = rate * L
            r = v / (L + x)
            F = A * TRUE.nominal_stress_MPa(np.log1p(x / L), r) + rng.normal(0, 2.0, x.size)
            out.append(FitCurve(f"SYNTHETIC-{rate:g}-{k}", f"{rate:g}", rate, x / v, x, F, r,
                                A, L, "crosshead"))
    return out


def test_settings_form_gives_the_keyword_form_fit():
    curves = _curves()
    fs = FitSettings.from_mapping({"model": "devita-slaughter", "max_strain": 0.25,
                                   "starts": 2, "seed": 5, "intervals": "asymptotic"}, "test")
    by_settings = fit(curves, fs)
    by_keywords = fit(curves, "devita-slaughter", max_strain=0.25, n_starts=2, seed=5,
                      intervals="asymptotic")
    for name in ("alpha", "beta", "K_MPa", "eta_MPa_s"):
        a, b = by_settings.parameters[name].value, by_keywords.parameters[name].value
        assert math.isclose(a, b, rel_tol=1e-12), name
    # and the settings are what FIT.json records
    assert by_settings.settings.options == fs


def test_settings_form_refuses_a_keyword_it_would_ignore():
    fs = FitSettings.from_mapping({"model": "devita-slaughter"}, "test")
    with pytest.raises(TypeError, match="found max_strain, n_starts given as well"):
        fit(_curves(), fs, max_strain=0.2, n_starts=4)
