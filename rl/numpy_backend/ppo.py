"""``NumpyPPO``: stable-baselines3's ``PPO`` with its rollout loop and update computed in numpy.

The algorithm class, the rollout buffer and its GAE, the callbacks, the
logger and the saved policy (its torch state) are SB3's; what runs without torch is
the rollout's forward pass (:meth:`NumpyPPO._collect_rollouts_numpy`, a copy
of SB3's loop that calls the compiled forward pass on numpy arrays and
writes the buffer rows in place) and PPO's update (:meth:`NumpyPPO.train`,
the :class:`~rl.numpy_backend.engine.Engine`'s minibatch steps on the
buffer's arrays). The package docstring says what is equal to stock SB3 and
what differs; :mod:`rl.numpy_backend.sb3_internals` lists the SB3 internals
this module relies on.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from .engine import Engine
from .errors import UnsupportedOptionError
from .policy import NumpyForwardPolicy
from .sb3_internals import (
    PPO,
    FlattenExtractor,
    RolloutBuffer,
    check_sb3_version,
    explained_variance,
    is_image_space,
    obs_as_tensor,
)

__all__ = ["NumpyPPO", "unsupported_options"]


def unsupported_options(model: PPO) -> list[str]:
    """What of a constructed SB3 ``PPO`` the numpy backend does not compute (empty: all of it)."""
    problems = []
    if model.use_sde:
        problems.append("gSDE (use_sde)")
    if model.clip_range_vf is not None:
        problems.append("clip_range_vf")
    if model.target_kl is not None:
        problems.append("target_kl")
    if model.device.type != "cpu":
        problems.append(f"device {model.device} (CPU only)")
    if not isinstance(model.action_space, spaces.Box) or not isinstance(
        model.observation_space, spaces.Box
    ):
        problems.append("non-Box spaces")
    elif model.policy.normalize_images and is_image_space(
        model.observation_space, check_channels=False
    ):
        problems.append("image observations (normalize_images)")
    if type(model.rollout_buffer) is not RolloutBuffer:
        problems.append(f"rollout buffer {type(model.rollout_buffer).__name__}")
    policy = model.policy
    if not isinstance(policy.features_extractor, FlattenExtractor) or policy.squash_output:
        problems.append("a features extractor other than Flatten, or squashed outputs")
    layers = {
        repr(layer)
        for net in (policy.mlp_extractor.policy_net, policy.mlp_extractor.value_net)
        for i, layer in enumerate(net)
        if not isinstance(layer, torch.nn.Linear if i % 2 == 0 else torch.nn.Tanh)
    }
    if layers:
        problems.append(f"layers {', '.join(sorted(layers))} (only Linear/Tanh MLPs)")
    opt = policy.optimizer
    if (
        type(opt) is not torch.optim.Adam
        or opt.defaults.get("weight_decay")
        or opt.defaults.get("amsgrad")
        or opt.defaults.get("maximize")
    ):
        problems.append(f"optimizer {type(opt).__name__} (only plain Adam)")
    return problems


class NumpyPPO(PPO):
    """``stable_baselines3.PPO`` whose rollout loop and PPO update run without torch.

    Constructed like ``PPO``. With ``policy="MlpPolicy"`` (SB3's
    ``ActorCriticPolicy``) it collects with its own loop; with
    :class:`~rl.numpy_backend.policy.NumpyForwardPolicy` it collects with SB3's
    stock loop on the same numpy forward pass (the reference of the tests and
    the benchmark). Either way the update is :meth:`train`.

    Raises:
        UnsupportedOptionError: at construction, for what :func:`unsupported_options` lists.
        SB3VersionError: the installed SB3 is not the minor version the backend mirrors.
    """

    def _setup_model(self) -> None:
        check_sb3_version()
        super()._setup_model()
        problems = unsupported_options(self)
        if problems:
            raise UnsupportedOptionError(tuple(problems))
        self._np_engine = Engine(self.policy)
        self._np_rng = np.random.default_rng(self.seed)
        if isinstance(self.policy, NumpyForwardPolicy):
            self.policy.bind(self._numpy_act)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_np_engine", "_np_rng"]

    def _numpy_act(
        self, obs: np.ndarray, deterministic: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The forward pass on ``B`` observations; the noise comes from the backend's generator.

        Returns:
            actions (B, n_act), values (B, 1), log-probabilities (B,).
        """
        x = np.asarray(obs, np.float32).reshape(len(obs), -1)
        engine = self._np_engine
        noise = (
            None
            if deterministic
            else self._np_rng.standard_normal((len(x), engine.log_std.size), dtype=np.float32)
        )
        return engine.act(x, noise)

    def collect_rollouts(
        self, env: Any, callback: Any, rollout_buffer: Any, n_rollout_steps: int
    ) -> bool:
        """Fill ``rollout_buffer`` with ``n_rollout_steps`` steps per env; False if a callback stopped it.

        SB3's own loop when the policy is a ``NumpyForwardPolicy``, else
        :meth:`_collect_rollouts_numpy`; both on the numpy forward pass, with the
        parameters read from the torch policy first (in case it was changed).
        """
        self._np_engine.pull(self.policy, with_optimizer=False)
        if isinstance(self.policy, NumpyForwardPolicy):
            return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        return self._collect_rollouts_numpy(env, callback, rollout_buffer, n_rollout_steps)

    def _collect_rollouts_numpy(
        self, env: Any, callback: Any, rollout_buffer: Any, n_rollout_steps: int
    ) -> bool:
        """``OnPolicyAlgorithm.collect_rollouts`` of SB3 2.9 with the per-step torch round trips taken out.

        Step for step SB3's loop: the same policy calls in the same order (so the
        same noise draws), the same clipping, callbacks (``update_locals`` with the
        same variable names, then ``on_step``), episode-info buffer, time-limit
        bootstrapping (with the torch critic, as SB3 does, so the rewards are
        bit-equal) and the same buffer contents (tested bit for bit against SB3's
        loop on :class:`NumpyForwardPolicy`). What differs: the forward pass is
        called on numpy directly rather than through ``obs_as_tensor`` and
        ``policy(...)``, the buffer row is written in place rather than through
        ``RolloutBuffer.add``'s copies, and in the callbacks' locals ``values`` and
        ``log_probs`` are numpy arrays rather than tensors.
        """
        assert self._last_obs is not None, "No previous observation was provided"
        self.policy.set_training_mode(False)
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        act = self._numpy_act
        n_envs = env.num_envs
        act_shape = (n_envs, *self.action_space.shape)
        low, high = self.action_space.low, self.action_space.high
        buf = rollout_buffer
        obs_shape = (n_envs, *buf.obs_shape)
        while n_steps < n_rollout_steps:
            actions, values, log_probs = act(self._last_obs)
            actions = actions.reshape(act_shape)
            clipped_actions = np.minimum(
                np.maximum(actions, low), high
            )  # = np.clip, without its dispatch
            new_obs, rewards, dones, infos = env.step(clipped_actions)
            self.num_timesteps += n_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1
            if dones.any():
                for idx in np.flatnonzero(dones):
                    info = infos[idx]
                    if info.get("terminal_observation") is not None and info.get(
                        "TimeLimit.truncated", False
                    ):
                        terminal_obs = self.policy.obs_to_tensor(info["terminal_observation"])[0]
                        with torch.no_grad():
                            terminal_value = self.policy.predict_values(terminal_obs)[0]
                        rewards[idx] += self.gamma * terminal_value
            pos = buf.pos
            buf.observations[pos] = np.reshape(self._last_obs, obs_shape)
            buf.actions[pos] = actions.reshape(n_envs, buf.action_dim)
            buf.rewards[pos] = rewards
            buf.episode_starts[pos] = self._last_episode_starts
            buf.values[pos] = values.reshape(n_envs)
            buf.log_probs[pos] = log_probs
            buf.pos = pos + 1
            buf.full = buf.pos == buf.buffer_size
            self._last_obs = new_obs
            self._last_episode_starts = dones
        with torch.no_grad():
            values = self.policy.predict_values(obs_as_tensor(new_obs, self.device))
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def train(self) -> None:
        """``PPO.train`` of SB3 2.9 in numpy: ``n_epochs`` passes of minibatch steps, then the logs.

        The learning rate and the clip range come from their schedules at the
        current progress, as in SB3; the minibatch permutation is drawn once per
        epoch from numpy's global RNG, as ``RolloutBuffer.get`` draws it, and the
        minibatches are its consecutive slices (the last one may be shorter, down to
        one sample, which is not advantage-normalized, as in SB3).
        """
        engine = self._np_engine
        engine.pull(self.policy, with_optimizer=True)
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        group = self.policy.optimizer.param_groups[0]
        clip_range = float(self.clip_range(self._current_progress_remaining))  # type: ignore[operator]
        buf = self.rollout_buffer
        # RolloutBuffer.get flattens (n_steps, n_envs, ...) to (n_steps * n_envs, ...) once and
        # draws one permutation per call from numpy's global RNG: the same here, without the
        # per-minibatch torch tensors it builds
        names = ("observations", "actions", "advantages", "returns", "log_probs")
        data = {k: getattr(buf, k) for k in names}
        if not buf.generator_ready:
            data = {k: buf.swap_and_flatten(v) for k, v in data.items()}
        n = buf.buffer_size * buf.n_envs
        obs = data["observations"].reshape(n, -1).astype(np.float32, copy=False)
        act = data["actions"].reshape(n, -1).astype(np.float32, copy=False)
        adv = data["advantages"].reshape(n).astype(np.float32, copy=False)
        ret = data["returns"].reshape(n).astype(np.float32, copy=False)
        old = data["log_probs"].reshape(n).astype(np.float32, copy=False)
        hyper = dict(
            clip_range=clip_range,
            ent_coef=float(self.ent_coef),
            vf_coef=float(self.vf_coef),
            max_grad_norm=float(self.max_grad_norm),
            lr=float(group["lr"]),
            betas=tuple(group["betas"]),
            eps=float(group["eps"]),
            normalize_advantage=bool(self.normalize_advantage),
        )
        pg, vl, el, cf = [], [], [], []
        update = engine.update
        for _ in range(self.n_epochs):
            idx = np.random.permutation(n)
            # one gather per epoch; the minibatches are then contiguous slices of it
            o, a, ad, r, ol = obs[idx], act[idx], adv[idx], ret[idx], old[idx]
            kls = []
            for start in range(0, n, self.batch_size):
                b = slice(start, start + self.batch_size)
                p, v, e, loss, kl, c = update(o[b], a[b], ad[b], r[b], ol[b], **hyper)
                pg.append(p)
                vl.append(v)
                el.append(e)
                cf.append(c)
                kls.append(kl)
            self._n_updates += 1
        engine.push(self.policy)

        explained_var = explained_variance(buf.values.flatten(), buf.returns.flatten())
        self.logger.record("train/entropy_loss", np.mean(el))
        self.logger.record("train/policy_gradient_loss", np.mean(pg))
        self.logger.record("train/value_loss", np.mean(vl))
        self.logger.record("train/approx_kl", np.mean(kls))
        self.logger.record("train/clip_fraction", np.mean(cf))
        self.logger.record("train/loss", loss)
        self.logger.record("train/explained_variance", explained_var)
        self.logger.record("train/std", float(np.exp(engine.log_std).mean()))
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
