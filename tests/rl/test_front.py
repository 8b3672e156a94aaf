"""Conditioned trials' fronts and ``python -m rl evaluate-front``: real rollouts of saved policies, reproducible.

Expected values: every front point's objectives recomputed from its own trace
file with numpy, the union checked with pymoo's non-dominated sorting, and
re-evaluations of the same saved policy (which must agree exactly).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rl_helpers import rl_command

from records import (
    TrialRequest,
    read_front,
    read_result,
    sha256_file,
    write_request,
)
from rl.errors import NotConditionedError, TrialConfigError
from rl.evaluate import read_trace
from rl.front import evaluate_front
from rl.trial import run_trial

COND = {"eval_alphas": "0:1:0.5", "checkpoint_every": 128}


@pytest.fixture(scope="module")
def cond_trial(tmp_path_factory, twin_fmu, tiny_train_shared) -> Path:
    """A tiny conditioned trial: 2 PPO iterations of 2 x 64 steps, a checkpoint after the first."""
    return _trained(tmp_path_factory.mktemp("cond") / "c0", 0, twin_fmu, tiny_train_shared, COND)


def _trained(d: Path, seed: int, twin_fmu, train, conditioning: dict) -> Path:
    """``d`` holding a completed conditioned trial of ``train`` (its folder name is its id)."""
    req = TrialRequest(
        trial_id=d.name,
        alpha=0.5,
        seed=seed,
        fmu=str(twin_fmu),
        train=dict(train),
        conditioning=conditioning,
    )
    write_request(d, req)
    res = run_trial(d)
    assert res.status == "completed", res.error
    return d


def _objectives_of(trace_path: Path) -> tuple[float, float]:
    t = read_trace(trace_path)
    return float(np.mean(np.abs(t.theta_deg - t.theta_ref_deg))), float(np.mean(t.power_w))


def test_conditioned_result_holds_real_rollouts_of_saved_policies(cond_trial):
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    r = read_result(cond_trial)
    assert r.schema_ == "aero2-trial-result/3" and r.env_config["observe_alpha"] is True
    assert r.conditioning["eval_alphas"] == [0.0, 0.5, 1.0]
    assert [f.label for f in r.checkpoint_fronts] == ["0000000128"]
    assert r.front.label == "final" and r.front.timesteps == r.training_steps == 256
    assert (
        r.policy_sha256 == r.front.policy_sha256 == sha256_file(cond_trial / "policy.safetensors")
    )
    everything = []
    for f in [*r.checkpoint_fronts, r.front]:
        assert f.policy_sha256 == sha256_file(cond_trial / f.policy)
        assert [p.alpha for p in f.points] == [0.0, 0.5, 1.0]
        for p in f.points:
            assert p.objectives.as_tuple() == _objectives_of(cond_trial / p.trace)
            everything.append((p.objectives.as_tuple(), f.label, p.alpha))
    # the top-level objectives are the final policy at the trial's own alpha
    at_half = next(p for p in r.front.points if p.alpha == 0.5)
    assert r.objectives == at_half.objectives
    # the union: exactly the non-dominated points of every front, each naming its policy
    objs = np.array([o for o, _, _ in everything])
    nd = NonDominatedSorting().do(objs, only_non_dominated_front=True)
    expect = {(everything[i][1], everything[i][2]) for i in nd}
    got = {(p.label, p.alpha) for p in r.union_front}
    # exact duplicates (the same rollout twice) keep one copy; pymoo keeps both
    assert got <= expect and {tuple(objs[i]) for i in nd} == {
        p.objectives.as_tuple() for p in r.union_front
    }
    for p in r.union_front:
        assert (cond_trial / p.policy).is_file() and (cond_trial / p.trace).is_file()


def test_one_policy_chosen_on_validation_is_scored_on_the_test_set(cond_trial):
    from pymoo.indicators.hv import HV

    r = read_result(cond_trial)
    fronts = {f.label: f for f in [*r.checkpoint_fronts, r.front]}
    # the choice, by hand: each candidate's validation front normalized by every
    # candidate's points together, its pymoo hypervolume against 1.1 (ties: the later)
    pts = np.array([p.objectives.as_tuple() for f in fronts.values() for p in f.points])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    hv = {
        k: HV(ref_point=np.array([1.1, 1.1]))(
            (np.array([p.objectives.as_tuple() for p in f.points]) - lo) / (hi - lo)
        )
        for k, f in fronts.items()
    }
    best = max(hv.values())
    assert r.selected_policy == [k for k, v in hv.items() if v == best][-1]
    chosen = fronts[r.selected_policy]
    tf = r.test_front
    assert tf.label == chosen.label and tf.policy_sha256 == chosen.policy_sha256
    assert [p.alpha for p in tf.points] == [0.0, 0.5, 1.0]
    for p, v in zip(tf.points, chosen.points, strict=True):
        assert p.objectives == v.objectives  # its validation objectives, kept
        assert p.test.reference_set == "test-v1" and len(p.test.episodes) == 16
    # the trial's own test objectives: the chosen policy at the trial's alpha (0.5)
    half = next(p for p in tf.points if p.alpha == 0.5)
    assert r.test == half.test
    # every evaluation rollout counted: the trial's own validation and the 6 points of its
    # 2 validation fronts (3 alphas each), then 16 test episodes for each of the 3 test front
    # points and for the trial's own test scoring
    assert r.evaluation_steps == 800 * (1 + 6) + 16 * 800 * (3 + 1)


def test_evaluate_front_is_reproducible_and_agrees_with_the_trial(cond_trial):
    a = evaluate_front(cond_trial, "0:1:0.25", label="rep-a")
    b = evaluate_front(cond_trial, [0.0, 0.25, 0.5, 0.75, 1.0], label="rep-b", test=False)
    assert [p.objectives for p in a.front.points] == [p.objectives for p in b.front.points]
    # every point on the test set too, on the plant the trial was scored on
    assert a.scored_on == read_result(cond_trial).scored_on and b.front.points[0].test is None
    assert all(
        p.test.reference_set == "test-v1" and len(p.test.episodes) == 16 for p in a.front.points
    )
    assert len({p.test.tracking_error_deg for p in a.front.points}) > 1
    assert read_front(cond_trial / "front.rep-a.json") == a
    own = {p.alpha: p.objectives for p in read_result(cond_trial).front.points}
    for p in a.front.points:
        if p.alpha in own:
            assert p.objectives == own[p.alpha]
        assert p.trace.startswith("fronts/rep-a/")
        assert p.objectives.as_tuple() == _objectives_of(cond_trial / p.trace)
    assert a.front.policy_sha256 == read_result(cond_trial).policy_sha256


def test_evaluate_front_of_a_checkpoint(cond_trial):
    r = read_result(cond_trial)
    ck = r.checkpoint_fronts[0]
    rec = evaluate_front(cond_trial, "0:1:0.5", label="ck", policy=ck.policy, test=False)
    assert rec.front.timesteps == 128 and rec.front.policy_sha256 == ck.policy_sha256
    assert [p.objectives for p in rec.front.points] == [p.objectives for p in ck.points]


def test_evaluate_front_command(cond_trial):
    proc = rl_command("-q", "evaluate-front", str(cond_trial), "--alphas", "0,1", "--label", "cli")
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    printed = json.loads(out.strip().splitlines()[-1])
    rec = read_front(cond_trial / "front.cli.json")
    assert [p["alpha"] for p in printed] == [0.0, 1.0]
    assert printed[1]["power_w"] == rec.front.points[1].objectives.power_w


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"label": "final"}, "label"),
        ({"label": "0000000128"}, "label"),
        ({"label": "a/b"}, "label"),
        ({"alphas": "0:1:-1"}, "alphas"),
        ({"alphas": [0.5, 2.0]}, "alphas"),
        ({"policy": "../elsewhere/policy.safetensors"}, "policy"),
        ({"policy": "result.json"}, "policy"),
    ],
)
def test_evaluate_front_refuses_bad_arguments_naming_them(cond_trial, kwargs, field):
    args = {"alphas": "0:1:0.5", "label": "bad", **kwargs}
    with pytest.raises(TrialConfigError) as exc:
        evaluate_front(cond_trial, args.pop("alphas"), **args)
    assert exc.value.field == field
    assert not (cond_trial / "front.bad.json").exists()


def test_evaluate_front_command_reports_bad_alphas(cond_trial):
    proc = rl_command("evaluate-front", str(cond_trial), "--alphas", "0,x")
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 1 and "alphas" in out


def test_a_failed_evaluation_leaves_the_previous_record(cond_trial, monkeypatch):
    import rl.evaluate

    before = evaluate_front(cond_trial, "0:1:1", label="keep", test=False)
    calls = []
    real = rl.evaluate.rollout

    def failing(*a, **kw):
        calls.append(1)
        if len(calls) > 1:
            raise RuntimeError("FMU died")
        return real(*a, **kw)

    monkeypatch.setattr(rl.evaluate, "rollout", failing)
    with pytest.raises(RuntimeError):
        evaluate_front(cond_trial, "0:1:0.5", label="keep")
    assert read_front(cond_trial / "front.keep.json") == before


def test_a_one_alpha_trial_has_no_front(make_trial):
    d = make_trial(alpha=0.3)
    assert run_trial(d).status == "completed"
    r = read_result(d)
    assert r.front is None and r.conditioning is None and r.env_config["observe_alpha"] is False
    assert (
        r.policy_sha256 == sha256_file(d / "policy.safetensors") and r.total_training_steps == 256
    )
    with pytest.raises(NotConditionedError):
        evaluate_front(d, "0:1:0.5")


def test_conditioned_request_refuses_observe_alpha_false(make_trial):
    d = make_trial(conditioning={}, env={"observe_alpha": False})
    r = run_trial(d)
    assert r.status == "failed" and "env.observe_alpha" in r.error.message


@pytest.mark.parametrize(
    ("cond", "field"),
    [
        ({"distribution": "bins", "weights": []}, "conditioning.weights"),
        ({"eval_alphas": "0:1"}, "conditioning.eval_alphas"),
        ({"unknown": 1}, "conditioning.unknown"),
    ],
)
def test_bad_conditioning_gives_a_failed_record_naming_the_field(make_trial, cond, field):
    r = run_trial(make_trial(conditioning=cond))
    assert r.status == "failed" and r.error.type == "TrialConfigError"
    assert f"'{field}'" in r.error.message and r.training_steps == 0


@pytest.mark.slow
def test_a_small_conditioned_training_by_command_writes_a_valid_front_record(tmp_path, twin_fmu):
    """``python -m rl train`` on a conditioned request (bins, per-alpha scale, checkpoints),
    then ``evaluate-front`` twice: the records validate, every trace backs its point, and the
    re-evaluations agree with each other and with the trial's own front."""
    d = tmp_path / "c"
    train = {"total_timesteps": 8192, "n_envs": 4, "n_steps": 256, "progress": "none"}
    cond = {
        "distribution": "bins",
        "weights": [2, 1, 1, 2],
        "reward_scale": "per_alpha",
        "eval_alphas": "0:1:0.25",
        "checkpoint_every": 4096,
    }
    write_request(
        d,
        TrialRequest(
            trial_id="c", alpha=0.0, seed=2, fmu=str(twin_fmu), train=train, conditioning=cond
        ),
    )
    proc = rl_command("-q", "train", str(d))
    out, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, out
    r = read_result(d)
    assert r.status == "completed" and r.training_steps == 8192
    assert [f.timesteps for f in r.checkpoint_fronts] == [4096]
    for f in [*r.checkpoint_fronts, r.front]:
        assert f.policy_sha256 == sha256_file(d / f.policy)
        assert [p.alpha for p in f.points] == [0.0, 0.25, 0.5, 0.75, 1.0]
        for p in f.points:
            assert p.objectives.as_tuple() == _objectives_of(d / p.trace)
    outs = []
    for label in ("x", "y"):
        proc = rl_command(
            "-q", "evaluate-front", str(d), "--alphas", "0:1:0.125", "--label", label, "--no-test"
        )
        o, _ = proc.communicate(timeout=600)
        assert proc.returncode == 0, o
        outs.append(read_front(d / f"front.{label}.json"))
    assert [p.objectives for p in outs[0].front.points] == [
        p.objectives for p in outs[1].front.points
    ]
    own = {p.alpha: p.objectives for p in r.front.points}
    shared = [p for p in outs[0].front.points if p.alpha in own]
    assert len(shared) == 5 and all(p.objectives == own[p.alpha] for p in shared)


def test_a_conditioned_request_without_a_budget_trains_the_conditioned_default(make_trial):
    from records import CONDITIONED_TOTAL_TIMESTEPS, TrainConfig, read_request
    from rl.trial import build_env_config, build_train_config
    from rl.trial_plan import plan_trial

    for cond, steps in (({}, CONDITIONED_TOTAL_TIMESTEPS), (None, TrainConfig().total_timesteps)):
        d = make_trial(train={"progress": "none"}, conditioning=cond)
        req = read_request(d)
        plan = plan_trial(req, d, build_train_config(req), build_env_config(req))
        assert plan.train_config.total_timesteps == steps
        assert plan.env_config.observe_alpha is (cond is not None)
    d = make_trial(train={"total_timesteps": 4096}, conditioning={})
    req = read_request(d)
    assert (
        plan_trial(
            req, d, build_train_config(req), build_env_config(req)
        ).train_config.total_timesteps
        == 4096
    )


# -- a policy conditioned on the weight simplex ------------------------------------------------
@pytest.fixture(scope="module")
def simplex_trial(tmp_path_factory, twin_fmu, tiny_train_shared) -> Path:
    """A tiny trial conditioned on the three-term weight simplex, evaluated at its 3-per-edge
    lattice, with a checkpoint after the first iteration."""
    cond = {"distribution": "simplex", "eval_grid_points": 3, "checkpoint_every": 128}
    d = tmp_path_factory.mktemp("simplex") / "s0"
    return _trained(d, 1, twin_fmu, tiny_train_shared, cond)


def _three_of(trace_path: Path) -> tuple[float, float, float]:
    """Tracking error, mean power and voltage total variation per second, from the trace."""
    t = read_trace(trace_path)
    du = np.abs(np.diff(np.concatenate([[0.0], t.u_v])))
    duration = len(t.u_v) * 0.1
    return (*_objectives_of(trace_path), float(du.sum() / duration))


def test_a_simplex_trial_evaluates_every_lattice_point_from_its_own_trace(simplex_trial):
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    r = read_result(simplex_trial)
    assert r.env_config["observe_alpha"] and r.env_config["observe_wear"]
    lattice = [(0.0, 0.0), (0.0, 0.5), (0.0, 1.0), (0.5, 0.0), (0.5, 0.5), (1.0, 0.0)]
    everything = []
    for f in [*r.checkpoint_fronts, r.front]:
        assert [(p.alpha, p.wear_weight) for p in f.points] == lattice
        for p in f.points:
            e, pw, tv = _three_of(simplex_trial / p.trace)
            assert p.objectives.as_tuple() == (e, pw)
            assert p.actuator.voltage_tv_v_per_s == pytest.approx(tv, rel=1e-9)
            everything.append((e, pw, p.actuator.voltage_tv_v_per_s))
    assert {p.trace for p in r.front.points} >= {"fronts/final/a0.5_w0.5.csv"}
    # The union is non-dominated in all three objectives (pymoo's sorting of every point).
    pts = np.array(everything)
    keep = NonDominatedSorting().do(pts, only_non_dominated_front=True)
    expected = sorted(map(tuple, pts[keep].tolist()))
    got = sorted((*p.objectives.as_tuple(), p.actuator.voltage_tv_v_per_s) for p in r.union_front)
    assert got == expected


def test_evaluate_front_of_a_simplex_policy_takes_the_lattice_and_refuses_single_alphas(
    simplex_trial,
):
    rec = evaluate_front(simplex_trial, "simplex:3", label="again", test=False)
    own = {(p.alpha, p.wear_weight): p.objectives for p in read_result(simplex_trial).front.points}
    assert {(p.alpha, p.wear_weight): p.objectives for p in rec.front.points} == own
    with pytest.raises(TrialConfigError, match="wear_weight") as exc:
        evaluate_front(simplex_trial, "0:1:0.5", label="bad")
    assert exc.value.field == "alphas"
    with pytest.raises(TrialConfigError, match="simplex:N") as exc:
        evaluate_front(simplex_trial, "simplex:1", label="bad")
    with pytest.raises(TrialConfigError, match="point of the simplex"):
        from rl.front import evaluate_policy_front

        evaluate_policy_front(
            simplex_trial, simplex_trial, "x", _one_alpha_val(simplex_trial), [(0.1, 0.2)], 0
        )


def _one_alpha_val(trial: Path):
    from twin.env import EnvConfig

    env = read_result(trial).env_config
    return EnvConfig.from_dict({**env, "observe_wear": False}).validation_twin()
