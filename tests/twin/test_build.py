"""The FMU builder: exporter selection, fake ``omc`` path, fingerprint rebuilds, validation fix.

The C exporter's own tests (compiler lookup and failures, its fingerprint) are in test_cfmu.py.
"""

from __future__ import annotations

import json
import os
import re
import stat
import zipfile
from pathlib import Path

import pytest

import twin.build as build
from twin.build import BuildError, add_initial_unknowns, build_fmu, omc_script, select_exporter
from twin.cli import main
from twin.fmu import FMU, validate_fmu


def _no_omc(name):
    return None


def _omc_at(name):
    return "/opt/openmodelica/bin/omc" if name == "omc" else None


# -- exporter selection --------------------------------------------------------
def test_auto_picks_pythonfmu_without_omc_or_a_c_compiler():
    assert select_exporter("auto", which=_no_omc) == "pythonfmu"


def test_auto_picks_c_with_a_compiler_but_no_omc():
    assert select_exporter("auto", which=lambda n: "/usr/bin/cc" if n == "cc" else None) == "c"


def test_auto_picks_openmodelica_with_omc():
    assert select_exporter("auto", which=_omc_at) == "openmodelica"


def test_explicit_choices():
    assert select_exporter("pythonfmu", which=_omc_at) == "pythonfmu"
    assert select_exporter("openmodelica", which=_omc_at) == "openmodelica"
    assert select_exporter("c", which=lambda n: f"/usr/bin/{n}") == "c"


def test_openmodelica_without_omc_is_a_clear_error():
    with pytest.raises(BuildError, match="'openmodelica' requested but 'omc' is not on PATH"):
        select_exporter("openmodelica", which=_no_omc)


def test_cli_offers_every_exporter():
    from twin import cli

    assert cli._EXPORTERS == ("auto", *build.EXPORTERS)  # kept apart: --help imports nothing


def test_unknown_exporter():
    with pytest.raises(BuildError, match="unknown exporter 'dymola'"):
        select_exporter("dymola", which=_no_omc)


def test_omc_script_exports_fmi2_cosimulation():
    script = omc_script()
    assert f'loadFile("{build.MODELICA_SOURCE.as_posix()}")' in script
    assert 'buildModelFMU(Aero2Pitch, version="2.0", fmuType="cs"' in script
    assert "--fmiFlags=s:cvode" in script


# -- the omc path, with a fake omc on PATH --------------------------------------
def _fake_omc(tmp_path: Path, monkeypatch, body: str) -> Path:
    bindir = tmp_path / "fakebin"
    bindir.mkdir()
    omc = bindir / "omc"
    omc.write_text("#!/bin/sh\n" + body)
    omc.chmod(omc.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    monkeypatch.setenv("PATH", f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}")
    return omc


@pytest.fixture
def fake_omc(tmp_path, monkeypatch, twin_fmu):
    """An ``omc`` that checks the script, keeps a copy of it and of the model beside it, and
    'exports' a prebuilt FMU."""
    seen = tmp_path / "seen.mos"
    monkeypatch.setenv("FAKE_OMC_FMU", str(twin_fmu))
    monkeypatch.setenv("FAKE_OMC_SEEN", str(seen))
    _fake_omc(
        tmp_path,
        monkeypatch,
        (
            'cp "$1" "$FAKE_OMC_SEEN"\n'
            'cp Aero2Pitch.mo "$FAKE_OMC_SEEN.mo"\n'
            "grep -q 'buildModelFMU(Aero2Pitch' \"$1\" || { echo 'no buildModelFMU' >&2; exit 3; }\n"
            'cp "$FAKE_OMC_FMU" Aero2Pitch.fmu\n'
            "echo '\"Aero2Pitch.fmu\"'\n"
        ),
    )
    return seen


def test_build_takes_the_omc_path_when_omc_is_on_path(fake_omc, tmp_path, twin_fmu):
    out = tmp_path / "out"
    result = build_fmu(out)
    assert result.exporter == "openmodelica"
    assert result.rebuilt
    assert "openmodelica" in result.describe()
    assert result.path.read_bytes() == twin_fmu.read_bytes()  # what our fake "exported"
    # omc ran the documented script on the model rendered from twin/plant.py's table
    assert fake_omc.read_text() == omc_script(Path("Aero2Pitch.mo"))
    assert fake_omc.with_suffix(".mos.mo").read_text() == build.modelica_source()
    assert json.loads((out / "Aero2Pitch.fmu.json").read_text())["exporter"] == "openmodelica"
    again = build_fmu(out)
    assert (again.exporter, again.rebuilt) == ("openmodelica", False)


def test_cli_build_says_which_path_it_took(fake_omc, tmp_path, capsys):
    assert main(["build", "--build-dir", str(tmp_path / "cli")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"Aero2Pitch\.fmu \[openmodelica, built\]", out), out


def test_failing_omc_is_a_build_error(tmp_path, monkeypatch):
    _fake_omc(
        tmp_path, monkeypatch, 'echo "Error: Failed to build model: Aero2Pitch" >&2\nexit 1\n'
    )
    with pytest.raises(
        BuildError,
        match=r"(?s)omc failed to export .*Aero2Pitch\.mo \(exit 1\).*Failed to build model",
    ):
        build_fmu(tmp_path / "out", exporter="openmodelica")
    assert not (tmp_path / "out" / "Aero2Pitch.fmu").exists()


def test_cli_build_reports_a_missing_omc(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))  # no omc anywhere
    assert main(["build", "--exporter", "openmodelica", "--build-dir", str(tmp_path / "x")]) == 2
    assert "'omc' is not on PATH" in capsys.readouterr().err


# -- rebuild only when sources change -------------------------------------------
def test_rebuilds_only_when_sources_change(tmp_path, monkeypatch):
    out = tmp_path / "out"
    first = build_fmu(out, exporter="pythonfmu")
    assert first.rebuilt
    mtime = first.path.stat().st_mtime_ns
    second = build_fmu(out, exporter="pythonfmu")
    assert not second.rebuilt and "reused" in second.describe()
    assert first.path.stat().st_mtime_ns == mtime
    assert build_fmu(out, exporter="pythonfmu", force=True).rebuilt

    # an edited plant source is a changed source
    import twin.exporters.pythonfmu as pyfmu

    edited = tmp_path / "plant.py"
    edited.write_text(pyfmu.PLANT_SOURCE.read_text() + "\n# an edit\n")
    monkeypatch.setattr(pyfmu, "PLANT_SOURCE", edited)
    changed = build_fmu(out, exporter="pythonfmu")
    assert changed.rebuilt
    with zipfile.ZipFile(changed.path) as z:
        assert z.read("resources/aero2pitch_plant.py").decode().endswith("# an edit\n")
    assert not build_fmu(out, exporter="pythonfmu").rebuilt
    monkeypatch.undo()
    assert build_fmu(out, exporter="pythonfmu").rebuilt  # back to the original source


def test_corrupt_stamp_or_missing_fmu_rebuilds(tmp_path):
    out = tmp_path / "out"
    built = build_fmu(out, exporter="pythonfmu")
    (out / "Aero2Pitch.fmu.json").write_text("{not json")
    assert build_fmu(out, exporter="pythonfmu").rebuilt
    built.path.unlink()
    assert build_fmu(out, exporter="pythonfmu").rebuilt


def _fingerprint(name: str) -> str:
    from twin.exporters import exporter

    return exporter(name).fingerprint()


def test_fingerprint_depends_on_exporter_and_modelica_source(tmp_path, monkeypatch):
    import twin.exporters.openmodelica as om_exporter

    py, om = _fingerprint("pythonfmu"), _fingerprint("openmodelica")
    assert py != om
    c = _fingerprint("c") if build.find_c_compiler() else None
    assert c not in (py, om)
    mo = tmp_path / "Aero2Pitch.mo"
    mo.write_text(build.MODELICA_SOURCE.read_text().replace("J_r * der(w0)", "J_r*der(w0)"))
    monkeypatch.setattr(om_exporter, "MODELICA_SOURCE", mo)
    assert _fingerprint("openmodelica") != om
    assert _fingerprint("pythonfmu") == py  # the fallback does not use the .mo
    if c is not None:
        assert _fingerprint("c") == c  # nor does the C FMU


# -- fmpy validation --------------------------------------------------------------
@pytest.mark.parametrize("which", ["twin_fmu", "python_fmu"])
def test_built_fmu_passes_fmpy_validation(which, request):
    assert validate_fmu(request.getfixturevalue(which)) == []


def test_initial_unknowns_fix(python_fmu, edit_fmu):
    """pythonfmu 0.7 omits InitialUnknowns; fmpy rejects that, the fix repairs it."""
    twin_fmu = python_fmu
    stripped = edit_fmu(
        twin_fmu,
        xml=lambda x: re.sub(r"\s*<InitialUnknowns>.*?</InitialUnknowns>", "", x, flags=re.S),
    )
    problems = validate_fmu(stripped)
    assert any("InitialUnknowns does not contain the expected set" in p for p in problems)
    assert add_initial_unknowns(stripped) is True
    assert validate_fmu(stripped) == []
    assert add_initial_unknowns(stripped) is False  # idempotent
    with zipfile.ZipFile(twin_fmu) as a, zipfile.ZipFile(stripped) as b:
        assert sorted(a.namelist()) == sorted(b.namelist())
    with FMU(stripped) as fmu:  # still a working FMU
        fmu.initialize()
        fmu.set("u", 5.0)
        fmu.step(0.1)
        assert fmu.get("w0") > 0


def test_cli_build_fallback_then_reuse(tmp_path, capsys):
    args = ["build", "--exporter", "pythonfmu", "--build-dir", str(tmp_path)]
    assert main(args) == 0
    assert "[pythonfmu, built]" in capsys.readouterr().out
    assert main(args) == 0
    assert "[pythonfmu, reused (sources unchanged)]" in capsys.readouterr().out
    assert main([*args, "--force"]) == 0
    assert "[pythonfmu, built]" in capsys.readouterr().out


# -- every exporter: outputs at t = 0 and the default experiment ----------------------------------
@pytest.mark.parametrize("which", ["c_fmu", "python_fmu"])
def test_outputs_at_t0_see_the_input_set_before_initialization(which, request):
    """Rotors at rest, u = 6 V: i0 = 6 / R_m = 0.714 A, i1 = -i0, P = 2 u^2 / R_m = 8.571 W."""
    with FMU(request.getfixturevalue(which)) as fmu:
        fmu.initialize({"u": 6.0})
        power, i0, i1, energy = fmu.get_many(["power", "i0", "i1", "energy"])
        assert (i0, i1) == (pytest.approx(6.0 / 8.4), pytest.approx(-6.0 / 8.4))
        assert power == pytest.approx(2 * 36.0 / 8.4) and energy == 0.0
        fmu.initialize()  # reset: the start value of u (0) again
        assert fmu.get_many(["power", "i0"]) == [0.0, 0.0]


def test_the_python_plant_starts_with_its_input():
    from twin.plant import Aero2Plant

    p = Aero2Plant(u=30.0)  # clipped to u_max = 24 V; rotors at rest: the current limit 2 A
    assert (p.u, p.i0, p.i1, p.power, p.energy) == (24.0, 2.0, -2.0, 96.0, 0.0)


@pytest.mark.parametrize("which", ["c_fmu", "python_fmu"])
def test_every_model_description_has_the_default_experiment(which, request):
    from twin.plant import FMU_DEFAULT_EXPERIMENT

    with FMU(request.getfixturevalue(which)) as fmu:
        de = fmu.model_description.defaultExperiment
        got = {"startTime": de.startTime, "stopTime": de.stopTime, "stepSize": de.stepSize}
    assert {k: float(v) for k, v in got.items()} == FMU_DEFAULT_EXPERIMENT


def test_the_modelica_source_declares_the_default_experiment():
    from twin.plant import FMU_DEFAULT_EXPERIMENT as de

    text = build.MODELICA_SOURCE.read_text()
    m = re.search(
        r"experiment\(StartTime = ([\d.]+), StopTime = ([\d.]+), Interval = ([\d.]+)\)", text
    )
    assert m is not None
    assert tuple(map(float, m.groups())) == (de["startTime"], de["stopTime"], de["stepSize"])
