"""rl.numpy_backend: stable-baselines3's PPO with its hot loops out of torch (``backend = "numpy"``).

Why: with two 64x64 tanh MLPs and minibatches of 64 samples, a stock PPO
trial spends its time in torch's per-call overhead, not in arithmetic. Here
the PPO update is a few numpy matrix products per layer (actor and critic
stacked when they have the same shape) plus compiled numba kernels for
everything elementwise, and the rollout loop calls a compiled forward pass
on numpy arrays directly (figures: ``docs/benchmarks.md``).

What is the same as ``stable_baselines3.PPO`` (tested against it,
``tests/rl/test_numpy_ppo.py``): the algorithm class, the rollout loop step
for step (its own copy of ``collect_rollouts``, which fills the buffer
bit-for-bit as SB3's loop does on the same forward pass), the rollout buffer
and its GAE, the minibatch permutation (drawn from numpy's global RNG
exactly as ``RolloutBuffer.get`` draws it), the loss (clipped surrogate,
per-minibatch advantage normalization with the unbiased std or none, MSE
value loss, entropy bonus), the learning-rate and clip-range schedules, the
joint gradient-norm clipping over all parameters, torch's Adam arithmetic
(bias corrections, ``eps`` outside the square root), the logged ``train/*``
values, the initialization (the torch policy is built by SB3 and its
parameters read from it), and the saved policy (:mod:`rl.policy_io`), a
plain SB3 PPO policy with its Adam state.

What differs: the action noise in collection comes from a numpy generator
seeded with the model's seed, not from torch's generator (a run is
reproducible, but not sample-for-sample equal to a stock run), and the
arithmetic is float32 numpy/BLAS and numba instead of torch kernels
(rounding-level differences). Supported: ``MlpPolicy`` on ``Box``
observation and action spaces of any dimension, actor and critic networks
of any widths with tanh activations (SB3's default), plain Adam; gSDE,
value clipping, ``target_kl`` and the rest of
:func:`~rl.numpy_backend.ppo.unsupported_options` raise
:class:`UnsupportedOptionError` at construction.

This deliberately re-implements what torch's autograd and optimizer and
SB3's rollout loop already do, for speed; the equivalence tests keep it
honest, and :mod:`rl.numpy_backend.sb3_internals` lists what of SB3 it
mirrors (the SB3 version is pinned to it).

Modules: :mod:`~rl.numpy_backend.ppo` (``NumpyPPO``),
:mod:`~rl.numpy_backend.engine` (parameters, Adam, forward and update),
:mod:`~rl.numpy_backend.nets` (the numpy MLPs), :mod:`~rl.numpy_backend.kernels`
(numba), :mod:`~rl.numpy_backend.policy` (``NumpyForwardPolicy``, SB3's loop
on the numpy forward pass), :mod:`~rl.numpy_backend.vec_env`
(``LeanDummyVecEnv``), :mod:`~rl.numpy_backend.backend` (the entry of
:mod:`rl.backends`), :mod:`~rl.numpy_backend.sb3_internals`,
:mod:`~rl.numpy_backend.errors`. ``import rl.numpy_backend`` is light; the
names below load torch and SB3 on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "LeanDummyVecEnv",
    "NumpyBackend",
    "NumpyBackendError",
    "NumpyForwardPolicy",
    "NumpyPPO",
    "SB3VersionError",
    "UnsupportedOptionError",
]

_WHERE = {
    "LeanDummyVecEnv": "vec_env",
    "NumpyBackend": "backend",
    "NumpyBackendError": "errors",
    "NumpyForwardPolicy": "policy",
    "NumpyPPO": "ppo",
    "SB3VersionError": "errors",
    "UnsupportedOptionError": "errors",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module 'rl.numpy_backend' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
