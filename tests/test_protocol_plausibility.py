"""Protocol detection from the history, and plausibility warnings for impossible values.

Curves here are SYNTHETIC closed forms (ramp-hold with exponential relaxation, sinusoidal
cycles, preconditioning then ramp), so the protocol is known by construction.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import ligfit
from ligfit.core.settings import AnalysisSettings
from ligfit.io.protocol import detect_protocol
from ligfit.properties import specimen_warnings

from .conftest import VENDOR, fixture_curve, run_cli

T = np.linspace(0, 100, 1001)


def relaxation() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = 0.1 * np.minimum(T, 10)  # ramp to 1 mm in 10 s, then held
    F = np.where(T < 10, 20 * x, 20 * (0.5 + 0.5 * np.exp(-(T - 10) / 20)))
    return T, x, F


def cyclic() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = 0.5 - 0.5 * np.cos(2 * np.pi * T / 10)  # ten cycles 0-1 mm
    return T, x, 40 * x


def precondition_then_ramp() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = np.where(T < 50, 0.3 * (0.5 - 0.5 * np.cos(2 * np.pi * T / 10)), 0.1 * (T - 50))
    F = 30 * x
    F[-3:] = 1.0
    return T, x, F


def staged_failure() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = 0.05 * T  # crosshead keeps moving; force drops, recovers, fails
    F = np.where(T < 50, 10 * x, np.where(T < 55, 5 * x, 12 * x))
    F[-3:] = 0.0
    return T, x, F


@pytest.mark.parametrize("make, kind", [(relaxation, "relaxation"), (cyclic, "cyclic"),
                                        (precondition_then_ramp, "preconditioning+ramp"),
                                        (staged_failure, "failure"),
                                        (fixture_curve, "failure")])
def test_protocol_is_detected_from_the_history(make, kind):
    t, x, F = make()
    p = detect_protocol(t, x, F)
    assert p.kind == kind, p.reason
    assert p.is_failure_test == (kind not in ("relaxation", "cyclic"))
    assert detect_protocol(None, x, F).kind == kind  # sample numbers stand in for time


def test_relaxation_reason_names_the_hold_and_the_decay():
    p = detect_protocol(*relaxation())
    # force decays from 20 N to 20 (0.5 + 0.5 e^(-90/20)) = 10.11 N over the 90 s hold
    assert "held at 1 mm for 90 s" in p.reason and "10.1 N" in p.reason
    assert p.peaks == (100,)


def _study(tmp_path, curves: dict[str, tuple], L: float = 30, A: float = 50) -> ligfit.Study:
    rows = ["specimen,file,strain_rate_per_s,length_mm,area_mm2"]
    for name, (t, x, F) in curves.items():
        pd.DataFrame({"time_s": t, "elongation_mm": x, "force_N": F}).to_csv(
            tmp_path / f"{name}.csv", index=False)
        rows.append(f"{name},{name}.csv,0.003,{L},{A}")
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    return ligfit.load_study(tmp_path / "s.csv")


def test_relaxation_and_cyclic_records_claim_no_failure_properties(tmp_path):
    st = _study(tmp_path, {"R": relaxation(), "C": cyclic(), "OK": fixture_curve()})
    df = ligfit.properties_table(st).set_index("specimen")
    for sid, kind in (("R", "relaxation"), ("C", "cyclic")):
        assert df.loc[sid, "protocol"] == kind
        assert np.isnan(df.loc[sid, "failure_force_N"]) and np.isnan(df.loc[sid, "failure_strain"])
        assert np.isfinite(df.loc[sid, "stiffness_N_per_mm"])
        ws = [w for w in df.loc[sid, "warnings"].split("; ") if "not a failure test" in w]
        assert len(ws) == 1  # one warning
    assert df.loc["OK", "protocol"] == "failure"  # issue 28: named 'ramp' before
    assert df.loc["OK", "failure_force_N"] == pytest.approx(fixture_curve()[2].max())


def test_elongation_in_metres_and_force_in_kilonewtons_are_flagged(tmp_path):
    t, x, F = fixture_curve()
    st = _study(tmp_path, {"ok": (t, x, F), "m_as_mm": (t, x / 1000, F),
                           "kN_as_N": (t, x, F / 1000)})
    df = ligfit.properties_table(st).set_index("specimen")
    assert not [w for w in df.loc["ok", "warnings"].split("; ") if w.startswith("implausible")]
    m = df.loc["m_as_mm", "warnings"]
    # strain 2.65e-3 mm / 30 mm = 8.8e-5 < 0.5 %
    assert "implausible failure strain" in m and "elongation in m labelled mm?" in m
    assert "implausible Young's modulus" in m  # 1000 x 60 MPa
    k = df.loc["kN_as_N", "warnings"]
    # 0.22 N / 50 mm² = 0.0044 MPa < 0.01 MPa; E = 0.1 N/mm x 30 / 50 = 0.06 MPa < 0.1 MPa
    assert "implausible failure stress 0.0044 MPa" in k and "force in kN labelled N?" in k
    assert "implausible Young's modulus 0.0" in k
    lines = specimen_warnings(df.reset_index())
    assert len(lines) == 2 and lines[0].startswith("specimen m_as_mm: implausible")


def test_plausibility_lines_on_stderr_and_thresholds_settable(tmp_path):
    t, x, F = fixture_curve()
    _study(tmp_path, {"kN_as_N": (t, x, F / 1000)})
    out = tmp_path / "p.csv"
    code, _, err = run_cli("properties", str(tmp_path / "s.csv"), "--out", str(out), "--quiet")
    assert code == 0, err
    warn = [ln for ln in err.splitlines() if ln.startswith("ligfit: warning:")]
    assert len(warn) == 1 and "specimen kN_as_N" in warn[0] and "kN labelled N" in warn[0]
    assert "implausible" in pd.read_csv(out)["warnings"][0]
    (tmp_path / "m.toml").write_text(
        '[study]\nsheet = "s.csv"\n[analysis]\nplausible_failure_stress_MPa = [0.001, 1000]\n'
        'plausible_modulus_MPa = [0.01, 10000]\n')
    df = ligfit.properties_table(ligfit.load_study(tmp_path / "m.toml"))
    assert "implausible" not in df["warnings"][0]


def test_poor_linear_fit_and_early_failure_are_flagged():
    # a staircase: the force band 20-80 % holds two equal plateaus (120 and 180 N) over
    # uniform x, for which a straight line has R² = 3/4 exactly
    x = np.linspace(0, 3, 601)
    F = 60 * np.floor(x + 1)
    F[-5:] = 1
    a = ligfit.analyze_curve(x, F, 30, 50)
    assert a.linear_r2 == pytest.approx(0.75, abs=1e-3)
    assert any("implausible linear region: R² = 0.750 < 0.9" in w for w in a.warnings)
    # grip slip: the record peaks in its first samples, then slides at low force
    xs = np.linspace(0, 10, 1001)  # 0.01 mm per sample; peak at sample 15 of 1001 (1.5 %)
    Fs = np.where(xs <= 0.15, 2000 * xs, 5.0)
    b = ligfit.analyze_curve(xs, Fs, 30, 50, AnalysisSettings())
    assert any("early failure" in w and "grip slip" in w for w in b.warnings)


def test_bundled_demo_has_no_warnings():
    from ligfit.datasets.demo import demo_study_path

    df = ligfit.properties_table(ligfit.load_study(demo_study_path()))
    assert specimen_warnings(df) == []
    assert (df["warnings"] == "").all()


def test_vendor_samples_raise_no_unit_or_protocol_false_alarms(tmp_path):
    """Real exports: the Bluehill 2 cyclic record is recognised as cyclic (no failure checks);
    the silicone pulls (ODbL) stretch to 610-1570 % — rubber, not tissue — so only the failure
    strain bound (300 %, for soft tissue) is raised as a silicone user would set it."""
    import shutil

    cyc = VENDOR / "bluer_bluehill2_cyclic_CC0" / "vero_clear.is_ccyclic_RawData" / \
        "Specimen_RawData_6.csv"
    shutil.copy(cyc, tmp_path / "cyc.csv")
    # the cyclic record's geometry is not in its export: a size like the silicones' (18 mm²),
    # since a specimen 5x larger than the study's median is itself flagged (geometry_outliers)
    rows = ["specimen,file,strain_rate_per_s,length_mm,area_mm2", "cyc,cyc.csv,0.01,20,20"]
    for i, name in enumerate(["Ecoflex 00-30.csv", "Dragon Skin 10 MEDIUM.csv",
                              "Ecoflex 00-35 FAST.csv"]):
        shutil.copy(VENDOR / "soro_materials_db_silicones_ODbL" / name, tmp_path / f"s{i}.csv")
        rows.append(f"s{i},s{i}.csv,,,")  # length, area and rate from the export's metadata
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "m.toml").write_text('[study]\nsheet = "s.csv"\n[analysis]\n'
                                     'plausible_failure_strain = [0.005, 20]\n')
    df = ligfit.properties_table(ligfit.load_study(tmp_path / "m.toml")).set_index("specimen")
    assert df.loc["cyc", "protocol"] == "cyclic"
    assert [w for w in specimen_warnings(df.reset_index()) if "implausible" in w] == []
    assert df.loc["s0", "geometry_source"].startswith("length_mm: export 'Specimen Length (mm)'")
    assert df.loc["s0", "area_mm2"] == pytest.approx(18.0)  # 0.18 cm²
    assert df.loc["s0", "strain_rate_per_s"] == pytest.approx(450 / 60 / 33)  # v / L0
    default = ligfit.properties_table(ligfit.load_study(tmp_path / "s.csv"))
    # issue 28: the silicone exports end at their largest force (no drop), which is the
    # sub-failure rule: no failure properties unless the sheet declares failure
    assert (default["protocol"].iloc[1:] == "subfailure").all()
    assert default["failure_strain"].iloc[1:].isna().all()
    (tmp_path / "s.csv").write_text("\n".join([rows[0] + ",protocol", rows[1] + ","]
                                              + [r + ",failure" for r in rows[2:]]) + "\n")
    declared = ligfit.properties_table(ligfit.load_study(tmp_path / "s.csv"))
    assert declared["warnings"].str.contains("implausible failure strain").sum() == 3


def test_cycle_tops_fast_path_equals_find_peaks_on_random_histories() -> None:
    # cycle_tops answers a record with no large descent without scipy.signal; its answer
    # must be find_peaks' (topographic prominence) on every kind of history
    from scipy.signal import find_peaks

    from ligfit.io.protocol import cycle_tops

    def reference(x: np.ndarray, prominence: float) -> np.ndarray:
        x = np.nan_to_num(np.asarray(x, dtype=float), nan=-np.inf)
        finite = x[np.isfinite(x)]
        span = float(finite.max() - finite.min())
        padded = np.concatenate([[-np.inf], x, [-np.inf]])
        return find_peaks(padded, prominence=prominence * span)[0] - 1

    rng = np.random.default_rng(0)
    for k in range(4000):
        n = int(rng.integers(3, 60))
        x = [np.cumsum(rng.normal(0.3, 1, n)),  # random walk with drift
             np.linspace(0, 5, n) + rng.normal(0, 0.05, n),  # noisy ramp
             np.round(np.cumsum(rng.random(n)) * 2) / 2,  # ramp with plateaus (ties)
             np.sin(np.linspace(0, rng.uniform(1, 20), n))
             + np.linspace(0, rng.uniform(0, 3), n)][k % 4]  # cycles on a drift
        if k % 50 == 0:
            x[rng.integers(0, n)] = np.nan
        if np.ptp(x[np.isfinite(x)]) == 0:
            continue
        pr = float(rng.choice([0.01, 0.05, 0.2]))
        assert np.array_equal(cycle_tops(x, pr), reference(x, pr)), (k, x)
