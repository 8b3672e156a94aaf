"""records.TrainConfig: defaults, validation naming the field, round trip."""

from __future__ import annotations

import inspect
import json

import pytest

from records import TrainConfig, TrainConfigError


def test_defaults_are_valid_and_round_trip_through_json():
    cfg = TrainConfig()
    back = TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back == cfg
    assert back.net_arch == cfg.net_arch and isinstance(back.net_arch, tuple)


def test_authors_setup_is_sb3_ppo_defaults():
    from stable_baselines3 import PPO

    sig = inspect.signature(PPO.__init__).parameters
    a = TrainConfig.authors()
    for name in (
        "n_steps",
        "batch_size",
        "n_epochs",
        "learning_rate",
        "gamma",
        "gae_lambda",
        "clip_range",
        "ent_coef",
        "vf_coef",
        "max_grad_norm",
    ):
        assert getattr(a, name) == sig[name].default, name
    assert (
        a.total_timesteps == 150_000
        and a.n_envs == 1
        and a.net_arch == (64, 64)
        and not a.normalize
    )
    assert (
        a.use_sde is sig["use_sde"].default and a.sde_sample_freq == sig["sde_sample_freq"].default
    )
    assert (
        a.fast_update is False
    )  # stock SB3: its Adam (for-loop kernel) and validated distributions
    assert a.backend == "sb3"
    from stable_baselines3.common.policies import ActorCriticPolicy

    assert (
        a.log_std_init
        == inspect.signature(ActorCriticPolicy.__init__).parameters["log_std_init"].default
    )


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"batch_size": "64"}, "train.batch_size"),
        ({"n_envs": 0}, "train.n_envs"),
        ({"total_timesteps": True}, "train.total_timesteps"),
        ({"learning_rate": float("nan")}, "train.learning_rate"),
        ({"gamma": 1.5}, "train.gamma"),
        ({"net_arch": [64, 0]}, "train.net_arch"),
        ({"progress": "loud"}, "train.progress"),
        ({"max_train_seconds": -1}, "train.max_train_seconds"),
        ({"batch_size": 4096, "n_envs": 1, "n_steps": 2048}, "train.batch_size"),
        ({"n_step": 128}, "train.n_step"),
        ({"use_sde": 1}, "train.use_sde"),
        ({"fast_update": "yes"}, "train.fast_update"),
        ({"sde_sample_freq": 0}, "train.sde_sample_freq"),
        ({"backend": "jax"}, "train.backend"),
        ({"use_sde": True, "backend": "numpy"}, "train.use_sde"),  # the numpy backend has no gSDE
        ({"saturation_share_limit": 1.0}, "train.saturation_share_limit"),  # a share below 1
        ({"saturation_share_limit": -0.01}, "train.saturation_share_limit"),
        ({"saturation_share_limit": True}, "train.saturation_share_limit"),
        ({"saturation_share_limit": "0.02"}, "train.saturation_share_limit"),
        ({"lagrange_lr": 0.0}, "train.lagrange_lr"),
    ],
)
def test_bad_fields_are_named(data, field):
    with pytest.raises(TrainConfigError) as err:
        TrainConfig.from_dict(data, prefix="train.")
    assert err.value.field == field
    assert field in str(err.value)


def test_trained_timesteps_rounds_up_to_whole_rollouts():
    cfg = TrainConfig(total_timesteps=1000, n_envs=2, n_steps=128, batch_size=64)
    assert cfg.rollout_size == 256
    assert cfg.trained_timesteps == 1024


def test_frozen():
    with pytest.raises(AttributeError):
        TrainConfig().n_envs = 3  # type: ignore[misc]


def test_presets_keep_the_rollout_and_validate():
    for cfg in (TrainConfig(), TrainConfig.fast(), TrainConfig.authors()):
        assert cfg.rollout_size == 2048 and TrainConfig.from_dict(cfg.to_dict()) == cfg
    # the default is the authors' update on 4 envs (same 2048-sample rollout), computed by numpy
    same = TrainConfig.authors(
        total_timesteps=TrainConfig().total_timesteps,
        backend="numpy",
        fast_update=True,
        n_envs=4,
        n_steps=512,
    )
    assert TrainConfig() == same
    assert TrainConfig.from_dict({"use_sde": True, "backend": "sb3"}).use_sde
    with pytest.raises(TrainConfigError, match="use_sde"):
        TrainConfig(use_sde=True, backend="numpy")
