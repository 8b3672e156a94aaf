"""What the numpy backend takes from stable-baselines3 beyond its public API, all in one module.

The backend mirrors stable-baselines3 **2.9** (:data:`MIRRORED_SB3`). It copies
three SB3 methods step for step (:data:`MIRRORED_METHODS`), extends or calls
private ones (:data:`PRIVATE_METHODS`), reads and writes the algorithm's
private state (:data:`ALGORITHM_FIELDS`), writes the rollout buffer's arrays
in place of ``RolloutBuffer.add`` and reads them in place of
``RolloutBuffer.get`` (:data:`BUFFER_WRITTEN`, :data:`BUFFER_READ`), reuses
``DummyVecEnv``'s buffers (:data:`DUMMY_VEC_ENV_FIELDS`), and finds the
policy's weights by their parameter names (:data:`POLICY_NET` ...) and Adam's
moments by torch's state keys (:data:`ADAM_STATE`). None of that is covered by
SB3's compatibility promises, so pyproject pins ``stable-baselines3>=2.9,<2.10``
and :func:`check_sb3_version` refuses any other minor version at construction.

The equivalence tests are the upgrade gate (``tests/rl/test_numpy_ppo.py``,
``tests/rl/test_vec_env.py``): to move to another SB3 minor version, install
it, compare each method of :data:`MIRRORED_METHODS` with its new source,
update the copies, run those tests (they compare the numpy backend with stock
SB3 on the same data), then change the pin and :data:`MIRRORED_SB3` together.
``tests/rl/test_numpy_ppo.py::test_sb3_internals_exist`` checks that every
name listed here exists in the installed SB3.

The other modules of :mod:`rl.numpy_backend` import SB3 only through this one.
"""

from __future__ import annotations

import re
from importlib.metadata import version

from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import DummyVecEnv

from .errors import SB3VersionError

__all__ = [
    "ACTION_HEAD",
    "ADAM_STATE",
    "ALGORITHM_FIELDS",
    "BUFFER_READ",
    "BUFFER_WRITTEN",
    "DUMMY_VEC_ENV_FIELDS",
    "LOG_STD",
    "MIRRORED_METHODS",
    "MIRRORED_SB3",
    "POLICY_NET",
    "PRIVATE_METHODS",
    "VALUE_HEAD",
    "VALUE_NET",
    "ActorCriticPolicy",
    "DummyVecEnv",
    "FlattenExtractor",
    "OnPolicyAlgorithm",
    "PPO",
    "RolloutBuffer",
    "check_sb3_version",
    "explained_variance",
    "is_image_space",
    "obs_as_tensor",
]

MIRRORED_SB3: tuple[int, int] = (2, 9)
"""The (major, minor) version of stable-baselines3 whose internals the backend mirrors."""

MIRRORED_METHODS: dict[str, str] = {
    "OnPolicyAlgorithm.collect_rollouts": "NumpyPPO._collect_rollouts_numpy",
    "PPO.train": "NumpyPPO.train",
    "DummyVecEnv.step_wait": "LeanDummyVecEnv.step_wait",
}
"""SB3 method -> the backend's copy of it (same steps, same order, same results)."""

PRIVATE_METHODS: tuple[str, ...] = (
    "PPO._setup_model",  # extended through super(): the checks and the engine
    "BaseAlgorithm._excluded_save_params",  # extended: the engine is not saved
    "BaseAlgorithm._update_info_buffer",  # called by the rollout loop
    "BaseAlgorithm._update_learning_rate",  # called by the update (lr schedules, logging)
)
"""Private SB3 methods the backend extends or calls."""

ALGORITHM_FIELDS: tuple[str, ...] = (
    "_last_obs",
    "_last_episode_starts",
    "_current_progress_remaining",
    "_n_updates",
    "num_timesteps",
)
"""Private (and public) state of ``OnPolicyAlgorithm`` the rollout loop and the update read or write."""

BUFFER_WRITTEN: tuple[str, ...] = (
    "observations",
    "actions",
    "rewards",
    "episode_starts",
    "values",
    "log_probs",
    "pos",
    "full",
)
"""``RolloutBuffer`` fields the rollout loop writes, as ``RolloutBuffer.add`` would."""

BUFFER_READ: tuple[str, ...] = (
    "observations",
    "actions",
    "advantages",
    "returns",
    "log_probs",
    "values",
    "buffer_size",
    "n_envs",
    "obs_shape",
    "action_dim",
    "generator_ready",
    "swap_and_flatten",
)
"""``RolloutBuffer`` fields (and the static ``swap_and_flatten``) the update reads, as ``RolloutBuffer.get`` would."""

DUMMY_VEC_ENV_FIELDS: tuple[str, ...] = (
    "envs",
    "actions",
    "keys",
    "buf_obs",
    "buf_rews",
    "buf_dones",
    "buf_infos",
    "reset_infos",
)
"""``DummyVecEnv`` state that ``LeanDummyVecEnv.step_wait`` uses."""

POLICY_NET = "mlp_extractor.policy_net."
"""Prefix of the actor's hidden layers in ``ActorCriticPolicy.named_parameters()`` (``<prefix><i>.weight``)."""
VALUE_NET = "mlp_extractor.value_net."
"""Prefix of the critic's hidden layers."""
ACTION_HEAD = "action_net"
"""The actor's output layer (the action means)."""
VALUE_HEAD = "value_net"
"""The critic's output layer."""
LOG_STD = "log_std"
"""The Gaussian policy's state-independent log standard deviations."""

ADAM_STATE: tuple[str, str, str] = ("exp_avg", "exp_avg_sq", "step")
"""``torch.optim.Adam``'s per-parameter state keys (first moment, second moment, step count)."""


def installed_sb3() -> str:
    """The installed stable-baselines3 version string."""
    return version("stable-baselines3")


def check_sb3_version(installed: str | None = None) -> None:
    """Refuse a stable-baselines3 whose (major, minor) differs from :data:`MIRRORED_SB3`.

    Args:
        installed: a version string; default the installed SB3's.

    Raises:
        SB3VersionError: another minor version (``installed`` and ``mirrored`` say which).
    """
    installed = installed_sb3() if installed is None else installed
    match = re.match(r"(\d+)\.(\d+)", installed)  # "2.9.2", "2.10.0a1" -> (2, 9), (2, 10)
    if match is None or (int(match[1]), int(match[2])) != MIRRORED_SB3:
        raise SB3VersionError(installed, MIRRORED_SB3)
