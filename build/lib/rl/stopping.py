"""Stopping a trial on SIGTERM / SIGINT: at once, and within a bounded time in any case.

:class:`StopFlag` is installed for the whole of ``python -m rl train``, before
its imports:

- the first signal raises :class:`rl.errors.TrialInterrupted` where the main
  thread is (importing, reading the request, building the envs, training,
  evaluating), and the trial records ``interrupted``; while the trial writes
  its records (``deferred``) a signal is only noted, so that no record is cut
  short; later signals raise ``KeyboardInterrupt``;
- a watchdog thread, woken at C level by the signal
  (:func:`signal.set_wakeup_fd`), kills the process with SIGKILL if it has
  not exited ``grace_s`` seconds after the first signal. Python signal
  handlers run only between bytecodes, so a trial stuck inside an FMU call
  would otherwise never end (and would keep the study lock it inherited from
  its sweep); the watchdog needs only the GIL to be free, which ctypes
  releases during every FMI call.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import socket
import threading
from collections.abc import Iterator
from typing import Any

from .errors import TrialInterrupted

__all__ = ["DEFAULT_GRACE_S", "StopFlag"]

log = logging.getLogger("rl")

#: Seconds a trial has, after the first SIGTERM / SIGINT, to write its record and exit.
DEFAULT_GRACE_S = 10.0
_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class StopFlag:
    """SIGTERM / SIGINT handling of one trial process (see the module docstring).

    Calling the flag returns the name of the signal received, or ``None``.

    Args:
        grace_s: seconds from the first signal to SIGKILL (``None``: no watchdog).

    Attributes:
        signal_name: the first signal received (``"SIGTERM"`` / ``"SIGINT"``) or ``None``.
        deferred: while true, a signal is only noted (set it while writing a record).
        active: the handlers are installed.
    """

    def __init__(self, grace_s: float | None = DEFAULT_GRACE_S):
        if grace_s is not None and not grace_s > 0:
            raise ValueError(f"grace_s must be a positive number of seconds, got {grace_s!r}")
        self.grace_s = grace_s
        self.signal_name: str | None = None
        self.deferred = False
        self.active = False
        self._previous: dict[int, Any] = {}
        self._done = threading.Event()

    def __call__(self) -> str | None:
        return self.signal_name

    def _handle(self, signum: int, frame: Any) -> None:
        name = signal.Signals(signum).name
        first = self.signal_name is None
        if first:
            self.signal_name = name
            log.warning("%s received: stopping the trial", name)
        if self.deferred:
            return
        raise TrialInterrupted(name) if first else KeyboardInterrupt(name)

    def _watch(self, reader: socket.socket) -> None:
        # The reader stays open until the block ends: a later signal's wakeup byte must find
        # its peer, or Python reports a BrokenPipeError from the signal handler.
        with reader:
            while True:
                try:
                    data = reader.recv(64)
                except OSError:
                    return
                if not data or self._done.is_set():
                    return
                if any(b in _SIGNALS for b in data):
                    break
            if self._done.wait(self.grace_s):
                return
            os.write(
                2,
                f"rl: still running {self.grace_s:g} s after {self.signal_name or 'a signal'}: "
                "killing the trial (SIGKILL)\n".encode(),
            )
            os.kill(os.getpid(), signal.SIGKILL)

    @contextlib.contextmanager
    def installed(self) -> Iterator[StopFlag]:
        """Install the handlers (and the watchdog) for the duration of the block.

        Outside the main thread nothing is installed (Python delivers signals to
        the main thread only).
        """
        if threading.current_thread() is not threading.main_thread() or self.active:
            yield self
            return
        for s in _SIGNALS:
            self._previous[s] = signal.signal(s, self._handle)
        reader = writer = None
        old_fd = -1
        self._done = threading.Event()
        if self.grace_s is not None:
            reader, writer = socket.socketpair()
            writer.setblocking(False)
            old_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
            threading.Thread(target=self._watch, args=(reader,), daemon=True).start()
        self.active = True
        try:
            yield self
        finally:
            self.active = False
            if writer is not None:
                signal.set_wakeup_fd(old_fd)  # before the watchdog may close its reader
            self._done.set()
            if writer is not None:
                with contextlib.suppress(OSError):
                    writer.send(b"\0")  # wakes the watchdog, which then returns
                writer.close()
            for s, h in self._previous.items():
                signal.signal(s, h)
            self._previous.clear()
