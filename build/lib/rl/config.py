"""The training configuration of one trial, :class:`records.TrainConfig`, under its rl name.

It is defined in :mod:`records` so that the sweep can validate a study's
``[train]`` table without importing rl or torch.
"""

from records.train_config import TrainConfig

__all__ = ["TrainConfig"]
