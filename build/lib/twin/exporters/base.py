"""The exporter interface, and what every exporter shares: the model name, package files, archives.

An exporter turns the plant (``twin/plant.py``, its interface table
``FMU_VARIABLES``) into an FMI 2.0 co-simulation FMU. :mod:`twin.build`
chooses one by name from :data:`twin.exporters.EXPORTERS` and drives it
through the three methods of :class:`Exporter` only.
"""

from __future__ import annotations

import hashlib
import shutil
import zipfile
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

__all__ = ["FMU_DIR", "MODEL_NAME", "PLANT_SOURCE", "Exporter", "Which", "hash_parts", "write_zip"]

#: ``shutil.which``-like lookup of a program on PATH (injectable for tests).
Which = Callable[[str], str | None]

#: The FMU's model name and model identifier (``Aero2Pitch.fmu``, ``binaries/*/Aero2Pitch.so``).
MODEL_NAME = "Aero2Pitch"
_PACKAGE = Path(__file__).resolve().parent.parent
#: The plant: the physics every exporter states (pythonfmu ships this very file).
PLANT_SOURCE = _PACKAGE / "plant.py"
#: The FMU sources inside the package (package data: found in any install).
FMU_DIR = _PACKAGE / "_fmu"


class Exporter(ABC):
    """One way of building the twin FMU.

    A fresh instance serves one build: it may cache what it looked up (a
    compiler, its version) between :meth:`fingerprint` and :meth:`build`.
    """

    #: The name users choose it by (``python -m twin build --exporter <name>``).
    name: str = ""

    @abstractmethod
    def missing(self, which: Which = shutil.which) -> str | None:
        """What this machine lacks for this exporter, as a sentence; ``None`` = available."""

    def available(self, which: Which = shutil.which) -> bool:
        """Whether this exporter can build here."""
        return self.missing(which) is None

    @abstractmethod
    def fingerprint(self) -> str:
        """A digest of everything the FMU is built from; a changed digest means rebuild.

        Raises:
            BuildError: a tool it needs cannot be run.
        """

    @abstractmethod
    def build(self, dest: Path) -> dict[str, Any]:
        """Write the FMU to ``dest`` (a path that does not exist yet).

        Returns:
            Extra fields for the build stamp (e.g. the compiler and its command).

        Raises:
            BuildError: the tool failed; the message carries its output.
        """


def hash_parts(kind: str, parts: Iterable[tuple[str, bytes]]) -> str:
    """sha256 over ``kind`` and named blobs (each as its name and its own sha256)."""
    h = hashlib.sha256(kind.encode())
    for name, blob in parts:
        h.update(name.encode() + b"\0" + hashlib.sha256(blob).digest())
    return h.hexdigest()


def write_zip(dest: Path, members: Iterable[tuple[str, bytes, int]]) -> None:
    """An FMU archive of ``(name, content, mode)`` members with fixed dates (reproducible)."""
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for name, blob, mode in members:
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = mode << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, blob)
