"""Fixtures of the twin tests: the twin FMU of each exporter, an FMI 3.0 "vendor" FMU, FMU-copy surgery."""

from __future__ import annotations

import shutil
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parents[2]
PITCHDEG_MAP = DATA / "pitchdeg.toml"


def _exporter_here() -> str:
    """What ``build_fmu()`` picks on this machine, leaving OpenModelica out."""
    from twin.build import find_c_compiler

    return "c" if find_c_compiler() is not None else "pythonfmu"


@pytest.fixture(scope="session")
def twin_fmu(tmp_path_factory) -> Path:
    """The built-in twin FMU as the default build makes it: the C FMU when a C
    compiler is found, else pythonfmu. (Overrides ``tests/conftest.py``'s
    pythonfmu build for the twin tests. OpenModelica is never used here, even
    where ``omc`` is installed: its CVODE solver does not give the Python
    plant's numbers these tests pin.)"""
    from twin.build import build_fmu

    return build_fmu(tmp_path_factory.mktemp("fmu"), exporter=_exporter_here()).path


@pytest.fixture(scope="session")
def python_fmu(tmp_path_factory) -> Path:
    """The twin FMU built by the pythonfmu exporter, for tests of that exporter."""
    from twin.build import build_fmu

    return build_fmu(tmp_path_factory.mktemp("pyfmu"), exporter="pythonfmu").path


@pytest.fixture(scope="session")
def c_fmu(tmp_path_factory) -> Path:
    """The twin FMU built by the C exporter; skips where no C compiler is found."""
    from twin.build import build_fmu, find_c_compiler

    if find_c_compiler() is None:
        pytest.skip("no C compiler found ($CC, cc or gcc): the C exporter cannot build here")
    return build_fmu(tmp_path_factory.mktemp("cfmu"), exporter="c").path


@pytest.fixture(scope="session")
def fmi3_fmu(tmp_path_factory) -> Path:
    """``PitchDeg.fmu``: FMI 3.0 co-simulation built by pythonfmu3 (another exporter).

    Same physics as the built-in twin (a copy of ``twin/plant.py`` under
    another module name), other variable names and units; see
    ``data/pitchdeg_fmi3_slave.py`` and its map ``data/pitchdeg.toml``.
    """
    from pythonfmu3 import FmuBuilder

    src = tmp_path_factory.mktemp("fmi3_src")
    script = src / "pitchdeg_fmi3_slave.py"
    shutil.copy2(DATA / script.name, script)
    plant = src / "pitchdeg_plant.py"
    shutil.copy2(ROOT / "twin" / "plant.py", plant)
    try:
        built = FmuBuilder.build_FMU(
            script, dest=tmp_path_factory.mktemp("fmi3"), project_files=[plant]
        )
    finally:  # the builder imports the script; keep the test process clean
        for mod in ("pitchdeg_fmi3_slave", "pitchdeg_plant"):
            sys.modules.pop(mod, None)
        while str(src) in sys.path:
            sys.path.remove(str(src))
    return Path(built)


VENDOR_MAP = """\
[signals]
input = "Vin"
theta = { name = "pitch_deg", scale = 0.017453292519943295 }
omega = "pitch_rate"
current0 = "I_a"
current1 = "I_b"

[parameters]
theta0 = "phi_init"
omega0 = "rate_init"
K_sp = "gravity_k"
"""


@pytest.fixture(scope="session")
def vendor_fmu(tmp_path_factory) -> tuple[str, str]:
    """``VendorPitch.fmu``: a pythonfmu FMI 2.0 FMU as a vendor would export it (no
    InitialUnknowns; pitch in degrees, currents, no power; see ``data/vendor_pitch_slave.py``),
    and its map ``VendorPitch.toml`` beside it."""
    from pythonfmu import FmuBuilder

    src = tmp_path_factory.mktemp("vendor_src")
    shutil.copy2(DATA / "vendor_pitch_slave.py", src / "vendor_pitch_slave.py")
    shutil.copy2(ROOT / "twin" / "plant.py", src / "vendor_pitch_plant.py")
    out = tmp_path_factory.mktemp("vendor")
    try:
        fmu = FmuBuilder.build_FMU(
            src / "vendor_pitch_slave.py", dest=out, project_files=[src / "vendor_pitch_plant.py"]
        )
    finally:
        for mod in ("vendor_pitch_slave", "vendor_pitch_plant"):
            sys.modules.pop(mod, None)
        while str(src) in sys.path:
            sys.path.remove(str(src))
    vmap = Path(fmu).with_suffix(".toml")
    vmap.write_text(VENDOR_MAP)
    return str(fmu), str(vmap)


@pytest.fixture(scope="session")
def pitchdeg_map() -> Path:
    """The variable map (TOML) of :func:`fmi3_fmu`."""
    return PITCHDEG_MAP


@pytest.fixture
def edit_fmu(tmp_path) -> Callable[..., Path]:
    """Copy an FMU, dropping members and/or rewriting its model description.

    ``edit_fmu(src, drop=prefix_or_None, xml=fn_or_None) -> path`` where
    ``xml(text) -> text`` edits ``modelDescription.xml``.
    """
    counter = iter(range(1000))

    def edit(src: Path, drop: str | None = None, xml: Callable[[str], str] | None = None) -> Path:
        dest = tmp_path / f"edited{next(counter)}.fmu"
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                if drop is not None and info.filename.startswith(drop):
                    continue
                data = zin.read(info.filename)
                if xml is not None and info.filename == "modelDescription.xml":
                    data = xml(data.decode("utf-8")).encode("utf-8")
                zout.writestr(info, data)
        return dest

    return edit


@pytest.fixture
def make(twin_fmu):
    """Factory of ``Aero2PitchEnv`` on the session's twin FMU; closes every env it made."""
    from twin.env import Aero2PitchEnv

    envs = []

    def _make(**kw):
        if kw.get("backend", "fmu") == "fmu":
            kw.setdefault("fmu", str(twin_fmu))
        env = Aero2PitchEnv(**kw)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()


@pytest.fixture(scope="module")
def fmu(twin_fmu) -> str:
    """The session's twin FMU path as a string (what env configs hold)."""
    return str(twin_fmu)
