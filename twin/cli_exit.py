"""The exit of every command line of the project when its reader goes away.

Standard library only (``import twin`` loads no numpy), shared by ``python -m twin``,
``python -m rl`` and ``python -m mobo``.
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable, Sequence

__all__ = ["quiet_broken_pipe"]


def quiet_broken_pipe(main: Callable[[Sequence[str] | None], int]) -> Callable[..., int]:
    """``main`` exiting 141, quietly, when stdout is closed early (e.g. ``| head -1``)."""

    @functools.wraps(main)
    def run(argv: Sequence[str] | None = None) -> int:
        try:
            try:
                return main(argv)
            finally:  # also after --help: a closed pipe fails here, not at interpreter exit
                sys.stdout.flush()
        except BrokenPipeError:  # the reader went away: the usual quiet exit, 128 + SIGPIPE
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 141

    return run
