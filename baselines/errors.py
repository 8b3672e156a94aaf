"""The error hierarchy of :mod:`baselines`: bad input names what and where."""

from __future__ import annotations

__all__ = ["BaselineError", "BaselineInputError"]


class BaselineError(Exception):
    """Base class of every error raised by :mod:`baselines`."""


class BaselineInputError(BaselineError, ValueError):
    """A bad argument; ``argument`` names it."""

    def __init__(self, argument: str, message: str):
        self.argument = argument
        super().__init__(f"{argument}: {message}")
