"""The FMU exporters of the built-in twin, chosen by name from one table.

===============  =============================================================  ============
name             what                                                           needs
===============  =============================================================  ============
``openmodelica``  ``omc`` exports ``twin/_fmu/Aero2Pitch.mo`` (CVODE inside)     ``omc``
``c``             the hand-written C FMU ``twin/_fmu/aero2pitch.c``, compiled    a C compiler
``pythonfmu``     ``twin/plant.py`` in a pythonfmu FMU (Python at run time)      nothing more
===============  =============================================================  ============

:data:`EXPORTERS` lists them in the order ``"auto"`` tries them. Each is an
:class:`Exporter` (``missing`` / ``available``, ``fingerprint``, ``build``),
one module each; :func:`twin.build.build_fmu` drives them all alike.
"""

from __future__ import annotations

import shutil

from ..errors import BuildError
from .base import MODEL_NAME, Exporter, Which
from .c import CExporter
from .openmodelica import OpenModelicaExporter
from .pythonfmu import PythonFMUExporter

__all__ = ["EXPORTERS", "MODEL_NAME", "Exporter", "exporter", "select_exporter"]

#: name -> exporter class, in the order ``"auto"`` tries them.
EXPORTERS: dict[str, type[Exporter]] = {
    cls.name: cls for cls in (OpenModelicaExporter, CExporter, PythonFMUExporter)
}


def select_exporter(prefer: str = "auto", which: Which = shutil.which) -> str:
    """The exporter's name: ``prefer`` if it is available, or for ``"auto"`` the first available.

    Raises:
        BuildError: ``prefer`` names an exporter this machine lacks what for
            (the message says what), or no exporter at all.
    """
    if prefer == "auto":
        for name, cls in EXPORTERS.items():
            if cls().available(which):
                return name
        raise BuildError(
            "no exporter is available: "
            + "; ".join(f"{name}: {cls().missing(which)}" for name, cls in EXPORTERS.items())
        )
    if prefer not in EXPORTERS:
        known = ", ".join(map(repr, ("auto", *EXPORTERS)))
        raise BuildError(f"unknown exporter {prefer!r}: use {known}")
    why = EXPORTERS[prefer]().missing(which)
    if why is not None:
        raise BuildError(f"exporter {prefer!r} requested but {why}", prefer)
    return prefer


def exporter(name: str) -> Exporter:
    """A fresh exporter instance by name (one per build)."""
    try:
        return EXPORTERS[name]()
    except KeyError:
        raise BuildError(
            f"unknown exporter {name!r}: use {', '.join(map(repr, EXPORTERS))}"
        ) from None
