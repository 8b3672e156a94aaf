"""Fixtures of the twin tests: the twin FMU of each exporter, FMU-copy surgery (the FMI 3.0
"vendor" FMU is shared by all tests: ``tests/conftest.py``)."""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest


def _exporter_here() -> str:
    """What ``build_fmu()`` picks on this machine, leaving OpenModelica out."""
    from twin.build import find_c_compiler

    return "c" if find_c_compiler() is not None else "pythonfmu"


@pytest.fixture(scope="session")
def twin_fmu(tmp_path_factory) -> Path:
    """The built-in twin FMU as the default build makes it: the C FMU when a C
    compiler is found, else pythonfmu. (Overrides ``tests/conftest.py``'s
    build, which may also pick OpenModelica, for the twin tests. OpenModelica is never used here, even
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
