"""Durable file I/O and provenance helpers shared by every package.

* :func:`atomic_text_file`, :func:`write_json_atomic`: temp file in the same
  folder, fsync, ``os.replace``, fsync of the folder, so a reader sees the old
  file or the new one, never half of one.
* :func:`read_json`: errors name the file (and the line for bad JSON).
* :func:`record_lock`: an advisory lock (``flock``) on a lock file beside a record, held
  around every read-modify-write of it, so two processes updating one record both land.
* :func:`keep_aside`: move an unusable record beside itself under a new, time-stamped name.
* A path ending in ``.gz`` is gzip-compressed JSON for both (a replay table of
  conditioned runs holds every front of every saved policy).
* :func:`sha256_file`, :func:`utc_now`, :func:`package_versions`: what every
  record states about its inputs, time and software.

Standard library only.
"""

from __future__ import annotations

import errno
import fcntl
import gzip
import hashlib
import json
import os
import platform
import tempfile
import zlib
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from .errors import RecordError

__all__ = [
    "LOCK_SUFFIX",
    "atomic_text_file",
    "keep_aside",
    "package_versions",
    "read_json",
    "record_lock",
    "sha256_file",
    "utc_now",
    "write_json_atomic",
]


def _file_mode() -> int:
    umask = os.umask(
        0
    )  # the only way to read it; done once, at import, not per write (process-wide)
    os.umask(umask)
    return 0o666 & ~umask


#: Mode of written records: what ``open`` would give (mkstemp's 0600 would hide them from other users).
_FILE_MODE = _file_mode()


@contextmanager
def atomic_text_file(
    path: str | os.PathLike[str], newline: str | None = None, binary: bool = False
) -> Iterator[Any]:
    """Open a temp file beside ``path`` for writing; on a clean exit it replaces ``path`` durably.

    The temp file is fsynced, renamed over ``path`` and the folder fsynced; if
    the block raises, the temp file is removed and ``path`` is untouched.
    ``binary``: the file takes bytes (``newline`` is then unused).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, _FILE_MODE)
        opened = (
            os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", newline=newline, encoding="utf-8")
        )
        with opened as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def write_json_atomic(path: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as JSON to ``path`` atomically and durably (gzip-compressed when ``path``
    ends in ``.gz``, with no time stamp, so the same data gives the same bytes).

    Raises:
        ValueError: ``data`` holds NaN or infinity (JSON has no such values).
    """
    text = json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n"
    if Path(path).suffix == ".gz":
        with atomic_text_file(path, binary=True) as f:
            f.write(gzip.compress(text.encode("utf-8"), mtime=0))
        return
    with atomic_text_file(path) as f:
        f.write(text)


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON file (gzip-compressed when its name ends in ``.gz``); errors name the file
    (and the line for bad JSON).

    Raises:
        RecordError: missing file or invalid JSON.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise RecordError(path, "file not found") from None
    try:
        text = (gzip.decompress(raw) if path.suffix == ".gz" else raw).decode("utf-8")
    except EOFError:
        raise RecordError(
            path,
            "truncated gzip file (it ends before its end-of-stream marker): restore or rewrite it",
        ) from None
    except (gzip.BadGzipFile, zlib.error) as exc:
        raise RecordError(path, f"not gzip-compressed: {exc}") from None
    except UnicodeDecodeError as exc:
        raise RecordError(path, f"not UTF-8 text: {exc}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise RecordError(
            path, f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
        ) from None


#: Suffix of the lock file of a record: ``result.json`` is locked through ``.result.json.lock``.
LOCK_SUFFIX = ".lock"


@contextmanager
def record_lock(path: str | os.PathLike[str]) -> Iterator[None]:
    """Hold an exclusive advisory lock on the record ``path`` for the block.

    The lock is ``flock`` on ``.<name>.lock`` beside the record (created if
    missing, never removed: removing it would let two processes lock two
    different files). Every read-modify-write of a record takes it, so two
    processes updating one record (e.g. two ``rl evaluate`` runs) run one after
    the other and neither update is lost; readers need no lock (writes are
    atomic). The lock file is opened with ``O_NOFOLLOW``: a link in its place is
    refused, never followed out of the folder. Blocks until the lock is free; the
    OS releases it when the holder dies.

    Raises:
        RecordError: the lock file cannot be opened (a link in its place, a
            read-only folder, ...), naming it.
    """
    path = Path(path)
    lock = path.with_name(f".{path.name}{LOCK_SUFFIX}")
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        fd = os.open(lock, flags, _FILE_MODE)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise RecordError(
                lock,
                "is a symbolic link: a record's lock file must be a plain file in its "
                "folder; remove the link",
            ) from None
        raise RecordError(lock, f"cannot open the lock file: {exc.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def keep_aside(path: str | os.PathLike[str], tag: str) -> Path:
    """Rename the file ``path`` to ``<name>.<tag>-<UTC time>`` in its folder and return the new path.

    The time is ``YYYYmmddTHHMMSSZ``; ``-1``, ``-2``, ... is appended when that
    name is taken, so nothing kept aside is overwritten. For a record that
    cannot be used (e.g. ``result.json.corrupt-20250101T120000Z``).
    """
    path = Path(path)
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    dest = path.with_name(f"{path.name}.{tag}-{stamp}")
    n = 0
    while dest.exists() or dest.is_symlink():
        n += 1
        dest = path.with_name(f"{path.name}.{tag}-{stamp}-{n}")
    os.rename(path, dest)
    return dest


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def utc_now() -> str:
    """ISO 8601 UTC timestamp, seconds precision."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def package_versions(distributions: Iterable[str]) -> dict[str, str]:
    """``{"python": ..., dist: version}``; a missing distribution is ``"not installed"``."""
    out = {"python": platform.python_version()}
    for name in distributions:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out
