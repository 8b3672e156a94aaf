"""Folders whose writes must stay inside them: study and trial folders hold no links.

A study or trial folder may come from someone else (a colleague's copy, a results
archive, a cluster share). A symbolic link inside it (as ``.lock``, ``trials/``,
``trial.log``, ``logs/``, a trial's folder or any record) would make a sweep or a trial
write wherever the link points. So every command that writes into such a folder first
refuses any link inside it (:func:`refuse_links`), and opens the files it appends to
without following links (:func:`open_no_follow`). The folder itself may be reached
through a link (``runs -> /scratch/runs``): only what lies inside it is checked.

Standard library only.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

from .errors import RecordError

__all__ = ["LinkedPathError", "links_in", "open_no_follow", "refuse_links"]


class LinkedPathError(RecordError):
    """A folder that must hold only its own files holds a symbolic link (``path`` is the link)."""


def links_in(root: str | os.PathLike[str]) -> list[Path]:
    """The symbolic links inside ``root`` (at any depth, not followed), sorted; ``[]`` if
    ``root`` does not exist."""
    root = Path(root)
    found: list[Path] = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in dirnames + filenames:  # os.walk lists a link to a folder among dirnames
            p = Path(dirpath) / name
            if p.is_symlink():
                found.append(p)
    return sorted(found)


def _message(link: Path, what: str, root: Path) -> str:
    try:
        target = os.readlink(link)
    except OSError:
        target = "?"
    return (
        f"is a symbolic link (to {target}) inside the {what} {root}: a {what} must hold its own "
        "files, so nothing is written through it; replace the link by a copy of what it points "
        "to, or remove it"
    )


def refuse_links(root: str | os.PathLike[str], what: str = "study folder") -> None:
    """Raise :class:`LinkedPathError` naming the first symbolic link inside ``root``.

    Args:
        root: the folder (itself possibly reached through a link).
        what: how the message names the folder (``"study folder"``, ``"trial folder"``).
    """
    links = links_in(root)
    if links:
        raise LinkedPathError(links[0], _message(links[0], what, Path(root)))


def open_no_follow(
    path: str | os.PathLike[str], flags: int, mode: int = 0o644, what: str = "study folder"
) -> int:
    """``os.open(path, flags | O_NOFOLLOW, mode)``: a link at ``path`` is refused, not followed.

    Raises:
        LinkedPathError: ``path`` is a symbolic link.
    """
    try:
        return os.open(path, flags | os.O_NOFOLLOW, mode)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            p = Path(path)
            raise LinkedPathError(p, _message(p, what, p.parent)) from None
        raise
