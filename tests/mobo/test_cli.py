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
