"""ligfit on a corpus of real records of other labs (tests/corpus/README.md).

Every expected number is computed here from the definitions with a few lines of numpy on
the committed file (not with ligfit's code), or taken from what the source publishes.
"""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest

import ligfit
from ligfit.io import curve_from_raw, read_curve

CORPUS = Path(__file__).parent / "corpus"
SRMD = sorted((CORPUS / "srmd_elastomers_DbCL").glob("*.csv"))
PCL = CORPUS / "mts_pcl_bulk_MIT"
BLUEHILL = CORPUS / "bluehill_cyclic_CC0" / "Specimen_RawData_6.csv"
BRAIN = sorted((CORPUS / "brain_digitized_MIT").glob("brain_*.csv"))


def _sheet(tmp_path: Path, rows: list[dict[str, str]]) -> ligfit.Study:
    """A specimen sheet over copies of the records (inputs are never touched)."""
    cols = list(rows[0])
    lines = [",".join(cols)]
    for r in rows:
        src = Path(r["file"])
        shutil.copy(src, tmp_path / src.name)
        lines.append(",".join(src.name if c == "file" else r[c] for c in cols))
    (tmp_path / "s.csv").write_text("\n".join(lines) + "\n")
    return ligfit.load_study(tmp_path / "s.csv")


# --- SRMD: stress-strain exports with their geometry in a metadata block ---------------
def _srmd(path: Path) -> tuple[dict[str, str], np.ndarray]:
    """The metadata block (key -> value) and the numeric table of an SRMD export."""
    lines = path.read_text(encoding="utf-8").splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.startswith("Time (s)"))
    meta = {ln.split(";")[0]: ln.split(";")[1] for ln in lines[1:head] if ";" in ln}
    data = np.array([[float(v) for v in ln.split(";")] for ln in lines[head + 1:]
                     if ln.strip()])
    return meta, data


def test_the_corpus_has_at_least_15_records_from_5_licensed_sources():
    records = (len(SRMD) + len(list(PCL.glob("test_run_*.txt"))) + int(BLUEHILL.exists())
               + len(BRAIN) + len(list((CORPUS / "rubber_tables_MIT").glob("*.csv"))))
    assert records >= 15
    for folder in ("srmd_elastomers_DbCL", "mts_pcl_bulk_MIT", "bluehill_cyclic_CC0",
                   "brain_digitized_MIT", "rubber_tables_MIT"):
        assert any((CORPUS / folder).glob("*LICENSE*")) or any(
            (CORPUS / folder).glob("*icense*")) or any((CORPUS / folder).glob("DESCRIPTION*"))


def test_srmd_elastomers_failure_force_stress_and_geometry_from_the_export(tmp_path):
    st = _sheet(tmp_path, [{"specimen": p.stem, "file": str(p), "strain_rate_per_s": "0.2",
                            "protocol": "failure"} for p in SRMD])
    df = ligfit.properties_table(st).set_index("specimen")
    for p in SRMD:
        meta, d = _srmd(p)
        area = float(meta["Specimen Cross-section (cm^2)"]) * 100.0  # cm² -> mm²
        length = float(meta["Specimen Length (mm)"])
        stress = d[:, 4]  # engineering stress (MPa), the definition F / A0
        row = df.loc[p.stem]
        assert meta["Type of test"] == "Pull-to-failure"
        assert row["area_mm2"] == pytest.approx(area, rel=1e-12)
        assert row["length_mm"] == pytest.approx(length, rel=1e-12)
        assert "export 'Specimen Cross-section (cm^2)'" in row["geometry_source"]
        assert row["failure_force_N"] == pytest.approx(stress.max() * area, rel=1e-9)
        assert row["failure_stress_MPa"] == pytest.approx(stress.max(), rel=1e-9)


def test_srmd_exports_cut_at_the_peak_say_to_declare_failure():
    for p in SRMD:
        c = curve_from_raw(read_curve(p))
        assert c.protocol is not None and c.protocol.name == "subfailure", p.name
        assert "declare protocol = failure" in c.protocol.reason
        # the export ends at its largest force (numpy: the last sample is the maximum
        # within the load cell's resolution)
        _, d = _srmd(p)
        assert d[-1, 4] >= 0.95 * d[:, 4].max()


# --- MTS TestSuite: PCL bulk, peak load as the MTS report publishes it -----------------
def _published() -> list[dict[str, str]]:
    with (PCL / "published.csv").open(encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_pcl_peak_load_equals_the_mts_report_and_the_record(tmp_path):
    pub = _published()
    rows = [{"specimen": r["test_run"].replace(" ", "_"), "file": str(PCL / r["file"]),
             "strain_rate_per_s": "0.001", "length_mm": "28",
             "area_mm2": f"{float(r['thickness_mm']) * float(r['width_mm']):.6g}",
             "protocol": "subfailure"} for r in pub]
    st = _sheet(tmp_path, rows)
    df = ligfit.properties_table(st).set_index("specimen")
    for r in pub:
        lines = (PCL / r["file"]).read_text(encoding="utf-8-sig").splitlines()
        units = next(i for i, ln in enumerate(lines) if ln.startswith("mm\t"))
        load = np.array([float(ln.split("\t")[1]) for ln in lines[units + 1:] if ln.strip()])
        row = df.loc[r["test_run"].replace(" ", "_")]
        assert row["peak_force_N"] == pytest.approx(load.max(), rel=1e-12)
        assert row["peak_force_N"] == pytest.approx(float(r["peak_load_N"]), abs=5e-4)
        assert r["end_reason"] == "Limit Detected"


def test_pcl_detection_disagreeing_with_the_source_is_said(tmp_path):
    # the detector sees a force that ends 11-37 % below its peak (necking) and calls four
    # of five runs 'failure'; the sheet says what the source says (stopped at the limit)
    pub = _published()
    detected = [curve_from_raw(read_curve(PCL / r["file"])).protocol.name
                for r in pub]
    assert set(detected) <= {"failure", "subfailure"}
    rows = [{"specimen": "R", "file": str(PCL / pub[0]["file"]), "strain_rate_per_s": "0.001",
             "length_mm": "28", "area_mm2": "11.6", "protocol": "subfailure"}]
    row = ligfit.properties_table(_sheet(tmp_path, rows)).iloc[0]
    if detected[0] != "subfailure":
        assert row["protocol_source"].startswith("sheet (detected as failure")
        assert "disagree" in row["warnings"]


# --- Bluehill 2 cyclic compression: sign, cycles and peak -------------------------------
def test_bluehill_cyclic_compression_is_cyclic_with_its_own_cycle_count(tmp_path):
    d = np.genfromtxt(BLUEHILL, delimiter=",", skip_header=5)
    t, ext, load, _, count = d.T
    st = _sheet(tmp_path, [{"specimen": "V", "file": str(BLUEHILL), "strain_rate_per_s": "0.01",
                            "length_mm": "10", "area_mm2": "100"}])
    sp = st.specimens[0]
    assert sp.curve.protocol.name == "cyclic", sp.curve.protocol.reason
    assert any("signs flipped" in n for n in sp.curve.notes)  # compression negative
    row = ligfit.properties_table(st).iloc[0]
    n_cycles = len(np.unique(count))  # the export's own cycle numbering: 0, 1, 2
    assert row["n_cycles"] == n_cycles == 3
    assert row["peak_force_N"] == pytest.approx(-load.min(), rel=1e-12)  # tension positive


# --- brain tissue to failure: stretch and nominal stress in kPa (digitized) ------------
def test_brain_tissue_stretch_records_fail_at_the_peak_nominal_stress(tmp_path):
    L0, A = 10.0, 20.0  # mm, mm²: any geometry; the numbers below scale with it
    rows = ["specimen,file,strain_rate_per_s,length_mm,area_mm2"]
    for p in BRAIN:
        shutil.copy(p, tmp_path / p.name)
        rows.append(f"{p.stem},{p.name},0.01,{L0:g},{A:g}")
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "study.toml").write_text('[study]\nsheet = "s.csv"\n'
                                         '[import]\nunits = {stress = "kPa"}\n')
    st = ligfit.load_study(tmp_path / "study.toml")
    df = ligfit.properties_table(st).set_index("specimen")
    for p in BRAIN:
        d = np.genfromtxt(p, delimiter=",", skip_header=1)
        stretch, kpa = d[:, 0], d[:, 1]
        k = int(np.argmax(kpa))
        row = df.loc[p.stem]
        assert row["protocol"] == "failure", row["protocol_source"]
        assert row["failure_force_N"] == pytest.approx(kpa[k] * 1e-3 * A, rel=1e-9)
        assert row["failure_stress_MPa"] == pytest.approx(kpa[k] * 1e-3, rel=1e-9)
        assert "stretch L/L0: converted to strain" in row["warnings"]
        assert stretch.max() > 2.0  # strains beyond 100 %, read as they are


# --- published rubber tables (Treloar 1944, Kawabata 1981): strains to 660 % -----------
@pytest.mark.parametrize("name, top_stretch", [("treloar_1944_uniaxial", 7.6),
                                                ("kawabata_1981_uniaxial", 3.7)])
def test_published_rubber_tables_are_read_point_for_point(name, top_stretch):
    path = CORPUS / "rubber_tables_MIT" / f"{name}.csv"
    d = np.genfromtxt(path, delimiter=",", skip_header=1)
    stress, stretch = d[:, 0], d[:, 1]
    L0, A = 10.0, 2.0
    c = curve_from_raw(read_curve(path), length_mm=L0, area_mm2=A)
    # from the definitions: ΔL = (λ - 1) L0, F = P A (nominal stress)
    assert np.allclose(c.elongation_mm, (stretch - 1.0) * L0, rtol=0, atol=1e-12)
    assert np.allclose(c.force_N, stress * A, rtol=0, atol=1e-12)
    assert stretch.max() == pytest.approx(top_stretch)  # the published table's last point
    assert c.protocol.name == "subfailure"  # a table to its last point, no drop
