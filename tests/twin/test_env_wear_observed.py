"""The wear weight per episode (``reset(options={"wear_weight": w})``) and its observation.

Expected values: the three-term reward of docs/plant.md written out here
(``-((1 - alpha - w) e + alpha p + w d)``, ``d = |u_k - u_k-1| / 48 V``),
the scaling ``2 w - 1``, and the env with a fixed ``wear_weight`` (same seed,
same actions), which a per-episode weight must reproduce step for step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.env import Aero2PitchEnv, EnvConfig, EnvConfigError, ResetOptionError

P_MAX, D_SCALE = 96.0, 48.0


def _hand_reward(alpha: float, wear: float, info: dict, u_prev: float) -> float:
    e = min(abs(math.radians(info["theta_deg"] - info["theta_ref_deg"])) / (math.pi / 2), 1.0)
    p = min(info["power_w"] / P_MAX, 1.0)
    d = abs(info["u_v"] - u_prev) / D_SCALE
    return -((1 - alpha - wear) * e + alpha * p + wear * d)


def _actions(n: int, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.1, 1.1, (n, 1)).astype(np.float32)


def test_the_wear_observation_has_five_entries_and_passes_the_checkers(twin_fmu):
    from gymnasium.utils.env_checker import check_env

    env = Aero2PitchEnv(
        EnvConfig(alpha=0.2, fmu=str(twin_fmu), observe_alpha=True, observe_wear=True)
    )
    try:
        assert env.observation_space.shape == (5,)
        check_env(env, skip_render_check=True)
    finally:
        env.close()


@pytest.mark.parametrize(("alpha", "wear"), [(0.0, 0.0), (0.2, 0.5), (0.0, 1.0), (0.3, 0.7)])
def test_a_per_episode_wear_weight_rewards_as_the_fixed_weight_env(make, alpha, wear):
    cond = make(alpha=0.5, observe_alpha=True, observe_wear=True, episode_seconds=10.0)
    fixed = make(alpha=alpha, wear_weight=wear, episode_seconds=10.0)
    oc, _ = cond.reset(seed=5, options={"alpha": alpha, "wear_weight": wear})
    of, _ = fixed.reset(seed=5)
    assert oc[:3].tobytes() == of.tobytes()
    assert (oc[3], oc[4]) == (np.float32(2 * alpha - 1), np.float32(2 * wear - 1))
    assert (cond.alpha, cond.wear_weight) == (alpha, wear)
    u_prev = 0.0
    for a in _actions(100):
        oc, rc, _, trunc, ic = cond.step(a)
        of, rf, _, _, _ = fixed.step(a)
        assert rc == rf and oc[:3].tobytes() == of.tobytes()
        assert oc[4] == np.float32(2 * wear - 1)
        assert rc == pytest.approx(_hand_reward(alpha, wear, ic, u_prev), abs=1e-12)
        u_prev = ic["u_v"]
    assert trunc


def test_a_reset_without_the_option_takes_the_configured_wear_weight(make):
    env = make(alpha=0.1, wear_weight=0.25, observe_alpha=True, observe_wear=True)
    env.reset(seed=0, options={"alpha": 0.3, "wear_weight": 0.6})
    obs, _ = env.reset(seed=0)
    assert env.wear_weight == 0.25 and obs[4] == np.float32(-0.5) and obs[3] == np.float32(-0.8)


def test_a_bad_wear_option_is_refused_naming_it_before_anything_changes(make):
    env = make(alpha=0.4, observe_alpha=True, observe_wear=True)
    env.reset(seed=0, options={"alpha": 0.2, "wear_weight": 0.3})
    env.step(np.zeros(1, np.float32))
    for bad in (1.5, -0.1, float("nan"), "0.3", True):
        with pytest.raises(ResetOptionError) as exc:
            env.reset(options={"alpha": 0.1, "wear_weight": bad})
        assert exc.value.option == "wear_weight"
    with pytest.raises(ResetOptionError, match="exceeds 1") as exc:
        env.reset(options={"alpha": 0.6, "wear_weight": 0.5})
    assert exc.value.option == "wear_weight"
    assert (env.alpha, env.wear_weight, env.elapsed_steps) == (0.2, 0.3, 1)


def test_observe_wear_needs_the_alpha_observation_and_old_configs_read():
    with pytest.raises(EnvConfigError) as exc:
        EnvConfig(alpha=0.1, observe_wear=True)
    assert exc.value.field == "observe_wear"
    with pytest.raises(EnvConfigError) as exc:
        EnvConfig(alpha=0.1, observe_alpha=True, observe_wear="yes")
    assert exc.value.field == "observe_wear"
    cfg = EnvConfig(alpha=0.1, observe_alpha=True, observe_wear=True)
    assert EnvConfig.from_dict(cfg.to_dict()) == cfg
    old = {k: v for k, v in EnvConfig(alpha=0.1).to_dict().items() if k != "observe_wear"}
    assert EnvConfig.from_dict(old).observe_wear is False  # records written before the field
