"""Grid alphas, the Ax client rebuilt from records, and MOBO with real Ax on the fake objective."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mobo_helpers import calls, fake_objectives, make_study

import mobo.sweep
from mobo.strategies import (
    BO_OPTIMIZER,
    BO_OPTIMIZER_ENV,
    GridStrategy,
    MoboExtremesStrategy,
    MoboStrategy,
    bo_optimizer,
)
from mobo.study import Study
from mobo.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[2]


def test_grid_is_equally_spaced():
    g = GridStrategy(11)
    assert g.alphas == pytest.approx([k / 10 for k in range(11)])
    first = g.suggest([], 3)
    assert [s.alpha for s in first] == pytest.approx([0.0, 0.1, 0.2]) and {
        s.generator for s in first
    } == {"grid"}


def test_driver_asks_for_as_many_candidates_as_free_workers(tmp_path, fake_config, monkeypatch):
    asked = []

    class Spy(GridStrategy):
        def suggest(self, records, n):
            asked.append((len(records), n))
            return super().suggest(records, n)

    monkeypatch.setattr(mobo.sweep, "make_strategy", lambda config, ref, d: Spy(config.budget))
    run_sweep(tmp_path / "s", fake_config("grid", budget=5, workers=2, sleep_s=0.3), out=None)
    assert asked[0] == (0, 2)  # both workers free: 2 candidates at once
    assert max(n for _, n in asked) == 2 and sum(n for _, n in asked) >= 5


def test_ax_client_rebuilt_from_records(tmp_path):
    from ax.core.trial_status import TrialStatus

    entries = [(0.1, "Sobol", fake_objectives(0.1)), (0.5, "Sobol", "failed"), (0.9, "Sobol", None)]
    make_study(tmp_path / "s", "mobo", entries)
    recs = Study.load(tmp_path / "s").records()
    client = MoboStrategy(Study.load(tmp_path / "s").config, (22.0, 105.6)).build_client(recs)
    trials = client._experiment.trials
    assert [trials[i].status for i in range(3)] == [
        TrialStatus.COMPLETED,
        TrialStatus.FAILED,
        TrialStatus.RUNNING,
    ]
    df = client._experiment.lookup_data().df
    assert sorted(df["metric_name"]) == [
        "power_w",
        "tracking_error_deg",
    ]  # only the completed trial has data
    assert set(df["mean"]) == set(fake_objectives(0.1))
    thresholds = {
        t.metric_names[0]: t.bound
        for t in client._experiment.optimization_config.objective_thresholds
    }
    assert thresholds == {"tracking_error_deg": 22.0, "power_w": 105.6}


def test_the_acquisition_optimizer_is_the_default_unless_the_environment_sets_it():
    assert BO_OPTIMIZER == {"num_restarts": 8, "raw_samples": 256}
    assert BO_OPTIMIZER_ENV == "AERO2_BO_OPTIMIZER"
    assert bo_optimizer({}) == bo_optimizer({BO_OPTIMIZER_ENV: " "}) == BO_OPTIMIZER
    assert bo_optimizer({BO_OPTIMIZER_ENV: "raw_samples=32"}) == {
        "num_restarts": 8,
        "raw_samples": 32,
    }
    assert bo_optimizer({BO_OPTIMIZER_ENV: " raw_samples = 16 , num_restarts=3,"}) == {
        "num_restarts": 3,
        "raw_samples": 16,
    }
    assert bo_optimizer({BO_OPTIMIZER_ENV: "n_burnin=500,mc_samples=32"}) == {
        **BO_OPTIMIZER,
        "n_burnin": 500,
        "mc_samples": 32,
    }
    for bad, match in (
        ("restarts=2", "'restarts=2' is not <key>=<int>"),
        ("num_restarts", "is not <key>=<int>"),
        ("num_restarts=0", "num_restarts must be a positive integer, got '0'"),
        ("raw_samples=1.5", "raw_samples must be a positive integer"),
        ("num_restarts=4,raw_samples=2", "raw_samples must be at least num_restarts"),
    ):
        with pytest.raises(ValueError, match=match):
            bo_optimizer({BO_OPTIMIZER_ENV: bad})


def test_the_acquisition_optimizer_reaches_the_qlognehvi_step(tmp_path, monkeypatch):
    """Read when the strategy is made, given to Ax's BoTorch step of both Ax strategies; the
    default passes BoTorch nothing else (its own burn-in and MC samples)."""
    make_study(tmp_path / "s", "mobo", [])
    config = Study.load(tmp_path / "s").config
    monkeypatch.setenv(BO_OPTIMIZER_ENV, "num_restarts=3,raw_samples=16,n_burnin=7,mc_samples=9")
    made = [MoboStrategy(config, (22.0, 105.6)), MoboExtremesStrategy(config, (22.0, 105.6))]
    monkeypatch.delenv(BO_OPTIMIZER_ENV)
    made.append(MoboStrategy(config, (22.0, 105.6)))
    given = []
    for strategy in made:
        (node,) = [
            n for n in strategy.build_client([])._generation_strategy._nodes if "BoTorch" in n.name
        ]
        (spec,) = node.generator_specs
        acqf = spec.generator_kwargs.get("botorch_acqf_options")
        given.append((spec.generator_gen_kwargs["model_gen_options"]["optimizer_kwargs"], acqf))
    light = ({"num_restarts": 3, "raw_samples": 16, "options": {"n_burnin": 7}}, {"mc_samples": 9})
    assert given == [light, light, (BO_OPTIMIZER, None)]


@pytest.fixture(scope="module")
def mobo_study(tmp_path_factory):
    """An uninterrupted MOBO sweep (5 Sobol + 6 BO, seed 0) on the fake objective."""
    tmp = tmp_path_factory.mktemp("mobo")
    fmu = tmp / "dummy.fmu"
    fmu.write_bytes(b"x")
    from mobo_helpers import FAKE_TRIAL

    from mobo.config import StudyConfig

    config = StudyConfig(
        strategy="mobo",
        budget=11,
        n_sobol=5,
        seed=0,
        fmu=str(fmu),
        reference_point=(22.0, 105.6),
        trial_command=(sys.executable, str(FAKE_TRIAL), "{trial_dir}"),
        train={"fake": {"calls_log": str(tmp / "calls.log")}},
    )
    run_sweep(tmp / "mobo", config, out=None)
    return tmp, config, Study.load(tmp / "mobo").records()


def test_mobo_runs_exactly_5_sobol_then_6_qlognehvi(mobo_study):
    tmp, _, recs = mobo_study
    assert len(recs) == 11 and all(r.completed for r in recs)
    assert [r.generator for r in recs] == ["Sobol"] * 5 + ["BoTorch"] * 6
    assert {r.suggestion.get("acquisition") for r in recs[5:]} == {
        "qLogNoisyExpectedHypervolumeImprovement"
    }
    assert all(0.0 <= r.alpha <= 1.0 for r in recs)
    for r in recs:
        assert r.objectives == pytest.approx(fake_objectives(r.alpha))
    assert (tmp / "mobo" / "ax_snapshot.json").exists()  # the cache
    assert sorted(t for e, t in calls(tmp) if e == "done") == [f"{k:04d}" for k in range(11)]


def test_mobo_is_seeded(mobo_study):
    _, config, recs = mobo_study
    again = MoboStrategy(config, (22.0, 105.6)).suggest([], 5)
    assert [s.alpha for s in again] == pytest.approx([r.alpha for r in recs[:5]], abs=1e-12)
    other = MoboStrategy(config.replace(seed=1), (22.0, 105.6)).suggest([], 5)
    assert [s.alpha for s in other] != pytest.approx([r.alpha for r in recs[:5]])
    # a BO step from the same records gives the same candidate (rebuilt client, re-seeded)
    bo = MoboStrategy(config, (22.0, 105.6)).suggest(recs[:6], 1)
    assert bo[0].generator == "BoTorch" and bo[0].alpha == pytest.approx(recs[6].alpha, abs=1e-6)


def test_mobo_killed_mid_trial_resumes_to_the_same_alphas(mobo_study, tmp_path):
    _, ref_config, ref = mobo_study
    config = ref_config.replace(
        budget=8, train={"fake": {"calls_log": str(tmp_path / "calls.log"), "sleep_s": 1.0}}
    )
    cfg = tmp_path / "study.toml"
    d = config.to_dict()
    cfg.write_text(
        "\n".join(
            [
                f"{k} = {json.dumps(v)}"
                for k, v in d.items()
                if v is not None and not isinstance(v, dict)
            ]
            + ["[train.fake]"]
            + [f"{k} = {json.dumps(v)}" for k, v in d["train"]["fake"].items()]
        )
        + "\n"
    )
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mobo",
            "sweep",
            "--study",
            str(tmp_path / "m"),
            "--config",
            str(cfg),
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        t0 = time.monotonic()
        while ("start", "0006") not in calls(tmp_path):  # the second BO trial is running
            assert proc.poll() is None and time.monotonic() - t0 < 300
            time.sleep(0.05)
        proc.kill()
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert [r.final for r in Study.load(tmp_path / "m").records()] == [True] * 6 + [False]
    run_sweep(tmp_path / "m", config, out=None)
    recs = Study.load(tmp_path / "m").records()
    assert [r.generator for r in recs] == ["Sobol"] * 5 + ["BoTorch"] * 3
    assert [r.alpha for r in recs] == pytest.approx([r.alpha for r in ref[:8]], abs=1e-6)
    done = [t for e, t in calls(tmp_path) if e == "done"]
    assert sorted(done) == [f"{k:04d}" for k in range(8)]


def test_mobo_two_candidates_at_a_time_and_waits_at_the_sobol_switch(mobo_study, tmp_path):
    _, config, recs = mobo_study
    two = MoboStrategy(config, (22.0, 105.6)).suggest(recs[:6], 2)
    assert [s.generator for s in two] == ["BoTorch", "BoTorch"] and two[0].alpha != pytest.approx(
        two[1].alpha
    )
    # 5 Sobol trials suggested, one still running: BO needs all 5 observed, Sobol is used up -> nothing yet
    entries = [(r.alpha, "Sobol", r.objectives) for r in recs[:4]] + [
        (recs[4].alpha, "Sobol", None)
    ]
    make_study(tmp_path / "s", "mobo", entries)
    pending = Study.load(tmp_path / "s").records()
    assert MoboStrategy(config, (22.0, 105.6)).suggest(pending, 2) == []
