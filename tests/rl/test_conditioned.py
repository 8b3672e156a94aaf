"""Alpha drawn per episode: the sampler's distributions, the reset wrapper in a vector env, per-alpha reward scale.

Expected values: the distributions' own definitions checked with scipy
(Kolmogorov-Smirnov, chi-square), the reward formula of plant.md written out,
and SB3's running-variance definition (prior count 1e-4, mean 0, variance 1)
written as the closed-form pooled variance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from records import ConditioningConfig
from rl.conditioned import AlphaEpisodes, AlphaSampler, make_conditioned_vec_env
from rl.numpy_backend.vec_env import LeanDummyVecEnv
from twin.env import Aero2PitchEnv, EnvConfig

P_MAX = 96.0


def _hand_reward(alpha: float, info: dict) -> float:
    e = min(abs(math.radians(info["theta_deg"] - info["theta_ref_deg"])) / (math.pi / 2), 1.0)
    p = min(info["power_w"] / P_MAX, 1.0)
    return -(1 - alpha) * e - alpha * p


def _draws(cfg: ConditioningConfig, n: int = 20000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s = AlphaSampler(cfg)
    return np.array([s.draw(rng) for _ in range(n)])


# -- the sampler -------------------------------------------------------------------------------
def test_uniform_draws_are_uniform_on_the_range():
    x = _draws(ConditioningConfig(alpha_low=0.2, alpha_high=0.7, distribution="uniform"))
    assert x.min() >= 0.2 and x.max() <= 0.7
    assert stats.kstest(x, stats.uniform(loc=0.2, scale=0.5).cdf).pvalue > 1e-3


def test_bins_draw_each_bin_by_its_weight_and_uniformly_within():
    x = _draws(ConditioningConfig(distribution="bins", weights=[1, 0, 3, 4]))
    counts = np.histogram(x, bins=[0, 0.25, 0.5, 0.75, 1.0])[0]
    assert counts[1] == 0
    expected = np.array([1, 3, 4]) / 8 * len(x)
    assert stats.chisquare(counts[[0, 2, 3]], expected).pvalue > 1e-3
    third = x[(x >= 0.5) & (x < 0.75)]
    assert stats.kstest(third, stats.uniform(loc=0.5, scale=0.25).cdf).pvalue > 1e-3


def test_discrete_draws_only_the_listed_alphas_equally():
    x = _draws(ConditioningConfig(distribution="discrete", alphas=[0.0, 0.5, 0.9]))
    values, counts = np.unique(x, return_counts=True)
    assert values.tolist() == [0.0, 0.5, 0.9]
    assert stats.chisquare(counts).pvalue > 1e-3


# -- the wrapper in a vector env ---------------------------------------------------------------
def _vec(twin_fmu, cond: ConditioningConfig, seed: int, n_envs: int = 2):
    cfg = EnvConfig(alpha=0.5, fmu=str(twin_fmu), observe_alpha=True, episode_seconds=1.0)
    return make_conditioned_vec_env(
        lambda: Aero2PitchEnv(cfg), cond, n_envs, seed, LeanDummyVecEnv, 0.99
    )


def _episode_alphas(vec) -> list[list[float]]:
    return [vec.envs[i].env.episode_alphas for i in range(vec.num_envs)]  # under Monitor


def test_every_auto_reset_draws_and_alpha_holds_within_the_episode(twin_fmu):
    vec = _vec(twin_fmu, ConditioningConfig(), seed=3)
    try:
        obs = vec.reset()
        rng = np.random.default_rng(0)
        episode = [0, 0]
        for _ in range(35):  # 10-step episodes: three auto-resets per env
            before = obs.copy()
            obs, rewards, dones, infos = vec.step(rng.uniform(-1, 1, (2, 1)).astype(np.float32))
            for i in range(2):
                alpha = _episode_alphas(vec)[i][episode[i]]
                assert before[i, 3] == np.float32(2 * alpha - 1)
                assert rewards[i] == pytest.approx(_hand_reward(alpha, infos[i]), abs=1e-6)
                if dones[i]:
                    assert infos[i]["terminal_observation"][3] == before[i, 3]
                    episode[i] += 1
                    new = _episode_alphas(vec)[i][episode[i]]
                    assert obs[i, 3] == np.float32(2 * new - 1) and new != alpha
                else:
                    assert obs[i, 3] == before[i, 3]  # never mid-episode
        alphas = _episode_alphas(vec)
        assert [len(a) for a in alphas] == [4, 4] and alphas[0] != alphas[1]
    finally:
        vec.close()


def test_alpha_draws_are_seeded_per_env(twin_fmu):
    def draws(seed):
        vec = _vec(twin_fmu, ConditioningConfig(), seed)
        try:
            vec.reset()
            for _ in range(25):
                vec.step(np.zeros((2, 1), np.float32))
            return _episode_alphas(vec)
        finally:
            vec.close()

    a, b, c = draws(5), draws(5), draws(6)
    assert a == b and a != c
    assert a[1][0] == c[0][0]  # env 1 of seed 5 is seeded 6, as env 0 of seed 6


def test_a_caller_given_alpha_is_kept(twin_fmu):
    cfg = EnvConfig(alpha=0.5, fmu=str(twin_fmu), observe_alpha=True)
    env = AlphaEpisodes(Aero2PitchEnv(cfg), AlphaSampler(ConditioningConfig()), seed=0)
    try:
        obs, _ = env.reset(seed=1, options={"alpha": 0.25})
        assert obs[3] == np.float32(-0.5) and env.unwrapped.alpha == 0.25
    finally:
        env.close()


def test_the_wrapper_needs_the_alpha_observation(twin_fmu):
    env = Aero2PitchEnv(EnvConfig(alpha=0.5, fmu=str(twin_fmu)))
    try:
        with pytest.raises(ValueError, match="observe_alpha"):
            AlphaEpisodes(env, AlphaSampler(ConditioningConfig()))
    finally:
        env.close()


# -- per-alpha reward scale --------------------------------------------------------------------
def _pooled_var(returns: list[float], prior: float = 1e-4) -> float:
    """SB3 RunningMeanStd's variance after these samples: the pooled variance with a prior
    of weight 1e-4, mean 0, variance 1."""
    x = np.asarray(returns)
    n = len(x)
    m2 = prior * 1.0 + n * x.var() + x.mean() ** 2 * prior * n / (prior + n)
    return m2 / (prior + n)


def test_per_alpha_scale_divides_by_the_running_std_of_the_bins_returns(twin_fmu):
    cond = ConditioningConfig(reward_scale="per_alpha", scale_bins=4)
    vec = _vec(twin_fmu, cond, seed=1)
    gamma = 0.99
    try:
        obs = vec.reset()
        ret = np.zeros(2)
        seen: dict[int, list[float]] = {k: [] for k in range(4)}
        rng = np.random.default_rng(2)
        episode = [0, 0]
        for _ in range(40):
            obs, scaled, dones, infos = vec.step(rng.uniform(-1, 1, (2, 1)).astype(np.float32))
            for i in range(2):
                alpha = _episode_alphas(vec)[i][episode[i]]
                raw = _hand_reward(alpha, infos[i])
                k = min(int(alpha * 4), 3)
                ret[i] = ret[i] * gamma + raw
                seen[k].append(ret[i])
                expected = raw / math.sqrt(_pooled_var(seen[k]) + 1e-8)
                assert scaled[i] == pytest.approx(expected, rel=1e-6, abs=1e-9)
                if dones[i]:
                    ret[i] = 0.0
                    episode[i] += 1
        assert sum(len(v) > 0 for v in seen.values()) >= 2
    finally:
        vec.close()


# -- the weight simplex (three reward terms) ---------------------------------------------------
def _hand_reward3(alpha: float, wear: float, info: dict, u_prev: float) -> float:
    e = min(abs(math.radians(info["theta_deg"] - info["theta_ref_deg"])) / (math.pi / 2), 1.0)
    p = min(info["power_w"] / P_MAX, 1.0)
    d = abs(info["u_v"] - u_prev) / 48.0
    return -((1 - alpha - wear) * e + alpha * p + wear * d)


@pytest.mark.parametrize("concentration", [None, (3.0, 1.0, 0.5)])
def test_simplex_draws_follow_the_dirichlet_marginals(concentration):
    """A Dirichlet(c) weight's marginal is Beta(c_i, sum(c) - c_i) (scipy's Beta)."""
    cfg = ConditioningConfig(distribution="simplex", concentration=concentration)
    c = np.asarray(cfg.concentration)
    s, rng = AlphaSampler(cfg), np.random.default_rng(0)
    draws = [s.draw_options(rng) for _ in range(20000)]
    alpha = np.array([d["alpha"] for d in draws])
    wear = np.array([d["wear_weight"] for d in draws])
    assert (alpha >= 0).all() and (wear >= 0).all() and (alpha + wear <= 1 + 1e-12).all()
    for x, i in ((alpha, 1), (wear, 2), (1 - alpha - wear, 0)):
        assert stats.kstest(x, stats.beta(c[i], c.sum() - c[i]).cdf).pvalue > 1e-3


def _simplex_vec(twin_fmu, cond: ConditioningConfig, seed: int):
    cfg = EnvConfig(
        alpha=0.5, fmu=str(twin_fmu), observe_alpha=True, observe_wear=True, episode_seconds=1.0
    )
    return make_conditioned_vec_env(
        lambda: Aero2PitchEnv(cfg), cond, 2, seed, LeanDummyVecEnv, 0.99
    )


def test_simplex_episodes_draw_both_weights_at_every_reset_and_reward_three_terms(twin_fmu):
    vec = _simplex_vec(twin_fmu, ConditioningConfig(distribution="simplex"), seed=4)
    try:
        obs = vec.reset()
        rng = np.random.default_rng(1)
        episode, u_prev = [0, 0], [0.0, 0.0]
        for _ in range(25):
            before = obs.copy()
            obs, rewards, dones, infos = vec.step(rng.uniform(-1, 1, (2, 1)).astype(np.float32))
            for i in range(2):
                w = vec.envs[i].env
                alpha, wear = w.episode_alphas[episode[i]], w.episode_wear_weights[episode[i]]
                assert before[i, 3] == np.float32(2 * alpha - 1)
                assert before[i, 4] == np.float32(2 * wear - 1)
                expected = _hand_reward3(alpha, wear, infos[i], u_prev[i])
                assert rewards[i] == pytest.approx(expected, abs=1e-6)
                u_prev[i] = infos[i]["u_v"]
                if dones[i]:
                    episode[i] += 1
                    u_prev[i] = 0.0
        wears = vec.envs[0].env.episode_wear_weights
        assert len(set(wears)) == len(wears) == 3  # a fresh draw each episode
    finally:
        vec.close()


def test_simplex_conditioning_needs_the_wear_observation(twin_fmu):
    env = Aero2PitchEnv(EnvConfig(alpha=0.5, fmu=str(twin_fmu), observe_alpha=True))
    try:
        with pytest.raises(ValueError, match="observe_wear"):
            AlphaEpisodes(env, AlphaSampler(ConditioningConfig(distribution="simplex")))
    finally:
        env.close()


def test_per_alpha_scale_on_the_simplex_keeps_one_statistic_per_weight_cell(twin_fmu):
    cond = ConditioningConfig(distribution="simplex", reward_scale="per_alpha", scale_bins=3)
    vec = _simplex_vec(twin_fmu, cond, seed=2)
    gamma = 0.99
    try:
        vec.reset()
        ret = np.zeros(2)
        seen: dict[int, list[float]] = {}
        rng = np.random.default_rng(3)
        episode, u_prev = [0, 0], [0.0, 0.0]
        for _ in range(40):
            _, scaled, dones, infos = vec.step(rng.uniform(-1, 1, (2, 1)).astype(np.float32))
            for i in range(2):
                w = vec.venv.envs[i].env
                alpha, wear = w.episode_alphas[episode[i]], w.episode_wear_weights[episode[i]]
                raw = _hand_reward3(alpha, wear, infos[i], u_prev[i])
                u_prev[i] = infos[i]["u_v"]
                k = min(int(alpha * 3), 2) * 3 + min(int(wear * 3), 2)
                ret[i] = ret[i] * gamma + raw
                seen.setdefault(k, []).append(ret[i])
                expected = raw / math.sqrt(_pooled_var(seen[k]) + 1e-8)
                assert scaled[i] == pytest.approx(expected, rel=1e-5, abs=1e-8)
                if dones[i]:
                    ret[i], u_prev[i] = 0.0, 0.0
                    episode[i] += 1
        assert len(vec.stats) == 9 and len(seen) >= 2
    finally:
        vec.close()
