"""The numpy PPO engine: flat float32 parameters, gradients and Adam moments beside the torch policy.

:class:`Engine` mirrors an SB3 ``ActorCriticPolicy`` (an MLP actor and critic
with tanh activations and a state-independent ``log_std``) and its
``torch.optim.Adam``: it reads them (:meth:`Engine.pull`), computes the
rollout's forward pass (:meth:`Engine.act`) and one minibatch step of PPO's
update (:meth:`Engine.update`), and writes them back (:meth:`Engine.push`).
The torch policy stays the source of truth that SB3 saves and evaluates.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from . import kernels
from .nets import MLP, PairNets, StackedNets
from .sb3_internals import ACTION_HEAD, ADAM_STATE, LOG_STD, POLICY_NET, VALUE_HEAD, VALUE_NET

__all__ = ["Engine"]

_EXP_AVG, _EXP_AVG_SQ, _STEP = ADAM_STATE


class Engine:
    """Flat float32 parameters, gradients and Adam moments mirroring ``policy.parameters()``.

    The flat vectors hold the parameters in the engine's own order (``_order[k]`` is the
    position in torch's ``parameters_to_vector`` order of the engine's element ``k``): when
    actor and critic have the same shapes, layer ``i`` of both sits side by side so the
    pair can be computed as one stack (:class:`StackedNets`). Adam is elementwise, so the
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
            idx = sorted(
                {int(k[len(prefix) :].split(".")[0]) for k in where if k.startswith(prefix)}
            )
            return [f"{prefix}{i}" for i in idx] + [head]

        actor = layer_names(POLICY_NET, ACTION_HEAD)
        critic = layer_names(VALUE_NET, VALUE_HEAD)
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
            self.nets: PairNets | StackedNets = StackedNets(
                [(w[0], b[0]) for w, b in pairs], [(w[1], b[1]) for w, b in pairs]
            )
            actor_layers = [(w[0][0], b[0][0]) for w, b in pairs]
            critic_layers = [(w[0][1], b[0][1]) for w, b in pairs]
        else:

            def mlp(names: list[str]) -> MLP:
                ws = [(views(f"{k}.weight"), views(f"{k}.bias")) for k in names]
                return MLP([(w[0], b[0]) for w, b in ws], [(w[1], b[1]) for w, b in ws])

            self.nets = PairNets(mlp(actor), mlp(critic))
            actor_layers, critic_layers = self.nets.actor.layers, self.nets.critic.layers
        self.log_std, self.g_log_std = views(LOG_STD)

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
        if all(p in state and _EXP_AVG in state[p] for p in self.params):
            with torch.no_grad():
                self.m[:] = torch.cat([state[p][_EXP_AVG].flatten() for p in self.params]).numpy()[
                    order
                ]
                self.v[:] = torch.cat(
                    [state[p][_EXP_AVG_SQ].flatten() for p in self.params]
                ).numpy()[order]
            self.step = int(float(state[self.params[0]][_STEP]))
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
                if _EXP_AVG not in s:
                    s[_EXP_AVG] = torch.zeros_like(p, memory_format=torch.preserve_format)
                    s[_EXP_AVG_SQ] = torch.zeros_like(p, memory_format=torch.preserve_format)
                s[_EXP_AVG].copy_(m[lo:hi].view_as(p))
                s[_EXP_AVG_SQ].copy_(v[lo:hi].view_as(p))
                s[_STEP] = torch.tensor(float(self.step), dtype=torch.float32)
                lo = hi

    # -- the two hot loops ----------------------------------------------------------------------------
    def act(
        self, obs: np.ndarray, noise: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rollout's forward pass, compiled, on the parameters in place.

        Args:
            obs: (B, n_obs) observations (flattened).
            noise: (B, n_act) standard-normal draws, or ``None`` for the mean action.

        Returns:
            (actions (B, n_act) = mean + std * noise, values (B, 1), log-probabilities (B,)
            of the actions under the current policy).
        """
        if noise is None:  # deterministic: the mean
            noise = np.zeros((len(obs), self.log_std.size), np.float32)
        return kernels.act(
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
        """One minibatch step of PPO's update: loss, gradient, joint norm clipping, Adam.

        Args:
            obs: (B, n_obs) observations; actions: (B, n_act); advantages, returns and
                old_log_prob: (B,), as ``RolloutBuffer.get`` yields them.
            clip_range ... normalize_advantage: the hyperparameters of this step (``lr`` and
                ``clip_range`` already evaluated from their schedules).

        Returns:
            (policy-gradient loss, value loss, entropy loss, loss, approx KL, clip fraction)
            of the minibatch, as ``PPO.train`` computes them before the step.
        """
        mu, value, cache = self.nets.forward(obs)
        dy, d_mu, d_value = self.nets.output_grads(len(obs))
        stats = self._stats
        # the elementwise rest of the step is two compiled loops (kernels.py)
        kernels.surrogate_loss(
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
        kernels.clip_and_adam(
            self.flat, self.grad, self.m, self.v, self.step, max_grad_norm, lr, b1, b2, eps
        )
        pg_loss, value_loss, entropy_loss, loss, approx_kl, clip_fraction = stats.tolist()
        return pg_loss, value_loss, entropy_loss, loss, approx_kl, clip_fraction
