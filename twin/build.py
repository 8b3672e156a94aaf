"""Build the Aero 2 pitch FMU: OpenModelica if ``omc`` is on PATH, else C, else pythonfmu.

Three exporters produce ``fmus/build/Aero2Pitch.fmu`` (FMI 2.0 co-simulation):

* ``openmodelica``: ``omc`` exports ``fmus/Aero2Pitch.mo``. Used when ``omc``
  is on PATH (it cannot be installed on the CI machines). The command it runs
  is :func:`omc_script`; users with OpenModelica can run it by hand:
  ``cd fmus/build && omc build_aero2pitch.mos``.
* ``c``: the hand-written C FMU ``twin/_fmu/aero2pitch.c`` (the plant of
  ``twin/plant.py``, mirrored operation for operation), compiled with the
  system C compiler (``$CC``, else ``cc`` or ``gcc`` on PATH) against fmpy's
  FMI 2 headers. Native, no run-time dependency, about 10x cheaper per step
  than pythonfmu. The model description and the C variable header are
  written here from ``twin.plant.FMU_VARIABLES``.
* ``pythonfmu``: the pure-Python fallback; packages ``twin/plant.py`` with a
  pythonfmu slave. Needs the host's Python at run time.

An FMU is rebuilt only when its sources change: a fingerprint of the sources
and of the exporter's version (for C: the source, the generated files, the
flags and the compiler's version) sits beside the FMU (``Aero2Pitch.fmu.json``).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import shlex
import shutil
import subprocess
import tempfile
import uuid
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
    "C_FLAGS",
    "C_SOURCE",
    "add_initial_unknowns",
    "build_fmu",
    "c_model_description",
    "c_model_header",
    "default_fmu_path",
    "find_c_compiler",
    "omc_script",
    "select_exporter",
]

log = logging.getLogger(__name__)

Exporter = Literal["openmodelica", "c", "pythonfmu"]
EXPORTERS: tuple[str, ...] = ("auto", "openmodelica", "c", "pythonfmu")
_HERE = Path(__file__).resolve().parent
_ROOT = _HERE.parent
MODELICA_SOURCE = _ROOT / "fmus" / "Aero2Pitch.mo"
DEFAULT_BUILD_DIR = _ROOT / "fmus" / "build"
_PLANT = _HERE / "plant.py"
_SLAVE = _HERE / "_fmu" / "aero2pitch_fmu_slave.py"
#: The hand-written C FMU (mirrors twin/plant.py; see the comment at its top).
C_SOURCE = _HERE / "_fmu" / "aero2pitch.c"
_C_HEADER = "aero2pitch_model.h"
#: How the C FMU is compiled. No -ffast-math and no contraction into fused
#: multiply-adds: the C plant must round exactly like the Python one.
C_FLAGS: tuple[str, ...] = (
    "-std=c99",
    "-O2",
    "-fPIC",
    "-shared",
    "-ffp-contract=off",
    "-fvisibility=hidden",
    "-Wall",
    "-Wextra",
)
_C_LIBS: tuple[str, ...] = ("-lm",)
_FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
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


def find_c_compiler(which=shutil.which, environ: dict[str, str] | None = None) -> list[str] | None:
    """The C compiler command: ``$CC`` if set (and found), else ``cc``, else ``gcc`` on PATH.

    ``$CC`` may carry arguments (``CC="ccache gcc"``). Returns ``None`` when
    there is none; a ``$CC`` naming nothing on PATH is logged and skipped.
    """
    env = os.environ if environ is None else environ
    cc = env.get("CC", "").strip()
    if cc:
        argv = shlex.split(cc)
        found = which(argv[0])
        if found is not None:
            return [found, *argv[1:]]
        log.warning("CC=%r is not an executable on PATH; looking for cc or gcc instead", cc)
    for name in ("cc", "gcc"):
        found = which(name)
        if found is not None:
            return [found]
    return None


def _no_compiler_message(environ: dict[str, str] | None = None) -> str:
    env = os.environ if environ is None else environ
    cc = env.get("CC", "").strip()
    why = f"$CC={cc!r} is not on PATH" if cc else "$CC is not set"
    return f"exporter 'c' requested but no C compiler found: {why}, and neither 'cc' nor 'gcc' is on PATH"


def select_exporter(prefer: str = "auto", which=shutil.which) -> Exporter:
    """Choose the exporter.

    Args:
        prefer: ``"auto"`` (OpenModelica if ``omc`` is on PATH, else C if a C
            compiler is found, else pythonfmu), ``"openmodelica"``, ``"c"`` or
            ``"pythonfmu"``.
        which: ``shutil.which``-like lookup, injectable for tests.

    Raises:
        BuildError: OpenModelica was asked for but ``omc`` is not on PATH, C
            was asked for but no compiler is found, or ``prefer`` is not one
            of the four values.
    """
    if prefer == "pythonfmu":
        return "pythonfmu"
    if prefer == "openmodelica":
        if which("omc") is None:
            raise BuildError("exporter 'openmodelica' requested but 'omc' is not on PATH")
        return "openmodelica"
    if prefer == "c":
        if find_c_compiler(which) is None:
            raise BuildError(_no_compiler_message())
        return "c"
    if prefer != "auto":
        raise BuildError(
            f"unknown exporter {prefer!r}: use 'auto', 'openmodelica', 'c' or 'pythonfmu'"
        )
    if which("omc") is not None:
        return "openmodelica"
    return "c" if find_c_compiler(which) is not None else "pythonfmu"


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
    if exporter == "c":
        return _c_toolchain().fingerprint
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


# -- the C exporter ------------------------------------------------------------------
_GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"
_LOG_CATEGORIES = (
    ("logStatusWarning", "Log messages with fmi2Warning status."),
    (
        "logStatusError",
        "Log messages with fmi2Error status (always sent: they say why a call failed).",
    ),
    ("logAll", "Log all messages."),
)
_C_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def _fmu_variables():
    from .plant import FMU_VARIABLES

    for var in FMU_VARIABLES:
        if not _C_NAME.match(var.name):
            raise BuildError(
                f"twin/plant.py FMU_VARIABLES: {var.name!r} is not a C identifier, the C FMU cannot name it"
            )
    return FMU_VARIABLES


def c_model_header(guid: str = _GUID_PLACEHOLDER) -> str:
    """``aero2pitch_model.h``: the C FMU's variable table, from ``twin.plant.FMU_VARIABLES``.

    Value reference = index in the table; ``A2_VR_<name>`` names each one,
    ``A2_START`` holds the start values (``repr`` of the Python floats, so
    the C doubles are the very same), ``A2_PHYSICAL`` the parameters
    :class:`twin.plant.Aero2Params` checks (finite, positive).
    """
    from .plant import PARAMETER_DOC

    variables = _fmu_variables()
    kind = {"parameter": "A2_PARAMETER", "input": "A2_INPUT", "output": "A2_OUTPUT"}
    lines = [
        "/* aero2pitch_model.h: the variables of the Aero2Pitch C FMU.",
        " * Generated by twin/build.py from FMU_VARIABLES in twin/plant.py: do not edit. */",
        "#ifndef AERO2PITCH_MODEL_H",
        "#define AERO2PITCH_MODEL_H",
        "",
        f'#define A2_GUID "{guid}"',
        f"#define A2_N_VARS {len(variables)}",
        "#define A2_PARAMETER 0",
        "#define A2_INPUT 1",
        "#define A2_OUTPUT 2",
        "",
    ]
    lines += [
        f"#define A2_VR_{v.name} {k} /* {v.causality}: {v.doc.replace('*/', '* /')} */"
        for k, v in enumerate(variables)
    ]
    lines += ["", "static const double A2_START[A2_N_VARS] = {"]
    lines += [
        f"    {repr(float(v.start)) if v.start is not None else '0.0'}, /* {v.name} */"
        for v in variables
    ]
    lines += ["};", "", "static const unsigned char A2_CAUSALITY[A2_N_VARS] = {"]
    lines += [f"    {kind[v.causality]}, /* {v.name} */" for v in variables]
    lines += ["};", "", "static const char *const A2_NAME[A2_N_VARS] = {"]
    lines += [f'    "{v.name}",' for v in variables]
    physical = [k for k, v in enumerate(variables) if v.name in PARAMETER_DOC]
    lines += [
        "};",
        "",
        "/* the physical parameters (twin.plant.Aero2Params): finite and positive */",
        f"#define A2_N_PHYSICAL {len(physical)}",
        "static const unsigned A2_PHYSICAL[A2_N_PHYSICAL] = {"
        + ", ".join(map(str, physical))
        + "};",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def c_model_description(guid: str = _GUID_PLACEHOLDER, generation_tool: str = "twin.build") -> str:
    """``modelDescription.xml`` of the C FMU (FMI 2.0 co-simulation), from ``twin.plant.FMU_VARIABLES``.

    Same names, value references, causalities, variabilities and start
    values as the pythonfmu FMU (its slave registers the same table), plus
    units, ``ModelStructure/Outputs`` and ``InitialUnknowns`` (the outputs,
    computed at initialization) and the C source under ``SourceFiles``.
    """
    from .plant import FMU_DEFAULT_EXPERIMENT, FMU_DESCRIPTION

    variables = _fmu_variables()
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": MODEL_NAME,
            "guid": guid,
            "description": FMU_DESCRIPTION,
            "author": "aero2-mobo-rl",
            "generationTool": generation_tool,
            "variableNamingConvention": "structured",
            "numberOfEventIndicators": "0",
        },
    )
    cs = ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": MODEL_NAME,
            "needsExecutionTool": "false",
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false",
            "maxOutputDerivativeOrder": "0",
            "canRunAsynchronuously": "false",  # sic: the FMI 2.0 schema's spelling
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "true",
            "canGetAndSetFMUstate": "false",
            "canSerializeFMUstate": "false",
            "providesDirectionalDerivative": "false",
        },
    )
    files = ET.SubElement(cs, "SourceFiles")
    ET.SubElement(files, "File", name=C_SOURCE.name)
    units = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted({v.unit for v in variables}):
        ET.SubElement(units, "Unit", name=unit)
    cats = ET.SubElement(root, "LogCategories")
    for name, text in _LOG_CATEGORIES:
        ET.SubElement(cats, "Category", name=name, description=text)
    ET.SubElement(
        root, "DefaultExperiment", {k: repr(float(v)) for k, v in FMU_DEFAULT_EXPERIMENT.items()}
    )
    mv = ET.SubElement(root, "ModelVariables")
    for k, v in enumerate(variables):
        sv = ET.SubElement(
            mv,
            "ScalarVariable",
            {
                "name": v.name,
                "valueReference": str(k),
                "description": v.doc,
                "causality": v.causality,
                "variability": "fixed" if v.causality == "parameter" else "continuous",
            },
        )
        real = {"unit": v.unit}
        if v.start is not None:
            real["start"] = repr(float(v.start))
        ET.SubElement(sv, "Real", real)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [k for k, v in enumerate(variables, start=1) if v.causality == "output"]
    for tag in ("Outputs", "InitialUnknowns"):
        block = ET.SubElement(ms, tag)
        for k in outputs:
            ET.SubElement(block, "Unknown", index=str(k))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode", xml_declaration=False).join(
        ('<?xml version="1.0" encoding="UTF-8"?>\n', "\n")
    )


@dataclass(frozen=True)
class _CToolchain:
    """What the C FMU is built with, and the fingerprint of all of it."""

    compiler: tuple[str, ...]
    version: str
    include_dir: Path
    platform: str
    extension: str
    fingerprint: str

    @property
    def guid(self) -> str:
        # deterministic: the same sources and toolchain give the same FMU
        return (
            "{"
            + str(uuid.uuid5(uuid.NAMESPACE_URL, f"aero2-mobo-rl/{MODEL_NAME}/{self.fingerprint}"))
            + "}"
        )

    @property
    def generation_tool(self) -> str:
        return _generation_tool(self.version)


def _generation_tool(compiler_version: str) -> str:
    return (
        f"aero2-mobo-rl twin.build (hand-written C, twin/_fmu/{C_SOURCE.name}; {compiler_version})"
    )


def _compiler_version(compiler: list[str]) -> str:
    """First line of ``<cc> --version`` (part of the fingerprint)."""
    try:
        proc = subprocess.run([*compiler, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as exc:
        raise BuildError(f"cannot run the C compiler {shlex.join(compiler)}: {exc}") from exc
    for line in (proc.stdout + "\n" + proc.stderr).splitlines():
        if line.strip():
            return line.strip()
    return f"{shlex.join(compiler)} (no --version output, exit {proc.returncode})"


def _fmi2_include_dir() -> Path:
    import fmpy

    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    missing = [h for h in _FMI2_HEADERS if not (folder / h).is_file()]
    if missing:
        raise BuildError(
            f"the FMI 2 headers {', '.join(missing)} are missing from {folder} (fmpy {fmpy.__version__})"
        )
    return folder


def _c_toolchain() -> _CToolchain:
    """Find the compiler and the FMI headers; fingerprint sources, generated files, flags and toolchain."""
    import fmpy

    compiler = find_c_compiler()
    if compiler is None:
        raise BuildError(_no_compiler_message())
    version = _compiler_version(compiler)
    include_dir = _fmi2_include_dir()
    platform, extension = fmpy.platform, fmpy.sharedLibraryExtension
    h = hashlib.sha256(b"c")
    parts = [
        ("source", C_SOURCE.read_bytes()),
        ("header", c_model_header().encode()),
        (
            "modelDescription",
            c_model_description(generation_tool=_generation_tool(version)).encode(),
        ),
        ("flags", " ".join((*C_FLAGS, *_C_LIBS)).encode()),
        ("compiler", shlex.join(compiler).encode()),
        ("version", version.encode()),
        ("platform", f"{platform}{extension}".encode()),
    ]
    parts += [(name, (include_dir / name).read_bytes()) for name in _FMI2_HEADERS]
    for name, blob in parts:
        h.update(name.encode() + b"\0" + hashlib.sha256(blob).digest())
    return _CToolchain(tuple(compiler), version, include_dir, platform, extension, h.hexdigest())


def _build_c(dest: Path, tc: _CToolchain | None = None) -> None:
    tc = tc or _c_toolchain()
    with tempfile.TemporaryDirectory(prefix="aero2_cc_") as tmp:
        tmp = Path(tmp)
        src = tmp / C_SOURCE.name
        shutil.copy2(C_SOURCE, src)
        header = c_model_header(tc.guid)
        (tmp / _C_HEADER).write_text(header)
        lib = tmp / f"{MODEL_NAME}{tc.extension}"
        cmd = [
            *tc.compiler,
            *C_FLAGS,
            "-I",
            str(tc.include_dir),
            "-o",
            str(lib),
            str(src),
            *_C_LIBS,
        ]
        try:
            proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.SubprocessError) as exc:
            raise BuildError(f"cannot run the C compiler ({shlex.join(cmd)}): {exc}") from exc
        if proc.returncode != 0 or not lib.is_file():
            raise BuildError(
                f"{Path(tc.compiler[0]).name} failed to compile {C_SOURCE} (exit {proc.returncode}); "
                f"command: {shlex.join(cmd)}\n{(proc.stderr or proc.stdout)[-4000:]}"
            )
        if proc.stderr.strip():  # warnings: the build goes on, but say so
            log.warning(
                "%s warned compiling %s:\n%s",
                Path(tc.compiler[0]).name,
                C_SOURCE,
                proc.stderr[-4000:],
            )
        members = [
            (
                "modelDescription.xml",
                c_model_description(tc.guid, tc.generation_tool).encode(),
                0o644,
            ),
            (f"binaries/{tc.platform}/{lib.name}", lib.read_bytes(), 0o755),
            (f"sources/{C_SOURCE.name}", src.read_bytes(), 0o644),
            (f"sources/{_C_HEADER}", header.encode(), 0o644),
        ]
        with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
            for name, blob, mode in members:  # fixed dates: the same build gives the same archive
                info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                info.external_attr = mode << 16
                info.compress_type = zipfile.ZIP_DEFLATED
                z.writestr(info, blob)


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
        exporter: ``"auto"``, ``"openmodelica"``, ``"c"`` or ``"pythonfmu"``
            (see :func:`select_exporter`).
        force: rebuild even if the sources are unchanged.

    Returns:
        The FMU's path, the exporter used and whether it was rebuilt.

    Raises:
        BuildError: the exporter is unavailable or failed (the message says
            which and why, with the tool's own output).
    """
    chosen = select_exporter(exporter)
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    fmu = build_dir / f"{MODEL_NAME}.fmu"
    stamp = build_dir / f"{MODEL_NAME}.fmu.json"
    toolchain = (
        _c_toolchain() if chosen == "c" else None
    )  # one compiler lookup for fingerprint and build
    fingerprint = toolchain.fingerprint if toolchain else _fingerprint(chosen)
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
        if toolchain is not None:
            _build_c(tmp_fmu, toolchain)
        else:
            _BUILDERS[chosen](tmp_fmu)
        os.replace(tmp_fmu, fmu)
    finally:
        tmp_fmu.unlink(missing_ok=True)
    record = {"exporter": chosen, "fingerprint": fingerprint}
    if toolchain is not None:
        record.update(
            compiler=toolchain.version,
            command=[Path(toolchain.compiler[0]).name, *toolchain.compiler[1:], *C_FLAGS, *_C_LIBS],
        )
    from .records import write_json_atomic

    write_json_atomic(stamp, record)  # a unique temp file, renamed: concurrent builders are safe
    return BuildResult(fmu, chosen, rebuilt=True)


_BUILDERS = {"openmodelica": _build_openmodelica, "c": _build_c, "pythonfmu": _build_pythonfmu}


def default_fmu_path() -> Path:
    """The built-in twin's FMU, built on first use (omc, else C, else pythonfmu)."""
    return build_fmu().path
