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

A conditioned training serves every weight at once, and the weights differ
in how hard they drive the amplifier: the tracking-heavy ones saturate, the
energy-heavy ones never do. One multiplier would hold only the mean share
over the weights drawn. With ``conditioning`` there is one multiplier per
cell of the weights (:func:`rl.conditioned.weight_cells`, the reward
scale's cells: ``scale_bins`` bins of alpha, by as many of the wear weight
on the simplex): a step pays its episode's cell's multiplier, and each cell's
multiplier follows the deterministic share of that cell's states in the
rollout. Each weight is then held within its cell's mean, not on its own.

The multipliers start at 0, so a training whose deterministic policy never
saturates more than ``b`` is the unconstrained one. ``lam`` and ``s`` are
logged each rollout (``constraint/lagrange_multiplier`` and
``constraint/saturation_share`` in ``logs/progress.csv``; with cells the
largest multiplier, the share over all states, and
``constraint/worst_cell_share``). The validation
episode and the recorded objectives are those of the env without the penalty.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from records import ConditioningConfig

from .actuator import LIMIT_TOLERANCE, amplifier_limits
from .conditioned import n_weight_cells, weight_cells

__all__ = [
    "LagrangeMultiplierCallback",
    "SaturationPenalty",
    "deterministic_saturated",
    "deterministic_saturation",
]


class SaturationPenalty(gym.Wrapper):
    """``reward - lagrange_multiplier * [|u| at the voltage limit]`` on an Aero2PitchEnv.

    The multipliers are an attribute (``lagrange_multipliers``, one per weight
    cell, 0 at the start) that :class:`LagrangeMultiplierCallback` sets through
    the vector env. Without ``conditioning`` there is one cell; with it, a step
    pays the multiplier of its episode's weight cell
    (:func:`rl.conditioned.weight_cells`, fixed at each reset), and ``info`` gets
    that cell as ``saturation_cell``.

    Args:
        env: the training env (with ``conditioning``: wrapping an
            :class:`rl.conditioned.AlphaEpisodes`, which sets each episode's weights).
        conditioning: the conditioned trial's config (gives the cells), or ``None``.
    """

    def __init__(self, env: gym.Env, conditioning: ConditioningConfig | None = None):
        super().__init__(env)
        self._conditioning = conditioning
        n_cells = 1 if conditioning is None else n_weight_cells(conditioning)
        self.lagrange_multipliers = np.zeros(n_cells)
        self._cell = 0
        limits = amplifier_limits(env.unwrapped)
        #: The voltage [V] at or above which a step counts as saturated.
        self.saturation_v = limits["u_max_v"] * (1.0 - LIMIT_TOLERANCE)
        #: The same threshold on the action scale (the env applies ``u = config.u_max_v * a``).
        self.saturation_action = self.saturation_v / env.unwrapped.config.u_max_v

    @property
    def lagrange_multiplier(self) -> float:
        """The multiplier the current episode pays (its cell's)."""
        return float(self.lagrange_multipliers[self._cell])

    @lagrange_multiplier.setter
    def lagrange_multiplier(self, value: float) -> None:
        if len(self.lagrange_multipliers) != 1:
            raise AttributeError("a conditioned penalty has one multiplier per weight cell")
        self.lagrange_multipliers = np.array([float(value)])

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        if self._conditioning is not None:
            u = self.env.unwrapped
            self._cell = int(weight_cells(self._conditioning, u.alpha, u.wear_weight)[0])
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        cost = 1.0 if abs(info["u_v"]) >= self.saturation_v else 0.0
        lam = float(self.lagrange_multipliers[self._cell])
        info["saturation_cost"] = cost
        info["lagrange_multiplier"] = lam
        if self._conditioning is not None:
            info["saturation_cell"] = self._cell
        return obs, reward - lam * cost, terminated, truncated, info


def deterministic_saturated(policy: Any, observations: np.ndarray, threshold: float) -> np.ndarray:
    """Whether ``policy``'s deterministic action saturates at each of ``observations`` (bool, ``(n,)``).

    Args:
        policy: an SB3 policy (``predict(obs, deterministic=True)`` clips to the action space).
        observations: ``(n, obs_dim)``, as the policy sees them (normalized where the
            training normalizes).
        threshold: the action at or above which (in absolute value) the voltage is at its limit.
    """
    actions, _ = policy.predict(observations, deterministic=True)
    return np.abs(np.asarray(actions).reshape(len(observations), -1)[:, 0]) >= threshold


def deterministic_saturation(policy: Any, observations: np.ndarray, threshold: float) -> float:
    """The share of ``observations`` at which ``policy``'s deterministic action saturates
    (the mean of :func:`deterministic_saturated`)."""
    return float(np.mean(deterministic_saturated(policy, observations, threshold)))


class LagrangeMultiplierCallback(BaseCallback):
    """``lam <- max(0, lam + lr (s - limit))`` after each rollout, per weight cell (module docstring).

    With one cell (a per-weight trial) ``s`` is the share of all the rollout's
    states. With ``n_cells > 1`` (a conditioned trial, the envs wrapped in
    :class:`SaturationPenalty` with the same cells) each state's cell is read
    from the step's ``info["saturation_cell"]``, and every cell with states in
    the rollout is updated with the share of its own states; the others keep
    their multiplier.

    Args:
        limit: the bound ``b`` on the saturation share, in [0, 1).
        lr: the multiplier's step size per rollout (reward units per unit of share).
        n_cells: the number of weight cells (1: one multiplier).
    """

    def __init__(self, limit: float, lr: float, n_cells: int = 1):
        super().__init__()
        self.limit = limit
        self.lr = lr
        self.multipliers = np.zeros(n_cells)
        self.history: list[tuple[int, float, float]] = []
        """``(timesteps, deterministic share, largest multiplier after the update)`` per rollout."""
        self._threshold = 1.0
        self._cells: list[list[int]] = []

    @property
    def multiplier(self) -> float:
        """The largest multiplier (with one cell: the multiplier)."""
        return float(self.multipliers.max())

    def _on_training_start(self) -> None:
        self._threshold = float(min(self.training_env.get_attr("saturation_action")))
        self.training_env.set_attr("lagrange_multipliers", self.multipliers.copy())

    def _on_rollout_start(self) -> None:
        self._cells = []

    def _on_step(self) -> bool:
        if len(self.multipliers) > 1:
            self._cells.append([int(info["saturation_cell"]) for info in self.locals["infos"]])
        return True

    def _on_rollout_end(self) -> None:
        buf = self.model.rollout_buffer
        obs = buf.observations.reshape(-1, *buf.obs_shape)
        saturated = deterministic_saturated(self.model.policy, obs, self._threshold)
        share = float(np.mean(saturated))
        if len(self.multipliers) == 1:
            self.multipliers[0] = max(0.0, self.multipliers[0] + self.lr * (share - self.limit))
        else:
            # buffer rows are (step, env), as the steps' infos were collected
            cells = np.asarray(self._cells, dtype=np.int64).reshape(-1)
            if len(cells) != len(saturated):
                raise RuntimeError(
                    f"the rollout has {len(saturated)} states but the penalty reported "
                    f"{len(cells)} cells"
                )
            counts = np.bincount(cells, minlength=len(self.multipliers))
            over = np.bincount(cells, weights=saturated, minlength=len(self.multipliers))
            seen = counts > 0
            shares = over[seen] / counts[seen]
            self.multipliers[seen] = np.maximum(
                0.0, self.multipliers[seen] + self.lr * (shares - self.limit)
            )
            self.logger.record("constraint/worst_cell_share", float(shares.max()))
        self.training_env.set_attr("lagrange_multipliers", self.multipliers.copy())
        self.history.append((int(self.num_timesteps), share, self.multiplier))
        self.logger.record("constraint/saturation_share", share)
        self.logger.record("constraint/lagrange_multiplier", self.multiplier)
