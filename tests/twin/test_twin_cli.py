"""``python -m twin``: fast help, lazy imports, the run command's outputs."""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from twin.cli import main

HEAVY = ("torch", "ax", "fmpy", "matplotlib", "numpy", "gymnasium", "stable_baselines3")


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)


def test_help_is_fast_and_imports_nothing_heavy():
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "twin", "--help"], capture_output=True, text=True, timeout=60
    )
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 0 and "build" in proc.stdout and "run" in proc.stdout
    assert elapsed < 3.0  # measured 0.08 s; generous for a loaded 2-core machine
    code = (
        "import sys\nfrom twin.cli import main\n"
        "for argv in (['--help'], ['run', '--help'], ['build', '--help']):\n"
        "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    proc = _python(code)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"


def test_import_twin_is_light():
    proc = _python(
        f"import sys, twin\nprint(sorted(m for m in {('torch', 'ax', 'fmpy', 'matplotlib')!r} if m in sys.modules))"
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_run_writes_plot_summary_and_trace(twin_fmu, tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, _ = _run(["run", "--fmu", str(twin_fmu), "--out", str(out)], capsys)
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["fmu"] == str(twin_fmu.resolve()) and s["fmi_version"] == "2.0"
    from twin.fmu import FMU

    with FMU(twin_fmu) as fmu:
        assert s["generation_tool"] == fmu.generation_tool and s["exporter"] == "external"
    assert s["variables"]["mapped"]["input"] == {"name": "u", "scale": 1.0}
    assert "theta" in s["variables"]["by_causality"]["output"]
    assert (
        s["fmpy_validation"] == [] and s["steps"] == 800 and s["duration_s"] == pytest.approx(80.0)
    )
    assert s["mean_abs_error_deg"] < 3.5 and 1.0 < s["mean_power_w"] < 10.0
    assert 0 < s["cost_per_step_us"] < 1e5
    for label in ("FMI version:", "mean |error|:", "mean power:", "cost per step:"):
        assert label in stdout
    assert f"{s['mean_abs_error_deg']:.3f} deg" in stdout
    # the summary's objectives follow from the raw trace
    with open(out / "trace.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 800
    theta = np.array([float(r["theta_rad"]) for r in rows])
    ref = np.array([float(r["theta_ref_rad"]) for r in rows])
    power = np.array([float(r["power_W"]) for r in rows])
    assert np.degrees(np.mean(np.abs(theta - ref))) == pytest.approx(
        s["mean_abs_error_deg"], rel=1e-6
    )
    assert np.mean(power) == pytest.approx(s["mean_power_w"], rel=1e-6)
    png = (out / "twin.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_run_with_a_vendor_fmu_and_its_map(fmi3_fmu, pitchdeg_map, twin_fmu, tmp_path, capsys):
    code, stdout, _ = _run(
        ["run", "--fmu", str(fmi3_fmu), "--map", str(pitchdeg_map), "--out", str(tmp_path / "v")],
        capsys,
    )
    assert code == 0
    vendor = json.loads((tmp_path / "v" / "summary.json").read_text())
    assert (
        vendor["fmi_version"] == "3.0"
        and vendor["variables"]["mapped"]["theta"]["name"] == "pitch_deg"
    )
    assert "theta=pitch_deg" in stdout
    assert main(["run", "--fmu", str(twin_fmu), "--out", str(tmp_path / "o")]) == 0
    ours = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert vendor["mean_abs_error_deg"] == pytest.approx(ours["mean_abs_error_deg"], rel=1e-7)
    assert vendor["mean_power_w"] == pytest.approx(ours["mean_power_w"], rel=1e-7)


def test_validation_findings_are_warnings_unless_strict(twin_fmu, edit_fmu, tmp_path, capsys):
    bad = edit_fmu(
        twin_fmu,
        xml=lambda x: re.sub(r"\s*<InitialUnknowns>.*?</InitialUnknowns>", "", x, flags=re.S),
    )
    code, _, err = _run(
        ["run", "--fmu", str(bad), "--out", str(tmp_path / "r"), "--strict"], capsys
    )
    assert code == 2
    assert "fmpy's validation found 1 problem(s) (--strict refuses them)" in err
    assert "InitialUnknowns" in err and not (tmp_path / "r").exists()
    code, stdout, err = _run(["run", "--fmu", str(bad), "--out", str(tmp_path / "r")], capsys)
    assert code == 0 and "1 warning(s)" in stdout
    assert "warning: " in err and "twin.build.add_initial_unknowns" in err  # what to do about it
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert len(s["fmpy_validation"]) == 1
    code, stdout, _ = _run(
        ["run", "--fmu", str(bad), "--out", str(tmp_path / "s"), "--skip-validation"], capsys
    )
    assert code == 0 and "skipped" in stdout


def test_a_pythonfmu_vendor_fmu_runs_as_under_rl_train(vendor_fmu, tmp_path, capsys):
    """pythonfmu writes no InitialUnknowns: twin run warns and runs, as the env (rl train, mobo
    sweep) runs it; its map beside it (VendorPitch.toml) is found; power from its currents."""
    from twin.env import Aero2PitchEnv

    path, _ = vendor_fmu
    code, stdout, err = _run(["run", "--fmu", path, "--out", str(tmp_path / "v")], capsys)
    assert code == 0, err
    assert "InitialUnknowns" in err and "1 warning(s)" in stdout
    s = json.loads((tmp_path / "v" / "summary.json").read_text())
    assert s["power_definition"] == "sampled" and s["variable_map"].endswith("VendorPitch.toml")
    with Aero2PitchEnv(alpha=0.5, fmu=path, episode_seconds=1.0) as env:
        env.reset(seed=0)
        env.step(np.zeros(1, np.float32))


def test_a_map_without_power_reports_power_as_absent(twin_fmu, tmp_path, capsys):
    vmap = tmp_path / "bare.toml"
    vmap.write_text('[signals]\ninput = "u"\ntheta = "theta"\nomega = "omega"\n')
    out = tmp_path / "bare"
    code, stdout, err = _run(
        ["run", "--fmu", str(twin_fmu), "--map", str(vmap), "--out", str(out)], capsys
    )
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())  # valid JSON: no NaN
    assert s["mean_power_w"] is None and s["power_definition"] is None
    assert s["mean_power_sampled_w"] is None and s["mean_abs_error_deg"] < 3.5
    assert "mean power:        absent" in stdout
    with open(out / "trace.csv") as f:
        assert next(csv.reader(f)) == ["time_s", "theta_rad", "theta_ref_rad", "u_V"]
    assert (out / "twin.png").stat().st_size > 20_000


def test_outputs_are_written_all_or_none(twin_fmu, vendor_fmu, tmp_path, capsys, monkeypatch):
    """A run that fails (here: the vendor FMU's pitch turns NaN at full voltage, at t = 20.1 s)
    leaves the folder as the last good run wrote it, and blames the FMU, not the controller."""
    out = tmp_path / "run"
    assert _run(["run", "--fmu", str(twin_fmu), "--out", str(out)], capsys)[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert sorted(before) == ["summary.json", "trace.csv", "twin.png"]
    path, _ = vendor_fmu
    glitch = tmp_path / "glitch.toml"
    glitch.write_text(
        '[signals]\ninput = "Vin"\ntheta = { name = "pitch_glitch_deg", scale = 0.017453292519943295 }\n'
        'omega = "pitch_rate"\ncurrent0 = "I_a"\ncurrent1 = "I_b"\n'
    )
    code, _, err = _run(["run", "--fmu", path, "--map", str(glitch), "--out", str(out)], capsys)
    assert code == 2
    assert "non-finite plant signal at t = " in err and "output 'pitch_glitch_deg'" in err
    assert "VendorPitch (VendorPitch.fmu)" in err and "[signals.theta]" in err
    assert "controller" not in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # a failure while writing (after the trace was staged): nothing replaced, no staging left
    import twin.cli

    def broken_plot(*args):
        raise ValueError("the plot failed")

    monkeypatch.setattr(twin.cli, "_plot", broken_plot)
    code, _, err = _run(["run", "--fmu", path, "--out", str(out)], capsys)
    assert code == 2 and "the plot failed" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_run_reports_bad_input_without_a_traceback(tmp_path, capsys):
    code, _, err = _run(
        ["run", "--fmu", str(tmp_path / "none.fmu"), "--out", str(tmp_path / "r")], capsys
    )
    assert code == 2 and err.startswith("error: ") and "file not found" in err


def _one_line_error(code: int, err: str) -> str:
    assert code == 2 and err.startswith("error: ") and "Traceback" not in err, err
    assert err.count("\n") == 1, err  # one line
    return err


@pytest.mark.parametrize(
    ("out", "says"),
    [
        ("afile/run", "afile is a file, not a folder"),
        ("afile", "is a file, not a folder"),
        ("/proc/no-such-folder/run", "cannot write there (/proc/no-such-folder)"),
    ],
)
def test_an_out_folder_that_cannot_be_written_is_refused_before_the_run(
    tmp_path, capsys, monkeypatch, out, says
):
    """One line naming --out and why, before the FMU is built or run."""
    import twin.build

    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("a file")
    monkeypatch.setattr(twin.build, "build_fmu", lambda *a, **k: pytest.fail("ran anyway"))
    err = _one_line_error(*_run(["run", "--out", out], capsys)[::2])
    assert f"--out {out}: " in err and says in err
    assert (tmp_path / "afile").read_text() == "a file"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_an_out_folder_without_write_permission_is_refused(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir(0o555)
    err = _one_line_error(*_run(["run", "--out", str(ro / "run")], capsys)[::2])
    assert "Permission denied" in err and "give a folder you can write to" in err


def test_a_folder_given_as_the_fmu_is_named_a_folder(tmp_path, capsys):
    folder = tmp_path / "plant"
    folder.mkdir()
    err = _one_line_error(
        *_run(["run", "--fmu", f"{folder}/", "--out", str(tmp_path / "r")], capsys)[::2]
    )
    assert f"{folder}: is a folder, not an FMU: give the .fmu file" in err
    assert "not found" not in err


def test_stdout_closed_early_exits_quietly():
    """``python -m twin modelica | head -1``: no BrokenPipe traceback, 128 + SIGPIPE."""
    p = subprocess.Popen(
        [sys.executable, "-m", "twin", "modelica"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    p.stdout.close()  # the reader is gone before the first write
    err = p.stderr.read()
    p.stderr.close()
    assert p.wait(60) == 141 and err == b""
