"""Training against the saturation constraint: a Lagrangian penalty on the steps at the voltage limit.

A study's constraint ``saturation_share <= b`` is checked on the validation
episode of the trained policy; Ax and the feasibility guards can only avoid
the weights whose trainings break it. ``TrainConfig.saturation_share_limit
= b`` lets the training itself keep it, in the manner of PPO-Lagrangian
(Ray, Achiam and Amodei, "Benchmarking Safe Exploration in Deep
Reinforcement Learning", 2019):

* :class:`SaturationPenalty` wraps each training env and subtracts
  ``lam * c_k`` from the reward of step ``k``, where ``c_k = 1`` when the
  voltage the plant received is at the amplifier's limit (the definition of
  ``saturation_share`` in :mod:`rl.actuator`) and ``0`` otherwise; ``info``
  gets ``saturation_cost`` (``c_k``) and ``lagrange_multiplier`` (``lam``).
* :class:`LagrangeMultiplierCallback` updates ``lam`` after every rollout by
  projected gradient ascent on the dual,
  ``lam <- max(0, lam + lr * (s - b))``, and sets it in every env for the
  next rollout. ``s`` is the share of the rollout's states at which the
  *deterministic* policy (the one validation measures) saturates, computed in
  one batched forward pass over the rollout buffer's observations. The
  stochastic policy's own share is higher by its exploration noise, and a
  multiplier driven by it would hold the mean action far from the limit;
  the penalty still acts through the sampled actions, the only ones the
  reward sees.

The multiplier starts at 0, so a training whose deterministic policy never
saturates more than ``b`` is the unconstrained one. ``lam`` and ``s`` are
logged each rollout (``constraint/lagrange_multiplier`` and
``constraint/saturation_share`` in ``logs/progress.csv``). The validation
episode and the recorded objectives are those of the env without the penalty.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from .actuator import LIMIT_TOLERANCE, amplifier_limits

__all__ = ["LagrangeMultiplierCallback", "SaturationPenalty", "deterministic_saturation"]


class SaturationPenalty(gym.Wrapper):
    """``reward - lagrange_multiplier * [|u| at the voltage limit]`` on an Aero2PitchEnv.

    The multiplier is an attribute (``lagrange_multiplier``, 0 at the start)
    that :class:`LagrangeMultiplierCallback` sets through the vector env.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.lagrange_multiplier = 0.0
        limits = amplifier_limits(env.unwrapped)
        #: The voltage [V] at or above which a step counts as saturated.
        self.saturation_v = limits["u_max_v"] * (1.0 - LIMIT_TOLERANCE)
        #: The same threshold on the action scale (the env applies ``u = config.u_max_v * a``).
        self.saturation_action = self.saturation_v / env.unwrapped.config.u_max_v

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        cost = 1.0 if abs(info["u_v"]) >= self.saturation_v else 0.0
        info["saturation_cost"] = cost
        info["lagrange_multiplier"] = self.lagrange_multiplier
        return obs, reward - self.lagrange_multiplier * cost, terminated, truncated, info


def deterministic_saturation(policy: Any, observations: np.ndarray, threshold: float) -> float:
    """The share of ``observations`` at which ``policy``'s deterministic action saturates.

    Args:
        policy: an SB3 policy (``predict(obs, deterministic=True)`` clips to the action space).
        observations: ``(n, obs_dim)``, as the policy sees them (normalized where the
            training normalizes).
        threshold: the action at or above which (in absolute value) the voltage is at its limit.
    """
    actions, _ = policy.predict(observations, deterministic=True)
    return float(
        np.mean(np.abs(np.asarray(actions).reshape(len(observations), -1)[:, 0]) >= threshold)
    )


class LagrangeMultiplierCallback(BaseCallback):
    """``lam <- max(0, lam + lr (s - limit))`` after each rollout (module docstring).

    Args:
        limit: the bound ``b`` on the saturation share, in [0, 1).
        lr: the multiplier's step size per rollout (reward units per unit of share).
    """

    def __init__(self, limit: float, lr: float):
        super().__init__()
        self.limit = limit
        self.lr = lr
        self.multiplier = 0.0
        self.history: list[tuple[int, float, float]] = []
        """``(timesteps, deterministic share, multiplier after the update)`` per rollout."""
        self._threshold = 1.0

    def _on_training_start(self) -> None:
        self._threshold = float(min(self.training_env.get_attr("saturation_action")))
        self.training_env.set_attr("lagrange_multiplier", self.multiplier)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        buf = self.model.rollout_buffer
        obs = buf.observations.reshape(-1, *buf.obs_shape)
        share = deterministic_saturation(self.model.policy, obs, self._threshold)
        self.multiplier = max(0.0, self.multiplier + self.lr * (share - self.limit))
        self.training_env.set_attr("lagrange_multiplier", self.multiplier)
        self.history.append((int(self.num_timesteps), share, self.multiplier))
        self.logger.record("constraint/saturation_share", share)
        self.logger.record("constraint/lagrange_multiplier", self.multiplier)
