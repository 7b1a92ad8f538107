"""Protocol decided by the record's own evidence (issue 35, part B).

Every record here is SYNTHETIC, built from a closed form so that the protocol and the
expected numbers are known by construction; the expected numbers are computed below
from the definitions with a few lines of numpy, not with ligfit's code:

* a myocardium-like ramp–hold: ramp to 15 % strain in 1 s, a 100 s hold whose length dips
  by 0.001 % of L0 (the averaging of several records), one-term relaxation to 85.4 % of
  the peak (true relaxation 14.6 %), exported with four decimals of mm;
* elastomer ramp–holds: a fast ramp, then an 1 800 s hold in which the crosshead settles
  by 2 % of the stretch and the force relaxes by 70–80 % (VHB-like), never to zero;
* a multi-ramp record: three sub-failure ramps to 4 % strain at three rates, each
  unloaded and rested, then a ramp to failure at 42 % strain;
* a torn vessel-wall strip: a positive peak of 0.304 N, then, as it snaps, a larger
  negative swing to -0.539 N.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import ligfit
from ligfit.io.curve import apply_sign, force_sign_evidence
from ligfit.io.protocol import detect_protocol, noise_sd, reversal_threshold
from ligfit.io.segments import split_ramps


def _study(tmp_path, curves: dict[str, tuple], protocol: dict[str, str] | None = None,
           length_mm: float = 10.0, decimals: int | None = None) -> ligfit.Study:
    head = "specimen,file,strain_rate_per_s,length_mm,area_mm2" + (",protocol" if protocol
                                                                   else "")
    rows = [head]
    for name, (t, x, F) in curves.items():
        df = pd.DataFrame({"time_s": t, "elongation_mm": x, "force_N": F})
        df.to_csv(tmp_path / f"{name}.csv", index=False,
                  float_format=None if decimals is None else f"%.{decimals}f")
        rows.append(f"{name},{name}.csv,0.01,{length_mm:g},2" + (
            f",{protocol.get(name, '')}" if protocol else ""))
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    return ligfit.load_study(tmp_path / "s.csv")


# --- a ramp-hold whose length dips by 0.001 % in the hold ------------------------------
L0 = 10.0  # mm
RELAX, TAU = 0.146, 20.0  # relaxed fraction at the end of the hold; time constant (s)


def myocardium(noise_N: float = 3e-4, seed: int = 1) -> tuple[np.ndarray, ...]:
    """SYNTHETIC ramp to 1.5 mm in 1 s, 100 s hold dipping by 1e-4 mm (0.001 % of L0)."""
    t = np.round(np.arange(0, 101.0 + 1e-9, 0.01), 2)
    x = np.where(t < 1.0, 1.5 * t, 1.5) - np.where(
        t > 1.0, 1e-5 * L0 * np.sin(np.pi * np.clip(t - 1.0, 0, 100) / 100) ** 2, 0.0)
    h = np.clip(t - 1.0, 0, None)
    # relaxation normalised so that the force at the end of the hold is (1 - RELAX) peak
    shape = (np.exp(-h / TAU) - np.exp(-100 / TAU)) / (1 - np.exp(-100 / TAU))
    F = np.where(t < 1.0, t ** 2, (1 - RELAX) + RELAX * shape)
    F = F + np.random.default_rng(seed).normal(0, noise_N, len(t))
    return t, x, F


def test_a_dip_within_the_resolution_is_no_unload_the_record_is_relaxation(tmp_path):
    t, x, F = myocardium()
    st = _study(tmp_path, {"M": (t, x, F)}, decimals=4)  # exported with 4 decimals of mm
    sp = st.specimens[0]
    assert sp.curve.protocol.name == "relaxation", sp.curve.protocol.reason
    row = ligfit.properties_table(st).iloc[0]
    assert row["protocol"] == "relaxation"
    assert row["protocol_source"].startswith("detected: elongation held at 1.5 mm")
    # truth from the definition: 100 (peak - end) / peak on the noise-free force
    truth = 100 * (1.0 - (1 - RELAX)) / 1.0
    assert row["relaxation_percent"] == pytest.approx(truth, rel=0.01)
    assert not np.isfinite(row.get("hysteresis_percent", np.nan))


def test_the_same_dip_in_memory_without_noise_is_still_no_unload():
    t, x, F = myocardium(noise_N=0.0)
    p = detect_protocol(t, x, F)
    assert p.name == "relaxation", p.reason


def test_a_real_reversal_above_the_noise_is_still_an_unload():
    # the same record, but the hold is replaced by a return to 1.2 mm and back: a cycle
    t, x, F = myocardium(noise_N=0.0)
    x = x.copy()
    x[(t > 30) & (t < 60)] = 1.2
    p = detect_protocol(t, x, F)
    assert p.name != "relaxation", p.reason


# --- elastomer 1 800 s holds: relaxation whatever the decay and drift ------------------
@pytest.mark.parametrize("left", [0.2, 0.26, 0.29, 0.35])
def test_an_elastomer_hold_is_relaxation_whatever_its_decay_and_drift(left):
    """SYNTHETIC VHB-like ramp-hold: ramp at 20 mm/s to 40.7 mm (an overshoot), then an
    1 800 s hold in which the crosshead settles back to 40 mm (2 % of the stretch), force
    relaxing to ``left`` of its peak, with 2 mN noise."""
    rng = np.random.default_rng(int(left * 100))
    t1 = 40.7 / 20.0
    t = np.concatenate([np.arange(0, t1, 0.02), t1 + np.geomspace(1e-3, 1800, 3000)])
    h = np.clip(t - t1, 0, None)
    x = np.where(t < t1, 20.0 * t, 40.0 + 0.7 * np.exp(-h / 0.5))
    x = np.round(x, 4)
    F = np.where(t < t1, 1.5 * t / t1,
                 1.5 * (left + (1 - left) * np.exp(-(h / 30.0) ** 0.4)))
    F = F + rng.normal(0, 0.002, len(t))
    p = detect_protocol(t, x, F)
    assert p.name == "relaxation", p.reason
    assert "never fell to the unloaded level" in p.reason


def test_a_rupture_during_a_hold_is_a_failure_not_relaxation():
    # the same hold, but the specimen tears at 100 s: force to the unloaded level
    t = np.concatenate([np.arange(0, 2.0, 0.02), 2.0 + np.geomspace(0.02, 1800, 3000)])
    x = np.where(t < 2.0, 20.0 * t, 40.0)
    F = np.where(t < 2.0, 0.75 * t, 1.5 * np.exp(-(np.clip(t - 2, 0, None) / 30.0) ** 0.4))
    F = np.where(t > 100, 0.0, F) + np.random.default_rng(5).normal(0, 0.002, len(t))
    p = detect_protocol(t, x, F)
    assert p.name == "failure", p.reason


# --- sub-failure ramps, then a ramp to failure: four ramps ------------------------------
def multiramp(noise_mm: float = 5e-4, seed: int = 2) -> tuple[np.ndarray, ...]:
    """SYNTHETIC: ramps to 4 % strain (0.8 mm on L0 = 20 mm) at 0.1, 1 and 10 %/s, each
    unloaded at the same rate and rested 60 s, then a ramp at 1 %/s to failure at 42 %."""
    L = 20.0
    segs_t, segs_x = [np.zeros(1)], [np.zeros(1)]
    t0 = 0.0
    for rate in (0.001, 0.01, 0.1):  # 1/s
        v = rate * L
        up = np.linspace(0, 0.8, 400)
        for part in (up, up[::-1], np.zeros(300)):
            dt = (np.abs(np.diff(part, prepend=part[0])) / v if part.any()
                  else np.full(len(part), 60.0 / len(part)))
            dt[dt == 0] = 0.01
            segs_t.append(t0 + np.cumsum(dt))
            segs_x.append(part)
            t0 = segs_t[-1][-1]
    up = np.linspace(0, 0.42 * L, 3000)
    segs_t.append(t0 + np.cumsum(np.full(len(up), (up[1] - up[0]) / (0.01 * L))))
    segs_x.append(up)
    t, x = np.concatenate(segs_t), np.concatenate(segs_x)
    # force: exponential toe, failure (drop to 0) at the end of the last ramp
    F = 2.0 * np.expm1(x / 2.0)
    last = t > segs_t[-1][0]
    F[last & (x > 0.41 * L)] = 0.0
    x = x + np.random.default_rng(seed).normal(0, noise_mm, len(x))
    return t, x, F


def test_sub_failure_ramps_small_beside_the_last_are_ramps():
    t, x, F = multiramp()
    ramps = split_ramps(t, x, F, length_mm=20.0)
    assert len(ramps) == 4
    # peaks from the definition: largest elongation of each excursion
    assert [r.peak_elongation_mm for r in ramps[:3]] == pytest.approx([0.8] * 3, abs=0.005)
    assert ramps[3].peak_elongation_mm == pytest.approx(0.42 * 20, abs=0.005)
    assert [r.strain_rate_per_s for r in ramps[:3]] == pytest.approx(
        [0.001, 0.01, 0.1], rel=0.01)
    assert ramps[3].to_failure and not any(r.to_failure for r in ramps[:3])


def test_noise_sd_is_the_white_noise_sd_of_a_ramp():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 10, 20000) + rng.normal(0, 0.01, 20000)
    assert noise_sd(x) == pytest.approx(0.01, rel=0.05)
    thr, words = reversal_threshold(x)
    assert thr == pytest.approx(8 * 0.01, rel=0.05) and "noise" in words


# --- the force sign: flipped only on unambiguous evidence ------------------------------
def vessel_strip() -> tuple[np.ndarray, ...]:
    """SYNTHETIC torn vessel-wall strip: force rises to 0.304 N at 2 mm, tears, and the
    snapping strip swings the load cell to -0.539 N before settling at 0."""
    x = np.linspace(0, 3, 3001)
    F = np.where(x < 2.0, 0.304 * (x / 2.0) ** 2, 0.0)
    after = x >= 2.0
    s = (x[after] - 2.0) / 0.2
    F[after] = -0.539 * np.exp(-((s - 0.5) / 0.25) ** 2) * (s < 2)
    F = F + np.random.default_rng(4).normal(0, 5e-4, len(x))
    return np.linspace(0, 30, len(x)), x, F


def test_a_torn_strip_keeps_its_sign_and_warns_naming_the_setting(tmp_path):
    t, x, F = vessel_strip()
    flip, doubt = force_sign_evidence(F)
    assert not flip
    assert "ambiguous" in doubt and 'sign = {force = "flip"}' in doubt
    st = _study(tmp_path, {"V": (t, x, F)})
    row = ligfit.properties_table(st).iloc[0]
    truth = float(np.max(F))  # the true peak, from the record (0.304 N + noise)
    assert row["failure_force_N"] == pytest.approx(truth, rel=0.01)
    assert row["failure_force_N"] == pytest.approx(0.304, rel=0.01)
    assert "force sign ambiguous" in row["warnings"]


def test_a_compression_positive_load_cell_is_still_flipped_without_a_word():
    t, x, F = vessel_strip()
    F = -np.where(x < 2.0, 0.304 * (x / 2.0) ** 2, 0.01)  # tension recorded negative
    force, _, notes = apply_sign(F, x)
    assert force.max() == pytest.approx(-F.min(), rel=1e-12)
    assert not any("ambiguous" in n for n in notes)


# --- an ambiguous record says so, naming the candidates and the sheet column ----------
def test_a_hold_that_relaxes_nearly_to_zero_is_ambiguous_and_says_how_to_settle_it(tmp_path):
    """SYNTHETIC ramp-hold relaxing to 6 % of its peak: relaxation (it never unloads) but
    close to a rupture; the warning names both and the sheet's protocol column."""
    t = np.concatenate([np.arange(0, 2.0, 0.02), 2.0 + np.geomspace(0.02, 600, 2000)])
    x = np.where(t < 2.0, 2.0 * t, 4.0)
    F = np.where(t < 2.0, 5.0 * t, 10.0 * (0.06 + 0.94 * np.exp(-np.clip(t - 2, 0, None) / 60)))
    F = F + np.random.default_rng(7).normal(0, 0.005, len(t))
    p = detect_protocol(t, x, F)
    assert p.name == "relaxation" and p.candidates == ("relaxation", "failure")
    st = _study(tmp_path, {"R": (t, x, F)})
    warn = "; ".join(st.specimens[0].curve.notes)
    assert "protocol ambiguous: relaxation or failure" in warn
    assert "sheet's protocol column" in warn
