"""One protocol per record decides which properties exist (issue 28).

Every record here is SYNTHETIC, built from a closed form so that the protocol and the
expected numbers are known by construction:

* load-unload: one cycle, F = k x + c x (xm - x) loading and k x - c x (xm - x) unloading,
  so loading energy k xm²/2 + c xm³/6, unloading k xm²/2 - c xm³/6;
* sub-failure: an exponential toe F = a (exp(b x) - 1) stopped at 10 N;
* ramp-hold: a linear spring with a two-term Prony relaxation function
  G(t) = g_inf + 0.3 exp(-t/2 s) + 0.25 exp(-t/60 s), ramped in 0.2 s and held 400 s
  (the hereditary integral in closed form, below).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import ligfit
from ligfit.io.protocol import detect_protocol
from ligfit.pipeline import specimen_warnings
from ligfit.properties import FAILURE_COLUMNS, analyze_study

K, C, XM = 20.0, 4.0, 2.0  # N/mm, N/mm², mm
G1, TAU1, G2, TAU2 = 0.3, 2.0, 0.25, 60.0
GINF = 1.0 - G1 - G2
RAMP_S, RATE_N_PER_S, HOLD_S = 0.2, 100.0, 400.0  # elastic force rate k·v during the ramp


def load_unload() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SYNTHETIC one load-unload cycle to XM and back to 0 (2001 samples each way)."""
    up = np.linspace(0.0, XM, 2001)
    down = up[::-1][1:]
    x = np.concatenate([up, down])
    F = np.concatenate([K * up + C * up * (XM - up), K * down - C * down * (XM - down)])
    return np.linspace(0, 40, len(x)), x, F


def subfailure() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SYNTHETIC toe-region ramp F = a (exp(b x) - 1) stopped at 10 N (no failure)."""
    a, b = 0.5, 1.5
    xtop = np.log(10.0 / a + 1.0) / b
    x = np.linspace(0.0, xtop, 3000)
    return np.linspace(0, 30, len(x)), x, a * np.expm1(b * x)


def relaxation_force(t: np.ndarray) -> np.ndarray:
    """Hereditary integral of a constant-rate elastic ramp with the Prony G, closed form."""
    t = np.asarray(t, float)
    taus, gs = np.array([TAU1, TAU2]), np.array([G1, G2])
    tr = np.minimum(t, RAMP_S)
    # ∫_0^tr G(t - s) ds = g_inf tr + Σ g τ (exp(-(t - tr)/τ) - exp(-t/τ))
    rel = GINF * tr + np.sum(gs[:, None] * taus[:, None]
                             * (np.exp(-(t - tr)[None, :] / taus[:, None])
                                - np.exp(-t[None, :] / taus[:, None])), axis=0)
    return RATE_N_PER_S * rel


def ramp_hold(noise: float = 0.002, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SYNTHETIC ramp to 1 mm in 0.2 s, held 400 s; force with load-cell noise (N)."""
    t = np.unique(np.concatenate([np.linspace(0, RAMP_S, 41), np.arange(RAMP_S, 20, 0.01),
                                  np.arange(20, RAMP_S + HOLD_S + 1e-9, 0.25)]))
    x = np.minimum(t / RAMP_S, 1.0)
    F = relaxation_force(t) + np.random.default_rng(seed).normal(0, noise, len(t))
    return t, x, F


def _study(tmp_path, curves: dict[str, tuple], protocol: dict[str, str] | None = None
           ) -> ligfit.Study:
    head = "specimen,file,strain_rate_per_s,length_mm,area_mm2" + (",protocol" if protocol
                                                                   else "")
    rows = [head]
    for name, (t, x, F) in curves.items():
        pd.DataFrame({"time_s": t, "elongation_mm": x, "force_N": F}).to_csv(
            tmp_path / f"{name}.csv", index=False)
        rows.append(f"{name},{name}.csv,0.01,20,10" + (f",{protocol.get(name, '')}"
                                                         if protocol else ""))
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    return ligfit.load_study(tmp_path / "s.csv")


@pytest.mark.parametrize("make, name", [(load_unload, "load-unload"),
                                        (subfailure, "subfailure"),
                                        (ramp_hold, "relaxation")])
def test_each_fixture_is_detected_as_its_protocol(make, name):
    p = detect_protocol(*make())
    assert p.name == name, p.reason
    assert not p.is_failure_test


def test_one_load_unload_cycle_gives_energies_and_hysteresis_not_failure(tmp_path):
    st = _study(tmp_path, {"LU": load_unload()})
    row = ligfit.properties_table(st).iloc[0]
    assert row["protocol"] == "load-unload" and row["protocol_source"].startswith("detected: ")
    load = K * XM**2 / 2 + C * XM**3 / 6  # 40 + 5.333 N·mm
    unload = K * XM**2 / 2 - C * XM**3 / 6
    assert row["loading_energy_Nmm"] == pytest.approx(load, rel=1e-5)
    assert row["unloading_energy_Nmm"] == pytest.approx(unload, rel=1e-5)
    assert row["hysteresis_percent"] == pytest.approx(100 * (load - unload) / load, rel=1e-4)
    assert row["n_cycles"] == 1
    assert row[list(FAILURE_COLUMNS)].isna().all()


def test_subfailure_ramp_reports_the_top_of_the_ramp_and_no_failure(tmp_path):
    st = _study(tmp_path, {"SF": subfailure()})
    row = ligfit.properties_table(st).iloc[0]
    assert row["protocol"] == "subfailure"
    assert row[list(FAILURE_COLUMNS)].isna().all()
    assert row["peak_force_N"] == pytest.approx(10.0, rel=1e-9)
    # F = a(exp(b x) - 1) is convex: a line through its top fifth (8-10 N) is steeper than
    # the tangent where F = 8 N and less steep than the tangent at the top, F' = b (F + a)
    a, b = 0.5, 1.5
    assert b * (8.0 + a) < row["stiffness_N_per_mm"] < b * (10.0 + a)
    assert row["youngs_modulus_MPa"] == pytest.approx(row["stiffness_N_per_mm"] * 20 / 10)
    assert "top of the loading ramp" in row["linear_method"]
    assert "subfailure record" in row["warnings"]
    assert "no failure drop" not in row["warnings"]


def test_ramp_hold_gives_the_prony_constants_within_2_percent(tmp_path):
    st = _study(tmp_path, {"RH": ramp_hold()})
    row = ligfit.properties_table(st).iloc[0]
    assert row["protocol"] == "relaxation"
    assert row[list(FAILURE_COLUMNS)].isna().all()
    assert row["tau1_s"] == pytest.approx(TAU1, rel=0.02)
    assert row["tau2_s"] == pytest.approx(TAU2, rel=0.02)
    assert row["g1"] == pytest.approx(G1, rel=0.02)
    assert row["g2"] == pytest.approx(G2, rel=0.02)
    assert row["tau1_s_ci95_low"] < TAU1 < row["tau1_s_ci95_high"]
    assert row["tau2_s_ci95_low"] < TAU2 < row["tau2_s_ci95_high"]
    # forces in the hold, from the closed form (noise 0.002 N)
    peak = float(relaxation_force(np.array([RAMP_S]))[0])
    assert row["peak_force_N"] == pytest.approx(peak, abs=0.01)
    for s, col in ((10, "force_at_10s_N"), (100, "force_at_100s_N")):
        assert row[col] == pytest.approx(float(relaxation_force(np.array([RAMP_S + s]))[0]),
                                         abs=0.01)
    end = float(relaxation_force(np.array([RAMP_S + HOLD_S]))[0])
    assert row["force_end_of_hold_N"] == pytest.approx(end, abs=0.01)
    assert row["relaxation_percent"] == pytest.approx(100 * (peak - end) / peak, abs=0.05)


def test_a_failure_record_keeps_failure_columns_and_others_have_none(tmp_path):
    from .conftest import fixture_curve

    st = _study(tmp_path, {"F": fixture_curve(), "LU": load_unload(), "SF": subfailure(),
                           "RH": ramp_hold()})
    df = ligfit.properties_table(st).set_index("specimen")
    assert df.loc["F", "protocol"] == "failure"
    assert df.loc["F", list(FAILURE_COLUMNS)].notna().all()
    for sid in ("LU", "SF", "RH"):
        assert df.loc[sid, list(FAILURE_COLUMNS)].isna().all(), sid
    assert np.isnan(df.loc["F", "tau1_s"]) and np.isnan(df.loc["F", "hysteresis_percent"])


def test_checks_and_qa_figure_say_which_protocol_was_read(tmp_path):
    from ligfit.output.figures import plot_specimen

    st = _study(tmp_path, {"LU": load_unload(), "SF": subfailure(), "RH": ramp_hold()})
    analyses = analyze_study(st)
    checks = specimen_warnings(st, analyses)
    for sp, a, name in zip(st.specimens, analyses, ("load-unload", "subfailure",
                                                    "relaxation"), strict=True):
        assert any(w.startswith(f"{name} record") for w in checks[sp.id]), checks[sp.id]
        ax = plot_specimen(sp, a)
        # the title says the protocol and, in brief, the evidence that decided it
        assert f"protocol {name} (detected: " in ax.get_title(loc="left")
        assert sp.curve.protocol.brief in ax.get_title(loc="left")
        # no failure point is claimed where no failure was tested
        (mark,) = [ln for ln in ax.get_lines() if ln.get_gid() == "failure"]
        assert mark.get_label().startswith("peak ") and "no failure tested" in mark.get_label()
        import matplotlib.pyplot as plt

        plt.close(ax.figure)


def test_a_declared_protocol_wins_and_a_disagreement_warns(tmp_path):
    st = _study(tmp_path, {"LU": load_unload(), "SF": subfailure()},
                protocol={"LU": "failure", "SF": ""})
    df = ligfit.properties_table(st).set_index("specimen")
    assert df.loc["LU", "protocol"] == "failure" and df.loc["LU", "protocol_source"].startswith(
        "sheet (detected as load-unload: ")
    assert np.isfinite(df.loc["LU", "failure_force_N"])
    assert "the sheet's protocol 'failure' and the record disagree" in df.loc["LU", "warnings"]
    assert "detected as 'load-unload'" in df.loc["LU", "warnings"]
    # an empty cell is not a declaration: detected
    assert df.loc["SF", "protocol"] == "subfailure" and df.loc["SF", "protocol_source"].startswith(
        "detected: no drop")


def test_a_rupture_followed_by_the_crosshead_returning_is_a_failure():
    t, x, F = load_unload()
    F = np.where(np.arange(len(F)) > 1500, 0.01, F)  # broke at 1.5 mm, then returned
    assert detect_protocol(t, x, F).name == "failure"


def test_three_load_unload_cycles_are_cyclic_with_the_hysteresis_of_each(tmp_path):
    t1, x1, F1 = load_unload()
    x = np.concatenate([x1, x1[1:], x1[1:]])
    F = np.concatenate([F1, F1[1:], F1[1:]])
    st = _study(tmp_path, {"CY": (np.linspace(0, 120, len(x)), x, F)})
    row = ligfit.properties_table(st).iloc[0]
    assert row["protocol"] == "cyclic" and row["n_cycles"] == 3
    load = K * XM**2 / 2 + C * XM**3 / 6
    unload = K * XM**2 / 2 - C * XM**3 / 6
    for col in ("hysteresis_percent", "hysteresis_percent_last"):
        assert row[col] == pytest.approx(100 * (load - unload) / load, rel=1e-4)
    assert row[list(FAILURE_COLUMNS)].isna().all()


def test_force_held_while_elongation_grows_is_creep(tmp_path):
    """SYNTHETIC creep: a 10 s ramp to 50 N, then 50 N held for 200 s while elongation
    creeps by 0.3 (1 - exp(-t / 40 s)) mm."""
    t = np.linspace(0, 210, 4201)
    ramp = t <= 10
    x = np.where(ramp, 0.1 * t, 1.0 + 0.3 * (1 - np.exp(-(t - 10) / 40)))
    F = np.where(ramp, 5.0 * t, 50.0)
    p = detect_protocol(t, x, F)
    assert p.name == "creep", p.reason
    row = ligfit.properties_table(_study(tmp_path, {"CR": (t, x, F)})).iloc[0]
    assert row["protocol"] == "creep"
    assert row["creep_elongation_mm"] == pytest.approx(0.3 * (1 - np.exp(-200 / 40)), rel=1e-3)
    assert row["peak_force_N"] == pytest.approx(50.0)
    assert row[list(FAILURE_COLUMNS)].isna().all()


def test_cycles_csv_has_one_row_per_cycle():
    from ligfit.properties.protocols import cycles_table

    t1, x1, F1 = load_unload()
    x = np.concatenate([x1, 0.5 * x1[1:]])  # a second, half-size cycle: F scales as below
    F = np.concatenate([F1, K * 0.5 * x1[1:]])  # elastic second cycle: no hysteresis
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        st = _study(Path(d), {"LU2": (np.linspace(0, 60, len(x)), x, F)},
                    protocol={"LU2": "cyclic"})
        tab = cycles_table(st)
    assert list(tab["cycle"]) == [1, 2]
    load = K * XM**2 / 2 + C * XM**3 / 6
    assert tab["loading_energy_Nmm"].iloc[0] == pytest.approx(load, rel=1e-5)
    assert tab["loading_energy_Nmm"].iloc[1] == pytest.approx(K * (XM / 2) ** 2 / 2, rel=1e-5)
    assert tab["hysteresis_percent"].iloc[1] == pytest.approx(0.0, abs=1e-6)
