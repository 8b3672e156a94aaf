"""rl.constrained: the Lagrangian penalty on saturated steps, the multiplier's update, a real training."""

from __future__ import annotations

import csv
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from records import ConditioningConfig
from rl.conditioned import AlphaEpisodes, AlphaSampler
from rl.constrained import LagrangeMultiplierCallback, SaturationPenalty, deterministic_saturation
from rl.trial import run_trial
from twin.env import Aero2PitchEnv
from twin.env_config import EnvConfig


def _hand_reward(alpha, info):
    """The paper's reward from the step's info (wear weight 0): -(1 - alpha) e - alpha p."""
    return -(1.0 - alpha) * info["e_norm"] - alpha * info["p_norm"]


@pytest.mark.parametrize(
    ("rate", "actions", "costs"),
    [
        # no safety layer: the plant gets 24 a, clipped to +-24 V; saturated iff |a| >= 1
        (None, [1.0, 0.5, -1.0, 1.3, -0.99, 0.0], [1, 0, 1, 1, 0, 0]),
        # a 100 V/s rate limit (10 V per 0.1 s step): 10, 20, 24 V; the cost is what the plant got
        (100.0, [1.0, 1.0, 1.0, 1.0], [0, 0, 1, 1]),
    ],
)
def test_the_penalty_is_the_multiplier_on_each_step_at_the_voltage_limit(
    twin_fmu, rate, actions, costs
):
    cfg = EnvConfig(alpha=0.3, fmu=str(twin_fmu), voltage_rate_limit_v_per_s=rate)
    env = SaturationPenalty(Aero2PitchEnv(cfg))
    try:
        env.reset(seed=4)
        env.lagrange_multiplier = 0.25
        for a, c in zip(actions, costs, strict=True):
            _, reward, _, _, info = env.step(np.array([a], dtype=np.float32))
            assert info["saturation_cost"] == c and info["lagrange_multiplier"] == 0.25
            assert reward == pytest.approx(_hand_reward(0.3, info) - 0.25 * c, abs=1e-12)
    finally:
        env.close()


class _Policy:
    """``predict`` returns the next of the given action batches (as SB3's, clipped to [-1, 1])."""

    def __init__(self, batches):
        self._batches = iter(batches)

    def predict(self, obs, deterministic=False):
        assert deterministic
        a = np.asarray(next(self._batches), dtype=np.float32).reshape(-1, 1)
        assert len(a) == len(obs)
        return np.clip(a, -1.0, 1.0), None


def test_deterministic_share_counts_the_actions_at_the_limit():
    obs = np.zeros((8, 3), dtype=np.float32)
    policy = _Policy([[1.0, -1.0, 0.999, 2.0, 0.0, -0.5, -3.0, 0.9]])
    assert deterministic_saturation(policy, obs, 1.0) == 4 / 8
    policy = _Policy([[0.95, 0.96, 0.5, 0.0]])
    assert deterministic_saturation(policy, obs[:4], 0.95) == 2 / 4


class _VecEnv:
    def __init__(self):
        self.set: list[float] = []

    def get_attr(self, name):
        assert name == "saturation_action"
        return [1.0, 1.0]

    def set_attr(self, name, value):
        assert name == "lagrange_multipliers" and len(value) == 1
        self.set.append(float(value[0]))


def test_the_multiplier_rises_by_the_excess_and_is_projected_on_zero():
    """Limit 0.1, step 0.5; shares 0.5, 0, 0, 0.25 of 4 states -> 0.2, 0.15, 0.1, 0.175 by hand;
    then shares 0 four times -> 0.125, 0.075, 0.025, 0 (not -0.025)."""
    shares = [[1, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0]] + [[0, 0, 0, 0]] * 4
    vec = _VecEnv()
    logged: dict[str, list[float]] = {}
    model = SimpleNamespace(
        rollout_buffer=SimpleNamespace(observations=np.zeros((2, 2, 3)), obs_shape=(3,)),
        policy=_Policy(shares),
        num_timesteps=0,
        get_env=lambda: vec,
        logger=SimpleNamespace(record=lambda k, v: logged.setdefault(k, []).append(v)),
    )
    cb = LagrangeMultiplierCallback(limit=0.1, lr=0.5)
    cb.init_callback(model)
    cb.on_training_start({}, {})
    for _ in shares:
        cb.on_rollout_end()
    expected = [0.2, 0.15, 0.1, 0.175, 0.125, 0.075, 0.025, 0.0]
    assert vec.set[0] == 0.0  # the first rollout trains unpenalized
    assert vec.set[1:] == pytest.approx(expected, abs=1e-12)
    assert logged["constraint/lagrange_multiplier"] == pytest.approx(expected, abs=1e-12)
    assert logged["constraint/saturation_share"] == [0.5, 0, 0, 0.25, 0, 0, 0, 0]


def test_a_real_constrained_training_penalizes_what_the_multiplier_says(make_trial, tiny_train):
    """Real PPO, 4 rollouts, a bound of 0 (any deterministic saturation raises the multiplier).
    The logged multiplier follows the update rule from the logged shares, and the record
    carries the config; each logged share is recomputed from the policy's Gaussian mean."""
    train = {
        **tiny_train,
        "total_timesteps": 512,
        "log_std_init": 1.0,
        "saturation_share_limit": 0.0,
        "lagrange_lr": 2.0,
    }
    d = make_trial(alpha=0.0, train=train)
    r = run_trial(d)
    assert r.status == "completed", r.error
    assert r.train_config["saturation_share_limit"] == 0.0 and r.train_config["lagrange_lr"] == 2.0
    with open(d / "logs" / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    shares = [float(x["constraint/saturation_share"]) for x in rows]
    lams = [float(x["constraint/lagrange_multiplier"]) for x in rows]
    assert len(rows) == 4
    lam = 0.0
    for s, logged in zip(shares, lams, strict=True):
        lam = max(0.0, lam + 2.0 * (s - 0.0))
        assert logged == pytest.approx(lam, abs=1e-12)


def _mean_at_the_limit(model) -> np.ndarray:
    """Per state of the rollout buffer: is the policy's Gaussian mean at the action limit 1
    (recomputed in torch, independently of rl.constrained's batched ``predict``)."""
    import torch

    buf = model.rollout_buffer
    obs = torch.as_tensor(buf.observations.reshape(-1, *buf.obs_shape))
    with torch.no_grad():
        mean = model.policy.get_distribution(obs).distribution.mean.numpy()[:, 0]
    return np.abs(mean) >= 1.0


def test_the_penalty_reaches_the_learner_and_the_share_is_the_gaussian_mean_at_the_limit(
    tmp_path, twin_fmu, tiny_train
):
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from records import TrainConfig
    from rl.train import train_policy

    seen: list[tuple[float, float, float]] = []  # (reward, hand reward, multiplier * cost)
    means_share: list[float] = []

    class Probe(BaseCallback):
        def _on_training_start(self):
            # an untrained policy's mean action is near 0: move it to the limit, so that about
            # half the states saturate and the multiplier has something to act on
            with torch.no_grad():
                self.model.policy.action_net.bias.fill_(1.0)

        def _on_step(self):
            for rew, info in zip(self.locals["rewards"], self.locals["infos"], strict=True):
                penalty = info["lagrange_multiplier"] * info["saturation_cost"]
                seen.append((float(rew), _hand_reward(0.0, info), penalty))
            return True

        def _on_rollout_end(self):
            means_share.append(float(np.mean(_mean_at_the_limit(self.model))))

    cfg = TrainConfig.from_dict(
        {**tiny_train, "total_timesteps": 512, "log_std_init": 1.0, "saturation_share_limit": 0.0}
    )
    out = train_policy(
        cfg,
        EnvConfig(alpha=0.0, fmu=str(twin_fmu)),
        3,
        tmp_path,
        lambda: None,
        extra_callbacks=[Probe()],
    )
    assert out.timesteps == 512
    with open(tmp_path / "logs" / "progress.csv") as f:
        logged = [float(x["constraint/saturation_share"]) for x in csv.DictReader(f)]
    assert logged == pytest.approx(means_share, abs=1e-12)
    assert 0 < logged[0] < 1  # the comparison means something
    penalties = [p for _, _, p in seen]
    assert any(p > 0 for p in penalties)  # the multiplier did act (else the test shows nothing)
    for rew, hand, p in seen:
        assert rew == pytest.approx(hand - p, abs=1e-6)


@pytest.mark.parametrize("conditioned", [False, True])
def test_a_training_whose_multiplier_stays_zero_is_the_unconstrained_one(
    make_trial, tiny_train, conditioned
):
    """The penalty and the multiplier's forward pass draw nothing: while the deterministic policy
    stays within the bound the constrained training is the unconstrained one, weight for weight
    (the zips differ only in the start time SB3 saves); conditioned on the simplex too, with its
    multiplier per cell and the front at every lattice weight."""
    fields = {}
    if conditioned:
        fields = {
            "conditioning": {
                "distribution": "simplex",
                "eval_grid_points": 3,
                "checkpoint_every": 0,
            }
        }
    plain = make_trial(alpha=0.3, seed=7, **fields)
    bound = make_trial(
        alpha=0.3, seed=7, train={**tiny_train, "saturation_share_limit": 0.5}, **fields
    )
    a, b = run_trial(plain), run_trial(bound)
    assert a.status == b.status == "completed", (a.error, b.error)
    with open(bound / "logs" / "progress.csv") as f:
        assert {float(r["constraint/lagrange_multiplier"]) for r in csv.DictReader(f)} == {0.0}
    assert a.objectives == b.objectives and a.actuator == b.actuator
    if conditioned:
        assert a.front is not None and b.front is not None and len(a.front.points) == 6
        assert a.front.points == b.front.points  # 6 lattice weights (3 per edge)
    from safetensors.torch import load_file

    pa, pb = load_file(plain / "policy.safetensors"), load_file(bound / "policy.safetensors")
    assert pa.keys() == pb.keys() and all((pa[k] == pb[k]).all() for k in pa)


def test_a_conditioned_penalty_charges_each_episode_its_weight_cell_s_multiplier(twin_fmu):
    """Cells of 10 bins of alpha by 10 of the wear weight: (0.25, 0.1) is cell 2 * 10 + 1 = 21,
    (0.05, 0.72) cell 0 * 10 + 7 = 7 (by hand); the multipliers are 0.01 x the cell's index."""
    cond = ConditioningConfig(distribution="simplex")
    cfg = EnvConfig(alpha=0.5, fmu=str(twin_fmu), observe_alpha=True, observe_wear=True)
    env = SaturationPenalty(AlphaEpisodes(Aero2PitchEnv(cfg), AlphaSampler(cond)), cond)
    try:
        env.lagrange_multipliers = np.arange(100) / 100.0
        for alpha, wear, cell in ((0.25, 0.1, 21), (0.05, 0.72, 7)):
            env.reset(seed=1, options={"alpha": alpha, "wear_weight": wear})
            u_prev = 0.0
            for a, c in ((1.0, 1), (0.2, 0), (-1.0, 1)):
                _, reward, _, _, info = env.step(np.array([a], dtype=np.float32))
                assert info["saturation_cell"] == cell and info["saturation_cost"] == c
                assert info["lagrange_multiplier"] == cell / 100.0
                e, p = info["e_norm"], info["p_norm"]
                hand = -((1 - alpha - wear) * e + alpha * p + wear * abs(info["u_v"] - u_prev) / 48)
                assert reward == pytest.approx(hand - cell / 100.0 * c, abs=1e-9)
                u_prev = info["u_v"]
        with pytest.raises(AttributeError, match="per weight cell"):
            env.lagrange_multiplier = 0.5
    finally:
        env.close()


class _CellsVecEnv(_VecEnv):
    def set_attr(self, name, value):
        assert name == "lagrange_multipliers"
        self.set.append(np.array(value))


def test_each_cell_s_multiplier_follows_the_share_of_its_own_states():
    """Limit 0.1, step 0.5, 2 steps x 2 envs. Rollout 1: cells (3, 5) both steps, saturated
    (1, 0) then (1, 1): cell 3 share 1 -> 0.45, cell 5 share 0.5 -> 0.2. Rollout 2: all four
    states in cell 3, none saturated -> 0.45 - 0.05 = 0.4; cell 5 unseen keeps 0.2 (by hand)."""
    vec = _CellsVecEnv()
    logged: dict[str, list[float]] = {}
    model = SimpleNamespace(
        rollout_buffer=SimpleNamespace(observations=np.zeros((2, 2, 3)), obs_shape=(3,)),
        policy=_Policy([[1, 0, 1, 1], [0, 0, 0, 0]]),
        num_timesteps=0,
        get_env=lambda: vec,
        logger=SimpleNamespace(record=lambda k, v: logged.setdefault(k, []).append(v)),
    )
    cb = LagrangeMultiplierCallback(limit=0.1, lr=0.5, n_cells=8)
    cb.init_callback(model)
    cb.on_training_start({}, {})
    for cells in ([[3, 5], [3, 5]], [[3, 3], [3, 3]]):
        cb.on_rollout_start()
        for row in cells:
            cb.update_locals({"infos": [{"saturation_cell": c} for c in row]})
            assert cb.on_step()
        cb.on_rollout_end()
    assert np.array_equal(vec.set[0], np.zeros(8))
    expected = [np.array([0, 0, 0, 0.45, 0, 0.2, 0, 0]), np.array([0, 0, 0, 0.4, 0, 0.2, 0, 0])]
    for got, want in zip(vec.set[1:], expected, strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert logged["constraint/saturation_share"] == [0.75, 0.0]
    assert logged["constraint/worst_cell_share"] == [1.0, 0.0]
    assert logged["constraint/lagrange_multiplier"] == pytest.approx([0.45, 0.4], abs=1e-12)


def test_a_real_conditioned_training_pays_and_updates_each_cell_s_multiplier(
    tmp_path, twin_fmu, tiny_train
):
    """Real PPO over the simplex (cells of 10 x 10 bins), bound 0, step 2, 4 rollouts. Each
    stored reward is the three-term reward minus the multiplier on saturated steps; each
    cell's multiplier is, by hand, 2 x the sum of its states' shares over the rollouts so far,
    with the shares recomputed from the Gaussian mean, and each step pays its cell's."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from records import TrainConfig
    from rl.train import train_policy

    cond = ConditioningConfig(distribution="simplex")
    seen: list[tuple[float, float, float]] = []  # (reward, hand reward, multiplier * cost)
    paid: list[tuple[int, int, float]] = []  # (rollout, cell, multiplier the step paid)
    cells: list[list[int]] = []
    hand = np.zeros(100)
    after: list[np.ndarray] = []  # the hand multipliers after each rollout

    class Probe(BaseCallback):
        def _on_training_start(self):
            with torch.no_grad():  # about half the states at the limit (as above)
                self.model.policy.action_net.bias.fill_(1.0)

        def _on_rollout_start(self):
            cells.clear()

        def _on_step(self):
            obs = np.asarray(self.model._last_obs, np.float64)  # the states the step started at
            row = []
            for o, rew, info in zip(obs, self.locals["rewards"], self.locals["infos"], strict=True):
                alpha, wear = (o[-2] + 1) / 2, (o[-1] + 1) / 2
                terms = (1 - alpha - wear) * info["e_norm"] + alpha * info["p_norm"]
                r_hand = -(terms + wear * info["d_norm"])
                seen.append(
                    (float(rew), r_hand, info["lagrange_multiplier"] * info["saturation_cost"])
                )
                cell = min(int(alpha * 10), 9) * 10 + min(int(wear * 10), 9)
                assert info["saturation_cell"] == cell
                paid.append((len(after), cell, info["lagrange_multiplier"]))
                row.append(cell)
            cells.append(row)
            return True

        def _on_rollout_end(self):
            sat = _mean_at_the_limit(self.model)
            flat = np.asarray(cells).reshape(-1)
            for c in set(flat.tolist()):
                hand[c] = max(0.0, hand[c] + 2.0 * float(np.mean(sat[flat == c])))
            after.append(hand.copy())

    cfg = TrainConfig.from_dict(
        {
            **tiny_train,
            "total_timesteps": 512,
            "log_std_init": 1.0,
            "saturation_share_limit": 0.0,
            "lagrange_lr": 2.0,
        }
    )
    env_cfg = EnvConfig(alpha=0.5, fmu=str(twin_fmu), observe_alpha=True, observe_wear=True)
    out = train_policy(
        cfg, env_cfg, 3, tmp_path, lambda: None, conditioning=cond, extra_callbacks=[Probe()]
    )
    assert out.timesteps == 512 and len(after) == 4
    with open(tmp_path / "logs" / "progress.csv") as f:
        logged = [float(x["constraint/lagrange_multiplier"]) for x in csv.DictReader(f)]
    assert logged == pytest.approx([a.max() for a in after], abs=1e-6)
    assert any(p > 0 for _, _, p in seen)  # the multipliers did act (else nothing is shown)
    for rew, r_hand, p in seen:
        assert rew == pytest.approx(r_hand - p, abs=1e-5)
    for k, cell, lam in paid:
        assert lam == pytest.approx(0.0 if k == 0 else after[k - 1][cell], abs=1e-6)


def test_saturation_profiles_recomputes_the_validation_share(make_trial, tiny_train):
    """studies/saturation_profiles.py rolls the saved policy out itself: on the validation
    profile it must find the share that the trial's own path (rl.evaluate.rollout, then
    rl.actuator) gives, for a policy moved to saturate most of the time; and it reads the
    multiplier log a constrained training wrote."""
    import importlib.util

    import torch

    from records import read_result
    from rl.actuator import actuator_metrics
    from rl.evaluate import rollout
    from twin.env_config import VALIDATION_SETTINGS

    path = Path(__file__).resolve().parents[2] / "studies" / "saturation_profiles.py"
    spec = importlib.util.spec_from_file_location("saturation_profiles", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    train = {**tiny_train, "log_std_init": 1.0, "saturation_share_limit": 0.0, "lagrange_lr": 2.0}
    d = make_trial(alpha=0.0, train=train)
    assert run_trial(d).status == "completed"
    res = read_result(d)
    env_cfg = dict(res.env_config)
    (recorded,) = mod.episode_shares(d, [0], {**env_cfg, **VALIDATION_SETTINGS})
    assert recorded == res.actuator.saturation_share
    from rl.policy_io import read_policy, save_policy_files

    model = read_policy(d).build_model()
    with torch.no_grad():
        model.policy.action_net.bias.fill_(2.0)
    save_policy_files(model, None, d)  # the trial trained without normalization
    (again,) = mod.episode_shares(d, [0], {**env_cfg, **VALIDATION_SETTINGS})
    val = Aero2PitchEnv(EnvConfig.from_dict({**env_cfg, **VALIDATION_SETTINGS}))
    try:
        trace = rollout(model, val)
    finally:
        val.close()
    expected = actuator_metrics(trace, u_max_v=24.0, i_max_a=2.0)["saturation_share"]
    assert expected > 0.5 and again == expected
    held = mod.episode_shares(d, [mod.HELD_OUT_SEED, mod.HELD_OUT_SEED + 1], env_cfg)
    assert len(held) == 2 and all(0.0 <= s <= 1.0 for s in held)
    with open(d / "logs" / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    share, lam = mod.multiplier_log(d, last=2)
    assert share == pytest.approx(
        np.mean([float(r["constraint/saturation_share"]) for r in rows[-2:]])
    )
    assert lam == float(rows[-1]["constraint/lagrange_multiplier"])
    plain = make_trial(alpha=0.0)
    assert run_trial(plain).status == "completed" and mod.multiplier_log(plain) is None
