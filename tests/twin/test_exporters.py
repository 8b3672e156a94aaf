"""The exporters package: one interface, one table, the Modelica interface from the variable table,
build folders outside the package, and a non-editable install that builds and runs the twin.

The exporters' own behaviour is tested with the real tools in test_cfmu.py (C), test_build.py
(pythonfmu, a fake ``omc``) and test_modelica.py (rumoca on the rendered Modelica source).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import twin.build as build
import twin.exporters as exporters
from twin.errors import BuildError
from twin.exporters import EXPORTERS, Exporter, select_exporter
from twin.exporters.openmodelica import MODELICA_SOURCE, modelica_source
from twin.plant import FMU_DESCRIPTION, FMU_VARIABLES

ROOT = Path(__file__).resolve().parents[2]


# -- one interface, one table --------------------------------------------------------------------
def test_the_table_names_every_exporter_in_auto_order():
    assert list(EXPORTERS) == ["openmodelica", "c", "pythonfmu"]
    for name, cls in EXPORTERS.items():
        assert issubclass(cls, Exporter) and cls.name == name


def test_auto_takes_the_first_available_in_table_order(monkeypatch):
    monkeypatch.delenv("CC", raising=False)
    found = {"omc": "/x/omc", "cc": "/x/cc"}
    assert select_exporter("auto", found.get) == "openmodelica"
    assert select_exporter("auto", {"cc": "/x/cc"}.get) == "c"
    assert select_exporter("auto", lambda n: None) == "pythonfmu"
    with pytest.raises(
        BuildError, match="exporter 'openmodelica' requested but 'omc' is not on PATH"
    ):
        select_exporter("openmodelica", {"cc": "/x/cc"}.get)


class _Copy(Exporter):
    """A fake exporter (orchestration test only): 'builds' by copying an FMU; fingerprint settable."""

    name = "copy"
    source = Path("/nonexistent.fmu")
    digest = "one"
    builds = 0

    def missing(self, which=shutil.which):
        return None

    def fingerprint(self):
        return type(self).digest

    def build(self, dest):
        type(self).builds += 1
        shutil.copy2(type(self).source, dest)
        return {"copied_from": str(type(self).source)}


def test_build_fmu_drives_any_exporter_of_the_table_alike(monkeypatch, tmp_path, twin_fmu):
    """No special case: a new entry in the table is built, stamped, reused and rebuilt like any."""
    monkeypatch.setitem(exporters.EXPORTERS, "copy", _Copy)
    monkeypatch.setattr(_Copy, "source", twin_fmu)
    monkeypatch.setattr(_Copy, "builds", 0)
    first = build.build_fmu(tmp_path, exporter="copy")
    assert (first.exporter, first.rebuilt) == ("copy", True)
    assert first.path.read_bytes() == twin_fmu.read_bytes()
    stamp = json.loads((tmp_path / "Aero2Pitch.fmu.json").read_text())
    assert stamp == {"exporter": "copy", "fingerprint": "one", "copied_from": str(twin_fmu)}
    assert not build.build_fmu(tmp_path, exporter="copy").rebuilt and _Copy.builds == 1
    monkeypatch.setattr(_Copy, "digest", "two")
    assert build.build_fmu(tmp_path, exporter="copy").rebuilt and _Copy.builds == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Aero2Pitch.fmu", "Aero2Pitch.fmu.json"]


def test_a_failing_exporter_leaves_no_fmu_and_no_stamp(monkeypatch, tmp_path):
    class Broken(_Copy):
        name = "broken"

        def build(self, dest):
            dest.write_bytes(b"half an FMU")
            raise BuildError("the tool failed", self.name)

    monkeypatch.setitem(exporters.EXPORTERS, "broken", Broken)
    with pytest.raises(BuildError, match="the tool failed") as err:
        build.build_fmu(tmp_path, exporter="broken")
    assert err.value.exporter == "broken" and list(tmp_path.iterdir()) == []


# -- the OpenModelica FMU's interface comes from the variable table -----------------------------
def test_the_committed_modelica_source_is_up_to_date():
    assert MODELICA_SOURCE.read_text() == modelica_source(), (
        "twin/_fmu/Aero2Pitch.mo is stale: python -m twin modelica --write"
    )


def test_the_modelica_interface_is_the_variable_table():
    text = modelica_source()
    assert "model Aero2Pitch\n  // -- generated" in text and f'"{FMU_DESCRIPTION}"' in text
    decl = re.compile(
        r"^  (parameter |input |output )Real (\w+)\(unit = \"([^\"]*)\"[^)]*\)(?: = (\S+))? \"([^\"]*)\";",
        re.M,
    )
    found = {m[2]: m for m in decl.finditer(text)}
    assert list(found) == [v.name for v in FMU_VARIABLES]
    for v in FMU_VARIABLES:
        m = found[v.name]
        assert (m[1].strip(), m[3], m[5]) == (v.causality, v.unit, v.description), v.name
        if v.causality == "parameter":
            assert float(m[4]) == v.start, v.name


def test_the_cli_prints_and_writes_the_rendered_source(tmp_path, monkeypatch, capsys):
    import twin.exporters.openmodelica as om
    from twin.cli import main

    assert main(["modelica"]) == 0
    assert capsys.readouterr().out == modelica_source()
    stale = tmp_path / "Aero2Pitch.mo"
    stale.write_text(MODELICA_SOURCE.read_text().replace("= 0.0204", "= 1.0"))
    monkeypatch.setattr(om, "MODELICA_SOURCE", stale)
    assert main(["modelica", "--write"]) == 0
    assert stale.read_text() == MODELICA_SOURCE.read_text() and "0.0204" in stale.read_text()


def test_rendering_regenerates_a_stale_interface():
    stale = (
        MODELICA_SOURCE.read_text()
        .replace(
            '  parameter Real K_sp(unit = "N.m/rad") = 0.0204 "gravity (restoring) stiffness";\n',
            "",
        )
        .replace("StopTime = 80.0", "StopTime = 10.0")
    )
    assert stale != MODELICA_SOURCE.read_text()
    assert modelica_source(stale) == MODELICA_SOURCE.read_text()
    with pytest.raises(BuildError, match="expected 2 generated regions"):
        modelica_source("model Aero2Pitch\nend Aero2Pitch;\n")


# -- build folders --------------------------------------------------------------------------------
def test_default_build_dir(tmp_path, monkeypatch):
    checkout = tmp_path / "checkout"
    checkout.mkdir()
    (checkout / "pyproject.toml").write_text("")
    installed = tmp_path / "site-packages"
    installed.mkdir()
    env = {"XDG_CACHE_HOME": str(tmp_path / "xdg")}
    cache = tmp_path / "xdg" / "aero2-mobo-rl" / "fmus"
    assert build.default_build_dir(env, checkout) == checkout / "fmus" / "build"
    assert build.default_build_dir(env, installed) == cache  # never into site-packages
    assert not (installed / "fmus").exists()
    assert build.default_build_dir({**env, "AERO2_FMU_DIR": "/x/fmus"}, checkout) == Path("/x/fmus")
    monkeypatch.setattr(build, "_writable_dir", lambda folder: False)  # a read-only checkout
    assert build.default_build_dir(env, checkout) == cache
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert (
        build.default_build_dir({}, installed)
        == tmp_path / "home" / ".cache" / "aero2-mobo-rl" / "fmus"
    )


def test_this_checkout_builds_into_fmus_build():
    assert build.default_build_dir({}) == ROOT / "fmus" / "build"


@pytest.mark.slow
def test_a_non_editable_install_builds_and_runs_the_twin(tmp_path):
    """pip-install a copy of the project into a folder (no editable link to the checkout), then in a
    fresh process elsewhere build the twin FMU with the default settings and fly it."""
    src = tmp_path / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    for part in ("records", "twin", "rl", "mobo"):
        shutil.copytree(ROOT / part, src / part, ignore=ignore)
    for f in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / f, src / f)
    site = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(site),
            str(src),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    code = (
        "import twin, twin.build as b\n"
        "from twin.simulator import FMUPlant\n"
        "from twin.exporters.openmodelica import modelica_source\n"
        "r = b.build_fmu()\n"
        "with FMUPlant(r.path) as p:\n"
        "    p.reset(); s = p.step(6.0)\n"
        "print(twin.__file__); print(r.path); print(r.exporter); print(s.energy > 0)\n"
        "print(len(modelica_source()) > 1000)\n"
    )
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site), "XDG_CACHE_HOME": str(tmp_path / "cache")}
    env.pop(build.BUILD_DIR_ENV, None)
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=work, env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    module, fmu, exporter, stepped, modelica = proc.stdout.split()
    assert Path(module).is_relative_to(site)
    assert Path(fmu) == tmp_path / "cache" / "aero2-mobo-rl" / "fmus" / "Aero2Pitch.fmu"
    assert exporter == build.select_exporter() and stepped == "True" and modelica == "True"
    assert not any(site.rglob("*.fmu"))  # nothing written into the installed package
