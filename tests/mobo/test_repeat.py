"""The repeated study, in replay mode on small synthetic tables and in real mode with the fake trial."""

from __future__ import annotations

import csv
import statistics
import sys
from pathlib import Path

import numpy as np
import pytest

from mobo.cli import main
from mobo.config import StudyConfig
from mobo.repeat import run_repeat
from mobo.replay import ReplayTable
from mobo.study import Study
from records import Objectives, TrialResult

pymoo_hv = pytest.importorskip("pymoo.indicators.hv")

FAKE = Path(__file__).with_name("fake_trial.py")
REF = (20.0, 70.0)


def row(alpha: float, seed: int, e: float, p: float) -> TrialResult:
    return TrialResult(
        trial_id=f"{seed:04d}",
        status="completed",
        alpha=alpha,
        seed=seed,
        objectives=Objectives(tracking_error_deg=e, power_w=p),
    )


def _config(tmp_path: Path, **kw) -> StudyConfig:
    plant = tmp_path / "plant.fmu"
    plant.write_bytes(b"stand-in")
    base = dict(
        budget=3,
        n_sobol=3,
        reference_point=REF,
        fmu=str(plant),
        trial_command=(sys.executable, str(FAKE), "{trial_dir}"),
    )
    return StudyConfig(**{**base, **kw})


def _objectives(study: Path) -> list[tuple[float, float]]:
    return [r.objectives for r in Study.load(study).records()]


def _pymoo(points) -> float:
    return float(pymoo_hv.HV(ref_point=np.array(REF))(np.array(points))) if points else 0.0


def test_one_alpha_table_gives_values_known_by_hand(tmp_path):
    """Every alpha maps to the table's only record (6, 18): each front is that one point, so
    HV = (20 - 6) (70 - 18) = 728, spacing undefined, maximum spread 0, and MOBO reaches the
    grid's HV at its first trial; the spread over repeats is 0."""
    t = ReplayTable((row(0.5, 0, 6.0, 18.0),), ("seed0",), REF, path=tmp_path / "t.json")
    res = run_repeat(tmp_path / "rep", _config(tmp_path), 3, replay=t)
    assert res.mode == "replay" and len(res.runs) == 6
    for r in res.runs:
        assert (r.hypervolume, r.maximum_spread, r.n_front, r.n_completed) == (728.0, 0.0, 1, 3)
        assert np.isnan(r.spacing)
    assert [r.seed for r in res.runs] == [0, 0, 1, 1, 2, 2]
    assert [r.trials_to_grid_hv for r in res.runs if r.strategy == "mobo"] == [1, 1, 1]
    s = {(x["strategy"], x["metric"]): x for x in res.summary}
    assert (s["grid", "hypervolume"]["mean"], s["grid", "hypervolume"]["std"]) == (728.0, 0.0)
    assert s["mobo", "spacing"]["n"] == 0 and np.isnan(s["mobo", "spacing"]["mean"])
    assert s["mobo", "trials_to_grid_hv"]["mean"] == 1.0 and ("grid", "trials_to_grid_hv") not in s
    text = res.report.read_text()
    assert "**Mode: replay.**" in text and "No policy was trained" in text and str(t.path) in text
    with open(res.runs_csv) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6 and {r["mode"] for r in rows} == {"replay"}


def test_replay_repeat_with_bo_matches_pymoo_and_statistics(tmp_path):
    """alpha 0, .5, 1 with two seeds at .5: (6, 18) or (8, 20). A grid of 3 has HV 786 or 676 (by hand:
    4*7 + 12*52 + 2*67, 6*7 + 10*50 + 2*67) depending on the draw; MOBO (2 Sobol + 1 qLogNEHVI trial)
    is checked against pymoo's HV, and the summary against the statistics module."""
    t = ReplayTable(
        (
            row(0.0, 0, 2.0, 63.0),
            row(0.5, 0, 6.0, 18.0),
            row(0.5, 1, 8.0, 20.0),
            row(1.0, 0, 18.0, 3.0),
        ),
        ("d",) * 4,
        REF,
        path=tmp_path / "t.json",
    )
    res = run_repeat(tmp_path / "rep", _config(tmp_path, n_sobol=2), 2, replay=t)
    for r in res.runs:
        study = tmp_path / "rep" / r.study
        objs = _objectives(study)
        assert r.hypervolume == pytest.approx(_pymoo(objs), rel=1e-12)
        if r.strategy == "grid":
            drawn = Study.load(study).records()[1].result.extra["replay"]["seed"]
            assert r.hypervolume == {0: 786.0, 1: 676.0}[drawn]
        else:
            hvs = [_pymoo(objs[: k + 1]) for k in range(3)]
            reach = next((k + 1 for k, h in enumerate(hvs) if h >= r.grid_hv * (1 - 1e-9)), None)
            assert r.trials_to_grid_hv == reach
            assert r.grid_hv == next(
                g.hypervolume for g in res.runs if g.strategy == "grid" and g.seed == r.seed
            )
            gens = [rec.generator for rec in Study.load(study).records()]
            assert gens == ["Sobol", "Sobol", "BoTorch"]
    s = {(x["strategy"], x["metric"]): x for x in res.summary}
    for strategy in ("grid", "mobo"):
        hv = [r.hypervolume for r in res.runs if r.strategy == strategy]
        assert s[strategy, "hypervolume"]["mean"] == pytest.approx(statistics.mean(hv))
        assert s[strategy, "hypervolume"]["std"] == pytest.approx(statistics.stdev(hv))
        assert (s[strategy, "hypervolume"]["min"], s[strategy, "hypervolume"]["max"]) == (
            min(hv),
            max(hv),
        )


def test_real_repeat_with_the_fake_trial_through_the_cli(tmp_path):
    """Real mode: every trial runs the trial command. The fake's objectives do not depend on the
    seed, so every grid sweep of (0, .5, 1) has HV 786 (by hand, see above)."""
    cfg = tmp_path / "study.toml"
    (tmp_path / "plant.fmu").write_bytes(b"stand-in")
    cfg.write_text(
        f'budget = 3\nn_sobol = 3\nreference_point = [20.0, 70.0]\nfmu = "{tmp_path / "plant.fmu"}"\n'
        f'trial_command = ["{sys.executable}", "{FAKE}", "{{trial_dir}}"]\n'
    )
    assert (
        main(
            [
                "repeat",
                "--repeats",
                "2",
                "--root",
                str(tmp_path / "rep"),
                "--config",
                str(cfg),
                "--quiet",
            ]
        )
        == 0
    )
    with open(tmp_path / "rep" / "repeat_runs.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["strategy"], r["seed"], r["mode"]) for r in rows] == [
        ("grid", "0", "real"),
        ("mobo", "0", "real"),
        ("grid", "1", "real"),
        ("mobo", "1", "real"),
    ]
    assert [float(r["hypervolume"]) for r in rows if r["strategy"] == "grid"] == [786.0, 786.0]
    for r in rows:
        if r["strategy"] == "mobo":
            assert float(r["hypervolume"]) == pytest.approx(
                _pymoo(_objectives(tmp_path / "rep" / r["study"]))
            )
    text = (tmp_path / "rep" / "repeat_report.md").read_text()
    assert (
        "**Mode: real.**" in text
        and "trained for these figures" in text
        and "local process pool" in text
    )


def test_repeat_cli_replay_and_bad_table(tmp_path, capsys):
    t = ReplayTable((row(0.5, 0, 6.0, 18.0),), ("seed0",), REF)
    t.save(tmp_path / "t.json")
    (tmp_path / "plant.fmu").write_bytes(b"stand-in")
    cfg = tmp_path / "study.toml"
    cfg.write_text(f'budget = 2\nn_sobol = 2\nfmu = "{tmp_path / "plant.fmu"}"\n')
    argv = [
        "repeat",
        "--replay",
        str(tmp_path / "t.json"),
        "-R",
        "1",
        "--root",
        str(tmp_path / "r"),
        "--config",
        str(cfg),
        "--quiet",
    ]
    assert main(argv) == 0
    assert "Mode: replay" in capsys.readouterr().out
    assert main(["repeat", "--replay", str(tmp_path / "nope.json"), "--quiet"]) == 1
    assert "nope.json: file not found" in capsys.readouterr().err
    (tmp_path / "t2.json").write_text((tmp_path / "t.json").read_text().replace("18.0", "19.0"))
    argv2 = [a if a != str(tmp_path / "t.json") else str(tmp_path / "t2.json") for a in argv]
    assert main(argv2) == 1  # another table into the same root: refused
    assert "holds a repeated study in replay mode" in capsys.readouterr().err
    assert (
        main(["repeat", "-R", "1", "--root", str(tmp_path / "r"), "--config", str(cfg), "--quiet"])
        == 1
    )  # real
    assert "not real" in capsys.readouterr().err
    with pytest.raises(ValueError, match="repeats"):
        run_repeat(tmp_path / "x", _config(tmp_path), 0, replay=t)
