"""The CLI answers fast and mobo stays light: no rl, SB3, torch, Ax or matplotlib at import."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from mobo_helpers import FAKE_TRIAL

ROOT = Path(__file__).resolve().parents[2]


def test_help_is_fast():
    t0 = time.monotonic()
    out = subprocess.run(
        [sys.executable, "-m", "mobo", "--help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.returncode == 0 and "sweep" in out.stdout and "compare" in out.stdout
    assert time.monotonic() - t0 < 3.0  # well under a second on an idle machine


def test_no_heavy_imports():
    code = (
        "import sys, mobo, mobo.cli, mobo.sweep, mobo.report, mobo.strategies, mobo.executors; "
        "print(sorted(m for m in ('rl', 'stable_baselines3', 'torch', 'ax', 'botorch', 'matplotlib') "
        "if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.stdout.strip() == "[]", out.stderr


@pytest.mark.parametrize("bad", ["budget = 0\n", "strategy = 'x'\n"])
def test_bad_config_exit_1_naming_the_field(tmp_path, bad):
    cfg = tmp_path / "c.toml"
    cfg.write_text(bad)
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "mobo",
            "sweep",
            "--study",
            str(tmp_path / "s"),
            "--config",
            str(cfg),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1 and str(cfg) in out.stderr and bad.split()[0] in out.stderr


def test_cli_grid_sweep_and_status(tmp_path):
    fmu = tmp_path / "x.fmu"
    fmu.write_bytes(b"x")
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        f'budget = 3\nfmu = "{fmu}"\ntrial_command = ["{{python}}", "{FAKE_TRIAL}", "{{trial_dir}}"]\n'
        "reference_point = [22.0, 105.6]\n"  # the dummy FMU cannot run the zero-action episode
    )
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "mobo",
            "sweep",
            "--strategy",
            "grid",
            "--study",
            str(tmp_path / "g"),
            "--config",
            str(cfg),
            "--workers",
            "2",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "trial 3/3" in out.stderr and "HV" in out.stderr and "remaining" in out.stderr
    st = subprocess.run(
        [sys.executable, "-m", "mobo", "status", str(tmp_path / "g")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert st.returncode == 0 and st.stdout.count(" completed ") == 3


@pytest.mark.parametrize("argv", [["--help"], ["sweep", "--help"]])
def test_help_imports_neither_torch_nor_ax(argv):
    code = (
        "import runpy, sys\n"
        f"sys.argv = ['mobo', *{argv!r}]\n"
        "try:\n    runpy.run_module('mobo', run_name='__main__')\n"
        "except SystemExit as e:\n    assert e.code == 0, e.code\n"
        "print(sorted(m for m in ('torch', 'ax', 'botorch', 'stable_baselines3', 'rl') "
        "if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert "usage:" in out.stdout and out.stdout.strip().splitlines()[-1] == "[]"


def _sweep_cli(tmp_path, config_text: str, study: str = "s") -> subprocess.CompletedProcess:
    cfg = tmp_path / "c.toml"
    cfg.write_text(config_text)
    return subprocess.run(
        [sys.executable, "-m", "mobo", "sweep", "--study", str(tmp_path / study)]
        + ["--config", str(cfg)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_a_sweep_whose_trials_all_failed_exits_1(tmp_path):
    fmu = tmp_path / "x.fmu"
    fmu.write_bytes(b"x")
    out = _sweep_cli(
        tmp_path,
        f'strategy = "grid"\nbudget = 2\nfmu = "{fmu}"\nreference_point = [22.0, 105.6]\n'
        f'trial_command = ["{{python}}", "{FAKE_TRIAL}", "{{trial_dir}}"]\n'
        '[train.fake]\nfail_ids = ["0000", "0001"]\n',
    )
    assert out.returncode == 1, out.stderr
    assert "all 2 trials" in out.stderr and "trial 0000: FakeError" in out.stderr


def test_a_typo_in_train_fails_before_any_trial(tmp_path):
    out = _sweep_cli(tmp_path, "[train]\ntotal_timestep = 5000\n")
    assert out.returncode == 1
    assert "field 'train.total_timestep': unknown field" in out.stderr
    assert not (tmp_path / "s").exists()


def test_an_fmu_that_does_not_open_fails_before_any_trial(tmp_path):
    fmu = tmp_path / "broken.fmu"
    fmu.write_bytes(b"not a zip")
    out = _sweep_cli(tmp_path, f'fmu = "{fmu}"\n')
    assert out.returncode == 1
    assert "field 'fmu': the plant does not open" in out.stderr and "not a zip" in out.stderr
    assert not (tmp_path / "s").exists()


def test_a_derived_reference_point_needs_a_plant_that_runs(tmp_path):
    # A custom trial command is not checked against the plant, but the reference point is derived
    # from the plant's zero-action episode: a dummy FMU fails, naming the field, before any trial.
    fmu = tmp_path / "x.fmu"
    fmu.write_bytes(b"x")
    out = _sweep_cli(
        tmp_path,
        f'fmu = "{fmu}"\ntrial_command = ["{{python}}", "{FAKE_TRIAL}", "{{trial_dir}}"]\n',
    )
    assert out.returncode == 1
    assert "field 'fmu': the reference point is derived" in out.stderr
    assert "give reference_point" in out.stderr and not (tmp_path / "s" / "trials").exists()


def test_a_config_that_is_not_utf8_is_named(tmp_path):
    cfg = tmp_path / "latin1.toml"
    cfg.write_bytes('strategy = "grid"\n# réglages\n'.encode("latin-1"))
    out = subprocess.run(
        [sys.executable, "-m", "mobo", "sweep", "--study", str(tmp_path / "s")]
        + ["--config", str(cfg)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1 and "Traceback" not in out.stderr
    (line,) = out.stderr.splitlines()
    assert line.startswith(f"mobo: error: {cfg}: ") and "not UTF-8 text (byte 0xe9" in line
    assert "save it as UTF-8" in line and not (tmp_path / "s").exists()


def test_a_folder_given_as_the_fmu_is_named_a_folder(tmp_path):
    (tmp_path / "plant").mkdir()
    out = _sweep_cli(tmp_path, f'fmu = "{tmp_path / "plant"}/"\n')
    assert out.returncode == 1
    (line,) = out.stderr.splitlines()
    assert "field 'fmu': " in line and "plant is a folder, not an FMU: give the .fmu file" in line
    assert "not found" not in line


def test_a_corrupt_study_json_is_named_once(tmp_path, fake_config):
    """The file in the message once, not ``study.json: study.json: ...``."""
    from mobo.sweep import run_sweep

    config = fake_config("grid", budget=2)
    run_sweep(tmp_path / "s", config, out=None)
    study_json = tmp_path / "s" / "study.json"
    study_json.write_bytes(study_json.read_bytes()[:100])
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        f'strategy = "grid"\nbudget = 2\nfmu = "{config.fmu}"\nreference_point = [22.0, 105.6]\n'
        f'trial_command = ["{{python}}", "{FAKE_TRIAL}", "{{trial_dir}}"]\n'
    )
    out = subprocess.run(
        [sys.executable, "-m", "mobo", "sweep", "--study", str(tmp_path / "s")]
        + ["--config", str(cfg)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1
    (line,) = out.stderr.splitlines()
    assert line.count("study.json") == 1 and "not valid JSON" in line, line


def test_status_into_a_closed_pipe_exits_quietly(tmp_path, fake_config):
    """``python -m mobo status STUDY | head -1``: no BrokenPipe traceback, 128 + SIGPIPE."""
    from mobo.sweep import run_sweep

    run_sweep(tmp_path / "s", fake_config("grid", budget=2), out=None)
    p = subprocess.Popen(
        [sys.executable, "-m", "mobo", "status", str(tmp_path / "s")],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    p.stdout.close()  # the reader is gone before the first write
    err = p.stderr.read()
    p.stderr.close()
    assert p.wait(60) == 141 and err == b""
