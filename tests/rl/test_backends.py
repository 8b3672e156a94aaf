"""rl.backends (the table), rl.sb3_backend, and the numpy backend's guards: refusals, the SB3 gate."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
import typing

import numpy as np
import pytest
import torch
from box_env import box_vec
from rl_helpers import ROOT

from records.train_config import Backend as BackendName
from rl.backends import BACKENDS, get_backend
from rl.config import TrainConfig
from rl.errors import RLError, TrialConfigError
from rl.numpy_backend import NumpyPPO, SB3VersionError, UnsupportedOptionError
from rl.numpy_backend import sb3_internals as internals

# -- the table ------------------------------------------------------------------------------------


def test_the_table_holds_exactly_the_backends_a_config_can_name():
    assert set(BACKENDS) == set(typing.get_args(BackendName))
    for name in BACKENDS:
        assert get_backend(name).name == name


def test_an_unknown_backend_is_a_config_error_naming_the_field():
    with pytest.raises(TrialConfigError) as err:
        get_backend("jax")
    assert err.value.field == "train.backend" and "numpy, sb3" in str(err.value)


def test_importing_the_table_and_the_numpy_package_imports_no_torch():
    code = (
        "import sys, rl.backends, rl.numpy_backend\n"
        "print('torch' in sys.modules, 'stable_baselines3' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert out.stdout.split() == ["False", "False"]


#: a config whose every PPO field differs from SB3's default, so a dropped field shows
ODD = TrainConfig(
    n_envs=2,
    n_steps=48,
    batch_size=32,
    n_epochs=3,
    learning_rate=1e-3,
    gamma=0.9,
    gae_lambda=0.8,
    clip_range=0.3,
    ent_coef=0.01,
    vf_coef=0.7,
    max_grad_norm=0.9,
    net_arch=(8, 5),
    log_std_init=-0.5,
)


@pytest.mark.parametrize(
    ("backend", "fast_update", "cls", "vec_cls"),
    [
        ("numpy", True, "NumpyPPO", "LeanDummyVecEnv"),
        ("sb3", False, "PPO", "DummyVecEnv"),
        ("sb3", True, "FastUpdatePPO", "DummyVecEnv"),
    ],
)
def test_each_backend_builds_ppo_with_every_field_of_the_config(backend, fast_update, cls, vec_cls):
    b = get_backend(backend)
    assert b.vec_env_class().__name__ == vec_cls
    cfg = ODD.replace(backend=backend, fast_update=fast_update)
    m = b.build(cfg, box_vec(cfg.n_envs, 2, vec_env_cls=b.vec_env_class()), seed=11)
    assert type(m).__name__ == cls
    assert (m.n_steps, m.batch_size, m.n_epochs, m.seed) == (48, 32, 3, 11)
    assert (m.gamma, m.gae_lambda, m.ent_coef, m.vf_coef, m.max_grad_norm) == (
        0.9,
        0.8,
        0.01,
        0.7,
        0.9,
    )
    assert m.lr_schedule(0.5) == 1e-3 and m.clip_range(0.5) == 0.3
    assert m.device.type == "cpu" and not m.use_sde
    policy = m.policy
    widths = [layer.out_features for layer in policy.mlp_extractor.policy_net[::2]]
    assert widths == [8, 5] == [layer.out_features for layer in policy.mlp_extractor.value_net[::2]]
    assert torch.all(policy.log_std == -0.5)
    opt = policy.optimizer
    assert opt.defaults["eps"] == 1e-5  # SB3's PPO default, kept by fast_update too
    assert bool(opt.defaults.get("fused")) is (cls == "FastUpdatePPO")


def _validation_seen_in_training(backend, fast_update, twin_fmu, tmp_path, tiny):
    """``torch.distributions``' process-wide validation flag as seen at every training step."""
    from rl.train import train_policy
    from twin.env_config import EnvConfig

    seen = []

    def should_stop():  # called by GuardCallback at every step
        seen.append(torch.distributions.Distribution._validate_args)
        return None

    cfg = TrainConfig(**{**tiny, "backend": backend, "fast_update": fast_update})
    train_policy(cfg, EnvConfig(alpha=0.5, fmu=str(twin_fmu)), 0, tmp_path, should_stop)
    return set(seen)


def test_fast_update_changes_no_process_wide_setting_on_the_numpy_backend(
    twin_fmu, tmp_path, tiny_train
):
    before = torch.distributions.Distribution._validate_args
    assert _validation_seen_in_training("numpy", True, twin_fmu, tmp_path / "n", tiny_train) == {
        before
    }
    # on the sb3 backend it switches validation off while learning, and restores it
    assert _validation_seen_in_training("sb3", True, twin_fmu, tmp_path / "s", tiny_train) == {
        False
    }
    assert torch.distributions.Distribution._validate_args is before


def test_fast_update_restores_the_setting_when_learning_fails(monkeypatch):
    from stable_baselines3 import PPO

    from rl.sb3_backend import FastUpdatePPO

    def boom(self, *a, **k):
        assert torch.distributions.Distribution._validate_args is False
        raise RuntimeError("boom")

    monkeypatch.setattr(PPO, "learn", boom)
    before = torch.distributions.Distribution._validate_args
    m = FastUpdatePPO("MlpPolicy", box_vec(1, 2), n_steps=64, batch_size=64, device="cpu")
    with pytest.raises(RuntimeError, match="boom"):
        m.learn(64)
    assert torch.distributions.Distribution._validate_args is before


# -- the numpy backend refuses what it does not compute -------------------------------------------


@pytest.mark.parametrize(
    ("kw", "what"),
    [
        ({"use_sde": True}, "gSDE"),
        ({"target_kl": 0.01}, "target_kl"),
        ({"clip_range_vf": 0.2}, "clip_range_vf"),
        ({"policy_kwargs": {"activation_fn": torch.nn.ReLU}}, "only Linear/Tanh"),
        ({"policy_kwargs": {"optimizer_class": torch.optim.SGD}}, "optimizer SGD"),
        ({"policy_kwargs": {"optimizer_kwargs": {"maximize": True}}}, "only plain Adam"),
        ({"policy_kwargs": {"optimizer_kwargs": {"weight_decay": 1e-4}}}, "only plain Adam"),
    ],
)
def test_unsupported_options_are_refused(kw, what):
    with pytest.raises(UnsupportedOptionError, match=what) as err:
        NumpyPPO("MlpPolicy", box_vec(1, 3), n_steps=64, batch_size=64, device="cpu", **kw)
    assert len(err.value.options) == 1 and what in err.value.options[0]
    assert isinstance(err.value, ValueError) and isinstance(err.value, RLError)
    assert 'backend = "sb3"' in str(err.value)


def test_several_unsupported_options_are_listed_together():
    with pytest.raises(UnsupportedOptionError) as err:
        NumpyPPO(
            "MlpPolicy", box_vec(1, 2), n_steps=64, batch_size=64, target_kl=0.1, clip_range_vf=0.1
        )
    assert err.value.options == ("clip_range_vf", "target_kl")


def test_non_box_spaces_are_refused():
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env

    vec = make_vec_env(lambda: gym.make("CartPole-v1"), n_envs=1)
    with pytest.raises(UnsupportedOptionError, match="non-Box spaces"):
        NumpyPPO("MlpPolicy", vec, n_steps=64, batch_size=64)


# -- the SB3 version the backend mirrors: the pin, the gate, the listed internals ----------------


def test_the_installed_sb3_is_the_mirrored_minor_version():
    """The gate: fails as soon as another SB3 minor version is installed."""
    internals.check_sb3_version()
    import stable_baselines3

    major, minor = internals.MIRRORED_SB3
    assert stable_baselines3.__version__.startswith(f"{major}.{minor}.")


@pytest.mark.parametrize("version", ["2.9.0", "2.9.2", "2.9.11rc1"])
def test_any_patch_release_of_the_mirrored_minor_version_passes(version):
    internals.check_sb3_version(version)


@pytest.mark.parametrize("version", ["2.8.1", "2.10.0", "2.90.0", "3.9.0", "2.10.0a1", "dev"])
def test_other_versions_are_refused_with_both_versions_named(version):
    with pytest.raises(SB3VersionError) as err:
        internals.check_sb3_version(version)
    assert err.value.installed == version and err.value.mirrored == internals.MIRRORED_SB3
    assert version in str(err.value) and "2.9.x" in str(err.value)


def test_the_pyproject_pin_is_the_mirrored_minor_version():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    (pin,) = [d for d in deps if re.match(r"stable-baselines3\b", d)]
    major, minor = internals.MIRRORED_SB3
    assert pin.replace(" ", "") == f"stable-baselines3>={major}.{minor},<{major}.{minor + 1}"


def test_sb3_internals_exist():
    """Every SB3 name the backend relies on exists in the installed SB3 (sb3_internals.py)."""
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.logger import configure

    owners = {
        "BaseAlgorithm": BaseAlgorithm,
        "OnPolicyAlgorithm": internals.OnPolicyAlgorithm,
        "PPO": internals.PPO,
        "DummyVecEnv": internals.DummyVecEnv,
    }
    for dotted in [*internals.MIRRORED_METHODS, *internals.PRIVATE_METHODS]:
        owner, name = dotted.split(".")
        assert callable(getattr(owners[owner], name, None)), dotted
        assert name in vars(owners[owner]), f"{dotted} is defined on {owner} itself"

    vec = box_vec(2, 3)
    m = internals.PPO("MlpPolicy", vec, n_steps=32, batch_size=32, n_epochs=1, device="cpu")
    m.set_logger(configure(None, []))
    m.learn(64)
    for name in internals.DUMMY_VEC_ENV_FIELDS:
        assert hasattr(vec, name), name
    for name in internals.ALGORITHM_FIELDS:
        assert hasattr(m, name), name
    assert type(m.rollout_buffer) is internals.RolloutBuffer
    for name in {*internals.BUFFER_WRITTEN, *internals.BUFFER_READ}:
        assert hasattr(m.rollout_buffer, name), name
    names = [n for n, _ in m.policy.named_parameters()]
    for prefix in (internals.POLICY_NET, internals.VALUE_NET):
        assert any(re.fullmatch(re.escape(prefix) + r"\d+\.(weight|bias)", n) for n in names)
    for head in (internals.ACTION_HEAD, internals.VALUE_HEAD):
        assert {f"{head}.weight", f"{head}.bias"} <= set(names)
    assert internals.LOG_STD in names
    state = m.policy.optimizer.state[m.policy.log_std]
    assert set(internals.ADAM_STATE) <= set(state)
    assert np.isfinite(float(state["step"]))
