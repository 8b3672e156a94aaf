"""rl.stopping.StopFlag in-process: raise at once, note while deferred, restore on exit.

The watchdog's kill of a trial stuck in a C call is tested on a real trial process in
``test_trial.py``."""

from __future__ import annotations

import os
import signal
import sys
import time

import pytest

from rl.errors import TrialInterrupted
from rl.stopping import StopFlag


def _deliver(sig: int) -> None:
    os.kill(os.getpid(), sig)
    time.sleep(0.2)  # the handler runs at the next bytecode


def test_the_first_signal_raises_at_once_and_is_remembered(monkeypatch):
    unraisable = []  # what the signal handler could not report (e.g. a closed wakeup fd)
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    before = signal.getsignal(signal.SIGTERM)
    flag = StopFlag(grace_s=60.0)
    with flag.installed():
        assert flag.active and flag() is None
        with pytest.raises(TrialInterrupted) as err:
            _deliver(signal.SIGTERM)
        assert err.value.signal_name == "SIGTERM" and err.value.signum == signal.SIGTERM
        assert flag() == "SIGTERM"
        time.sleep(0.2)  # the raise cut _deliver's sleep short: let the watchdog wake
        with pytest.raises(KeyboardInterrupt):  # a second signal
            _deliver(signal.SIGINT)
    assert signal.getsignal(signal.SIGTERM) is before and not flag.active
    assert signal.set_wakeup_fd(-1) == -1  # the wakeup fd was given back
    assert not unraisable, [u.exc_type for u in unraisable]  # the second signal's wakeup too


def test_a_deferred_signal_is_only_noted_and_the_watchdog_stands_down():
    flag = StopFlag(grace_s=0.5)
    with flag.installed():
        flag.deferred = True
        _deliver(signal.SIGINT)
        assert flag() == "SIGINT"
    time.sleep(1.0)  # past the grace: the block ended in time, so no SIGKILL came


def test_grace_must_be_positive():
    with pytest.raises(ValueError, match="grace_s"):
        StopFlag(grace_s=0)
