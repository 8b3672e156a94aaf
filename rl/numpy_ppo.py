"""SB3's PPO with its two hot loops in numpy: :class:`NumpyPPO` (``TrainConfig.backend = "numpy"``).

Why: on this task the network is two 64x64 tanh MLPs and a minibatch is 64
samples, so a stock PPO trial spends its time in torch's per-call overhead,
not in arithmetic. The same forward pass, backward pass, gradient clipping
and Adam step written as a few dozen numpy calls on the exact same arrays
are 7x cheaper per minibatch step, and collection gets cheaper too
(``benchmarks/bench_ppo.py``; figures in docs/rl.md, "Where the time goes").

What is the same as ``stable_baselines3.PPO`` (and tested against it,
``tests/rl/test_numpy_ppo.py``): the algorithm class, the rollout collection
loop, the rollout buffer and its GAE, the minibatch permutation (drawn from
numpy's global RNG exactly as ``RolloutBuffer.get`` draws it), the loss
(clipped surrogate, per-minibatch advantage normalization with the unbiased
std, MSE value loss, entropy bonus), the joint gradient-norm clipping over
all parameters, torch's Adam arithmetic (bias corrections, ``eps`` outside
the square root), the logged ``train/*`` values, the initialization (the
torch policy is built by SB3 and its parameters read from it), and the saved
``policy.zip``, which is a plain SB3 PPO policy with its Adam state.

What differs: the action noise in collection comes from a numpy generator
seeded with the model's seed, not from torch's generator (so a run is
reproducible, but not sample-for-sample equal to a stock run), and the
update is computed in float32 by numpy/BLAS instead of torch kernels
(rounding-level differences). Supported: ``MlpPolicy`` on a ``Box``
observation and action space, separate or equal-width actor and critic
networks with tanh activations (SB3's default), no gSDE, no value clipping,
no ``target_kl``; anything else raises ``ValueError`` at construction.

This deliberately re-implements what torch's autograd and optimizer already
do, for speed: the equivalence tests are what keep it honest.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import explained_variance, obs_as_tensor

__all__ = ["NumpyPPO"]

_LOG_SQRT_2PI = np.float32(0.5 * np.log(2.0 * np.pi))


class _MLP:
    """A tanh MLP whose weights are views into a flat parameter vector (torch layout, ``y = x W^T + b``)."""

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], grads: list[tuple[np.ndarray, np.ndarray]]):
        self.layers = layers
        self.grads = grads

    def forward(self, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """Output and the activations (input, then each hidden layer's output) for the backward pass."""
        acts = [x]
        for W, b in self.layers[:-1]:
            x = np.tanh(x @ W.T + b)
            acts.append(x)
        W, b = self.layers[-1]
        return x @ W.T + b, acts

    def backward(self, dy: np.ndarray, acts: list[np.ndarray]) -> None:
        """Write d(loss)/d(weights) into the gradient views, from d(loss)/d(output) ``dy``."""
        n = len(self.layers)
        for i in range(n - 1, -1, -1):
            W, _ = self.layers[i]
            gW, gb = self.grads[i]
            a = acts[i]
            np.matmul(dy.T, a, out=gW)
            np.sum(dy, axis=0, out=gb)
            if i:
                dy = (dy @ W) * (1.0 - a * a)


class _Engine:
    """Flat float32 parameters, gradients and Adam moments mirroring ``policy.parameters()``."""

    def __init__(self, policy: Any) -> None:
        self.params = list(policy.parameters())
        sizes = [p.numel() for p in self.params]
        n = sum(sizes)
        self.flat = np.zeros(n, np.float32)
        self.grad = np.zeros(n, np.float32)
        self.m = np.zeros(n, np.float32)
        self.v = np.zeros(n, np.float32)
        self.step = 0
        offsets = np.cumsum([0, *sizes])
        by_name: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for (name, p), lo, hi in zip(policy.named_parameters(), offsets[:-1], offsets[1:], strict=True):
            by_name[name] = (self.flat[lo:hi].reshape(p.shape), self.grad[lo:hi].reshape(p.shape))

        def mlp(prefix: str, head: str) -> _MLP:
            idx = sorted({int(k.split(".")[2]) for k in by_name if k.startswith(prefix)})
            names = [f"{prefix}{i}" for i in idx] + [head]
            return _MLP(
                [(by_name[f"{k}.weight"][0], by_name[f"{k}.bias"][0]) for k in names],
                [(by_name[f"{k}.weight"][1], by_name[f"{k}.bias"][1]) for k in names],
            )

        self.actor = mlp("mlp_extractor.policy_net.", "action_net")
        self.critic = mlp("mlp_extractor.value_net.", "value_net")
        self.log_std, self.g_log_std = by_name["log_std"]
        self.pull(policy, with_optimizer=True)

    # -- mirror <-> torch ---------------------------------------------------------------------------
    def pull(self, policy: Any, with_optimizer: bool) -> None:
        """Read the parameters (and Adam's state) from the torch policy: it is the source of truth."""
        with torch.no_grad():
            self.flat[:] = torch.nn.utils.parameters_to_vector(self.params).numpy()
        if not with_optimizer:
            return
        state = policy.optimizer.state
        if all(p in state and "exp_avg" in state[p] for p in self.params):
            with torch.no_grad():
                self.m[:] = torch.cat([state[p]["exp_avg"].flatten() for p in self.params]).numpy()
                self.v[:] = torch.cat([state[p]["exp_avg_sq"].flatten() for p in self.params]).numpy()
            self.step = int(float(state[self.params[0]]["step"]))
        else:
            self.m[:] = 0.0
            self.v[:] = 0.0
            self.step = 0

    def push(self, policy: Any) -> None:
        """Write the parameters and Adam's state into the torch policy and its optimizer."""
        # Copy into torch's own tensors rather than wrapping numpy memory: torch allocates
        # 64-byte-aligned storage and its kernels' rounding can depend on alignment, so wrapped
        # numpy buffers (16-byte malloc) would make evaluation depend on the heap's history.
        flat, m, v = torch.from_numpy(self.flat), torch.from_numpy(self.m), torch.from_numpy(self.v)
        state = policy.optimizer.state
        with torch.no_grad():
            lo = 0
            for p in self.params:
                hi = lo + p.numel()
                p.copy_(flat[lo:hi].view_as(p))
                s = state[p]
                if "exp_avg" not in s:
                    s["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                    s["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                s["exp_avg"].copy_(m[lo:hi].view_as(p))
                s["exp_avg_sq"].copy_(v[lo:hi].view_as(p))
                s["step"] = torch.tensor(float(self.step), dtype=torch.float32)
                lo = hi

    # -- the two hot loops ----------------------------------------------------------------------------
    def act(self, obs: np.ndarray, noise: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Actions (mean + std * noise), values and the actions' log-probabilities."""
        mu, _ = self.actor.forward(obs)
        value, _ = self.critic.forward(obs)
        if noise is None:  # deterministic: the mean
            noise = np.zeros_like(mu)
        std = np.exp(self.log_std)
        actions = mu + std * noise
        log_prob = np.sum(-0.5 * noise * noise - self.log_std - _LOG_SQRT_2PI, axis=1)
        return actions, value, log_prob

    def update(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        advantages: np.ndarray,
        returns: np.ndarray,
        old_log_prob: np.ndarray,
        *,
        clip_range: float,
        ent_coef: float,
        vf_coef: float,
        max_grad_norm: float,
        lr: float,
        betas: tuple[float, float],
        eps: float,
        normalize_advantage: bool,
    ) -> tuple[float, float, float, float, float, float]:
        """One minibatch gradient step; returns (pg loss, value loss, entropy loss, loss, approx kl, clip fraction)."""
        n = len(obs)
        f32 = np.float32
        mu, acts_pi = self.actor.forward(obs)
        value, acts_vf = self.critic.forward(obs)
        value = value[:, 0]
        adv = advantages
        if normalize_advantage and n > 1:
            adv = (adv - adv.mean()) / (adv.std(ddof=1) + f32(1e-8))
        log_std = self.log_std
        inv_std = np.exp(-log_std)
        z = (actions - mu) * inv_std
        log_prob = np.sum(-0.5 * z * z - log_std - _LOG_SQRT_2PI, axis=1)
        log_ratio = log_prob - old_log_prob
        ratio = np.exp(log_ratio)
        lo, hi = 1.0 - clip_range, 1.0 + clip_range
        surr1 = adv * ratio
        surr2 = adv * np.clip(ratio, lo, hi)
        pg_loss = -float(np.mean(np.minimum(surr1, surr2)))
        value_loss = float(np.mean((returns - value) ** 2))
        entropy_loss = -float(np.sum(0.5 + _LOG_SQRT_2PI + log_std))
        loss = pg_loss + ent_coef * entropy_loss + vf_coef * value_loss
        approx_kl = float(np.mean((ratio - 1.0) - log_ratio))
        clip_fraction = float(np.mean(np.abs(ratio - 1.0) > clip_range))

        # d loss / d ratio flows through the unclipped term where it is the smaller one. Ties
        # (ratio inside [lo, hi], where the two terms are equal): torch's min() gives each half
        # and clamp passes its half on, so the full gradient, as here.
        live = surr1 <= surr2
        d_log_prob = np.where(live, -adv * ratio / f32(n), f32(0.0))[:, None]
        d_mu = d_log_prob * z * inv_std
        self.g_log_std[:] = np.sum(d_log_prob * (z * z - 1.0), axis=0) - ent_coef
        self.actor.backward(d_mu, acts_pi)
        d_value = (f32(2.0 * vf_coef / n) * (value - returns))[:, None]
        self.critic.backward(d_value, acts_vf)

        g = self.grad
        total_norm = float(np.sqrt(np.dot(g, g)))
        coef = max_grad_norm / (total_norm + 1e-6)
        if coef < 1.0:
            g *= f32(coef)
        b1, b2 = betas
        self.step += 1
        self.m += (g - self.m) * f32(1.0 - b1)
        self.v *= f32(b2)
        self.v += f32(1.0 - b2) * g * g
        step_size = lr / (1.0 - b1**self.step)
        denom = np.sqrt(self.v) / f32(np.sqrt(1.0 - b2**self.step)) + f32(eps)
        self.flat -= f32(step_size) * self.m / denom
        return pg_loss, value_loss, entropy_loss, loss, approx_kl, clip_fraction


class NumpyPPO(PPO):
    """``stable_baselines3.PPO`` whose rollout forward pass and PPO update run in numpy (module docstring)."""

    def _setup_model(self) -> None:
        super()._setup_model()
        problems = []
        if self.use_sde:
            problems.append("gSDE (use_sde)")
        if self.clip_range_vf is not None:
            problems.append("clip_range_vf")
        if self.target_kl is not None:
            problems.append("target_kl")
        if not isinstance(self.action_space, spaces.Box) or not isinstance(self.observation_space, spaces.Box):
            problems.append("non-Box spaces")
        policy = self.policy
        if not isinstance(policy.features_extractor, FlattenExtractor) or policy.squash_output:
            problems.append("a features extractor other than Flatten, or squashed outputs")
        for net in (policy.mlp_extractor.policy_net, policy.mlp_extractor.value_net):
            for i, layer in enumerate(net):
                want = torch.nn.Linear if i % 2 == 0 else torch.nn.Tanh
                if not isinstance(layer, want):
                    problems.append(f"layer {layer!r} (only Linear/Tanh MLPs)")
        opt = policy.optimizer
        if type(opt) is not torch.optim.Adam or opt.defaults.get("weight_decay") or opt.defaults.get("amsgrad"):
            problems.append(f"optimizer {type(opt).__name__} (only plain Adam)")
        if problems:
            raise ValueError(f"NumpyPPO does not support {', '.join(problems)}: use stable_baselines3.PPO")
        self._np_engine = _Engine(policy)
        self._np_rng = np.random.default_rng(self.seed)
        engine, rng = self._np_engine, self._np_rng
        shape = self.action_space.shape

        def forward(obs: Any, deterministic: bool = False) -> tuple[Any, Any, Any]:
            x = obs.numpy() if isinstance(obs, torch.Tensor) else np.asarray(obs, np.float32)
            x = x.reshape(len(x), -1).astype(np.float32, copy=False)
            noise = None if deterministic else rng.standard_normal((len(x), engine.log_std.size), dtype=np.float32)
            a, v, lp = engine.act(x, noise)
            return torch.from_numpy(a.reshape((-1, *shape))), torch.from_numpy(v), torch.from_numpy(lp)

        # the rollout loop (OnPolicyAlgorithm.collect_rollouts) calls policy(obs); an instance
        # attribute keeps the saved policy a plain ActorCriticPolicy
        policy.forward = forward

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_np_engine", "_np_rng"]

    def collect_rollouts(self, env: Any, callback: Any, rollout_buffer: Any, n_rollout_steps: int) -> bool:
        """``OnPolicyAlgorithm.collect_rollouts`` with the per-step torch round trips taken out.

        Step for step the loop of SB3 2.x: the same policy calls in the same order (so the
        same noise draws), the same clipping, callbacks (``update_locals`` with the same
        variable names, then ``on_step``), episode-info buffer, time-limit bootstrapping
        (with the torch critic, as SB3 does, so the rewards are bit-equal) and the same
        buffer contents (``tests/rl/test_numpy_ppo.py`` compares the buffers exactly). What
        differs: the forward pass is called on numpy directly rather than through
        ``obs_as_tensor`` and ``policy(...)``, the buffer row is written in place rather
        than through ``RolloutBuffer.add``'s tensor copies, and in the callbacks' locals
        ``values`` and ``log_probs`` are numpy arrays rather than tensors.
        """
        engine, rng = self._np_engine, self._np_rng
        engine.pull(self.policy, with_optimizer=False)  # in case the torch policy was changed
        assert self._last_obs is not None, "No previous observation was provided"
        self.policy.set_training_mode(False)
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        n_envs = env.num_envs
        n_act = engine.log_std.size
        act_shape = (n_envs, *self.action_space.shape)
        low, high = self.action_space.low, self.action_space.high
        buf = rollout_buffer
        obs_shape = (n_envs, *buf.obs_shape)
        while n_steps < n_rollout_steps:
            obs = np.asarray(self._last_obs, np.float32).reshape(n_envs, -1)
            actions, values, log_probs = engine.act(obs, rng.standard_normal((n_envs, n_act), dtype=np.float32))
            actions = actions.reshape(act_shape)
            clipped_actions = np.clip(actions, low, high)
            new_obs, rewards, dones, infos = env.step(clipped_actions)
            self.num_timesteps += n_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1
            for idx in np.flatnonzero(dones):
                info = infos[idx]
                if info.get("terminal_observation") is not None and info.get("TimeLimit.truncated", False):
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
        """The PPO update of ``stable_baselines3.PPO.train``, in numpy (see the module docstring)."""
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
        for _ in range(self.n_epochs):
            idx = np.random.permutation(n)
            kls = []
            for start in range(0, n, self.batch_size):
                b = idx[start : start + self.batch_size]
                p, v, e, loss, kl, c = engine.update(obs[b], act[b], adv[b], ret[b], old[b], **hyper)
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
