"""The ``pythonfmu`` exporter: ``twin/plant.py`` itself inside a pythonfmu FMU (needs Python at run time).

The FMU packages ``twin/plant.py`` (as ``aero2pitch_plant.py``, a module name
no other FMU uses: two pythonfmu FMUs with the same module names collide in
one process) with the slave ``twin/_fmu/aero2pitch_fmu_slave.py``, which
registers ``FMU_VARIABLES`` in order. pythonfmu 0.7 writes no
``ModelStructure/InitialUnknowns``; :func:`add_initial_unknowns` declares them
after the build, so the FMU passes fmpy's validation.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

from ..errors import BuildError
from .base import FMU_DIR, PLANT_SOURCE, Exporter, Which, hash_parts

__all__ = ["SLAVE_SOURCE", "PythonFMUExporter", "add_initial_unknowns"]

#: The pythonfmu slave packaged with the plant.
SLAVE_SOURCE = FMU_DIR / "aero2pitch_fmu_slave.py"
#: Bump when the post-processing of the built FMU changes: it is part of the
#: fingerprint, so FMUs built by an older builder are rebuilt.
POSTPROCESS_VERSION = "initial-unknowns-1"


def _initial_unknown_indices(root: ET.Element) -> list[int]:
    """1-based indices of the variables FMI 2.0 requires in ``InitialUnknowns``.

    FMI 2.0 (section 2.2.8): every output whose ``initial`` is ``approx`` or
    ``calculated`` (the default for a non-constant output) and every
    ``calculatedParameter``. A co-simulation FMU from pythonfmu has no
    continuous-state derivatives, so nothing else is required.
    """
    indices = []
    for k, var in enumerate(root.iter("ScalarVariable"), start=1):
        causality = var.get("causality", "local")
        initial = var.get("initial")
        if (
            causality == "output"
            and var.get("variability") != "constant"
            and initial in (None, "approx", "calculated")
        ):
            indices.append(k)
        elif causality == "calculatedParameter":
            indices.append(k)
    return indices


def add_initial_unknowns(fmu: str | os.PathLike[str]) -> bool:
    """Declare ``ModelStructure/InitialUnknowns`` in an FMI 2.0 FMU, in place.

    pythonfmu 0.7 writes ``ModelStructure/Outputs`` but no
    ``InitialUnknowns``, so fmpy's validation (and strict importers) reject
    the FMU: "ModelStructure/InitialUnknowns does not contain the expected
    set of variables". The outputs are computed during initialization
    (``exit_initialization_mode`` publishes them), so listing them there is
    the truth, with no ``dependencies`` (= may depend on everything).

    Returns:
        Whether the model description was changed.
    """
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as z:
        infos = z.infolist()
        blobs = {i.filename: z.read(i.filename) for i in infos}
    root = ET.fromstring(blobs["modelDescription.xml"])
    structure = root.find("ModelStructure")
    if structure is None:
        structure = ET.SubElement(root, "ModelStructure")
    if structure.find("InitialUnknowns") is not None:
        return False
    wanted = _initial_unknown_indices(root)
    if not wanted:
        return False
    block = ET.Element("InitialUnknowns")
    for k in wanted:
        ET.SubElement(block, "Unknown", index=str(k))
    # Schema order: Outputs, Derivatives, InitialUnknowns.
    structure.append(block)
    ET.indent(root, space="\t")
    blobs["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    tmp = fmu.with_name(fmu.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for info in infos:  # same ZipInfo: keeps names, dates and permissions
            z.writestr(info, blobs[info.filename])
    os.replace(tmp, fmu)
    return True


class PythonFMUExporter(Exporter):
    """The pure-Python fallback: always available (pythonfmu is a dependency)."""

    name = "pythonfmu"

    def missing(self, which: Which = shutil.which) -> str | None:
        try:
            import pythonfmu  # noqa: F401
        except ImportError as exc:  # pragma: no cover - pythonfmu is a dependency
            return f"pythonfmu is not installed ({exc})"
        return None

    def fingerprint(self) -> str:
        import pythonfmu

        parts = [(f.name, f.read_bytes()) for f in (PLANT_SOURCE, SLAVE_SOURCE)]
        parts += [("pythonfmu", pythonfmu.__version__.encode())]
        parts += [("postprocess", POSTPROCESS_VERSION.encode())]
        return hash_parts("pythonfmu", parts)

    def build(self, dest: Path) -> dict[str, Any]:
        try:
            from pythonfmu import FmuBuilder
        except ImportError as exc:  # pragma: no cover - pythonfmu is a dependency
            raise BuildError(f"pythonfmu is not installed: {exc}", self.name) from exc
        with tempfile.TemporaryDirectory(prefix="aero2_build_") as tmp:
            tmp = Path(tmp)
            script = tmp / SLAVE_SOURCE.name
            shutil.copy2(SLAVE_SOURCE, script)
            plant_copy = tmp / "aero2pitch_plant.py"
            shutil.copy2(PLANT_SOURCE, plant_copy)
            try:
                built = FmuBuilder.build_FMU(script, dest=tmp / "out", project_files=[plant_copy])
            except Exception as exc:
                raise BuildError(
                    f"pythonfmu failed to build {dest.name}: {exc}", self.name
                ) from exc
            finally:  # the builder imports the slave: keep this process clean
                for mod in ("aero2pitch_fmu_slave", "aero2pitch_plant"):
                    sys.modules.pop(mod, None)
                while str(tmp) in sys.path:
                    sys.path.remove(str(tmp))
            add_initial_unknowns(Path(built))
            shutil.move(str(built), dest)
        import pythonfmu

        return {"pythonfmu": pythonfmu.__version__}
