"""The fronts report: test-set fronts beside the classical controller and the limit.

Expected values are hand calculations on hand-made fronts.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from mobo_helpers import make_study

from mobo.fronts_report import (
    Front,
    FrontsError,
    add_raises_hv,
    error_at_power,
    fronts_report,
    load_front,
    table_normalizations,
)
from mobo.metrics import Normalization
from records import (
    BaselineFront,
    BaselinePoint,
    ScoredOn,
    read_result,
    set_objectives,
    write_baseline,
    write_result,
)

SHA = "ab" * 32
PLANT = ScoredOn(fmu_sha256=SHA, variable_map_sha256=SHA, power_definition="step_mean")


def test_error_at_power_interpolates_on_the_front():
    f = np.array([[5.0, 1.0], [3.0, 2.0], [2.0, 4.0], [6.0, 3.0]])  # (6, 3) is dominated
    assert error_at_power(f, 1.0) == 5.0
    assert error_at_power(f, 1.5) == pytest.approx(4.0)
    assert error_at_power(f, 3.0) == pytest.approx(2.5)  # between (3, 2) and (2, 4)
    assert error_at_power(f, 0.5) is None  # every point draws more
    assert error_at_power(f, 6.0) == 2.0  # the least error of the front


def test_adding_a_front_raises_hv_by_what_it_adds():
    norm = Normalization((0.0, 0.0), (10.0, 10.0), "test")  # reference (11, 11)
    a = np.array([[5.0, 5.0]])  # HV 6 * 6 = 36 of 100
    assert add_raises_hv(a, np.array([[6.0, 6.0]]), norm) == pytest.approx(0.0)
    # with (2, 8): 3 * 3 + 6 * 6 = 45 of 100
    assert add_raises_hv(a, np.array([[2.0, 8.0]]), norm) == pytest.approx(0.09)


def test_three_normalizations():
    rl = Front("g", "grid", "rl", np.array([[4.0, 2.0], [3.0, 5.0]]), 10, 1, PLANT, "test-v1")
    lim = Front("l", "limit", "open_loop", np.array([[1.0, 1.0]]), 5, 5, PLANT, "test-v1")
    n = table_normalizations([rl, lim])
    assert n["paper"].raw_reference == pytest.approx((22.0, 105.6))
    assert (n["rl"].ideal, n["rl"].nadir) == ((3.0, 2.0), (4.0, 5.0))
    assert (n["union"].ideal, n["union"].nadir) == ((1.0, 1.0), (1.0 + 1.0, 1.0 + 1.0))


def _baseline(path, name, kind, pairs, fmu=SHA):
    points = [
        BaselinePoint(
            label=f"p{k}",
            params={"k": k},
            test=set_objectives("test-v1", "c" * 64, [(e, p)], 800),
        )
        for k, (e, p) in enumerate(pairs)
    ]
    rec = BaselineFront(
        name=name,
        kind=kind,
        title=name.upper(),
        causal=kind != "open_loop",
        scored_on=PLANT.model_copy(update={"fmu_sha256": fmu}),
        points=points,
        selection_env_steps=1000,
        test_env_steps=800 * len(pairs),
        seconds=1.0,
    )
    return write_baseline(path / f"{name}.json", rec)


def _test_study(tmp_path, pairs_val, pairs_test):
    study = make_study(
        tmp_path / "grid",
        "grid",
        [(a, "grid", v) for a, v in zip((0.0, 0.5, 1.0), pairs_val, strict=True)],
    )
    for rec, t in zip(study.records(), pairs_test, strict=True):
        res = read_result(rec.path)
        test = set_objectives("test-v1", "c" * 64, [t, t], 1600)
        res = res.model_copy(
            update={
                "test": test,
                "scored_on": PLANT,
                "training_steps": 1000,
                "evaluation_steps": 2400,
            }
        )
        write_result(rec.path, res)
    return study.path


def test_a_report_of_a_study_a_pid_and_the_limit(tmp_path):
    study = _test_study(
        tmp_path, [(3.0, 9.0), (5.0, 3.0), (20.0, 0.0)], [(2.0, 8.0), (4.0, 4.0), (18.0, 0.5)]
    )
    pid = _baseline(tmp_path, "pid", "pid", [(3.0, 6.0), (6.0, 2.0)])
    lim = _baseline(tmp_path, "limit", "open_loop", [(0.5, 8.0), (1.0, 2.0), (5.0, 0.2)])
    front = load_front(study)
    assert front.points.tolist() == [[2.0, 8.0], [4.0, 4.0], [18.0, 0.5]]  # test, not validation
    assert front.env_steps == 3 * (1000 + 2400) and front.eval_steps == 3 * 2400
    md, path = fronts_report([study, pid, lim], tmp_path / "out")
    data = json.loads((tmp_path / "out" / "fronts.json").read_text())
    rows = {r["name"]: r for r in data["fronts"]}
    # the study at 6 W: between (4, 4) and (2, 8): 3 deg; the limit at 1 W: between (5, .2)
    # and (1, 2): 5 - 4 * 0.8 / 1.8
    assert rows["grid"]["error_at_power_deg"]["6"] == pytest.approx(3.0)
    assert rows["limit"]["error_at_power_deg"]["1"] == pytest.approx(5 - 4 * 0.8 / 1.8)
    assert rows["limit"]["limit_share"]["union"] == pytest.approx(1.0)
    assert 0 < rows["grid"]["limit_share"]["union"] < 1
    assert set(rows["grid"]["classical_raises_hv"]["pid"]) == {"paper", "rl", "union"}
    assert "Against the classical controller" in md and (tmp_path / "out" / "fronts.png").is_file()


def test_fronts_of_other_plants_are_refused_unless_mixed(tmp_path):
    a = _baseline(tmp_path, "a", "pid", [(3.0, 6.0)])
    b = _baseline(tmp_path, "b", "pid", [(3.0, 6.0)], fmu="cd" * 32)
    with pytest.raises(FrontsError, match="another plant.*--mix"):
        fronts_report([a, b], tmp_path / "out")
    md, _ = fronts_report([a, b], tmp_path / "out", mix=True)
    assert "FMU abababab" in md and "FMU cdcdcdcd" in md


def test_a_study_scored_before_the_test_set_is_refused(tmp_path):
    study = make_study(tmp_path / "old", "grid", [(0.0, "grid", (3.0, 9.0))])
    with pytest.raises(FrontsError, match="no test-set objectives"):
        load_front(study.path)


def test_compare_reports_two_studies_beside_baseline_fronts(tmp_path):
    """``mobo compare A B --baselines ...``: Table 1 and the fronts section in one report;
    a study scored on validation only is refused with one line and no report."""
    import shutil

    from mobo.cli import main

    grid = _test_study(
        tmp_path, [(3.0, 9.0), (5.0, 3.0), (20.0, 0.0)], [(2.0, 8.0), (4.0, 4.0), (18.0, 0.5)]
    )
    other = tmp_path / "other"
    shutil.copytree(grid, other)
    pid = _baseline(tmp_path, "pid", "pid", [(3.0, 6.0), (6.0, 2.0)])
    lim = _baseline(tmp_path, "limit", "open_loop", [(0.5, 8.0), (1.0, 2.0), (5.0, 0.2)])
    out = tmp_path / "report"
    args = ["compare", str(grid), str(other), "--out", str(out), "--baselines", str(pid), str(lim)]
    assert main(args) == 0
    md = (out / "report.md").read_text()
    assert "## Table 1" in md and "## Beside the classical controllers" in md
    assert (
        "| PID |" in md
        and "](fronts/fronts.png)" in md
        and (out / "fronts" / "fronts.png").is_file()
    )
    old = make_study(tmp_path / "old", "grid", [(0.0, "grid", (3.0, 9.0))]).path
    assert (
        main(
            ["compare", str(old), str(grid), "--out", str(tmp_path / "r2"), "--baselines", str(pid)]
        )
        == 1
    )
    assert not (tmp_path / "r2" / "report.md").exists()


def test_compare_refuses_studies_of_other_plants_unless_mixed(tmp_path):
    """Two studies whose trials were scored on different FMUs: one line, no report; with
    ``--mix`` the report names each study's plant."""
    import shutil

    from mobo.cli import main

    grid = _test_study(tmp_path, [(3.0, 9.0), (5.0, 3.0), (20.0, 0.0)], [(2.0, 8.0)] * 3)
    other = tmp_path / "other"
    shutil.copytree(grid, other)
    for res_path in (other / "trials").glob("*/result.json"):
        res = read_result(res_path.parent)
        plant = res.scored_on.model_copy(update={"fmu_sha256": "cd" * 32})
        write_result(res_path.parent, res.model_copy(update={"scored_on": plant}))
    out = tmp_path / "r"
    assert main(["compare", str(grid), str(other), "--out", str(out)]) == 1
    assert not (out / "report.md").exists()
    assert main(["compare", str(grid), str(other), "--out", str(out), "--mix"]) == 0
    md = (out / "report.md").read_text()
    assert "**Different plants** (--mix)" in md and "FMU cdcdcdcdcd" in md and "FMU abababab" in md
