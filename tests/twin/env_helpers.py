"""Helpers of the env tests (imported as ``env_helpers``: the tests folder is on sys.path)."""

from __future__ import annotations

import json

import numpy as np


def rollout(env, seed: int, n: int = 150) -> list:
    """Everything an episode shows (observations, rewards, infos) as comparable values."""
    obs, info = env.reset(seed=seed)
    out = [obs.tobytes(), json.dumps(info, sort_keys=True)]
    rng = np.random.default_rng(99)
    for _ in range(n):
        obs, r, _, _, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        out += [obs.tobytes(), repr(r), json.dumps(info, sort_keys=True)]
    return out
