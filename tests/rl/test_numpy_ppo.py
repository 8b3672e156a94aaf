"""rl.numpy_ppo.NumpyPPO against stock stable-baselines3 PPO (the independent reference).

The update is compared on the same rollout, from the same weights, with the
same minibatch permutation: stock SB3 computes it with torch autograd and
torch's Adam, NumpyPPO by hand in numpy. Adam moves every parameter by about
the learning rate per step, so a wrong gradient, clipping rule or optimizer
step would differ by ~1e-4 or more; the two agree to float32 rounding.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch

from rl.numpy_ppo import NumpyPPO


def _vec(twin_fmu, n_envs):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    from twin.env import Aero2PitchEnv
    from twin.env_config import EnvConfig

    cfg = EnvConfig(alpha=0.5, fmu=str(twin_fmu))
    return make_vec_env(lambda: Aero2PitchEnv(cfg), n_envs=n_envs, seed=0, vec_env_cls=DummyVecEnv)


def _pair(twin_fmu, net_arch=(64, 64), n_envs=2, n_steps=128, vf_arch=None, **kw):
    """A stock PPO and a NumpyPPO with the same weights, and one rollout collected by the stock one."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import configure

    torch.set_num_threads(1)
    common = dict(
        n_steps=n_steps,
        seed=1,
        device="cpu",
        policy_kwargs={"net_arch": {"pi": list(net_arch), "vf": list(vf_arch or net_arch)}},
        **kw,
    )
    stock = PPO("MlpPolicy", _vec(twin_fmu, n_envs), **common)
    fast = NumpyPPO("MlpPolicy", _vec(twin_fmu, n_envs), **common)
    fast.policy.load_state_dict(stock.policy.state_dict())
    for m in (stock, fast):
        m.set_logger(configure(None, []))
        m._setup_learn(10 * n_steps * n_envs)
    cb = CallbackList([])
    cb.init_callback(stock)
    stock.collect_rollouts(stock.env, cb, stock.rollout_buffer, n_steps)
    fast.rollout_buffer = copy.deepcopy(stock.rollout_buffer)
    return stock, fast


def _flat(model):
    return torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach().clone()


def _train_both(stock, fast):
    init = _flat(stock)
    np.random.seed(7)  # RolloutBuffer.get draws its permutation from numpy's global RNG
    stock.train()
    np.random.seed(7)
    fast.train()
    return init, _flat(stock), _flat(fast)


@pytest.mark.parametrize(
    ("case", "kw"),
    [
        ("defaults", {}),
        # clip range 0.01 and a large step: most ratios leave the range, the clipped branch decides
        ("clipping", {"clip_range": 0.01, "learning_rate": 3e-3, "n_epochs": 4}),
        ("entropy bonus", {"ent_coef": 0.05, "vf_coef": 0.25, "max_grad_norm": 10.0}),
        ("one hidden layer", {"net_arch": (32,)}),
        ("three hidden layers", {"net_arch": (16, 16, 16)}),
        # 2 x 100 = 200 samples in minibatches of 64: the last one holds 8
        ("ragged minibatches", {"n_steps": 100, "batch_size": 64, "n_epochs": 2}),
        # actor and critic of different shapes: computed as two nets instead of one stack
        ("different actor and critic", {"net_arch": (32,), "vf_arch": (16, 24)}),
    ],
)
@pytest.mark.filterwarnings(
    "ignore:You have specified a mini-batch size"
)  # the ragged case, on purpose
def test_update_equals_stock_sb3(twin_fmu, case, kw):
    stock, fast = _pair(twin_fmu, **kw)
    # the same-shape nets are computed as one stack, the others as two nets: both are checked
    assert fast._np_engine.stacked is ("vf_arch" not in kw)
    init, after_stock, after_fast = _train_both(stock, fast)
    assert (after_stock - init).abs().max() > 1e-3, (
        "the update moved the parameters: the comparison means something"
    )
    assert (after_fast - after_stock).abs().max() < 2e-6, case

    a, b = stock.logger.name_to_value, fast.logger.name_to_value
    assert set(a) == set(b)
    for key, value in a.items():
        # abs: the losses are means of O(1) terms that cancel to ~1e-4, float32 rounding is ~1e-6
        assert float(b[key]) == pytest.approx(float(value), rel=1e-4, abs=1e-6), key
    if case == "clipping":
        assert a["train/clip_fraction"] > 0.1

    # Adam's state went back into the torch optimizer (saved in policy.zip)
    sa, sb = stock.policy.optimizer.state, fast.policy.optimizer.state
    for pa, pb in zip(stock.policy.parameters(), fast.policy.parameters(), strict=True):
        assert float(sb[pb]["step"]) == float(sa[pa]["step"]) > 0
        for k in ("exp_avg", "exp_avg_sq"):
            assert torch.allclose(sb[pb][k], sa[pa][k], rtol=1e-4, atol=1e-9), k


def test_a_second_update_continues_from_the_same_adam_state(twin_fmu):
    """Across rollouts the numpy Adam continues from torch's state, as stock SB3's does."""
    stock, fast = _pair(twin_fmu)
    _train_both(stock, fast)
    buf = copy.deepcopy(
        stock.rollout_buffer
    )  # a second pass over the same (already flattened) rollout
    fast.rollout_buffer = buf
    _, after_stock, after_fast = _train_both(stock, fast)
    assert (after_fast - after_stock).abs().max() < 2e-6


def test_rollout_forward_matches_the_torch_policy(twin_fmu):
    fast = NumpyPPO("MlpPolicy", _vec(twin_fmu, 1), n_steps=64, batch_size=64, seed=3, device="cpu")
    policy = fast.policy
    with torch.no_grad():
        policy.log_std.fill_(math.log(0.3))
        policy.action_net.weight.mul_(
            50.0
        )  # a policy whose mean is not ~0 (SB3 initializes it with gain 0.01)
    fast._np_engine.pull(policy, with_optimizer=False)
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 3)).astype(np.float32)
    t_obs = torch.from_numpy(obs)
    with torch.no_grad():
        dist = policy.get_distribution(t_obs).distribution
        mean, std = dist.mean, dist.stddev
        values = policy.predict_values(t_obs)
        mode, v_det, lp_det = policy(t_obs, deterministic=True)
        actions, v, log_prob = policy(t_obs)
    assert mean.abs().max() > 0.05
    assert torch.allclose(mode, mean, atol=1e-6) and torch.allclose(v, values, atol=1e-5)
    assert torch.allclose(v_det, values, atol=1e-5)
    ref_lp = torch.distributions.Normal(mean, std).log_prob(actions).sum(dim=1)
    assert torch.allclose(log_prob, ref_lp, atol=1e-5)
    assert torch.allclose(
        lp_det, torch.distributions.Normal(mean, std).log_prob(mean).sum(dim=1), atol=1e-5
    )

    # the exploration noise is N(0, std^2) around the mean
    many = torch.from_numpy(np.repeat(obs[:1], 20_000, axis=0))
    with torch.no_grad():
        draws = policy(many)[0][:, 0] - mean[0, 0]
    assert abs(float(draws.mean())) < 4 * 0.3 / math.sqrt(20_000)
    assert float(draws.std()) == pytest.approx(0.3, rel=0.03)


class _Recorder:
    """A callback that records what a user's callback would see at every step."""

    def __new__(cls):
        from stable_baselines3.common.callbacks import BaseCallback

        class Recorder(BaseCallback):
            def __init__(self):
                super().__init__()
                self.seen = []

            def _on_step(self):
                loc = self.locals
                self.seen.append(
                    (
                        self.num_timesteps,
                        loc["n_steps"],
                        loc["new_obs"].copy(),
                        loc["rewards"].copy(),
                        loc["dones"].copy(),
                        np.asarray(loc["clipped_actions"]).copy(),
                        np.asarray(loc["values"]).reshape(-1).copy(),
                        len(loc["infos"]),
                    )
                )
                return True

        return Recorder()


def _collect(model, loop, n_steps, callback):
    from stable_baselines3.common.callbacks import CallbackList

    cb = CallbackList([callback])
    cb.init_callback(model)
    ok = loop(model, model.env, cb, model.rollout_buffer, n_steps)
    return ok


@pytest.mark.parametrize("n_envs", [1, 3])
def test_lean_rollout_loop_fills_the_buffer_exactly_as_sb3s_loop(twin_fmu, n_envs):
    """NumpyPPO.collect_rollouts against SB3's OnPolicyAlgorithm.collect_rollouts on the same model.

    Episodes of 4 s (40 steps) end inside the 100-step rollouts, so the time-limit
    bootstrapping, the env resets and the episode-info buffer are exercised; two
    rollouts in a row check the state carried between them.
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.vec_env import DummyVecEnv

    from twin.env import Aero2PitchEnv
    from twin.env_config import EnvConfig

    cfg = EnvConfig(alpha=0.3, fmu=str(twin_fmu), episode_seconds=4.0)
    models = []
    for _ in range(2):
        vec = make_vec_env(
            lambda: Aero2PitchEnv(cfg), n_envs=n_envs, seed=5, vec_env_cls=DummyVecEnv
        )
        m = NumpyPPO("MlpPolicy", vec, n_steps=100, batch_size=50, seed=2, device="cpu")
        m.set_logger(configure(None, []))
        m._setup_learn(10_000)
        models.append(m)
    stock_model, lean_model = models
    recs = (_Recorder(), _Recorder())
    for _ in range(2):
        assert _collect(stock_model, OnPolicyAlgorithm.collect_rollouts, 100, recs[0])
        assert _collect(lean_model, NumpyPPO.collect_rollouts, 100, recs[1])
        a, b = stock_model.rollout_buffer, lean_model.rollout_buffer
        for name in (
            "observations",
            "actions",
            "rewards",
            "episode_starts",
            "values",
            "log_probs",
            "advantages",
            "returns",
        ):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
        assert b.full and b.pos == a.pos == 100
        np.testing.assert_array_equal(lean_model._last_obs, stock_model._last_obs)
        np.testing.assert_array_equal(
            lean_model._last_episode_starts, stock_model._last_episode_starts
        )
    assert lean_model.num_timesteps == stock_model.num_timesteps == 200 * n_envs
    # episodes began at steps 120 and 160 of the second rollout; at the truncations (steps 119
    # and 159) the buffer holds the reward plus gamma * V(terminal obs), unlike the raw reward
    assert np.count_nonzero(a.episode_starts) == 2 * n_envs
    for step in (119, 159):
        raw = recs[1].seen[step][3]
        assert np.all(raw != b.rewards[step - 100])
        assert np.all(np.abs(raw - b.rewards[step - 100]) > 1e-3)
    assert [e["r"] for e in lean_model.ep_info_buffer] == [
        e["r"] for e in stock_model.ep_info_buffer
    ]
    assert len(lean_model.ep_info_buffer) == 5 * n_envs
    assert len(recs[1].seen) == len(recs[0].seen) == 200
    for x, y in zip(recs[0].seen, recs[1].seen, strict=True):
        assert x[:2] == y[:2] and x[7] == y[7]
        for u, v in zip(x[2:7], y[2:7], strict=True):
            np.testing.assert_array_equal(u, v)


def test_lean_rollout_loop_stops_when_a_callback_says_so(twin_fmu):
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure

    class StopAt(BaseCallback):
        def _on_step(self):
            return self.n_calls < 7

    m = NumpyPPO("MlpPolicy", _vec(twin_fmu, 2), n_steps=64, batch_size=64, seed=0, device="cpu")
    m.set_logger(configure(None, []))
    m._setup_learn(1000)
    assert _collect(m, NumpyPPO.collect_rollouts, 64, StopAt()) is False
    assert m.num_timesteps == 14


def test_saved_policy_is_a_plain_sb3_policy(tmp_path, twin_fmu):
    """policy.zip loads with stock ``PPO.load``, acts the same, and holds the numpy Adam's state."""
    from stable_baselines3 import PPO

    fast = NumpyPPO(
        "MlpPolicy", _vec(twin_fmu, 2), n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu"
    )
    fast.learn(256)
    assert fast._np_engine.step == 4  # 2 rollouts of 128 samples, 2 minibatches each, 1 epoch
    fast.save(tmp_path / "policy.zip")
    loaded = PPO.load(tmp_path / "policy.zip", device="cpu")
    assert type(loaded.policy).__name__ == "ActorCriticPolicy"
    obs = np.random.default_rng(1).uniform(-1, 1, (16, 3)).astype(np.float32)
    assert np.array_equal(
        loaded.predict(obs, deterministic=True)[0], fast.predict(obs, deterministic=True)[0]
    )
    state = loaded.policy.optimizer.state
    m = torch.cat([state[p]["exp_avg"].flatten() for p in loaded.policy.parameters()]).numpy()
    assert float(state[next(iter(loaded.policy.parameters()))]["step"]) == 4
    assert (
        np.array_equal(m, fast._np_engine.to_torch_order(fast._np_engine.m)) and np.abs(m).max() > 0
    )


@pytest.mark.parametrize(
    ("kw", "what"),
    [
        ({"use_sde": True}, "gSDE"),
        ({"target_kl": 0.01}, "target_kl"),
        ({"clip_range_vf": 0.2}, "clip_range_vf"),
    ],
)
def test_unsupported_options_are_refused(twin_fmu, kw, what):
    with pytest.raises(ValueError, match=what):
        NumpyPPO("MlpPolicy", _vec(twin_fmu, 1), n_steps=64, batch_size=64, device="cpu", **kw)
