"""The comparison report: Table 1 against pymoo / hand values, figures, summary.csv, refusals."""

from __future__ import annotations

import csv
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from mobo_helpers import make_study

from mobo.errors import StudyError
from mobo.report import compare, read_trace_csv, status_text

REF = (22.0, 105.6)
GRID = [
    (0.0, "grid", (2.0, 63.0)),
    (0.25, "grid", (3.0, 36.75)),
    (0.5, "grid", "failed"),
    (0.75, "grid", (11.0, 6.75)),
    (1.0, "grid", (18.0, 3.0)),
]
MOBO = [
    (0.1, "Sobol", (2.16, 51.6)),
    (0.3, "Sobol", (3.44, 32.4)),
    (0.5, "BoTorch", (6.0, 18.0)),
    (0.3, "BoTorch", (3.44, 32.4)),
    (0.9, "BoTorch", (14.96, 3.6)),
]


def _hv(points):
    from pymoo.indicators.hv import HV

    return float(HV(ref_point=np.array(REF))(np.array(points, dtype=float)))


@pytest.fixture
def studies(tmp_path):
    make_study(tmp_path / "grid", "grid", GRID, REF)
    make_study(tmp_path / "mobo", "mobo", MOBO, REF)
    trace = tmp_path / "grid" / "trials" / "0000" / "validation_trace.csv"
    trace.write_text(
        "time_s,theta_deg,theta_ref_deg,u_v,power_w\n0.1,0.0,10.0,5.0,2.0\n0.2,1.0,10.0,6.0,3.0\n"
    )
    return tmp_path


def test_table_1_and_sample_efficiency(studies):
    md = compare(studies / "grid", studies / "mobo", studies / "report")
    g_hv = _hv([o for _, _, o in GRID if o != "failed"])
    m_hv = _hv([o for _, _, o in MOBO])
    row = next(line for line in md.splitlines() if line.startswith("| Hypervolume"))
    assert f"{g_hv:.2f}" in row and f"{m_hv:.2f}" in row and f"{m_hv - g_hv:+.2f}" in row
    # maximum spread by hand: grid ranges (16, 60), MOBO (12.8, 48)
    ms = next(line for line in md.splitlines() if line.startswith("| Maximum Spread"))
    assert f"{math.hypot(16, 60):.2f}" in ms and f"{math.hypot(12.8, 48):.2f}" in ms
    assert f"**{math.hypot(16, 60):.2f}**" in ms  # the better (larger) one in bold
    # the prefix of MOBO trials whose pymoo HV first reaches the grid's final HV
    prefix_hv = [_hv([o for _, _, o in MOBO[: k + 1]]) for k in range(len(MOBO))]
    k = next((i + 1 for i, h in enumerate(prefix_hv) if h >= g_hv - 1e-9), None)
    assert (f"after **{k}** trials" in md) if k else ("never" in md)
    if importlib.util.find_spec("twin.control") is not None:
        assert "PID (twin.control.PitchPID)" in md  # the classical reference point


def test_report_files_and_summary_csv(studies):
    out = studies / "report"
    compare(studies / "grid", studies / "mobo", out)
    for name in (
        "report.md",
        "front.png",
        "hv_progression.png",
        "spread_progression.png",
        "alpha_objectives.png",
        "validation_grid.png",
    ):
        assert (out / name).stat().st_size > 1000, name
    assert not (out / "validation_mobo.png").exists()  # no traces there: skipped, not an error
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert len(rows) == 10
    mobo_rows = [r for r in rows if r["study"] == "mobo"]
    assert [r["on_front"] for r in mobo_rows] == [
        "True",
        "True",
        "True",
        "False",
        "True",
    ]  # duplicate once
    assert [r["status"] for r in rows if r["study"] == "grid"][2] == "failed"
    assert float(mobo_rows[-1]["hv_after"]) == pytest.approx(_hv([o for _, _, o in MOBO]))


def test_different_reference_points_are_refused(tmp_path):
    make_study(tmp_path / "grid", "grid", GRID, REF)
    make_study(tmp_path / "mobo", "mobo", MOBO, (30.0, 105.6))
    with pytest.raises(StudyError, match="reference point"):
        compare(tmp_path / "grid", tmp_path / "mobo", tmp_path / "r")


def test_read_trace_both_namings(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("time,theta,theta_ref,u,power\n0.1,0.5,1.0,2.0,3.0\n")
    tr = read_trace_csv(p)
    assert tr["theta_deg"][0] == pytest.approx(math.degrees(0.5)) and tr["power_w"][0] == 3.0
    p.write_text("a,b\n1,2\n")
    assert read_trace_csv(p) is None


_TRACE = "time_s,theta_deg,theta_ref_deg,u_v,power_w\n" + "0.1,0.5,1.0,2.0,3.0\n" * 2000


def test_a_gzip_compressed_trace_reads_as_the_plain_one(tmp_path):
    import gzip

    (tmp_path / "t.csv").write_text(_TRACE)
    (tmp_path / "t.csv.gz").write_bytes(gzip.compress(_TRACE.encode()))
    plain, packed = read_trace_csv(tmp_path / "t.csv"), read_trace_csv(tmp_path / "t.csv.gz")
    assert plain.keys() == packed.keys() and len(packed["time_s"]) == 2000
    assert all(np.array_equal(plain[k], packed[k]) for k in plain)


def test_a_truncated_gzip_trace_is_one_error_naming_it(tmp_path):
    import gzip

    whole = gzip.compress(_TRACE.encode())
    p = tmp_path / "validation_trace.csv.gz"
    p.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(StudyError, match=r"validation_trace\.csv\.gz: truncated gzip file") as e:
        read_trace_csv(p)
    assert "\n" not in str(e.value) and "delete it" in str(e.value)
    p.write_bytes(b"\x1f\x8b" + b"junk" * 10)  # gzip magic, then junk
    with pytest.raises(StudyError, match="not a valid gzip file"):
        read_trace_csv(p)


def test_a_trace_that_is_not_utf8_is_named(tmp_path):
    p = tmp_path / "validation_trace.csv"
    p.write_bytes("time_s,theta_deg\n0.1,\xe9\n".encode("latin-1"))
    with pytest.raises(StudyError, match=r"validation_trace\.csv: not UTF-8 text"):
        read_trace_csv(p)


def test_compare_names_a_truncated_trace_in_one_line(studies):
    import gzip
    import subprocess
    import sys

    d = studies / "grid" / "trials" / "0000"
    (d / "validation_trace.csv").unlink()
    whole = gzip.compress(_TRACE.encode())
    (d / "validation_trace.csv.gz").write_bytes(whole[: len(whole) // 2])
    out = subprocess.run(
        [sys.executable, "-m", "mobo", "compare", str(studies / "grid"), str(studies / "mobo")]
        + ["--out", str(studies / "r")],
        cwd=Path(__file__).resolve().parents[2],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 1 and "Traceback" not in out.stderr
    (line,) = out.stderr.splitlines()
    assert "validation_trace.csv.gz: truncated gzip file" in line


def test_status_text(studies):
    text = status_text(studies / "mobo")
    assert "BoTorch" in text and f"HV {_hv([o for _, _, o in MOBO]):.3f}" in text


def _norm_hv(points, ideal, nadir):
    from pymoo.indicators.hv import HV

    Z = (np.array(points, dtype=float) - ideal) / (np.array(nadir) - ideal)
    return float(HV(ref_point=np.array([1.1, 1.1]))(Z))


def test_table_1_has_all_three_metrics_with_the_basis_said(studies):
    """Nothing declared: the pooled front of both studies normalizes. Grid and MOBO points pooled:
    ideal (2, 3), nadir (18, 63) (the grid's alpha 0 and 1). IGD+ and HV from pymoo."""
    from pymoo.indicators.igd_plus import IGDPlus

    from mobo.metrics import pareto_front

    md = compare(studies / "grid", studies / "mobo", studies / "report")
    g = [o for _, _, o in GRID if o != "failed"]
    m = [o for _, _, o in MOBO]
    ideal, nadir = np.array([2.0, 3.0]), np.array([18.0, 63.0])
    row = next(line for line in md.splitlines() if line.startswith("| Normalized hypervolume"))
    assert f"{_norm_hv(g, ideal, nadir):.4f}" in row and f"{_norm_hv(m, ideal, nadir):.4f}" in row
    front = (pareto_front(g + m) - ideal) / (nadir - ideal)
    igd = [float(IGDPlus(front)((np.array(x) - ideal) / (nadir - ideal))) for x in (g, m)]
    row = next(line for line in md.splitlines() if line.startswith("| IGD+"))
    assert f"{igd[0]:.4f}" in row and f"{igd[1]:.4f}" in row
    # the lowest-error grid point (2, 63) alone: (22 - 2) (105.6 - 63) = 852
    row = next(line for line in md.splitlines() if "share of it" in line)
    assert f"{852 / _hv(g):.3f}" in row
    assert "Nothing was declared" in md and "computed after they were seen" in md
    assert "normalized hypervolume" in md.split("## Sample efficiency")[1]


def test_declared_normalization_is_used_and_must_agree(tmp_path):
    decl = {"ideal_point": (1.0, 1.0), "nadir_point": (20.0, 70.0)}
    make_study(tmp_path / "grid", "grid", GRID, REF, **decl)
    make_study(tmp_path / "mobo", "mobo", MOBO, REF, **decl)
    md = compare(tmp_path / "grid", tmp_path / "mobo", tmp_path / "r")
    g = [o for _, _, o in GRID if o != "failed"]
    assert f"{_norm_hv(g, np.array([1.0, 1.0]), [20.0, 70.0]):.4f}" in md
    assert "Normalization (normalized HV, IGD+): config" in md and "Nothing was declared" not in md
    make_study(
        tmp_path / "other", "mobo", MOBO, REF, ideal_point=(0.0, 0.0), nadir_point=(20.0, 70.0)
    )
    with pytest.raises(StudyError, match="normalized metrics would not be comparable"):
        compare(tmp_path / "grid", tmp_path / "other", tmp_path / "r2")
    # A front given for the comparison normalizes both: its ideal (1, 3) and nadir (18, 70).
    front = tmp_path / "front.csv"
    front.write_text("tracking_error_deg,power_w\n1,70\n18,3\n5,30\n")
    md = compare(tmp_path / "grid", tmp_path / "other", tmp_path / "r3", reference_front=front)
    assert f"{_norm_hv(g, np.array([1.0, 3.0]), [18.0, 70.0]):.4f}" in md
    assert f"CSV {front}" in md


def test_compare_any_strategy_with_the_grid(tmp_path):
    make_study(tmp_path / "grid", "grid", GRID, REF)
    make_study(tmp_path / "ols", "ols", [(a, "corner", o) for a, _, o in MOBO], REF)
    md = compare(tmp_path / "grid", tmp_path / "ols", tmp_path / "r")
    assert "| Metric | Grid Search | ols | Difference |" in md and "vs ols" in md


def test_status_shows_the_three_metrics(studies):
    text = status_text(studies / "grid")
    g = [o for _, _, o in GRID if o != "failed"]
    # its own front normalizes: ideal (2, 3), nadir (18, 63)
    assert f"normalized HV {_norm_hv(g, np.array([2.0, 3.0]), [18.0, 63.0]):.4f}" in text
    assert "IGD+ 0.0000" in text and f"{100 * 852 / _hv(g):.1f} %" in text
    assert "Nothing was declared" in text
