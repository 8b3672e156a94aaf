"""Behaviour cloning: an alpha-conditioned PPO policy fitted to a teacher's actions.

The student is the policy network an alpha-conditioned trial trains (SB3's ``MlpPolicy`` of
the trial's :class:`records.TrainConfig`, built by the trial's backend, no observation
normalization), so what comes out is a normal saved policy (:mod:`rl.policy_io`) that every
command reading a trial folder accepts.

* :func:`new_student`: that network, untrained, for an env config's observation.
* :func:`fit_actor`: regression of the actor's mean (the deterministic action) on the
  teacher's actions, Adam on the mean squared error; the exploration ``log_std`` is then set
  to the log of the residual's root mean square (the maximum-likelihood Gaussian around the
  fitted mean), so a fine-tuning run explores at the scale of the fit's own error.
* :func:`student_actor`: ``obs -> action`` of the deterministic policy (what a rollout
  applies), e.g. for a DAgger rollout that a teacher labels.
* :func:`cloned_trainer`: a ``trainer`` for :func:`rl.trial.run_trial` that hands it a fitted
  student instead of training PPO, so the trial folder, its validation and test fronts and
  its result record are those of any conditioned trial.

The data are arrays (observations, the teacher's actions in env units); where they come
from is the caller's business (``studies/distill.py`` records them with the causal NMPC,
:mod:`baselines.demonstrations`). Nothing here imports ``baselines``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .errors import TrialConfigError

__all__ = ["cloned_trainer", "fit_actor", "new_student", "student_actor"]


def _spaces_env(observation_space: Any, action_space: Any) -> Any:
    import gymnasium

    class SpacesOnly(gymnasium.Env):
        def __init__(self) -> None:
            self.observation_space, self.action_space = observation_space, action_space

        def step(self, action: Any) -> Any:
            raise RuntimeError("a student network is fitted, not stepped")

        def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
            raise RuntimeError("a student network is fitted, not stepped")

    return SpacesOnly()


def new_student(cfg: Any, env_cfg: Any, seed: int) -> Any:
    """The untrained policy of a trial with ``cfg`` on ``env_cfg``'s observation (torch's
    threads set to ``cfg.torch_threads``, as :func:`rl.train.train_policy` sets them).

    Args:
        cfg: the trial's :class:`records.TrainConfig` (network, backend, PPO settings).
        env_cfg: the trial's training :class:`twin.env_config.EnvConfig`.
        seed: seeds the network's initialization.

    Raises:
        TrialConfigError: ``cfg.normalize`` (the student has no observation statistics).
    """
    import torch
    from gymnasium import spaces

    from twin.env import Aero2PitchEnv

    from .backends import get_backend

    torch.set_num_threads(cfg.torch_threads)  # as train_policy: the trial's thread count
    if cfg.algorithm != "ppo":
        raise TrialConfigError(
            "train.algorithm", 'a cloned student is a PPO actor: needs algorithm "ppo"'
        )
    if cfg.normalize:
        raise TrialConfigError(
            "train.normalize", "a cloned policy is fitted on raw observations: needs false"
        )
    probe = Aero2PitchEnv(env_cfg)
    try:
        obs_space, act_space = probe.observation_space, probe.action_space
    finally:
        probe.close()
    obs_space = spaces.Box(obs_space.low, obs_space.high, obs_space.shape, obs_space.dtype)
    backend = get_backend(cfg.backend)
    vec = backend.vec_env_class()(
        [lambda: _spaces_env(obs_space, act_space) for _ in range(cfg.n_envs)]
    )
    model = backend.build(cfg, vec, seed)
    model.env = None
    return model


def _actor_mean(policy: Any, x: Any) -> Any:
    from stable_baselines3.common.policies import BaseModel

    features = BaseModel.extract_features(policy, x, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def fit_actor(
    model: Any,
    observations: np.ndarray,
    actions: np.ndarray,
    *,
    epochs: int = 100,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    seed: int = 0,
    set_log_std: bool = True,
) -> dict[str, Any]:
    """Fit the actor's mean of ``model`` to ``actions`` at ``observations`` (in place).

    Only the actor (its MLP and ``action_net``) is trained; the critic and the policy's own
    optimizer state are left as they are. The loss is the mean squared error of the
    unclipped mean against the target; a target at +-1 is met by any mean beyond it (the
    env clips), so a mean past the bound on the target's side costs nothing.

    Args:
        model: an SB3 PPO model (:func:`new_student`, or a fitted one to continue).
        observations: ``(n, obs_dim)``, the observations as the env gives them.
        actions: ``(n,)`` or ``(n, 1)``, the teacher's actions in env units.
        epochs, batch_size, learning_rate: Adam's schedule (constant rate).
        seed: the minibatch order.
        set_log_std: set ``log_std`` to the log of the fit's root-mean-square residual.

    Returns:
        ``{"epochs", "samples", "rmse", "loss_curve", "seconds", "log_std"}``: the final
        root-mean-square error of the clipped mean (the action applied) over the data, the
        mean loss of every epoch.
    """
    import torch

    policy = model.policy
    obs = torch.as_tensor(np.asarray(observations, dtype=np.float32))
    target = torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(-1, 1))
    if obs.ndim != 2 or obs.shape[1] != policy.observation_space.shape[0]:
        raise ValueError(
            f"observations of shape {tuple(obs.shape)}, the policy observes "
            f"{policy.observation_space.shape}"
        )
    if len(obs) != len(target) or not len(obs):
        raise ValueError(f"{len(obs)} observations, {len(target)} actions")
    params = list(policy.mlp_extractor.policy_net.parameters()) + list(
        policy.action_net.parameters()
    )
    opt = torch.optim.Adam(params, lr=learning_rate)
    gen = torch.Generator().manual_seed(int(seed))
    lo, hi = float(policy.action_space.low[0]), float(policy.action_space.high[0])
    upper, lower = target >= hi, target <= lo
    policy.set_training_mode(True)
    curve = []
    t0 = time.perf_counter()
    n = len(obs)
    for _ in range(int(epochs)):
        order = torch.randperm(n, generator=gen)
        total = 0.0
        for start in range(0, n, batch_size):
            idx = order[start : start + batch_size]
            mean = _actor_mean(policy, obs[idx])
            err = mean - target[idx]
            # past the bound on the target's side the env applies the bound: no loss
            err = torch.where(upper[idx], torch.clamp(err, max=0.0), err)
            err = torch.where(lower[idx], torch.clamp(err, min=0.0), err)
            loss = (err * err).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        curve.append(total / n)
    policy.set_training_mode(False)
    with torch.no_grad():
        applied = torch.clamp(_actor_mean(policy, obs), lo, hi)
        rmse = float(torch.sqrt(torch.mean((applied - target) ** 2)))
        if set_log_std:
            policy.log_std.fill_(float(np.log(max(rmse, 1e-3))))
    return {
        "epochs": int(epochs),
        "samples": int(n),
        "rmse": rmse,
        "loss_curve": curve,
        "seconds": time.perf_counter() - t0,
        "log_std": float(policy.log_std.detach().reshape(-1)[0]),
    }


def student_actor(model: Any) -> Callable[[np.ndarray], float]:
    """``act(obs) -> action`` (a float in env units) of the deterministic policy, as a
    rollout applies it (:func:`rl.evaluate.deterministic_actor`)."""
    from .evaluate import deterministic_actor

    act = deterministic_actor(model)
    return lambda obs: float(np.asarray(act(obs)).reshape(-1)[0])


def cloned_trainer(model: Any, env_steps: int, seconds: float) -> Callable[..., Any]:
    """A ``trainer`` for :func:`rl.trial.run_trial` that returns ``model`` as trained.

    ``run_trial`` then saves it, validates it, evaluates its fronts and scores it on the test
    set exactly as after PPO. The result records ``env_steps`` (the env steps that produced the
    data, teacher and student rollouts) as its training steps and ``seconds`` as its
    training time.

    Raises (when called):
        TrialConfigError: the model's network or observation is not the trial's, or the
            request has a parent (a cloned policy starts from its data, not a parent).
    """

    def trainer(
        cfg: Any,
        env_cfg: Any,
        seed: int,
        out_dir: Any,
        should_stop: Any,
        show_bar: bool = False,
        *,
        conditioning: Any = None,
        parent: Any = None,
    ) -> Any:
        from twin.env import Aero2PitchEnv

        from .train import TrainOutcome

        if parent is not None:
            raise TrialConfigError("parent", "a cloned policy has no parent policy")
        arch = model.policy.net_arch
        arch = arch["pi"] if isinstance(arch, dict) else arch
        if list(arch) != list(cfg.net_arch):
            raise TrialConfigError(
                "train.net_arch", f"the fitted network has {list(arch)}, the trial {cfg.net_arch}"
            )
        probe = Aero2PitchEnv(env_cfg)
        try:
            shape = probe.observation_space.shape
        finally:
            probe.close()
        if tuple(model.observation_space.shape) != tuple(shape):
            raise TrialConfigError(
                "env",
                f"the fitted network observes {model.observation_space.shape}, the env {shape}",
            )
        model.num_timesteps = int(env_steps)
        return TrainOutcome(
            model=model, vecnormalize=None, timesteps=int(env_steps), train_seconds=seconds
        )

    return trainer
