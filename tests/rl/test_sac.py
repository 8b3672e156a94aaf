"""``train.algorithm = "sac"``: SB3's off-policy SAC in the trial, its refusals, and PPO unchanged.

Expected values: SB3's own ``SAC.predict`` (the fast action path and a reloaded policy must
give its actions bit for bit), the objectives a trial recorded (a re-evaluation of the saved
policy must reproduce them exactly), the step counts of the trial's configuration, and the
key set of a PPO config's mapping before the field existed.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from records import TrainConfig, read_result
from records.errors import TrainConfigError
from rl.errors import ParentPolicyError
from rl.trial import run_trial

SAC_TINY = {
    "algorithm": "sac",
    "backend": "sb3",
    "total_timesteps": 300,
    "n_envs": 2,
    "batch_size": 32,
    "learning_starts": 50,
    "gradient_steps": 1,
    "net_arch": [16, 16],
    "progress": "none",
}

#: The keys of ``TrainConfig().to_dict()`` before ``algorithm`` was added: a PPO record's
#: ``train_config``.
PPO_KEYS = [
    "total_timesteps", "n_envs", "n_steps", "batch_size", "n_epochs", "learning_rate", "gamma",
    "gae_lambda", "clip_range", "ent_coef", "vf_coef", "max_grad_norm", "net_arch",
    "log_std_init", "use_sde", "sde_sample_freq", "normalize", "eval_every", "torch_threads",
    "backend", "fast_update", "saturation_share_limit", "lagrange_lr", "max_train_seconds",
    "progress",
]  # fmt: skip


def test_a_ppo_config_maps_to_the_fields_it_had_before_sac():
    assert list(TrainConfig().to_dict()) == PPO_KEYS
    assert list(TrainConfig.authors().to_dict()) == PPO_KEYS
    assert TrainConfig.from_dict(TrainConfig().to_dict()) == TrainConfig()


def test_a_sac_config_records_its_own_fields_and_round_trips():
    cfg = TrainConfig.from_dict(dict(SAC_TINY, train_freq=4, tau=0.02))
    d = cfg.to_dict()
    assert d["algorithm"] == "sac" and d["train_freq"] == 4 and d["tau"] == 0.02
    assert "n_steps" not in d and "clip_range" not in d
    assert TrainConfig.from_dict(d) == cfg
    # steps are collected n_envs * train_freq at a time
    assert cfg.rollout_size == 8 and cfg.trained_timesteps == 304


@pytest.mark.parametrize(
    ("fields", "field", "says"),
    [
        ({"algorithm": "sac"}, "train.backend", 'backend "sb3" only'),
        ({**SAC_TINY, "n_steps": 128}, "train.n_steps", 'a PPO field: algorithm "sac"'),
        ({**SAC_TINY, "clip_range": 0.1}, "train.clip_range", "a PPO field"),
        ({**SAC_TINY, "saturation_share_limit": 0.1}, "train.saturation_share_limit", "PPO"),
        ({**SAC_TINY, "use_sde": True}, "train.use_sde", "a PPO field"),
        ({"tau": 0.01}, "train.tau", 'an off-policy field: algorithm "ppo"'),
        ({"learning_starts": 0}, "train.learning_starts", "off-policy"),
        ({"algorithm": "td3"}, "train.algorithm", "must be one of ppo, sac"),
        ({**SAC_TINY, "gradient_steps": 0}, "train.gradient_steps", "positive integer or -1"),
        ({**SAC_TINY, "tau": 0.0}, "train.tau", "must lie in"),
    ],
)
def test_fields_of_the_other_algorithm_are_refused_in_one_line(fields, field, says):
    with pytest.raises(TrainConfigError) as e:
        TrainConfig.from_dict(fields, prefix="train.")
    assert e.value.field == field and says in str(e.value) and "\n" not in str(e.value)


def test_the_fast_action_path_is_sacs_predict_bit_for_bit():
    import gymnasium as gym
    from stable_baselines3 import SAC

    from rl.evaluate import deterministic_actor

    class Spaces(gym.Env):
        observation_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    model = SAC("MlpPolicy", Spaces(), policy_kwargs={"net_arch": [32]}, seed=3, buffer_size=8)
    with __import__("torch").no_grad():  # large output weights: actions near both bounds
        model.policy.actor.mu.weight.mul_(30.0)
    act = deterministic_actor(model)
    rng = np.random.default_rng(1)
    near_bound = 0
    for _ in range(150):
        for obs in (rng.uniform(-1.2, 1.2, 4).astype(np.float32), rng.normal(size=4)):
            want = model.predict(obs, deterministic=True)[0]
            got = act(obs)
            assert got.dtype == want.dtype and got.shape == want.shape
            assert got.tobytes() == want.tobytes()
            near_bound += abs(float(want[0])) > 0.99
    assert 10 < near_bound < 290


def test_a_saved_sac_policy_reloads_acting_bit_for_bit(tmp_path):
    from box_env import box_vec
    from stable_baselines3 import SAC

    from rl.policy_io import load_policy, read_policy, save_policy_files

    vec = box_vec(1, seed=2)
    model = SAC(
        "MlpPolicy", vec, policy_kwargs={"net_arch": [16, 16]}, learning_starts=20,
        batch_size=16, buffer_size=500, seed=4, device="cpu",
    )  # fmt: skip
    model.learn(80)
    save_policy_files(model, None, tmp_path)
    meta = json.loads((tmp_path / "policy.json").read_text())
    assert meta["algorithm"] == "SAC" and meta["policy_class"] == "SACPolicy" and "ppo" not in meta
    assert meta["sac"]["num_timesteps"] == 80 and meta["sac"]["buffer_size"] == 500
    assert meta["sac"]["ent_coef"] == pytest.approx(model.log_ent_coef.exp().item(), rel=0)
    again, normalizer, saved = load_policy(tmp_path, vec.envs[0])
    assert normalizer is None and type(again) is SAC and again.num_timesteps == 80
    mine, theirs = model.policy.state_dict(), again.policy.state_dict()
    assert mine.keys() == theirs.keys() and all((mine[k] == theirs[k]).all() for k in mine)
    for obs in np.random.default_rng(5).normal(0.0, 2.0, (300, 4)).astype(np.float32):
        a = model.predict(obs, deterministic=True)[0]
        assert again.predict(obs, deterministic=True)[0].tobytes() == a.tobytes()
    # the PPO half is refused in a SAC file, and the SAC half in a PPO one
    meta["ppo"] = {"n_envs": 1}
    (tmp_path / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(Exception, match="policy.json"):
        read_policy(tmp_path)


@pytest.fixture(scope="module")
def sac_trial(tmp_path_factory, twin_fmu):
    """A tiny conditioned SAC trial: 300 steps, a checkpoint at 150, the front at 3 alphas."""
    from records import TrialRequest, write_request

    d = tmp_path_factory.mktemp("sac") / "s0"
    cond = {"distribution": "uniform", "eval_alphas": "0:1:0.5", "checkpoint_every": 150}
    write_request(
        d,
        TrialRequest(
            trial_id="s0", alpha=0.5, seed=1, fmu=str(twin_fmu), train=SAC_TINY,
            conditioning=cond,
        ),
    )  # fmt: skip
    res = run_trial(d)
    assert res.status == "completed", res.error
    return d


@pytest.mark.slow
def test_a_conditioned_sac_trial_records_real_rollouts_of_its_saved_policies(sac_trial):
    from records import sha256_file
    from rl.front import evaluate_front
    from rl.reevaluate import evaluate_trial

    r = read_result(sac_trial)
    assert r.train_config["algorithm"] == "sac" and r.training_steps == 300
    assert [f.label for f in r.checkpoint_fronts] == ["0000000150"]
    assert r.front.policy_sha256 == r.policy_sha256 == sha256_file(sac_trial / "policy.safetensors")
    meta = json.loads((sac_trial / "policy.json").read_text())
    assert meta["algorithm"] == "SAC" and meta["sac"]["num_timesteps"] == 300
    # what was recorded is what the saved files give again: validation, front and test front
    again = evaluate_trial(sac_trial, label="again")
    o = again["objectives"]
    assert (o["tracking_error_deg"], o["power_w"]) == r.objectives.as_tuple()
    rec = evaluate_front(sac_trial, "0:1:0.5", label="rep")
    assert [p.objectives for p in rec.front.points] == [p.objectives for p in r.front.points]
    half = next(p for p in rec.front.points if p.alpha == 0.5)  # the final policy, test set too
    assert again["test"] == half.test.model_dump(mode="json")
    chosen = next(f for f in [*r.checkpoint_fronts, r.front] if f.label == r.selected_policy)
    ck = evaluate_front(sac_trial, "0:1:0.5", label="ck", policy=chosen.policy)
    assert [p.test for p in ck.front.points] == [p.test for p in r.test_front.points]
    # every evaluation rollout counted: 1 + 2 x 3 validations, 16 test episodes x (3 + 1)
    assert r.evaluation_steps == 800 * 7 + 16 * 800 * 4


@pytest.mark.slow
def test_a_sac_trial_cannot_warm_start_nor_be_a_parent(sac_trial, make_trial):
    from records import ParentRef, sha256_file

    ref = ParentRef(
        trial=str(sac_trial),
        policy="policy.safetensors",
        policy_sha256=sha256_file(sac_trial / "policy.safetensors"),
    )
    r = run_trial(make_trial(train=dict(SAC_TINY), parent=ref.model_dump()))
    assert r.status == "failed" and "warm starts continue PPO policies" in r.error.message
    r = run_trial(make_trial(parent=ref.model_dump(), env={"observe_alpha": True}))
    assert r.status == "failed" and r.error.type == ParentPolicyError.__name__
    assert "a SAC policy: warm starts continue PPO policies only" in r.error.message


@pytest.mark.slow
def test_a_sac_policy_is_not_exported(sac_trial):
    from rl.exported_policy import ExportError, read_exported_policy

    with pytest.raises(ExportError, match="a SAC policy: only PPO policies are exported"):
        read_exported_policy(sac_trial)
