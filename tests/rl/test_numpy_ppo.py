"""rl.numpy_backend.NumpyPPO against stock stable-baselines3 PPO (the independent reference).

These are the upgrade gate of the SB3 pin (rl/numpy_backend/sb3_internals.py).
The update is compared on the same rollout, from the same weights, with the
same minibatch permutation: stock SB3 computes it with torch autograd and
torch's Adam, NumpyPPO by hand in numpy. Adam moves every parameter by about
the learning rate per step, so a wrong gradient, clipping rule or optimizer
step would differ by ~1e-4 or more; the two agree to float32 rounding. The
rollout loop is compared with SB3's own loop driving the same numpy forward
pass (``NumpyForwardPolicy``): the buffers must be equal bit for bit.

Two envs: the twin FMU (a 1-d action: actor and critic computed as one
stack) and the pure-numpy ``BoxEnv`` of ``box_env.py`` (2- and 3-d actions
with per-dimension bounds, terminations and truncations).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch
from box_env import box_vec

from rl.numpy_backend import NumpyForwardPolicy, NumpyPPO

# the ragged cases, on purpose
pytestmark = pytest.mark.filterwarnings("ignore:You have specified a mini-batch size")


def _fmu_vec(twin_fmu, seed=0, **env):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    from twin.env import Aero2PitchEnv
    from twin.env_config import EnvConfig

    cfg = EnvConfig(**{"alpha": 0.5, "fmu": str(twin_fmu), **env})

    def make(n_envs):
        return make_vec_env(
            lambda: Aero2PitchEnv(cfg), n_envs=n_envs, seed=seed, vec_env_cls=DummyVecEnv
        )

    return make


def _box(n_act):
    return lambda n_envs: box_vec(n_envs, n_act, seed=0)


def _pair(make_vec, net_arch=(64, 64), n_envs=2, n_steps=128, vf_arch=None, progress=None, **kw):
    """A stock PPO and a NumpyPPO with the same weights, and one rollout collected by the stock one.

    ``progress``: both models' ``_current_progress_remaining`` (what schedules are evaluated at).
    """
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
    stock = PPO("MlpPolicy", make_vec(n_envs), **common)
    fast = NumpyPPO("MlpPolicy", make_vec(n_envs), **common)
    fast.policy.load_state_dict(stock.policy.state_dict())
    for m in (stock, fast):
        m.set_logger(configure(None, []))
        m._setup_learn(10 * n_steps * n_envs)
    cb = CallbackList([])
    cb.init_callback(stock)
    stock.collect_rollouts(stock.env, cb, stock.rollout_buffer, n_steps)
    fast.rollout_buffer = copy.deepcopy(stock.rollout_buffer)
    if progress is not None:
        stock._current_progress_remaining = fast._current_progress_remaining = progress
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


def _assert_same_update(stock, fast, case):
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

    # Adam's state went back into the torch optimizer (what the saved policy holds)
    sa, sb = stock.policy.optimizer.state, fast.policy.optimizer.state
    for pa, pb in zip(stock.policy.parameters(), fast.policy.parameters(), strict=True):
        assert float(sb[pb]["step"]) == float(sa[pa]["step"]) > 0
        for k in ("exp_avg", "exp_avg_sq"):
            # a moment sums gradient terms of the tensor's scale: float32 rounding is relative to
            # that scale, not to an element that cancels to near zero
            scale = float(sa[pa][k].abs().max())
            assert torch.allclose(sb[pb][k], sa[pa][k], rtol=1e-4, atol=max(1e-9, 1e-4 * scale)), k
    return a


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
def test_update_equals_stock_sb3(twin_fmu, case, kw):
    stock, fast = _pair(_fmu_vec(twin_fmu), **kw)
    # the same-shape nets are computed as one stack, the others as two nets: both are checked
    assert fast._np_engine.stacked is ("vf_arch" not in kw)
    logged = _assert_same_update(stock, fast, case)
    if case == "clipping":
        assert logged["train/clip_fraction"] > 0.1


def _lr_schedule(progress):
    return 1e-3 * progress


def _clip_schedule(progress):
    return 0.05 + 0.15 * progress


@pytest.mark.parametrize("n_act", [2, 3])
@pytest.mark.parametrize(
    ("case", "kw"),
    [
        ("defaults", {}),
        ("no advantage normalization", {"normalize_advantage": False}),
        # 3 x 43 = 129 samples in minibatches of 64: the last one holds a single sample, which
        # SB3 does not normalize (its std is undefined)
        ("final minibatch of one", {"n_envs": 3, "n_steps": 43, "batch_size": 64, "n_epochs": 2}),
        (
            "lr and clip schedules",
            {"learning_rate": _lr_schedule, "clip_range": _clip_schedule, "progress": 0.4},
        ),
        ("clipping", {"clip_range": 0.01, "learning_rate": 3e-3, "n_epochs": 4}),
        ("entropy bonus", {"ent_coef": 0.05, "vf_coef": 0.25, "max_grad_norm": 10.0}),
    ],
)
def test_update_equals_stock_sb3_on_a_box_env(n_act, case, kw):
    stock, fast = _pair(_box(n_act), **kw)
    assert fast.action_space.shape == (n_act,) and not fast._np_engine.stacked
    assert stock.rollout_buffer.actions.shape[-1] == n_act
    logged = _assert_same_update(stock, fast, f"{case}, {n_act}-d")
    if case == "final minibatch of one":
        assert (3 * 43) % 64 == 1
    if case == "lr and clip schedules":
        # the schedules at progress 0.4, by hand: lr 1e-3 * 0.4, clip 0.05 + 0.15 * 0.4
        assert logged["train/learning_rate"] == pytest.approx(4e-4, rel=1e-12)
        assert logged["train/clip_range"] == pytest.approx(0.11, rel=1e-12)
        group = fast.policy.optimizer.param_groups[0]
        assert group["lr"] == pytest.approx(4e-4, rel=1e-12)
    if case == "clipping":
        assert logged["train/clip_fraction"] > 0.1


def test_a_second_update_continues_from_the_same_adam_state(twin_fmu):
    """Across rollouts the numpy Adam continues from torch's state, as stock SB3's does."""
    stock, fast = _pair(_fmu_vec(twin_fmu))
    _train_both(stock, fast)
    # a second pass over the same (already flattened) rollout
    fast.rollout_buffer = copy.deepcopy(stock.rollout_buffer)
    _, after_stock, after_fast = _train_both(stock, fast)
    assert (after_fast - after_stock).abs().max() < 2e-6


@pytest.mark.parametrize("env", ["fmu", "box3"])
def test_rollout_forward_matches_the_torch_policy(twin_fmu, env):
    """The numpy forward pass: torch's mean, value and log-probability; noise N(0, std^2)."""
    make = _fmu_vec(twin_fmu) if env == "fmu" else _box(3)
    fast = NumpyPPO("MlpPolicy", make(1), n_steps=64, batch_size=64, seed=3, device="cpu")
    policy = fast.policy
    assert "forward" not in vars(policy)  # nothing patched on the live torch policy
    std = 0.3
    with torch.no_grad():
        policy.log_std.fill_(math.log(std))
        # a policy whose mean is not ~0 (SB3 initializes it with gain 0.01)
        policy.action_net.weight.mul_(50.0)
    fast._np_engine.pull(policy, with_optimizer=False)
    n_obs = fast.observation_space.shape[0]
    obs = np.random.default_rng(0).uniform(-1, 1, (5, n_obs)).astype(np.float32)
    t_obs = torch.from_numpy(obs)
    with torch.no_grad():
        dist = policy.get_distribution(t_obs).distribution
        mean = dist.mean
        values = policy.predict_values(t_obs)
    mode, v_det, lp_det = (torch.from_numpy(x) for x in fast._numpy_act(obs, deterministic=True))
    actions, v, log_prob = (torch.from_numpy(x) for x in fast._numpy_act(obs))
    assert mean.abs().max() > 0.05
    assert torch.allclose(mode, mean, atol=1e-6) and torch.allclose(v, values, atol=1e-5)
    assert torch.allclose(v_det, values, atol=1e-5)
    normal = torch.distributions.Normal(mean, torch.full_like(mean, std))
    assert torch.allclose(log_prob, normal.log_prob(actions).sum(dim=1), atol=1e-5)
    assert torch.allclose(lp_det, normal.log_prob(mean).sum(dim=1), atol=1e-5)

    # the exploration noise is N(0, std^2) around the mean, independently per dimension
    draws = fast._numpy_act(np.repeat(obs[:1], 20_000, axis=0))[0] - mean[0].numpy()
    assert np.all(np.abs(draws.mean(axis=0)) < 4 * std / math.sqrt(20_000))
    np.testing.assert_allclose(draws.std(axis=0), std, rtol=0.03)
    if draws.shape[1] > 1:
        assert np.abs(np.corrcoef(draws.T)[0, 1:]).max() < 0.03


def test_numpy_forward_policy_is_the_numpy_pass_when_bound_and_torchs_otherwise(tmp_path):
    from stable_baselines3 import PPO

    model = NumpyPPO(NumpyForwardPolicy, _box(2)(1), n_steps=64, batch_size=64, seed=4)
    obs = np.random.default_rng(2).uniform(-1, 1, (6, 4)).astype(np.float32)
    with torch.no_grad():
        a, v, lp = model.policy(torch.from_numpy(obs), deterministic=True)
        torch_mean = model.policy.get_distribution(torch.from_numpy(obs)).mode()
    ref = model._numpy_act(obs, deterministic=True)
    for x, y in zip((a, v, lp), ref, strict=True):
        np.testing.assert_array_equal(x.numpy(), y)
    assert torch.allclose(a, torch_mean, atol=1e-6)

    model.save(tmp_path / "p.zip")
    loaded = PPO.load(tmp_path / "p.zip", device="cpu")
    assert isinstance(loaded.policy, NumpyForwardPolicy)
    torch.manual_seed(0)
    with torch.no_grad():
        unbound = loaded.policy(torch.from_numpy(obs))
    torch.manual_seed(0)
    with torch.no_grad():
        stock = super(NumpyForwardPolicy, loaded.policy).forward(torch.from_numpy(obs))
    for x, y in zip(unbound, stock, strict=True):
        assert torch.equal(x, y)


class _Recorder:
    """A callback that records what a user's callback would see at every step."""

    def __new__(cls):
        from stable_baselines3.common.callbacks import BaseCallback

        class Recorder(BaseCallback):
            def __init__(self):
                super().__init__()
                self.seen = []
                self.loops = set()

            def _on_step(self):
                loc = self.locals
                self.loops.add("sb3" if "obs_tensor" in loc else "numpy")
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
                        [bool(i.get("TimeLimit.truncated")) for i in loc["infos"]],
                    )
                )
                return True

        return Recorder()


def _collect(model, n_steps, callback):
    from stable_baselines3.common.callbacks import CallbackList

    cb = CallbackList([callback])
    cb.init_callback(model)
    return model.collect_rollouts(model.env, cb, model.rollout_buffer, n_steps)


_BUFFER = (
    "observations",
    "actions",
    "rewards",
    "episode_starts",
    "values",
    "log_probs",
    "advantages",
    "returns",
)


def _sb3_loop_and_numpy_loop(make_vec, n_steps, batch_size):
    """The same model twice: on SB3's loop (NumpyForwardPolicy) and on the numpy loop."""
    from stable_baselines3.common.logger import configure

    models = []
    for policy in (NumpyForwardPolicy, "MlpPolicy"):
        m = NumpyPPO(policy, make_vec(), n_steps=n_steps, batch_size=batch_size, seed=2)
        m.set_logger(configure(None, []))
        m._setup_learn(10_000)
        models.append(m)
    models[1].policy.load_state_dict(models[0].policy.state_dict())
    return models


def _assert_same_rollouts(stock_model, lean_model, recs, n_steps, rounds=2):
    for _ in range(rounds):
        assert _collect(stock_model, n_steps, recs[0])
        assert _collect(lean_model, n_steps, recs[1])
        a, b = stock_model.rollout_buffer, lean_model.rollout_buffer
        for name in _BUFFER:
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
        assert b.full and b.pos == a.pos == n_steps
        np.testing.assert_array_equal(lean_model._last_obs, stock_model._last_obs)
        np.testing.assert_array_equal(
            lean_model._last_episode_starts, stock_model._last_episode_starts
        )
    assert recs[0].loops == {"sb3"} and recs[1].loops == {"numpy"}
    assert lean_model.num_timesteps == stock_model.num_timesteps
    assert [e["r"] for e in lean_model.ep_info_buffer] == [
        e["r"] for e in stock_model.ep_info_buffer
    ]
    assert len(recs[1].seen) == len(recs[0].seen) == rounds * n_steps
    for x, y in zip(recs[0].seen, recs[1].seen, strict=True):
        assert x[:2] == y[:2] and x[7:] == y[7:]
        for u, v in zip(x[2:7], y[2:7], strict=True):
            np.testing.assert_array_equal(u, v)


@pytest.mark.parametrize("n_envs", [1, 3])
def test_numpy_rollout_loop_fills_the_buffer_exactly_as_sb3s_loop(twin_fmu, n_envs):
    """NumpyPPO's loop against SB3's OnPolicyAlgorithm.collect_rollouts on the same forward pass.

    Episodes of 4 s (40 steps) end inside the 100-step rollouts, so the time-limit
    bootstrapping, the env resets and the episode-info buffer are exercised; two
    rollouts in a row check the state carried between them.
    """
    make = _fmu_vec(twin_fmu, seed=5, alpha=0.3, episode_seconds=4.0)
    stock_model, lean_model = _sb3_loop_and_numpy_loop(lambda: make(n_envs), 100, 50)
    recs = (_Recorder(), _Recorder())
    _assert_same_rollouts(stock_model, lean_model, recs, 100)
    a, b = stock_model.rollout_buffer, lean_model.rollout_buffer
    assert lean_model.num_timesteps == 200 * n_envs
    # episodes began at steps 120 and 160 of the second rollout; at the truncations (steps 119
    # and 159) the buffer holds the reward plus gamma * V(terminal obs), unlike the raw reward
    assert np.count_nonzero(a.episode_starts) == 2 * n_envs
    for step in (119, 159):
        raw = recs[1].seen[step][3]
        assert np.all(raw != b.rewards[step - 100])
        assert np.all(np.abs(raw - b.rewards[step - 100]) > 1e-3)
    assert len(lean_model.ep_info_buffer) == 5 * n_envs


@pytest.mark.parametrize("n_act", [2, 3])
def test_numpy_rollout_loop_fills_the_buffer_exactly_as_sb3s_loop_on_a_box_env(n_act):
    """The same on BoxEnv: multi-dimensional actions clipped per dimension, both episode ends."""
    stock_model, lean_model = _sb3_loop_and_numpy_loop(lambda: box_vec(3, n_act, seed=5), 64, 64)
    recs = (_Recorder(), _Recorder())
    _assert_same_rollouts(stock_model, lean_model, recs, 64)
    seen = recs[1].seen
    low, high = lean_model.action_space.low, lean_model.action_space.high
    clipped = np.stack([s[5] for s in seen])  # (steps, envs, n_act)
    assert clipped.shape[-1] == n_act
    for j in range(n_act):  # each dimension hit its own bounds
        assert clipped[..., j].min() == low[j] and clipped[..., j].max() == high[j]
    ends = [(s[4][e], s[8][e]) for s in seen for e in range(3)]
    assert (True, True) in ends and (True, False) in ends  # truncations and terminations


def test_numpy_rollout_loop_stops_when_a_callback_says_so(twin_fmu):
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure

    class StopAt(BaseCallback):
        def _on_step(self):
            return self.n_calls < 7

    m = NumpyPPO("MlpPolicy", _fmu_vec(twin_fmu)(2), n_steps=64, batch_size=64, seed=0)
    m.set_logger(configure(None, []))
    m._setup_learn(1000)
    assert _collect(m, 64, StopAt()) is False
    assert m.num_timesteps == 14


def test_saved_policy_is_a_plain_sb3_policy(tmp_path, twin_fmu):
    """The saved policy (rl.policy_io) rebuilds as a stock SB3 ``PPO``, acts the same, and holds
    the numpy Adam's state."""
    from rl.policy_io import read_policy, save_policy_files

    fast = NumpyPPO(
        "MlpPolicy", _fmu_vec(twin_fmu)(2), n_steps=64, batch_size=64, n_epochs=1, seed=0
    )
    fast.learn(256)
    assert fast._np_engine.step == 4  # 2 rollouts of 128 samples, 2 minibatches each, 1 epoch
    save_policy_files(fast, None, tmp_path)
    loaded = read_policy(tmp_path).build_model()
    assert type(loaded).__name__ == "PPO"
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


_ACT_IN_A_FRESH_PROCESS = """
import hashlib
import numpy as np
from rl.numpy_backend import kernels
rng = np.random.default_rng(0)
sizes = [(3, 64), (64, 64), (64, 1)]
flat = (rng.standard_normal(20000) * 0.3).astype(np.float32)
rows, off = [], 0
for n_in, n_out in sizes * 2:
    rows.append((off, off + n_out * n_in, n_in, n_out))
    off += n_out * n_in + n_out
tables = np.array(rows[:3], np.int64), np.array(rows[3:], np.int64)
x = rng.uniform(-1, 1, (4, 3)).astype(np.float32)
noise = rng.standard_normal((4, 1)).astype(np.float32)
out = kernels.act(x, flat, *tables, np.zeros(1, np.float32), noise)
print(hashlib.sha256(b"".join(o.tobytes() for o in out)).hexdigest())
"""


def test_a_freshly_compiled_forward_pass_computes_what_the_cached_one_computes(tmp_path):
    import os
    import subprocess
    import sys

    from rl_helpers import ROOT

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}  # empty: the first process compiles

    def run():
        return subprocess.run(
            [sys.executable, "-c", _ACT_IN_A_FRESH_PROCESS],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            check=True,
        ).stdout

    compiled, cached = run(), run()
    if not any(tmp_path.rglob("*.nbi")):  # the second process must load from the cache
        pytest.fail("the first process wrote no numba cache")
    assert compiled == cached
