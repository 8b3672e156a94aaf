"""The conditioned strategy, warm starts, budgets in env steps and the cost axis (fake trials).

Expected values are hand calculations from the fake trial's known functions
(``tests/mobo/fake_trial.py``): the one-alpha trial at alpha gives
``(2 + 16 alpha^2, 3 + 60 (1 - alpha)^2)``; a conditioned trial with
``eval_alphas = "0:1:0.5"`` and a checkpoint has the final policy's points
(2.5, 63.5), (6.5, 18.5), (18.5, 3.5) and the checkpoint's (3.5, 64.5),
(7.5, 19.5), (18.0, 3.0), so its union front is (2.5, 63.5) and (6.5, 18.5)
(final) and (18.0, 3.0) (the checkpoint at half the steps).
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
from mobo_helpers import calls

from mobo.config import StudyConfig
from mobo.cost import cost_progression, study_objectives
from mobo.errors import ConditionedTrialError, StudyConfigError
from mobo.report import status_text
from mobo.strategies import make_strategy
from mobo.study import Study
from mobo.sweep import check_executor, run_sweep

COND = {"eval_alphas": "0:1:0.5", "checkpoint_every": 500}
UNION = [(2.5, 63.5), (6.5, 18.5), (18.0, 3.0)]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def conditioned(fake_config, budget=3, workers=1, **fields):
    base = fake_config("grid", budget=budget, workers=workers)
    train = {**base.train, "total_timesteps": 1000}
    return base.replace(
        strategy="conditioned",
        conditioning=COND,
        finetune_timesteps=100,
        train=train,
        **fields,
    )


def _requests(study: Path) -> list[dict]:
    return [
        json.loads((d / "request.json").read_text()) for d in sorted((study / "trials").iterdir())
    ]


def test_conditioned_sweep_seeds_the_front_with_the_union_and_fine_tunes_from_it(
    fake_config, tmp_path
):
    study = tmp_path / "cond"
    summary = run_sweep(study, conditioned(fake_config), out=None)
    assert (summary.completed, summary.failed) == (3, 0)
    reqs = _requests(study)
    # trial 1: the conditioned training at alpha 0, conditioning verbatim, from scratch
    assert reqs[0]["alpha"] == 0.0 and reqs[0]["conditioning"] == COND
    assert reqs[0].get("parent") is None and reqs[0]["train"]["total_timesteps"] == 1000
    t0 = study / "trials" / "0000"
    # trial 2: the low-error end first, from the union point at alpha 0 (the final policy)
    assert reqs[1]["alpha"] == 0.0
    assert reqs[1]["parent"] == {
        "trial": "../0000",
        "policy": "policy.zip",
        "policy_sha256": _sha(t0 / "policy.zip"),
    }
    assert reqs[1]["env"]["observe_alpha"] is True
    assert reqs[1]["train"]["total_timesteps"] == 100 and reqs[1].get("conditioning") is None
    # trial 3: extremes' next, alpha 1, from the union point there: the checkpoint
    ckpt = "checkpoints/0000000500/policy.zip"
    assert reqs[2]["alpha"] == 1.0
    assert reqs[2]["parent"]["policy"] == ckpt
    assert reqs[2]["parent"]["policy_sha256"] == _sha(t0 / ckpt)

    recs = Study.load(study).records()
    # the study's points: the union (3 points), then each fine-tuned point
    assert study_objectives(recs) == [*UNION, (2.0, 63.0), (18.0, 3.0)]
    # front (2, 63), (6.5, 18.5), (18, 3) against r = (22, 105.6), by hand:
    # 20 x 42.6 + 15.5 x 44.5 + 4 x 15.5 = 1603.75
    assert summary.hypervolume == pytest.approx(1603.75)
    # lineage: total_training_steps includes the parent policy's steps (1000 final, 500 checkpoint)
    assert [r.result.total_training_steps for r in recs] == [1000, 1100, 600]
    assert recs[2].result.parent.policy == ckpt and recs[2].result.parent.conditioned
    # cost: the sum of training_steps (1000 + 100 + 100), never of total_training_steps
    cost = cost_progression(recs, (22.0, 105.6))
    assert [c.env_steps for c in cost] == [1000, 1100, 1200]
    assert cost[0].metrics.hypervolume == pytest.approx(
        (22 - 2.5) * (105.6 - 63.5) + (22 - 6.5) * (63.5 - 18.5) + (22 - 18) * (18.5 - 3)
    )
    text = status_text(study)
    assert "Front quality against cost" in text and "| 3 | 1200 |" in text


def test_the_strategy_is_a_pure_function_of_the_records(fake_config, tmp_path):
    config = conditioned(fake_config)
    run_sweep(tmp_path / "s", config, out=None)
    recs = Study.load(tmp_path / "s").records()
    again = make_strategy(config, (22.0, 105.6)).suggest(recs[:2], 1)
    req = recs[2].request
    assert again[0].alpha == req.alpha
    assert again[0].request["parent"]["policy"] == req.parent.policy


def test_resume_reruns_a_pending_fine_tuning_trial_with_its_request(fake_config, tmp_path):
    config = conditioned(fake_config)
    study = tmp_path / "s"
    run_sweep(study, config, out=None)
    before = _requests(study)
    (study / "trials" / "0002" / "result.json").unlink()  # as if killed mid-trial
    run_sweep(study, config, out=None)
    assert _requests(study) == before
    assert [e for e in calls(tmp_path) if e[0] == "start"][-1] == ("start", "0002")


def test_fine_tuning_trials_run_in_parallel(fake_config, tmp_path):
    config = conditioned(fake_config, workers=2, budget=3)
    config = config.replace(
        train={**config.train, "fake": {**config.train["fake"], "sleep_s": 1.0}}
    )
    run_sweep(tmp_path / "s", config, out=None)
    events = calls(tmp_path)
    # the conditioned trial alone, then both fine-tuning trials started before either ends
    assert events[:2] == [("start", "0000"), ("done", "0000")]
    assert {e for e in events[2:4]} == {("start", "0001"), ("start", "0002")}
    reqs = _requests(tmp_path / "s")
    assert [r["alpha"] for r in reqs] == [0.0, 0.0, 1.0]


def test_a_failed_conditioned_trial_stops_the_sweep_with_a_clear_error(fake_config, tmp_path):
    base = conditioned(fake_config)
    config = base.replace(
        train={**base.train, "fake": {**base.train["fake"], "fail_ids": ["0000"]}}
    )
    with pytest.raises(ConditionedTrialError) as err:
        run_sweep(tmp_path / "s", config, out=None)
    assert err.value.trial_id == "0000" and err.value.error_type == "FakeError"
    assert "conditioned trial 0000 failed" in str(err.value)
    # the failed record is kept, nothing else was started
    assert [r.trial_id for r in Study.load(tmp_path / "s").records()] == ["0000"]


def test_the_cli_exits_non_zero_when_the_conditioned_trial_fails(fake_config, tmp_path):
    base = conditioned(fake_config)
    train = {**base.train, "fake": {**base.train["fake"], "fail_ids": ["0000"]}}
    cfg = tmp_path / "study.toml"
    cfg.write_text(
        f'strategy = "conditioned"\nbudget = 3\nfmu = "{base.fmu}"\n'
        f"trial_command = {json.dumps(list(base.trial_command))}\n"
        "reference_point = [22.0, 105.6]\nfinetune_timesteps = 100\n"
        f"[train]\ntotal_timesteps = 1000\n[train.fake]\nfail_ids = {json.dumps(train['fake']['fail_ids'])}\n"
        '[conditioning]\neval_alphas = "0:1:0.5"\n'
    )
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "mobo",
            "sweep",
            "--config",
            str(cfg),
            "--study",
            str(tmp_path / "s"),
        ],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
    )
    assert p.returncode == 1
    assert "conditioned trial 0000 failed" in p.stderr


def test_budget_steps_stops_before_a_trial_that_would_exceed_it(fake_config, tmp_path):
    # 1000 (conditioned) + 100 + 100 = 1200 <= 1250; a fourth trial would make it 1300
    config = conditioned(fake_config, budget=11, budget_steps=1250)
    summary = run_sweep(tmp_path / "c", config, out=None)
    assert summary.completed == 3
    # a grid of 1000-step trials: 2 fit in 2500 steps
    base = fake_config("grid", budget=4)
    grid = base.replace(train={**base.train, "total_timesteps": 1000}, budget_steps=2500)
    assert run_sweep(tmp_path / "g", grid, out=None).completed == 2
    with pytest.raises(StudyConfigError) as err:
        run_sweep(tmp_path / "x", grid.replace(budget_steps=999), out=None)
    assert err.value.field == "budget_steps"


def test_warm_start_nearest_starts_each_trial_from_the_nearest_completed_one(fake_config, tmp_path):
    base = fake_config("grid-coarse", budget=3)
    config = base.replace(
        train={**base.train, "total_timesteps": 1000},
        warm_start="nearest",
        warm_start_timesteps=50,
    )
    study = tmp_path / "w"
    run_sweep(study, config, out=None)
    reqs = _requests(study)
    assert [r["alpha"] for r in reqs] == [0.0, 1.0, 0.5]
    assert reqs[0].get("parent") is None and reqs[0]["train"]["total_timesteps"] == 1000
    sha0 = _sha(study / "trials" / "0000" / "policy.zip")
    assert reqs[1]["parent"] == {"trial": "../0000", "policy": "policy.zip", "policy_sha256": sha0}
    # 0.5 is as near to 0000 (alpha 0) as to 0001 (alpha 1): the earliest
    assert reqs[2]["parent"]["trial"] == "../0000"
    assert all("observe_alpha" not in r["env"] for r in reqs)  # one-alpha parents
    assert [r["train"]["total_timesteps"] for r in reqs] == [1000, 50, 50]
    recs = Study.load(study).records()
    assert [r.result.total_training_steps for r in recs] == [1000, 1050, 1050]
    assert cost_progression(recs, (22.0, 105.6))[-1].env_steps == 1100
    # the default: no warm start, and the identity of such a study is unchanged
    assert "warm_start" not in base.identity()
    assert config.identity()["warm_start"] == "nearest"


def test_executors_without_the_parents_folder_refuse_warm_starts(fake_config):
    from mobo.ray_executor import RayExecutor
    from mobo.replay import ReplayExecutor

    nearest = fake_config("extremes").replace(warm_start="nearest")
    for ex in (RayExecutor(workers=1), ReplayExecutor):
        with pytest.raises(StudyConfigError) as err:
            check_executor(nearest, ex)
        assert err.value.field == "warm_start"
        with pytest.raises(StudyConfigError) as err:
            check_executor(conditioned(fake_config, budget=1), ex)
        assert err.value.field == "strategy"
    check_executor(fake_config("extremes"), RayExecutor(workers=1))  # cold trials: fine


def test_conditioning_table_is_checked_at_load_naming_file_and_field(tmp_path):
    cfg = tmp_path / "study.toml"
    cfg.write_text('strategy = "conditioned"\n[conditioning]\neval_alpha = "0:1:0.5"\n')
    with pytest.raises(StudyConfigError) as err:
        StudyConfig.from_toml(cfg)
    assert err.value.field == "conditioning.eval_alpha" and str(cfg) in str(err.value)
    cfg.write_text('strategy = "conditioned"\n[conditioning]\ndistribution = "normal"\n')
    with pytest.raises(StudyConfigError, match="conditioning.distribution"):
        StudyConfig.from_toml(cfg)
    bad = {
        "conditioning.alpha_low": dict(strategy="grid", conditioning={"alpha_low": 2}),
        "conditioning.distribution": dict(
            strategy="conditioned",
            objectives=("tracking_error_deg", "power_w", "voltage_tv_v_per_s"),
            conditioning={"distribution": "bins"},
        ),
        "constraints": dict(strategy="conditioned", constraints=["saturation_share <= 0.02"]),
        "finetune_strategy": dict(strategy="conditioned", finetune_strategy="mobo"),
        "warm_start": dict(strategy="grid", warm_start="parent"),
        "budget_steps": dict(budget_steps=0),
        "finetune_timesteps": dict(strategy="conditioned", finetune_timesteps=0),
    }
    for field, values in bad.items():
        with pytest.raises(StudyConfigError) as err:
            StudyConfig(**values)
        assert err.value.field == field, values


def test_loading_a_conditioned_config_imports_no_torch(tmp_path):
    cfg = tmp_path / "study.toml"
    cfg.write_text('strategy = "conditioned"\n[conditioning]\neval_alphas = "0:1:0.5"\n')
    code = (
        "import sys; from mobo.config import StudyConfig; "
        f"c = StudyConfig.from_toml({str(cfg)!r}); "
        "assert c.conditioning == {'eval_alphas': '0:1:0.5'}; "
        "assert 'torch' not in sys.modules and 'ax' not in sys.modules"
    )
    subprocess.run(
        [sys.executable, "-c", code], check=True, cwd=Path(__file__).resolve().parents[2]
    )


def test_repeat_rows_carry_env_steps_and_the_report_plots_against_them(fake_config, tmp_path):
    from mobo.repeat import run_repeat

    config = conditioned(fake_config, budget=2)
    res = run_repeat(tmp_path / "bench", config, 1, strategies=("grid", "conditioned"), early=1)
    cond = [r for r in res.rows if r.strategy == "conditioned"]
    assert [r.env_steps for r in cond] == [1000, 1100]
    assert [r.n_completed for r in cond] == [1, 2]  # trials, not points
    grid = [r for r in res.rows if r.strategy == "grid"]
    assert [r.env_steps for r in grid] == [1000, 2000]
    md = res.report.read_text()
    assert "Front quality against cost" in md
    assert (tmp_path / "bench" / "repeat_cost.png").stat().st_size > 0


def test_repeat_refuses_conditioned_sweeps_in_replay_mode(fake_config, tmp_path):
    from mobo.repeat import run_repeat
    from mobo.replay import ReplayTable
    from records import Objectives, TrialResult

    cold = TrialResult(
        trial_id="0000",
        status="completed",
        alpha=0.0,
        seed=0,
        objectives=Objectives(tracking_error_deg=2.0, power_w=63.0),
    )
    table = ReplayTable((cold,), ("grid",), (22.0, 105.6))  # one-alpha rows only
    with pytest.raises(StudyConfigError, match="replay table holds cold one-alpha trainings only"):
        run_repeat(
            tmp_path / "b",
            conditioned(fake_config),
            1,
            strategies=("grid", "conditioned"),
            replay=table,
        )
    assert not (tmp_path / "b").exists()


@pytest.mark.slow
def test_a_tiny_conditioned_sweep_through_real_rl(tmp_path, tiny_train):
    """Real rl: one conditioned trial (3 eval alphas, a checkpoint), one fine-tuning trial."""
    from pymoo.indicators.hv import HV

    config = StudyConfig(
        strategy="conditioned",
        budget=2,
        seed=0,
        train=tiny_train,
        conditioning={"eval_alphas": "0:1:0.5", "checkpoint_every": 128},
        finetune_timesteps=128,
        reference_point=(22.0, 105.6),
    )
    summary = run_sweep(tmp_path / "c", config, out=None)
    recs = Study.load(tmp_path / "c").records()
    errors = [r.result.error.message[:800] for r in recs if r.result and r.result.error]
    assert summary.completed == 2, errors
    cond, tuned = recs[0].result, recs[1].result
    assert [p.alpha for p in cond.front.points] == [0.0, 0.5, 1.0]
    assert cond.union_front and cond.checkpoint_fronts
    # the fine-tuning trial: alpha 0, from the union point nearest 0, with its lineage
    nearest = min(cond.union_front, key=lambda u: (u.alpha, 0))
    assert recs[1].alpha == 0.0 and tuned.parent.trial_id == "0000" and tuned.parent.conditioned
    assert tuned.parent.policy == nearest.policy
    assert tuned.total_training_steps == tuned.training_steps + nearest.timesteps
    # the study's points: every union point, then the fine-tuned one
    union = [p.objectives.as_tuple() for p in cond.union_front]
    assert study_objectives(recs) == [*union, tuned.objectives.as_tuple()]
    # its hypervolume, by pymoo on the same points
    import numpy as np

    pts = np.array([*union, tuned.objectives.as_tuple()])
    assert summary.hypervolume == pytest.approx(float(HV(ref_point=np.array([22.0, 105.6]))(pts)))
    cost = cost_progression(recs, (22.0, 105.6))
    # cost: the two trials' own training steps (not the fine-tune's total with its parent's)
    # and every evaluation rollout: the fine-tune's validation and its 16 test episodes
    assert tuned.evaluation_steps == 800 + 16 * 800
    assert cost[-1].eval_steps == cond.evaluation_steps + tuned.evaluation_steps
    assert cost[-1].env_steps == cond.training_steps + tuned.training_steps + cost[-1].eval_steps
    assert tuned.training_steps >= 128 and cond.training_steps >= 256


def test_the_example_config_loads_and_its_budgets_agree():
    config = StudyConfig.from_toml(Path(__file__).resolve().parents[2] / "configs/conditioned.toml")
    assert config.strategy == "conditioned" and config.conditioning["checkpoint_every"] == 250000
    # 1,500,000 (records.CONDITIONED_TOTAL_TIMESTEPS: [train] sets none) + 4 x 102,400
    assert 1_500_000 + (config.budget - 1) * config.finetune_timesteps == 1_909_600
    assert 1_909_600 <= config.budget_steps


def test_compare_plots_the_union_points_and_reports_cost(fake_config, tmp_path):
    from mobo.report import compare, load_study_data

    base = fake_config("grid", budget=3)
    grid = base.replace(train={**base.train, "total_timesteps": 1000})
    run_sweep(tmp_path / "grid", grid, out=None)
    run_sweep(tmp_path / "cond", conditioned(fake_config), out=None)
    data = load_study_data(tmp_path / "cond")
    assert data.points.tolist() == [list(p) for p in [*UNION, (2.0, 63.0), (18.0, 3.0)]]
    assert data.point_alphas == [0.0, 0.5, 1.0, 0.0, 1.0]
    # front (2, 63) of 0001, (6.5, 18.5) and (18, 3) of 0000; 0002's (18, 3) equals 0000's,
    # and of duplicates the first counts
    assert {r.trial_id for r in data.front_records} == {"0000", "0001"}
    md = compare(tmp_path / "grid", tmp_path / "cond", tmp_path / "report")
    assert "## Front quality against cost" in md
    assert (tmp_path / "report" / "hv_cost.png").stat().st_size > 0
    # grid: 3 trials of 1000 steps; conditioned: 1000 + 100 + 100
    assert "| 3 | 3000 |" in md and "| 3 | 1200 |" in md


# -- three objectives: one policy over the weight simplex --------------------------------------
THREE = ("tracking_error_deg", "power_w", "voltage_tv_v_per_s")
SIMPLEX_COND = {"eval_grid_points": 3, "checkpoint_every": 500}


def _fake_point(w_t: float, w_e: float, w_w: float, shift: float) -> tuple[float, float, float]:
    """The fake trial's three objectives at these weights (tests/mobo/fake_trial.py), + shift."""
    return (
        2.0 + 16.0 * (w_e + w_w) ** 2 + shift,
        3.0 + 60.0 * (w_t + w_w) ** 2 + shift,
        5.0 + 100.0 * (w_t + w_e) ** 2 + shift,
    )


def test_a_three_objective_conditioned_sweep_trains_on_the_simplex_and_fine_tunes_from_it(
    fake_config, tmp_path
):
    """Trial 1 is conditioned on the simplex at the tracking vertex; the study's points are the
    feasible points of both its fronts; the fine-tunes start at the tracking vertex, then the
    next vertex (extremes over the simplex), each from the union point nearest its weights."""
    cfg = conditioned(fake_config, budget=3).replace(
        objectives=THREE,
        conditioning=SIMPLEX_COND,
        constraints=("saturation_share <= 0.3",),  # 0.6 w_t^2: infeasible at w_t = 1 only
        reference_point=(40.0, 250.0, 500.0),
    )
    study = tmp_path / "cond3"
    summary = run_sweep(study, cfg, out=None)
    assert (summary.completed, summary.failed) == (3, 0)
    reqs = _requests(study)
    assert reqs[0]["conditioning"] == {"distribution": "simplex", **SIMPLEX_COND}
    assert reqs[0]["alpha"] == 0.0 and reqs[0]["weights"] == {
        "tracking": 1.0,
        "energy": 0.0,
        "wear": 0.0,
    }
    # The study's points: the lattice (3 per edge) of the final policy (+0.5) and the
    # checkpoint (+1.0; -0.5 at alpha 1), less the infeasible tracking vertex of each.
    lattice = [(0.0, 0.0), (0.0, 0.5), (0.0, 1.0), (0.5, 0.0), (0.5, 0.5), (1.0, 0.0)]
    expected = []
    for shift_of in (lambda a: 1.0 if a < 1 else -0.5, lambda a: 0.5):  # checkpoint, final
        for a, w in lattice:
            if (a, w) != (0.0, 0.0):
                expected.append(_fake_point(1 - a - w, a, w, shift_of(a)))
    recs = Study.load(study).records()
    pts = study_objectives(recs)
    assert sorted(pts[: len(expected)]) == sorted(expected)  # halves: exact in binary
    # Fine-tune 1: the tracking vertex, from the union point there (the final policy's: the
    # union is not filtered by the constraint), observing alpha and the wear weight.
    t0 = study / "trials" / "0000"
    assert reqs[1]["weights"] == {"tracking": 1.0, "energy": 0.0, "wear": 0.0}
    assert reqs[1]["parent"]["policy"] == "policy.zip"
    assert reqs[1]["parent"]["policy_sha256"] == _sha(t0 / "policy.zip")
    assert reqs[1]["env"] == {"observe_alpha": True, "observe_wear": True}
    assert reqs[1]["train"]["total_timesteps"] == 100 and reqs[1].get("conditioning") is None
    # Fine-tune 2: the next vertex, the energy weight alone (alpha 1), from the union point
    # there: the checkpoint's (0.5 below the final policy's).
    assert reqs[2]["weights"] == {"tracking": 0.0, "energy": 1.0, "wear": 0.0}
    assert reqs[2]["parent"]["policy"] == "checkpoints/0000000500/policy.zip"
    # The report runs on the three-objective study.
    assert "conditioned" in status_text(study)


def test_three_objective_conditioning_must_be_the_simplex(fake_config):
    with pytest.raises(StudyConfigError) as err:
        conditioned(fake_config).replace(
            objectives=THREE,
            conditioning={"distribution": "uniform"},
            reference_point=(40.0, 250.0, 500.0),
        )
    assert err.value.field == "conditioning.distribution"


def test_the_low_end_fine_tune_can_train_longer_than_the_others(fake_config, tmp_path):
    study = tmp_path / "lowend"
    cfg = conditioned(fake_config, lowend_timesteps=300)
    assert run_sweep(study, cfg, out=None).completed == 3
    reqs = _requests(study)
    assert [r["train"]["total_timesteps"] for r in reqs] == [1000, 300, 100]
    assert cfg.identity()["lowend_timesteps"] == 300
    assert "lowend_timesteps" not in conditioned(fake_config).identity()  # older studies resume
    assert "lowend_timesteps" not in fake_config("grid").replace(lowend_timesteps=5).identity()
    with pytest.raises(StudyConfigError) as err:
        conditioned(fake_config, lowend_timesteps=0)
    assert err.value.field == "lowend_timesteps"


def _restart_seed(seed, k):
    """By hand: numpy's SeedSequence of (seed, k), its first 32-bit word, into [2^20, 2^31)."""
    import numpy as np

    word = int(np.random.SeedSequence([seed, k]).generate_state(1, dtype=np.uint32)[0])
    return 2**20 + word % (2**31 - 2**20)


def test_restart_seeds_are_no_study_seed_and_differ_per_study_and_restart():
    from mobo.strategies.base import fresh_seed

    seeds = {fresh_seed(s, k) for s in range(100) for k in (1, 2, 3)}
    assert len(seeds) == 300 and min(seeds) >= 2**20 and max(seeds) < 2**31


def _with_fake(cfg, **fake):
    return cfg.replace(train={**cfg.train, "fake": {**cfg.train["fake"], **fake}})


def test_a_conditioned_trial_that_never_tracks_is_trained_again_with_a_new_seed(
    fake_config, tmp_path
):
    """Trial 0000 tracks no better than 2.5 + 30 deg (> 10): the next trial is the same
    conditioned request with seed + 1; the fine-tune starts from the restart, which tracks
    (its best rollout 2.5 deg), and the sweep ends after one fine-tune though the budget has
    room for more."""
    cfg = _with_fake(conditioned(fake_config, budget=4, restarts=2, finetunes=1), spin_ids=["0000"])
    study = tmp_path / "restart"
    summary = run_sweep(study, cfg, out=None)
    assert (summary.completed, summary.failed) == (3, 0)
    reqs = _requests(study)
    assert [r.get("conditioning") for r in reqs] == [COND, COND, None]
    assert reqs[1]["seed"] == _restart_seed(reqs[0]["seed"], 1)
    assert reqs[1]["alpha"] == 0.0 and reqs[1].get("parent") is None
    assert reqs[2]["parent"]["trial"] == "../0001"  # the restart tracks: its policies
    assert reqs[2]["alpha"] == 0.0 and reqs[2]["seed"] == reqs[0]["seed"]
    sug = json.loads((study / "trials" / "0001" / "suggestion.json").read_text())
    assert sug["generator"] == "restart" and sug["restart_of"] == "0000"
    assert sug["restart_best_error_deg"] == pytest.approx(2.5 + 30.0)
    # every conditioned trial's points are on the study's points, the spinning ones first
    recs = Study.load(study).records()
    pts = study_objectives(recs)
    assert pts[:3] == [(e + 30.0, p) for e, p in UNION] and pts[3:6] == UNION
    # the cost counts the restart's steps too: 1000 + 1000 + 100
    assert [c.env_steps for c in cost_progression(recs, (60.0, 105.6))] == [1000, 2000, 2100]


def test_restarts_stop_at_their_cap_and_the_fine_tune_starts_from_the_best(fake_config, tmp_path):
    """No conditioned trial tracks below 1 deg (the fake's best is 2.5): two restarts, then
    the fine-tune from the one nearest to tracking (0001, which does not spin)."""
    cfg = _with_fake(
        conditioned(fake_config, budget=5, restarts=2, finetunes=1, restart_error_deg=1.0),
        spin_ids=["0000", "0002"],
    )
    study = tmp_path / "cap"
    assert run_sweep(study, cfg, out=None).completed == 4
    reqs = _requests(study)
    assert [r.get("conditioning") is not None for r in reqs] == [True, True, True, False]
    s0 = reqs[0]["seed"]
    assert [r["seed"] for r in reqs[:3]] == [s0, _restart_seed(s0, 1), _restart_seed(s0, 2)]
    assert reqs[3]["parent"]["trial"] == "../0001"


def test_a_tracking_conditioned_trial_is_not_restarted_and_the_requests_are_unchanged(
    fake_config, tmp_path
):
    plain = tmp_path / "plain"
    run_sweep(plain, conditioned(fake_config, budget=2), out=None)
    again = tmp_path / "again"
    cfg = conditioned(fake_config, budget=3, restarts=1, finetunes=1)
    assert run_sweep(again, cfg, out=None).completed == 2  # ends before its budget

    def same(study):  # every field but the study's name
        return [{k: v for k, v in r.items() if k != "study"} for r in _requests(study)]

    assert same(again) == same(plain)
    # resuming the finished study suggests nothing more
    assert run_sweep(again, cfg, out=None).completed == 2 and len(_requests(again)) == 2


def test_a_failed_restart_counts_and_the_fine_tune_starts_from_the_completed_trial(
    fake_config, tmp_path
):
    cfg = _with_fake(
        conditioned(fake_config, budget=3, restarts=1, finetunes=1),
        spin_ids=["0000"],
        fail_ids=["0001"],
    )
    study = tmp_path / "failed"
    summary = run_sweep(study, cfg, out=None)
    assert (summary.completed, summary.failed) == (2, 1)
    assert _requests(study)[2]["parent"]["trial"] == "../0000"


def test_restart_fields_are_checked_and_in_the_identity_only_when_set(fake_config):
    cfg = conditioned(fake_config, budget=3, restarts=1, finetunes=1)
    ident = cfg.identity()
    assert (ident["restarts"], ident["restart_error_deg"], ident["finetunes"]) == (1, 10.0, 1)
    plain = conditioned(fake_config).identity()
    assert not {"restarts", "restart_error_deg", "finetunes"} & set(plain)  # older studies resume
    for field, value in (("restarts", -1), ("restart_error_deg", 0.0), ("finetunes", 1.5)):
        with pytest.raises(StudyConfigError) as err:
            conditioned(fake_config, **{field: value})
        assert err.value.field == field
    with pytest.raises(StudyConfigError) as err:  # 1 + 2 + 1 trials do not fit in 3
        conditioned(fake_config, budget=3, restarts=2, finetunes=1)
    assert err.value.field == "budget" and "4 trials" in str(err.value)


def test_a_three_objective_restart_asks_the_simplex_again_at_the_tracking_vertex(
    fake_config, tmp_path
):
    cfg = _with_fake(
        conditioned(fake_config, budget=3, restarts=1, finetunes=1).replace(
            objectives=THREE,
            conditioning=SIMPLEX_COND,
            reference_point=(60.0, 250.0, 500.0),
        ),
        spin_ids=["0000"],
    )
    study = tmp_path / "cond3"
    assert run_sweep(study, cfg, out=None).completed == 3
    reqs = _requests(study)
    assert reqs[1]["conditioning"] == {"distribution": "simplex", **SIMPLEX_COND}
    assert reqs[1]["weights"] == {"tracking": 1.0, "energy": 0.0, "wear": 0.0}
    assert reqs[1]["seed"] == _restart_seed(reqs[0]["seed"], 1)
    assert reqs[2]["parent"]["trial"] == "../0001"
    assert reqs[2]["env"] == {"observe_alpha": True, "observe_wear": True}
