"""Log messages of FMU instances: one sink per instance, one C callback for the process.

An FMI 2 logger is variadic (``printf``-style arguments after the message),
which a ctypes callback cannot receive. fmpy's native proxy
(``fmpy.logging.addLoggerProxy``) formats the message in C and passes it on
to *one* function pointer held in a static of its library: the logger of the
callbacks struct registered last. Registering each instance's own Python
callback there (what ``fmpy.simulate_fmu`` does) sends every instance's
messages to the newest instance, and once that callback is freed the next
message calls freed memory. So here:

- the proxy always forwards to one Python callback, :data:`_TRAMPOLINE`,
  created once and never freed;
- each FMI 2 instance gets its own callbacks struct whose
  ``componentEnvironment`` is a per-instance key, which FMI 2 passes back as
  the first argument of every log call; the trampoline looks the instance's
  :class:`LogSink` up by that key (by the instance name for an FMU that
  passes no environment back);
- the proxy is loaded from a private copy of fmpy's library, so that other
  code of the process registering its own (short-lived) logger with fmpy's
  proxy cannot re-point the pointer twin's instances depend on. If the copy
  cannot be loaded (e.g. a temp folder mounted ``noexec``), fmpy's shared
  proxy is used and re-pointed at the trampoline at every instantiation.

FMI 3 loggers are not variadic: each FMI 3 instance gets its own Python
callback, kept by fmpy's slave object for the instance's lifetime.
"""

from __future__ import annotations

import collections
import ctypes
import itertools
import logging
import shutil
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["LogSink", "fmi2_callbacks", "fmi3_logger", "release"]

_STATUS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")
log = logging.getLogger("twin.fmu")


class LogSink:
    """The log messages of one FMU instance.

    Messages go to :mod:`logging` (warnings as warnings, the rest as debug)
    instead of stdout; the last few of status discard, error or fatal are
    kept for the :class:`twin.errors.FMUCallError` of the failing call.

    Args:
        label: how log lines name the FMU, e.g. ``"Aero2Pitch (a.fmu)"``.
        instance_name: the FMI instance name (used to attribute messages of
            an FMU that passes no ``componentEnvironment`` back).
        keep: how many error messages are kept.
    """

    __slots__ = ("instance_name", "label", "messages")

    def __init__(self, label: str, instance_name: str, keep: int = 8):
        self.label = label
        self.instance_name = instance_name
        self.messages: collections.deque[str] = collections.deque(maxlen=keep)

    def __call__(self, status: int, category: bytes | None, message: bytes | None) -> None:
        text = (message or b"").decode("utf-8", errors="replace").strip()
        name = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        # Errors travel in the FMUCallError that follows; only warnings need a log line.
        level = logging.WARNING if status == 1 else logging.DEBUG
        log.log(level, "%s [%s] %s", self.label, name, text)
        if status >= 2:
            self.messages.append(f"[{name}] {text}")

    def drain(self) -> str:
        """The kept messages joined with ``"; "`` (empty if none); clears them."""
        said = "; ".join(self.messages)
        self.messages.clear()
        return said


# -- FMI 2: one trampoline, per-instance keys ---------------------------------------
_SINKS: dict[int, LogSink] = {}
_KEYS = itertools.count(1)
_LOCK = threading.Lock()
_TRAMPOLINE: Any = None  # fmi2CallbackLoggerTYPE; module-global, so never freed
_PROXY: Any = None  # addLoggerProxy(callbacks*) in use, or None


def _dispatch(env: int | None, instance: bytes | None, status: int, category, message) -> None:
    """Route one (already formatted) FMI 2 log message to its instance's sink."""
    sink = _SINKS.get(env) if env else None
    if sink is None:  # an FMU that does not pass componentEnvironment back
        name = (instance or b"").decode("utf-8", errors="replace")
        named = [s for s in list(_SINKS.values()) if s.instance_name == name]
        if len(named) == 1:
            sink = named[0]
    if sink is not None:
        sink(status, category, message)
        return
    text = (message or b"").decode("utf-8", errors="replace").strip()
    level = logging.WARNING if status >= 1 else logging.DEBUG
    log.log(level, "FMU instance %r (no live twin.fmu instance) [%s] %s", instance, status, text)


def _load_proxy() -> Callable[[Any], None] | None:
    """``addLoggerProxy`` of a private copy of fmpy's proxy library, else fmpy's own.

    ``None`` if fmpy has no proxy for this platform (messages then arrive
    unformatted).
    """
    import fmpy

    try:
        import fmpy.logging as shared
    except Exception as exc:  # pragma: no cover - no proxy binary for this platform
        log.debug("fmpy's logger proxy is unavailable (%s); FMU messages arrive unformatted", exc)
        return None
    src = Path(shared.__file__).parent / fmpy.platform / f"logging{fmpy.sharedLibraryExtension}"
    tmp = tempfile.mkdtemp(prefix="twin_fmulog_")
    try:
        dest = Path(tmp) / f"twin_fmulog{fmpy.sharedLibraryExtension}"
        shutil.copyfile(src, dest)
        fn = ctypes.CDLL(str(dest)).addLoggerProxy
        fn.argtypes, fn.restype = [ctypes.c_void_p], None
        return fn
    except Exception as exc:  # e.g. a noexec temp folder
        log.debug("private copy of fmpy's logger proxy not loadable (%s); using fmpy's", exc)
        return shared.addLoggerProxy
    finally:  # a loaded library stays mapped after its file is deleted (not on Windows)
        shutil.rmtree(tmp, ignore_errors=True)


def fmi2_callbacks(sink: LogSink) -> tuple[Any, int]:
    """A new ``fmi2CallbackFunctions`` whose log messages reach ``sink``.

    The struct must live as long as the instance (fmpy's slave keeps it as
    ``slave.callbacks``); call :func:`release` with the returned key once the
    instance is freed.

    Returns:
        ``(callbacks, key)``.
    """
    global _TRAMPOLINE, _PROXY
    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    with _LOCK:
        if _TRAMPOLINE is None:
            _TRAMPOLINE = fmi2CallbackLoggerTYPE(_dispatch)
            _PROXY = _load_proxy()
        key = next(_KEYS)
        _SINKS[key] = sink
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _TRAMPOLINE
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    callbacks.componentEnvironment = key
    if _PROXY is not None:
        # Points the proxy's one static at the trampoline (again, for fmpy's shared
        # proxy, in case other code re-pointed it) and the struct at the proxy.
        _PROXY(ctypes.byref(callbacks))
    return callbacks, key


def release(key: int | None) -> None:
    """Forget the sink of a freed FMI 2 instance (later messages with its key are only logged)."""
    if key is not None:
        with _LOCK:
            _SINKS.pop(key, None)


def fmi3_logger(sink: LogSink) -> Callable[..., None]:
    """The ``logMessage`` callable of fmpy's ``FMU3Slave.instantiate`` for ``sink``."""

    def log_message(env, status, category, message) -> None:
        sink(status, category, message)

    return log_message
