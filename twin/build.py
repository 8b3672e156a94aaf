"""Build the Aero 2 pitch FMU: OpenModelica when ``omc`` is on PATH, else pythonfmu.

Two exporters produce ``fmus/build/Aero2Pitch.fmu`` (FMI 2.0 co-simulation):

* ``openmodelica``: ``omc`` exports ``fmus/Aero2Pitch.mo``. Used when ``omc``
  is on PATH (it cannot be installed on the CI machines). The command it runs
  is :func:`omc_script`; users with OpenModelica can run it by hand:
  ``cd fmus/build && omc build_aero2pitch.mos``.
* ``pythonfmu``: the pure-Python fallback; packages ``twin/plant.py`` with a
  pythonfmu slave. Needs the host's Python at run time.

An FMU is rebuilt only when its sources change: a fingerprint of the sources
and of the exporter's version sits beside the FMU (``Aero2Pitch.fmu.json``).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

__all__ = [
    "BuildError",
    "BuildResult",
    "DEFAULT_BUILD_DIR",
    "MODELICA_SOURCE",
    "add_initial_unknowns",
    "build_fmu",
    "default_fmu_path",
    "omc_script",
    "select_exporter",
]

log = logging.getLogger(__name__)

Exporter = Literal["openmodelica", "pythonfmu"]
_HERE = Path(__file__).resolve().parent
_ROOT = _HERE.parent
MODELICA_SOURCE = _ROOT / "fmus" / "Aero2Pitch.mo"
DEFAULT_BUILD_DIR = _ROOT / "fmus" / "build"
_PLANT = _HERE / "plant.py"
_SLAVE = _HERE / "_fmu" / "aero2pitch_fmu_slave.py"
MODEL_NAME = "Aero2Pitch"
#: Bump when the post-processing of the built FMU changes: it is part of the
#: fingerprint, so FMUs built by an older builder are rebuilt.
_POSTPROCESS_VERSION = "initial-unknowns-1"


class BuildError(RuntimeError):
    """The FMU could not be built; the message says by which exporter and why."""


@dataclass(frozen=True)
class BuildResult:
    """Where the FMU is and how it was made."""

    path: Path
    exporter: Exporter
    rebuilt: bool

    def describe(self) -> str:
        how = "built" if self.rebuilt else "reused (sources unchanged)"
        return f"{self.path} [{self.exporter}, {how}]"


def select_exporter(prefer: str = "auto", which=shutil.which) -> Exporter:
    """Choose the exporter.

    Args:
        prefer: ``"auto"`` (OpenModelica if ``omc`` is on PATH, else
            pythonfmu), ``"openmodelica"`` or ``"pythonfmu"``.
        which: ``shutil.which``-like lookup, injectable for tests.

    Raises:
        BuildError: OpenModelica was asked for but ``omc`` is not on PATH,
            or ``prefer`` is not one of the three values.
    """
    if prefer == "pythonfmu":
        return "pythonfmu"
    has_omc = which("omc") is not None
    if prefer == "openmodelica":
        if not has_omc:
            raise BuildError("exporter 'openmodelica' requested but 'omc' is not on PATH")
        return "openmodelica"
    if prefer != "auto":
        raise BuildError(f"unknown exporter {prefer!r}: use 'auto', 'openmodelica' or 'pythonfmu'")
    return "openmodelica" if has_omc else "pythonfmu"


def omc_script(source: Path = MODELICA_SOURCE, model: str = MODEL_NAME) -> str:
    """The OpenModelica script that exports ``model`` as an FMI 2.0 CS FMU.

    ``s:cvode`` embeds CVODE as the co-simulation solver (the default is
    explicit Euler, too coarse for the 0.15 s rotor time constant at 0.1 s steps).
    """
    return (
        f'loadFile("{source.as_posix()}"); getErrorString();\n'
        'setCommandLineOptions("--fmiFlags=s:cvode"); getErrorString();\n'
        f'buildModelFMU({model}, version="2.0", fmuType="cs", fileNamePrefix="{model}"); '
        "getErrorString();\n"
    )


def _fingerprint(exporter: Exporter) -> str:
    h = hashlib.sha256(exporter.encode())
    files = [MODELICA_SOURCE] if exporter == "openmodelica" else [_PLANT, _SLAVE]
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    if exporter == "pythonfmu":
        import pythonfmu

        h.update(pythonfmu.__version__.encode())
        h.update(_POSTPROCESS_VERSION.encode())
    return h.hexdigest()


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
        if causality == "output" and var.get("variability") != "constant" and initial in (None, "approx", "calculated"):
            indices.append(k)
        elif causality == "calculatedParameter":
            indices.append(k)
    return indices


def add_initial_unknowns(fmu: Path) -> bool:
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


def _build_pythonfmu(dest: Path) -> None:
    try:
        from pythonfmu import FmuBuilder
    except ImportError as exc:  # pragma: no cover - pythonfmu is a dependency
        raise BuildError(f"pythonfmu is not installed: {exc}") from exc
    with tempfile.TemporaryDirectory(prefix="aero2_build_") as tmp:
        tmp = Path(tmp)
        script = tmp / _SLAVE.name
        shutil.copy2(_SLAVE, script)
        plant_copy = tmp / "aero2pitch_plant.py"
        shutil.copy2(_PLANT, plant_copy)
        out = tmp / "out"
        try:
            built = FmuBuilder.build_FMU(script, dest=out, project_files=[plant_copy])
        except Exception as exc:
            raise BuildError(f"pythonfmu failed to build {dest.name}: {exc}") from exc
        finally:
            import sys

            for mod in ("aero2pitch_fmu_slave", "aero2pitch_plant"):
                sys.modules.pop(mod, None)
            while str(tmp) in sys.path:
                sys.path.remove(str(tmp))
        add_initial_unknowns(Path(built))
        shutil.move(str(built), dest)


def _build_openmodelica(dest: Path) -> None:
    with tempfile.TemporaryDirectory(prefix="aero2_omc_") as tmp:
        tmp = Path(tmp)
        (tmp / "build_aero2pitch.mos").write_text(omc_script())
        proc = subprocess.run(
            ["omc", "build_aero2pitch.mos"], cwd=tmp, capture_output=True, text=True, timeout=600
        )
        built = tmp / f"{MODEL_NAME}.fmu"
        if proc.returncode != 0 or not built.exists():
            raise BuildError(
                f"omc failed to export {MODELICA_SOURCE} (exit {proc.returncode}):\n"
                f"{proc.stdout[-2000:]}{proc.stderr[-2000:]}"
            )
        shutil.move(str(built), dest)


def build_fmu(
    build_dir: str | os.PathLike[str] = DEFAULT_BUILD_DIR,
    exporter: str = "auto",
    force: bool = False,
) -> BuildResult:
    """Build ``Aero2Pitch.fmu`` into ``build_dir``, or reuse it if up to date.

    Args:
        build_dir: output folder (created if needed).
        exporter: ``"auto"``, ``"openmodelica"`` or ``"pythonfmu"``.
        force: rebuild even if the sources are unchanged.

    Returns:
        The FMU's path, the exporter used and whether it was rebuilt.
    """
    chosen = select_exporter(exporter)
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    fmu = build_dir / f"{MODEL_NAME}.fmu"
    stamp = build_dir / f"{MODEL_NAME}.fmu.json"
    fingerprint = _fingerprint(chosen)
    if not force and fmu.exists() and stamp.exists():
        try:
            old = json.loads(stamp.read_text())
        except (OSError, json.JSONDecodeError):
            old = {}
        if old.get("fingerprint") == fingerprint and old.get("exporter") == chosen:
            return BuildResult(fmu, chosen, rebuilt=False)
    log.info("building %s with %s", fmu, chosen)
    # Build beside the target and move into place, so a concurrent reader
    # (another worker process) never sees a half-written FMU.
    fd, tmp_name = tempfile.mkstemp(prefix=f".{MODEL_NAME}.", suffix=".fmu", dir=build_dir)
    os.close(fd)
    tmp_fmu = Path(tmp_name)
    tmp_fmu.unlink()
    try:
        (_build_openmodelica if chosen == "openmodelica" else _build_pythonfmu)(tmp_fmu)
        os.replace(tmp_fmu, fmu)
    finally:
        tmp_fmu.unlink(missing_ok=True)
    stamp.write_text(json.dumps({"exporter": chosen, "fingerprint": fingerprint}, indent=2))
    return BuildResult(fmu, chosen, rebuilt=True)


def default_fmu_path() -> Path:
    """The built-in twin's FMU, built on first use (pythonfmu or omc)."""
    return build_fmu().path
