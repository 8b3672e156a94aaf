"""SB3's PPO with its hot loops out of torch: :class:`NumpyPPO` (``TrainConfig.backend = "numpy"``).

Why: on this task the network is two 64x64 tanh MLPs and a minibatch is 64
samples, so a stock PPO trial spends its time in torch's per-call overhead,
not in arithmetic. Here the PPO update is a few numpy matrix products per
layer (actor and critic stacked when they have the same shape) plus compiled
numba kernels for everything elementwise (:mod:`rl._kernels`), and the
rollout loop calls a compiled forward pass on numpy arrays directly
(``benchmarks/bench_ppo.py``; figures in docs/rl.md, "Where the time goes").

What is the same as ``stable_baselines3.PPO`` (and tested against it,
``tests/rl/test_numpy_ppo.py``): the algorithm class, the rollout loop step
for step (its own copy of ``collect_rollouts``, which fills the buffer
bit-for-bit as SB3's does), the rollout buffer and its GAE, the minibatch
permutation (drawn from numpy's global RNG exactly as ``RolloutBuffer.get``
draws it), the loss (clipped surrogate, per-minibatch advantage
normalization with the unbiased std, MSE value loss, entropy bonus), the
joint gradient-norm clipping over all parameters, torch's Adam arithmetic
(bias corrections, ``eps`` outside the square root), the logged ``train/*``
values, the initialization (the torch policy is built by SB3 and its
parameters read from it), and the saved ``policy.zip``, which is a plain SB3
PPO policy with its Adam state.

What differs: the action noise in collection comes from a numpy generator
seeded with the model's seed, not from torch's generator (so a run is
reproducible, but not sample-for-sample equal to a stock run), and the
arithmetic is float32 numpy/BLAS and numba instead of torch kernels
(rounding-level differences). Supported: ``MlpPolicy`` on a ``Box``
observation and action space, actor and critic networks of any widths with
tanh activations (SB3's default), no gSDE, no value clipping, no
``target_kl``; anything else raises ``ValueError`` at construction.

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

from . import _kernels

__all__ = ["NumpyPPO"]


class _MLP:
    """A tanh MLP whose weights are views into a flat parameter vector (torch layout, ``y = x W^T + b``)."""

    def __init__(
        self,
        layers: list[tuple[np.ndarray, np.ndarray]],
        grads: list[tuple[np.ndarray, np.ndarray]],
    ):
        self.layers = layers
        self.grads = grads

    def forward(self, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """Output and the activations (input, then each hidden layer's output) for the backward pass."""
        acts = [x]
        for W, b in self.layers[:-1]:
            x = x @ W.T
            x += b
            np.tanh(x, out=x)
            acts.append(x)
        W, b = self.layers[-1]
        y = x @ W.T
        y += b
        return y, acts

    def backward(self, dy: np.ndarray, acts: list[np.ndarray]) -> None:
        """Write d(loss)/d(weights) into the gradient views, from d(loss)/d(output) ``dy``."""
        for i in range(len(self.layers) - 1, -1, -1):
            W, _ = self.layers[i]
            gW, gb = self.grads[i]
            a = acts[i]
            np.matmul(dy.T, a, out=gW)
            np.sum(dy, axis=0, out=gb)
            if i:
                dy = dy @ W
                dy *= 1.0 - a * a


class _PairNets:
    """Actor and critic as two :class:`_MLP` (any widths; the general case)."""

    def __init__(self, actor: _MLP, critic: _MLP):
        self.actor, self.critic = actor, critic

    def forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, Any]:
        """(action means (B, n_act), values (B,), what the backward pass needs)."""
        mu, acts_pi = self.actor.forward(x)
        value, acts_vf = self.critic.forward(x)
        return mu, value[:, 0], (acts_pi, acts_vf)

    def output_grads(self, n: int) -> tuple[Any, np.ndarray, np.ndarray]:
        """Buffers for d(loss)/d(action means) (n, n_act) and d(loss)/d(values) (n,)."""
        d_mu = np.empty((n, self.actor.layers[-1][0].shape[0]), np.float32)
        d_value = np.empty(n, np.float32)
        return (d_mu, d_value), d_mu, d_value

    def backward(self, dy: Any, cache: Any) -> None:
        d_mu, d_value = dy
        self.actor.backward(d_mu, cache[0])
        self.critic.backward(d_value[:, None], cache[1])


class _StackedNets:
    """Actor and critic of the same shape (incl. a 1-d action) as one stack of two MLPs.

    Layer ``i`` of both nets is one ``(2, out, in)`` weight array (actor first), so every
    matrix product of the pair is one batched ``np.matmul`` call: half the numpy calls
    of :class:`_PairNets`, the same arithmetic (each product is still its own GEMM).
    """

    def __init__(
        self,
        layers: list[tuple[np.ndarray, np.ndarray]],
        grads: list[tuple[np.ndarray, np.ndarray]],
    ):
        self.layers = layers
        self.grads = grads

    def forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, Any]:
        acts = [x]
        h = x  # (B, in), broadcast against both nets' first layer
        for W, b in self.layers[:-1]:
            h = np.matmul(h, W.transpose(0, 2, 1))
            h += b[:, None, :]
            np.tanh(h, out=h)
            acts.append(h)
        W, b = self.layers[-1]
        out = np.matmul(h, W.transpose(0, 2, 1))
        out += b[:, None, :]
        return out[0], out[1, :, 0], acts

    def output_grads(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A (2, n, 1) buffer for d(loss)/d(outputs) and its actor (n, 1) and critic (n,) views."""
        dy = np.empty((2, n, 1), np.float32)
        return dy, dy[0], dy[1, :, 0]

    def backward(self, dy: np.ndarray, acts: Any) -> None:
        for i in range(len(self.layers) - 1, -1, -1):
            W, _ = self.layers[i]
            gW, gb = self.grads[i]
            a = acts[i]
            np.matmul(dy.transpose(0, 2, 1), a, out=gW)
            _kernels.sum_rows(dy, gb)
            if i:
                dy = np.matmul(dy, W)
                _kernels.tanh_backward(dy, a)


class _Engine:
    """Flat float32 parameters, gradients and Adam moments mirroring ``policy.parameters()``.

    The flat vectors hold the parameters in the engine's own order (``_order[k]`` is the
    position in torch's ``parameters_to_vector`` order of the engine's element ``k``): when
    actor and critic have the same shapes, layer ``i`` of both sits side by side so the
    pair can be computed as one stack (:class:`_StackedNets`). Adam is elementwise, so the
    order changes nothing but the summation order of the gradient norm.
    """

    def __init__(self, policy: Any) -> None:
        self.params = list(policy.parameters())
        named = list(policy.named_parameters())
        sizes = [p.numel() for _, p in named]
        offsets = np.cumsum([0, *sizes])
        where = {
            name: (int(lo), tuple(p.shape))
            for (name, p), lo in zip(named, offsets[:-1], strict=True)
        }

        def layer_names(prefix: str, head: str) -> list[str]:
            idx = sorted({int(k.split(".")[2]) for k in where if k.startswith(prefix)})
            return [f"{prefix}{i}" for i in idx] + [head]

        actor = layer_names("mlp_extractor.policy_net.", "action_net")
        critic = layer_names("mlp_extractor.value_net.", "value_net")
        self.stacked = len(actor) == len(critic) and all(
            where[f"{a}.{k}"][1] == where[f"{c}.{k}"][1]
            for a, c in zip(actor, critic, strict=True)
            for k in ("weight", "bias")
        )
        # the engine's order: the stacked pairs first (or torch's order), then whatever is left
        groups: list[list[str]] = []
        if self.stacked:
            for a, c in zip(actor, critic, strict=True):
                groups += [[f"{a}.weight", f"{c}.weight"], [f"{a}.bias", f"{c}.bias"]]
        placed = {name for g in groups for name in g}
        groups += [[name] for name, _ in named if name not in placed]
        order: list[np.ndarray] = []
        start: dict[str, int] = {}
        pos = 0
        for g in groups:
            start[g[0]] = pos
            for name in g:
                lo, shape = where[name]
                n = int(np.prod(shape))
                order.append(np.arange(lo, lo + n))
                pos += n
        self._order = np.concatenate(order)
        n = pos
        self.flat = np.zeros(n, np.float32)
        self.grad = np.zeros(n, np.float32)
        self.m = np.zeros(n, np.float32)
        self.v = np.zeros(n, np.float32)
        self._stats = np.zeros(6)
        self.step = 0

        def views(name: str, count: int = 1) -> tuple[np.ndarray, np.ndarray]:
            lo, shape = start[name], where[name][1]
            hi = lo + count * int(np.prod(shape))
            full = (count, *shape) if count > 1 else shape
            return self.flat[lo:hi].reshape(full), self.grad[lo:hi].reshape(full)

        if self.stacked:
            pairs = [(views(f"{a}.weight", 2), views(f"{a}.bias", 2)) for a in actor]
            self.nets: _PairNets | _StackedNets = _StackedNets(
                [(w[0], b[0]) for w, b in pairs], [(w[1], b[1]) for w, b in pairs]
            )
            actor_layers = [(w[0][0], b[0][0]) for w, b in pairs]
            critic_layers = [(w[0][1], b[0][1]) for w, b in pairs]
        else:

            def mlp(names: list[str]) -> _MLP:
                ws = [(views(f"{k}.weight"), views(f"{k}.bias")) for k in names]
                return _MLP([(w[0], b[0]) for w, b in ws], [(w[1], b[1]) for w, b in ws])

            self.nets = _PairNets(mlp(actor), mlp(critic))
            actor_layers, critic_layers = self.nets.actor.layers, self.nets.critic.layers
        self.log_std, self.g_log_std = views("log_std")

        # the rollout's forward pass (a few rows per call) runs compiled on the parameters in
        # place: a table of where each layer's weight and bias sit in the flat vector
        def table(layers: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
            base = self.flat.ctypes.data
            offset = lambda a: (a.ctypes.data - base) // a.itemsize  # noqa: E731
            return np.array(
                [(offset(W), offset(b), W.shape[1], W.shape[0]) for W, b in layers], np.int64
            )

        self._act_tables = (table(actor_layers), table(critic_layers))
        self.pull(policy, with_optimizer=True)

    # -- mirror <-> torch ---------------------------------------------------------------------------
    def to_torch_order(self, x: np.ndarray) -> np.ndarray:
        """A flat engine vector (parameters, ``m`` or ``v``) in torch's ``parameters()`` order."""
        out = np.empty_like(x)
        out[self._order] = x
        return out

    def pull(self, policy: Any, with_optimizer: bool) -> None:
        """Read the parameters (and Adam's state) from the torch policy: it is the source of truth."""
        order = self._order
        with torch.no_grad():
            self.flat[:] = torch.nn.utils.parameters_to_vector(self.params).numpy()[order]
        if not with_optimizer:
            return
        state = policy.optimizer.state
        if all(p in state and "exp_avg" in state[p] for p in self.params):
            with torch.no_grad():
                self.m[:] = torch.cat([state[p]["exp_avg"].flatten() for p in self.params]).numpy()[
                    order
                ]
                self.v[:] = torch.cat(
                    [state[p]["exp_avg_sq"].flatten() for p in self.params]
                ).numpy()[order]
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
        flat, m, v = (torch.from_numpy(self.to_torch_order(x)) for x in (self.flat, self.m, self.v))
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
    def act(
        self, obs: np.ndarray, noise: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Actions (mean + std * noise), values (B, 1) and the actions' log-probabilities."""
        if noise is None:  # deterministic: the mean
            noise = np.zeros((len(obs), self.log_std.size), np.float32)
        return _kernels.act(
            np.ascontiguousarray(obs, np.float32), self.flat, *self._act_tables, self.log_std, noise
        )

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
        mu, value, cache = self.nets.forward(obs)
        dy, d_mu, d_value = self.nets.output_grads(len(obs))
        stats = self._stats
        # the elementwise rest of the step is two compiled loops (rl/_kernels.py)
        _kernels.surrogate_loss(
            mu,
            value,
            actions,
            advantages,
            returns,
            old_log_prob,
            self.log_std,
            clip_range,
            ent_coef,
            vf_coef,
            normalize_advantage,
            d_mu,
            d_value,
            self.g_log_std,
            stats,
        )
        self.nets.backward(dy, cache)
        self.step += 1
        b1, b2 = betas
        _kernels.clip_and_adam(
            self.flat, self.grad, self.m, self.v, self.step, max_grad_norm, lr, b1, b2, eps
        )
        pg_loss, value_loss, entropy_loss, loss, approx_kl, clip_fraction = stats.tolist()
        return pg_loss, value_loss, entropy_loss, loss, approx_kl, clip_fraction


class NumpyPPO(PPO):
    """``stable_baselines3.PPO`` whose rollout loop and PPO update run without torch (module docstring)."""

    def _setup_model(self) -> None:
        super()._setup_model()
        problems = []
        if self.use_sde:
            problems.append("gSDE (use_sde)")
        if self.clip_range_vf is not None:
            problems.append("clip_range_vf")
        if self.target_kl is not None:
            problems.append("target_kl")
        if not isinstance(self.action_space, spaces.Box) or not isinstance(
            self.observation_space, spaces.Box
        ):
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
        if (
            type(opt) is not torch.optim.Adam
            or opt.defaults.get("weight_decay")
            or opt.defaults.get("amsgrad")
        ):
            problems.append(f"optimizer {type(opt).__name__} (only plain Adam)")
        if problems:
            raise ValueError(
                f"NumpyPPO does not support {', '.join(problems)}: use stable_baselines3.PPO"
            )
        self._np_engine = _Engine(policy)
        self._np_rng = np.random.default_rng(self.seed)
        engine, rng = self._np_engine, self._np_rng
        shape = self.action_space.shape

        def forward(obs: Any, deterministic: bool = False) -> tuple[Any, Any, Any]:
            x = obs.numpy() if isinstance(obs, torch.Tensor) else np.asarray(obs, np.float32)
            x = x.reshape(len(x), -1).astype(np.float32, copy=False)
            noise = (
                None
                if deterministic
                else rng.standard_normal((len(x), engine.log_std.size), dtype=np.float32)
            )
            a, v, lp = engine.act(x, noise)
            return (
                torch.from_numpy(a.reshape((-1, *shape))),
                torch.from_numpy(v),
                torch.from_numpy(lp),
            )

        # NumpyPPO's own rollout loop calls the engine directly; this keeps policy(obs) (e.g.
        # SB3's stock loop, the tests) on the same numpy forward pass and noise. An instance
        # attribute keeps the saved policy a plain ActorCriticPolicy
        policy.forward = forward

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_np_engine", "_np_rng"]

    def collect_rollouts(
        self, env: Any, callback: Any, rollout_buffer: Any, n_rollout_steps: int
    ) -> bool:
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
            actions, values, log_probs = engine.act(
                obs, rng.standard_normal((n_envs, n_act), dtype=np.float32)
            )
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
