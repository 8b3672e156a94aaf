"""rl.train and rl.callbacks: the learning curve's policy is the budget's policy; alpha reaches the agent."""

from __future__ import annotations

import csv
import json

import pytest

from rl.trial import run_trial


def _curve(d):
    with open(d / "validation_curve.csv") as f:
        return {
            int(r["timesteps"]): (float(r["tracking_error_deg"]), float(r["power_w"]))
            for r in csv.DictReader(f)
        }


def test_curve_point_equals_a_run_with_that_budget(make_trial, tiny_train):
    """The claim the budget study rests on: the policy after B steps of a longer run is the B-step policy."""
    short = run_trial(make_trial(train={**tiny_train, "total_timesteps": 256}))
    long_dir = make_trial(train={**tiny_train, "total_timesteps": 512, "eval_every": 128})
    long = run_trial(long_dir)
    curve = _curve(long_dir)
    assert sorted(curve) == [0, 128, 256, 384, 512]
    assert curve[256] == short.objectives.as_tuple()
    assert curve[512] == long.objectives.as_tuple()
    assert curve[256] != curve[512]  # the policy did change: the comparison means something


def test_same_seed_same_policy_other_seed_other_policy(make_trial):
    a = run_trial(make_trial(seed=5)).objectives
    b = run_trial(make_trial(seed=5)).objectives
    c = run_trial(make_trial(seed=6)).objectives
    assert a == b and a != c


def test_normalize_saves_and_uses_the_statistics(make_trial, tiny_train):
    d = make_trial(train={**tiny_train, "normalize": True})
    r = run_trial(d)
    assert r.status == "completed" and r.artifacts["policy_meta"] == "policy.json"
    saved = json.loads((d / "policy.json").read_text())["normalization"]
    assert saved["norm_obs"] and saved["norm_reward"] and saved["obs_rms"]["count"] > 256
    assert not (d / "vecnormalize.pkl").exists()


def test_wall_time_bound_fails_the_trial(make_trial, tiny_train):
    r = run_trial(
        make_trial(train={**tiny_train, "total_timesteps": 10_000_000, "max_train_seconds": 1.0})
    )
    assert r.status == "failed" and r.error.type == "TrainingTimeoutError"
    assert "1 s wall-time limit" in r.error.message


#: Short training for the alpha test: enough for alpha = 0 to learn to track.
ALPHA_TRAIN = {
    "total_timesteps": 40_960,
    "n_envs": 8,
    "n_steps": 256,
    "batch_size": 256,
    "n_epochs": 10,
    "learning_rate": 1e-3,
    "log_std_init": -1.0,
    "progress": "none",
}


@pytest.mark.slow
def test_energy_weight_reaches_the_agent(make_trial):
    """alpha = 1 (pure energy) draws markedly less power than alpha = 0 (pure tracking), which tracks."""
    track = run_trial(make_trial(alpha=0.0, seed=0, train=ALPHA_TRAIN))
    energy = run_trial(make_trial(alpha=1.0, seed=0, train=ALPHA_TRAIN))
    assert track.status == energy.status == "completed"
    e0, p0 = track.objectives.as_tuple()
    e1, p1 = energy.objectives.as_tuple()
    assert p1 < 0.2 * p0, (track.objectives, energy.objectives)
    assert e0 < 0.75 * e1, (track.objectives, energy.objectives)  # alpha = 0 learned to track


def test_fast_update_is_the_stock_sb3_update(tmp_path, twin_fmu):
    """``fast_update`` (fused Adam, no distribution validation) makes the same PPO update as stock SB3.

    Both runs collect their rollout with the same initial policy, so they see
    the same data; then a few minibatch steps. Adam moves every parameter by
    about lr = 3e-4 per step, so a different update (another lr, betas, eps,
    no gradient clipping, another loss) would differ by ~1e-4 or more; the two
    kernels differ only by rounding. (Many more steps would amplify rounding:
    Adam normalizes near-zero gradients to full-size steps.)
    """
    import torch

    from rl.config import TrainConfig
    from rl.train import train_policy
    from twin.env_config import EnvConfig

    env_cfg = EnvConfig(alpha=0.5, fmu=str(twin_fmu))
    base = dict(
        total_timesteps=256,
        n_envs=1,
        n_steps=256,
        batch_size=64,
        n_epochs=1,
        progress="none",
        backend="sb3",
    )
    before = torch.distributions.Distribution._validate_args

    def params(**cfg):
        out = train_policy(
            TrainConfig(**{**base, **cfg}), env_cfg, 3, tmp_path / str(len(seen)), lambda: None
        )
        assert torch.distributions.Distribution._validate_args is before  # restored after training
        seen.append(out.model.policy.optimizer)
        return torch.cat([p.detach().flatten() for p in out.model.policy.parameters()])

    seen: list = []
    stock, fast = params(fast_update=False), params(fast_update=True)
    assert not seen[0].defaults.get("fused") and seen[1].defaults.get("fused") is True
    init = params(fast_update=False, learning_rate=1e-12)
    assert (
        stock - init
    ).abs().max() > 5e-4  # 4 steps did move the parameters: the comparison means something
    assert (fast - stock).abs().max() < 1e-6
