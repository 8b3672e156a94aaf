"""The strategy benchmark, in replay mode on small synthetic tables and in real mode with the fake trial."""

from __future__ import annotations

import csv
import shutil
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
from scipy import stats  # noqa: E402

FAKE = Path(__file__).with_name("fake_trial.py")
REF = (20.0, 70.0)
COLUMNS = {
    "seed",
    "strategy",
    "trials",
    "hypervolume",
    "hypervolume_normalized",
    "igd_plus",
    "spacing",
    "maximum_spread",
    "env_steps",
    "trial_seconds",
    "final",
    "mode",
}


def row(alpha: float, seed: int, e: float, p: float, steps: int = 1000) -> TrialResult:
    return TrialResult(
        trial_id=f"{seed:04d}",
        status="completed",
        alpha=alpha,
        seed=seed,
        objectives=Objectives(tracking_error_deg=e, power_w=p),
        training_steps=steps,
        wall_seconds=10.0 + seed,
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


def _pymoo(points, ref=REF) -> float:
    return float(pymoo_hv.HV(ref_point=np.array(ref))(np.array(points))) if points else 0.0


def _csv(path: Path) -> list[dict[str, str]]:
    with open(path) as f:
        return list(csv.DictReader(f))


def test_one_alpha_table_gives_values_known_by_hand(tmp_path):
    """Every alpha maps to the table's only record (6, 18): each front is that one point, so
    HV = (20 - 6) (70 - 18) = 728, all of it the lowest-error point's; the table's front has no
    range, so it normalizes with unit ranges and the point sits at the ideal: normalized HV
    1.1^2 = 1.21, IGD+ 0; spacing undefined, maximum spread 0; every paired difference is 0."""
    t = ReplayTable((row(0.5, 0, 6.0, 18.0),), ("seed0",), REF, path=tmp_path / "t.json")
    res = run_repeat(tmp_path / "rep", _config(tmp_path), 3, replay=t)
    assert res.mode == "replay" and len(res.runs) == 6
    for r in res.runs:
        assert (r.hypervolume, r.maximum_spread, r.n_front, r.n_completed) == (728.0, 0.0, 1, 3)
        assert r.hypervolume_normalized == pytest.approx(1.21) and r.igd_plus == 0.0
        assert r.best_point_share == 1.0 and np.isnan(r.spacing)
        assert (r.env_steps, r.trial_seconds) == (3000, 30.0)  # the replayed trainings' cost
    assert [r.seed for r in res.runs] == [0, 0, 1, 1, 2, 2]
    assert [r.trials_to_grid_hv for r in res.runs if r.strategy == "mobo"] == [1, 1, 1]
    s = {(x["strategy"], x["metric"], x["trials"]): x for x in res.summary}
    assert {k for _, _, k in s} == {3}  # budget 3 < early 6: the budget alone
    assert (s["grid", "hypervolume", 3]["mean"], s["grid", "hypervolume", 3]["std"]) == (728.0, 0.0)
    assert s["mobo", "spacing", 3]["n"] == 0 and np.isnan(s["mobo", "spacing", 3]["mean"])
    (p,) = [x for x in res.paired if x["metric"] == "hypervolume_normalized"]
    assert (p["wins"], p["ties"], p["losses"], p["mean_diff"]) == (0, 3, 0, 0.0)
    assert np.isnan(p["wilcoxon_p"])  # every difference is zero
    text = res.report.read_text()
    assert "**Mode: replay.**" in text and "No policy was trained" in text and str(t.path) in text
    assert "shared draws" in text and "replay table" in text
    rows = _csv(res.runs_csv)
    assert (
        len(rows) == 6 * 3 and {r["mode"] for r in rows} == {"replay"} and COLUMNS <= set(rows[0])
    )
    assert [r["trials"] for r in rows[:3]] == ["1", "2", "3"] and rows[2]["final"] == "True"
    assert res.figure is not None and res.figure.stat().st_size > 1000


def test_replay_repeat_with_bo_matches_pymoo_and_statistics(tmp_path):
    """alpha 0, .5, 1 with two seeds at .5: (6, 18) or (8, 20). A grid of 3 has HV 786 or 676 (by hand:
    4*7 + 12*52 + 2*67, 6*7 + 10*50 + 2*67) depending on the draw; MOBO (2 Sobol + 1 qLogNEHVI trial)
    is checked against pymoo's HV; the summary against the statistics module and scipy's t."""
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
    res = run_repeat(tmp_path / "rep", _config(tmp_path, n_sobol=2), 3, replay=t, early=2)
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
            gens = [rec.generator for rec in Study.load(study).records()]
            assert gens == ["Sobol", "Sobol", "BoTorch"]
    # normalization: the table's front (2, 63), (6, 18), (18, 3): ideal (2, 3), nadir (18, 63)
    assert res.basis.normalization.ideal == (2.0, 3.0) and res.basis.normalization.nadir == (
        18.0,
        63.0,
    )
    s = {(x["strategy"], x["metric"], x["trials"]): x for x in res.summary}
    for strategy in ("grid", "mobo"):
        hv = [r.hypervolume for r in res.runs if r.strategy == strategy]
        x = s[strategy, "hypervolume", 3]
        assert x["mean"] == pytest.approx(statistics.mean(hv))
        assert x["std"] == pytest.approx(statistics.stdev(hv))
        assert (x["min"], x["max"]) == (min(hv), max(hv))
        lo, hi = stats.t.interval(0.95, len(hv) - 1, loc=np.mean(hv), scale=stats.sem(hv))
        if np.std(hv) > 0:
            assert (x["low"], x["high"]) == (pytest.approx(lo), pytest.approx(hi))
        early = [
            _pymoo(_objectives(tmp_path / "rep" / r.study)[:2])
            for r in res.runs
            if r.strategy == strategy
        ]
        assert s[strategy, "hypervolume", 2]["mean"] == pytest.approx(statistics.mean(early))


def test_shared_draws_give_every_strategy_the_same_seed_per_visit(tmp_path):
    """Three seeds at every table alpha; the k-th visit of a table alpha in a sweep replays the same
    table row in every strategy's sweep of that seed, and the visits of one alpha run through
    different rows before repeating."""
    rows = [
        row(a, s, 2 + 16 * a * a + s, 3 + 60 * (1 - a) ** 2 + s)
        for a in (0.0, 0.25, 0.5, 0.75, 1.0)
        for s in (0, 1, 2)
    ]
    t = ReplayTable(
        tuple(rows), tuple(f"seed{r.seed}" for r in rows), REF, path=tmp_path / "t.json"
    )
    strategies = ["grid", "grid-coarse", "extremes", "ols"]
    res = run_repeat(
        tmp_path / "rep", _config(tmp_path, budget=7), 2, replay=t, strategies=strategies
    )
    for seed in (0, 1):
        by_visit: dict[tuple[float, int], set[int]] = {}
        for s in strategies:
            seen: dict[float, list[int]] = {}
            for rec in Study.load(tmp_path / "rep" / f"{s}-s{seed}").records():
                rp = rec.result.extra["replay"]
                assert rp["draws"] == "shared" and rp["visit"] == len(seen.get(rp["alpha"], []))
                seen.setdefault(rp["alpha"], []).append(rp["seed"])
                by_visit.setdefault((rp["alpha"], rp["visit"]), set()).add(rp["seed"])
            for drawn in seen.values():
                assert len(set(drawn[:3])) == len(drawn[:3])  # a permutation: no repeat within 3
        assert all(len(v) == 1 for v in by_visit.values()), by_visit
        assert any(len({(a, k) for (a, k) in by_visit if a == alpha}) > 1 for alpha in t.alphas)
    assert {r.strategy for r in res.runs} == set(strategies)
    p = {(x["strategy"], x["metric"], x["trials"], x["grid_trials"]): x for x in res.paired}
    assert ("extremes", "hypervolume_normalized", 6, 7) in p  # 6 trials against the grid's 7


def test_paired_statistics_match_scipy(tmp_path):
    rows = [
        row(a, s, 2 + 16 * a * a + 0.5 * s, 3 + 60 * (1 - a) ** 2 + s)
        for a in np.linspace(0, 1, 9)
        for s in (0, 1, 2)
    ]
    t = ReplayTable(tuple(rows), tuple(f"s{r.seed}" for r in rows), REF, path=tmp_path / "t.json")
    res = run_repeat(
        tmp_path / "rep",
        _config(tmp_path, budget=5),
        6,
        replay=t,
        strategies=["grid", "extremes"],
        early=3,
    )
    runs = _csv(res.runs_csv)
    for metric, higher in (("hypervolume_normalized", True), ("igd_plus", False)):
        for k in (3, 5):
            val = {
                (r["strategy"], int(r["seed"])): float(r[metric])
                for r in runs
                if int(r["trials"]) == k
            }
            d = np.array([val["extremes", s] - val["grid", s] for s in range(6)])
            (p,) = [
                x
                for x in res.paired
                if (x["metric"], x["trials"], x["grid_trials"]) == (metric, k, k)
            ]
            assert p["mean_diff"] == pytest.approx(d.mean())
            assert p["wins"] == int(np.sum(d > 0 if higher else d < 0))
            nz = d[d != 0]
            if len(nz):
                assert p["wilcoxon_p"] == pytest.approx(stats.wilcoxon(nz).pvalue)
            if d.std() > 0:
                lo, hi = stats.t.interval(0.95, 5, loc=d.mean(), scale=stats.sem(d))
                assert (p["low"], p["high"]) == (pytest.approx(lo), pytest.approx(hi))
    assert (tmp_path / "rep" / "repeat_paired.csv").stat().st_size > 0
    assert (tmp_path / "rep" / "repeat_basis.json").exists()


def test_killed_benchmark_resumes_to_the_same_rows(tmp_path):
    rows = [
        row(a, s, 2 + 16 * a * a + s, 3 + 60 * (1 - a) ** 2)
        for a in np.linspace(0, 1, 5)
        for s in (0, 1)
    ]
    t = ReplayTable(tuple(rows), tuple(f"s{r.seed}" for r in rows), REF, path=tmp_path / "t.json")
    cfg = _config(tmp_path, budget=5)
    kw = dict(replay=t, strategies=["grid", "ols"])
    first = run_repeat(tmp_path / "rep", cfg, 2, **kw)
    before = _csv(first.runs_csv)
    # as if killed during seed 1's ols sweep, trial 3: later trials never written, trial 3 pending
    d = tmp_path / "rep" / "ols-s1" / "trials"
    for trial in sorted(d.iterdir())[3:]:
        shutil.rmtree(trial)
    (d / "0002" / "result.json").unlink()
    again = run_repeat(tmp_path / "rep", cfg, 2, **kw)
    assert _csv(again.runs_csv) == before


def test_real_repeat_with_the_fake_trial_through_the_cli(tmp_path):
    """Real mode: every trial runs the trial command. The fake's objectives do not depend on the
    seed, so every grid sweep of (0, .5, 1) has HV 786 (by hand, see above)."""
    cfg = tmp_path / "study.toml"
    (tmp_path / "plant.fmu").write_bytes(b"stand-in")
    cfg.write_text(
        f'budget = 3\nn_sobol = 3\nreference_point = [20.0, 70.0]\nfmu = "{tmp_path / "plant.fmu"}"\n'
        f'trial_command = ["{sys.executable}", "{FAKE}", "{{trial_dir}}"]\n'
    )
    argv = ["repeat", "--repeats", "2", "--root", str(tmp_path / "rep"), "--config", str(cfg)]
    assert main([*argv, "--strategies", "grid,extremes", "--quiet"]) == 0
    rows = _csv(tmp_path / "rep" / "repeat_runs.csv")
    finals = [r for r in rows if r["final"] == "True"]
    assert [(r["strategy"], r["seed"], r["mode"]) for r in finals] == [
        ("grid", "0", "real"),
        ("extremes", "0", "real"),
        ("grid", "1", "real"),
        ("extremes", "1", "real"),
    ]
    assert len(rows) == 12 and COLUMNS <= set(rows[0])
    assert [float(r["hypervolume"]) for r in finals if r["strategy"] == "grid"] == [786.0, 786.0]
    for r in finals:  # extremes: 0, 1, then 0.5 -- the grid's alphas
        assert float(r["hypervolume"]) == pytest.approx(
            _pymoo(_objectives(tmp_path / "rep" / r["study"]))
        )
    text = (tmp_path / "rep" / "repeat_report.md").read_text()
    assert "**Mode: real.**" in text and "trained for these figures" in text
    assert "local process pool" in text and "computed after they were seen" in text


def test_repeat_cli_replay_and_bad_input(tmp_path, capsys):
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
    assert main([*argv, "--strategies", "grid,bisect"]) == 1
    assert "strategies must be distinct names of grid" in capsys.readouterr().err
    with pytest.raises(ValueError, match="repeats"):
        run_repeat(tmp_path / "x", _config(tmp_path), 0, replay=t)
    with pytest.raises(ValueError, match="early"):
        run_repeat(tmp_path / "x", _config(tmp_path), 1, replay=t, early=0)


def test_a_config_that_trains_otherwise_than_the_table_is_refused(tmp_path):
    """A replayed trial gets the table's training: a config asking another (here the constrained
    training) must not be answered with it. Execution fields may differ."""
    src = {"study": "seed0", "train": {"total_timesteps": 4096, "progress": "none"}, "env": {}}
    t = ReplayTable((row(0.5, 0, 6.0, 18.0),), ("seed0",), REF, (src,), path=tmp_path / "t.json")
    asked = {"total_timesteps": 4096, "saturation_share_limit": 0.02}
    with pytest.raises(ValueError) as info:
        run_repeat(tmp_path / "x", _config(tmp_path, train=asked), 1, replay=t)
    msg = str(info.value)
    assert "train.saturation_share_limit" in msg and "'seed0'" in msg and str(t.path) in msg
    assert not (tmp_path / "x").exists()  # refused before any sweep
    with pytest.raises(ValueError, match="env.reference"):
        cfg = _config(tmp_path, train={"total_timesteps": 4096}, env={"reference": "sine"})
        run_repeat(tmp_path / "y", cfg, 1, replay=t)
    same = _config(tmp_path, train={"total_timesteps": 4096, "progress": "log"})
    assert run_repeat(tmp_path / "z", same, 1, replay=t).mode == "replay"


@pytest.mark.slow
def test_end_to_end_benchmark_of_the_five_strategies_on_a_tiny_table(tmp_path):
    """The issue's command on a 5-alpha x 2-seed table, real Ax for both MOBO strategies."""
    rows = [
        row(a, s, 2 + 16 * a * a + 0.3 * s, 3 + 60 * (1 - a) ** 2 + s)
        for a in np.linspace(0, 1, 5)
        for s in (0, 1)
    ]
    t = ReplayTable(tuple(rows), tuple(f"s{r.seed}" for r in rows), REF)
    t.save(tmp_path / "t.json")
    (tmp_path / "plant.fmu").write_bytes(b"stand-in")
    cfg = tmp_path / "study.toml"
    cfg.write_text(f'budget = 5\nn_sobol = 3\nfmu = "{tmp_path / "plant.fmu"}"\n')
    strategies = "grid,mobo,extremes,ols,mobo-extremes"
    argv = [
        "repeat",
        "--strategies",
        strategies,
        "--repeats",
        "2",
        "--replay",
        str(tmp_path / "t.json"),
    ]
    argv += ["--root", str(tmp_path / "r"), "--config", str(cfg), "--early", "3", "--quiet"]
    assert main(argv) == 0
    runs = _csv(tmp_path / "r" / "repeat_runs.csv")
    assert len(runs) == 5 * 2 * 5
    paired = _csv(tmp_path / "r" / "repeat_paired.csv")
    assert {r["strategy"] for r in paired} == {"mobo", "extremes", "ols", "mobo-extremes"}
    text = (tmp_path / "r" / "repeat_report.md").read_text()
    for s in strategies.split(","):
        assert f"| {s} | 3 |" in text and f"| {s} | 5 |" in text
    gens = {r["generator"] for r in runs if r["strategy"] == "mobo-extremes"}
    assert gens <= {"extremes", "BoTorch", "fill"} and "BoTorch" in gens
