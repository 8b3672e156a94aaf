"""Reports and status with actuator metrics, constraints and three objectives (fake-trial sweeps)."""

from __future__ import annotations

import csv
import sys

import numpy as np
import pytest
from mobo_helpers import FAKE_TRIAL

from mobo import projections
from mobo.config import StudyConfig
from mobo.report import compare, load_study_data, status_text
from mobo.sweep import run_sweep

THREE = ("tracking_error_deg", "power_w", "voltage_tv_v_per_s")
CONSTRAINT = "current_peak_a <= 1.6"


def fake_metrics(wt, we, ww):
    """The fake trial's metrics at weights (w_t, w_e, w_w), restated from its docstring."""
    return {
        "tracking_error_deg": 2 + 16 * (we + ww) ** 2,
        "power_w": 3 + 60 * (wt + ww) ** 2,
        "voltage_tv_v_per_s": 5 + 100 * (wt + we) ** 2,
        "saturation_share": 0.6 * wt**2,
        "current_rms_a": 0.2 + 0.8 * wt,
        "current_peak_a": 0.5 + 1.5 * wt,
        "current_limit_s": 8 * max(0.0, wt - 0.9),
        "max_abs_pitch_deg": 30 + 10 * wt,
    }


def _config(tmp, strategy, budget, objectives=None, **fake):
    fmu = tmp / "dummy.fmu"
    fmu.write_bytes(b"x")
    extra = (
        {"objectives": objectives, "reference_point": (22.0, 105.6, 528.0)} if objectives else {}
    )
    return StudyConfig(
        strategy=strategy,
        budget=budget,
        trial_command=(sys.executable, str(FAKE_TRIAL), "{trial_dir}"),
        fmu=str(fmu),
        train={"fake": fake},
        constraints=(CONSTRAINT,),
        **({"reference_point": (22.0, 105.6)} | extra),
    )


@pytest.fixture(scope="module")
def two(tmp_path_factory):
    """Two objectives, the constraint; the grid's trial 0001 has no actuator metrics."""
    tmp = tmp_path_factory.mktemp("two")
    run_sweep(tmp / "grid", _config(tmp, "grid", 5, no_actuator_ids=["0001"]), out=None)
    run_sweep(tmp / "ols", _config(tmp, "ols", 5), out=None)
    compare(tmp / "grid", tmp / "ols", tmp / "report")
    return tmp


@pytest.fixture(scope="module")
def three(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("three")
    run_sweep(tmp / "grid", _config(tmp, "grid", 10, THREE), out=None)
    run_sweep(tmp / "extremes", _config(tmp, "extremes", 6, THREE), out=None)
    compare(tmp / "grid", tmp / "extremes", tmp / "report")
    return tmp


def test_report_lists_each_policy_with_its_actuator_metrics(two):
    md = (two / "report" / "report.md").read_text()
    assert "## Policies: objectives and what they ask of the actuator" in md
    head = (
        "| trial | alpha | generator | tracking_error_deg [deg] | power_w [W] | TV(u) [V/s] | saturated "
        "| I rms [A] | I peak [A] | at i_max [s] | max abs pitch [deg] | front | feasible |"
    )
    assert md.count(head) == 2  # one table per study
    # grid alpha 0.25: w_t = 0.75: TV 5 + 100 = 105, saturation 0.6 * 0.5625, I rms 0.8, peak 1.625
    m = fake_metrics(0.75, 0.25, 0.0)
    assert (
        f"| 0001 | 0.250 | grid | {m['tracking_error_deg']:.3f} | {m['power_w']:.3f} | — | — | — | — "
        "| — | — |  | **no: current_peak_a missing** |"
    ) in md
    m = fake_metrics(0.5, 0.5, 0.0)
    assert (
        f"| 0002 | 0.500 | grid | 6.000 | 18.000 | 105.0 | {m['saturation_share']:.3f} | 0.60 | 1.25 "
        "| 0.00 | 35.0 | yes | yes |"
    ) in md
    # alpha 0: the peak current 2 A violates the constraint: marked, and on no front
    assert (
        "| 0000 | 0.000 | grid | 2.000 | 63.000 | 105.0 | 0.600 | 1.00 | 2.00 | 0.80 | 40.0 |  | "
        "**no: current_peak_a = 2 (needs <= 1.6)** |" in md
    )
    assert "Infeasible trials of Grid (grid):" in md
    assert "- trial 0000 (alpha 0.000): current_peak_a = 2 (needs <= 1.6)" in md
    assert "- trial 0001 (alpha 0.250): current_peak_a missing" in md
    assert (
        "Constraints (a trial violating one, or lacking its metric, is infeasible and on no front): "
        "`current_peak_a <= 1.6`." in md
    )
    fronts = md.split("## Pareto fronts")[1].split("## Policies")[0]
    assert "alpha=0.000" not in fronts.split("**Grid (grid)**")[1].split("\n")[0]


def test_infeasible_trials_are_on_no_front_and_out_of_the_hypervolume(two):
    from pymoo.indicators.hv import HV

    data = load_study_data(two / "grid")
    feasible = [r for r in data.records if r.feasible]
    assert [r.trial_id for r in feasible] == ["0002", "0003", "0004"]
    expected = HV(ref_point=np.array([22.0, 105.6]))(np.array([r.objectives for r in feasible]))
    assert data.final.hypervolume == pytest.approx(float(expected))
    assert all(r.feasible for r in data.front_records)


def test_summary_csv_has_weights_actuator_metrics_and_feasibility(two):
    rows = [r for r in csv.DictReader(open(two / "report" / "summary.csv")) if r["study"] == "grid"]
    assert [r["feasible"] for r in rows] == ["False", "False", "True", "True", "True"]
    assert rows[0]["violations"] == "current_peak_a = 2 (needs <= 1.6)"
    assert rows[1]["current_peak_a"] == "" and rows[1]["violations"] == "current_peak_a missing"
    m = fake_metrics(0.25, 0.75, 0.0)
    for name in (
        "voltage_tv_v_per_s",
        "saturation_share",
        "current_rms_a",
        "current_peak_a",
        "current_limit_s",
        "max_abs_pitch_deg",
    ):
        assert float(rows[3][name]) == pytest.approx(m[name]), name
    assert (float(rows[3]["w_tracking"]), float(rows[3]["w_energy"]), float(rows[3]["w_wear"])) == (
        0.25,
        0.75,
        0.0,
    )
    # the study's own summary.csv, written by the sweep, has the same columns
    own = list(csv.DictReader(open(two / "grid" / "summary.csv")))
    assert [r["feasible"] for r in own] == ["False", "False", "True", "True", "True"]


def test_status_shows_actuator_metrics_and_marks_infeasible_trials(two):
    text = status_text(two / "grid")
    lines = {line.split()[0]: line for line in text.splitlines() if line.startswith("  0")}
    assert "TV 105.0, sat 0.600, Irms 1.00, Ipk 2.00, t@imax 0.80, |pitch| 40.0" in lines["0000"]
    assert lines["0000"].endswith("INFEASIBLE (current_peak_a = 2 (needs <= 1.6))")
    assert lines["0001"].endswith("INFEASIBLE (current_peak_a missing)")
    assert "INFEASIBLE" not in lines["0002"]
    assert "constraints: current_peak_a <= 1.6" in text
    assert "infeasible: 2 of 5 completed" in text


def test_three_objective_report_lists_every_objective(three):
    from pymoo.indicators.hv import HV

    out = three / "report"
    md = (out / "report.md").read_text()
    assert "f3 = voltage_tv_v_per_s [V/s], total variation of the voltage" in md
    assert "r = (22.000 deg, 105.600 W, 528.000 V/s)" in md
    assert "Hypervolume [deg W V/s]" in md
    for name in ("front_pairs.png", "front_3d.png", "hv_progression.png", "spread_progression.png"):
        assert (out / name).stat().st_size > 1000, name
    assert not (out / "front.png").exists() and not (out / "alpha_objectives.png").exists()
    head = "| trial | weights | generator | tracking_error_deg [deg] | power_w [W] | voltage_tv_v_per_s [V/s] | saturated |"
    assert head in md  # the TV is an objective here: not repeated among the actuator columns
    # the grid's HV over its feasible trials, by pymoo on the fake metrics of the lattice points
    data = load_study_data(three / "grid")
    pts = [
        tuple(fake_metrics(*r.weights)[n] for n in THREE)
        for r in data.records
        if fake_metrics(*r.weights)["current_peak_a"] <= 1.6
    ]
    expected = float(HV(ref_point=np.array([22.0, 105.6, 528.0]))(np.array(pts)))
    assert data.final.hypervolume == pytest.approx(expected)
    assert "w=(0.000, 0.000, 1.000) -> (18.000 deg, 63.000 W, 5.000 V/s)" in md


def test_status_of_a_three_objective_study(three):
    text = status_text(three / "extremes")
    assert "objectives: tracking_error_deg, power_w, voltage_tv_v_per_s" in text
    line = next(x for x in text.splitlines() if x.startswith("  0002"))
    assert "w=(0.000, 0.000, 1.000)" in line and "18.000 deg" in line and "5.000 V/s" in line


def test_pairwise_projections_show_every_pair_and_mark_infeasible_points(three):
    data = load_study_data(three / "grid")
    fig, axes = projections.front_pairs_figure([data], THREE)
    assert len(axes) == 3
    labels = [(ax.get_xlabel(), ax.get_ylabel()) for ax in axes]
    assert labels == [
        ("tracking_error_deg [deg]", "power_w [W]"),
        ("tracking_error_deg [deg]", "voltage_tv_v_per_s [V/s]"),
        ("power_w [W]", "voltage_tv_v_per_s [V/s]"),
    ]
    # first panel: all 10 points, the front, and the infeasible ones (peak current > 1.6 A)
    by_label = {c.get_label(): c for c in axes[1].collections}
    bad = [r for r in data.records if r.feasible is False]
    assert len(bad) == sum(fake_metrics(*r.weights)["current_peak_a"] > 1.6 for r in data.records)
    crosses = by_label[f"{data.label}: infeasible ({len(bad)})"].get_offsets()
    np.testing.assert_allclose(
        sorted(map(tuple, crosses)),
        sorted((r.objectives[0], r.objectives[2]) for r in bad),
    )
    allp = by_label[f"{data.label}: all trials (10)"].get_offsets()
    np.testing.assert_allclose(allp, data.points[:, [0, 2]])


def test_a_3d_scatter_needs_three_objectives(tmp_path, three):
    data = load_study_data(three / "grid")
    with pytest.raises(ValueError, match="needs 3 objectives"):
        projections.plot_front_3d([data], THREE[:2], tmp_path / "x.png")
    p = projections.plot_front_3d([data], THREE, tmp_path / "f.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_projections_zoom_to_the_fronts_and_count_the_trials_beyond(tmp_path):
    from types import SimpleNamespace

    front = np.array([[3.0, 6.0, 9.0], [5.0, 3.0, 4.5], [20.0, 0.0, 0.0]])
    spinning = np.array([[150000.0, 38.0, 0.3]])  # a beam that spins: infeasible, far away
    data = SimpleNamespace(
        strategy="grid",
        label="Grid",
        points=np.vstack([front, spinning]),
        feasible_points=front,
        infeasible_points=spinning,
    )
    # the limits span the front with 6 % of its range on each side (mobo.plots._limits)
    box = projections.zoom_box([data])
    assert box == [
        pytest.approx((3.0 - 0.06 * 17, 20.0 + 0.06 * 17)),
        pytest.approx((-0.06 * 6, 6.0 + 0.06 * 6)),
        pytest.approx((-0.06 * 9, 9.0 + 0.06 * 9)),
    ]
    fig, axes = projections.front_pairs_figure([data], THREE)
    assert axes[0].get_xlim() == pytest.approx(box[0]) and axes[0].get_ylim() == pytest.approx(
        box[1]
    )
    notes = [t.get_text() for ax in axes for t in ax.texts]
    assert notes == ["1 trial(s) beyond the axes"] * 3
    # without any feasible front the axes span every sampled point
    none = SimpleNamespace(**{**vars(data), "feasible_points": np.empty((0, 3))})
    assert projections.zoom_box([none])[0] == pytest.approx(
        (3.0 - 0.06 * 149997.0, 150000.0 + 0.06 * 149997.0)
    )
    p = projections.plot_front_3d([data], THREE, tmp_path / "f.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
