"""``NumpyForwardPolicy``: SB3's actor-critic policy whose ``forward`` is the numpy backend's.

SB3's own rollout loop (``OnPolicyAlgorithm.collect_rollouts``) gets its
actions, values and log-probabilities from ``policy(obs)``. With this policy
class, ``NumpyPPO(NumpyForwardPolicy, env)`` runs that stock loop on the
numpy forward pass, drawing the same noise from the same generator as
NumpyPPO's own loop: the reference that loop is tested against
(``tests/rl/test_numpy_ppo.py``: the same buffer, bit for bit) and measured
against (``benchmarks/bench_rollout_loop.py``). The default ``"MlpPolicy"``
is the plain ``ActorCriticPolicy``; nothing is patched on it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from .sb3_internals import ActorCriticPolicy

__all__ = ["NumpyAct", "NumpyForwardPolicy"]

NumpyAct = Callable[[np.ndarray, bool], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""``act(obs (B, n_obs), deterministic) -> (actions (B, n_act), values (B, 1), log_probs (B,))``."""


class NumpyForwardPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` whose forward pass is a bound numpy ``act`` (torch's until bound).

    ``NumpyPPO`` binds its forward pass at construction; a policy loaded by
    ``PPO.load`` or built by another algorithm stays unbound and computes
    torch's forward pass. ``predict`` and ``evaluate_actions`` are torch's in
    either case.
    """

    _numpy_act: NumpyAct | None = None

    def bind(self, act: NumpyAct) -> None:
        """Compute :meth:`forward` with ``act`` from now on."""
        self._numpy_act = act

    def forward(
        self, obs: torch.Tensor, deterministic: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Actions ``(B, *action_shape)``, values ``(B, 1)`` and log-probabilities ``(B,)``."""
        act = self._numpy_act
        if act is None:
            return super().forward(obs, deterministic)
        x = obs.numpy() if isinstance(obs, torch.Tensor) else np.asarray(obs)
        actions, values, log_probs = act(x, deterministic)
        return (
            torch.from_numpy(actions.reshape((-1, *self.action_space.shape))),
            torch.from_numpy(values),
            torch.from_numpy(log_probs),
        )
