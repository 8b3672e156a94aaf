"""Errors of :mod:`rl.numpy_backend`, in :mod:`rl`'s hierarchy (:class:`rl.errors.RLError`)."""

from __future__ import annotations

from ..errors import RLError

__all__ = ["NumpyBackendError", "SB3VersionError", "UnsupportedOptionError"]


class NumpyBackendError(RLError):
    """Base class of the numpy backend's errors."""


class UnsupportedOptionError(NumpyBackendError, ValueError):
    """``NumpyPPO`` was given options it does not compute (use ``stable_baselines3.PPO``).

    Attributes:
        options: what is unsupported, one entry per option (e.g. ``"target_kl"``).
    """

    def __init__(self, options: tuple[str, ...]):
        self.options = tuple(options)
        super().__init__(
            f"NumpyPPO does not support {', '.join(self.options)}: use stable_baselines3.PPO "
            '(TrainConfig.backend = "sb3")'
        )


class SB3VersionError(NumpyBackendError):
    """The installed stable-baselines3 is not the minor version the backend mirrors.

    Attributes:
        installed: the installed version string.
        mirrored: the (major, minor) version the backend mirrors.
    """

    def __init__(self, installed: str, mirrored: tuple[int, int]):
        self.installed = installed
        self.mirrored = mirrored
        want = f"{mirrored[0]}.{mirrored[1]}"
        super().__init__(
            f"the numpy PPO backend mirrors stable-baselines3 {want}.x, but {installed} is "
            f'installed: install stable-baselines3=={want}.* or use backend "sb3" '
            "(upgrading the backend: rl/numpy_backend/sb3_internals.py)"
        )
