"""A study folder holding a symbolic link is refused: nothing a sweep writes lands outside it.

Each case plants a link where a sweep writes (``.lock``, ``trials/``, ``trial.log``, a
trial's ``logs/``, a trial's folder) pointing at a folder or file outside the study, runs
the sweep, and checks that it stops with one line naming the link and that nothing outside
changed (the outside folder's listing and bytes, before and after).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mobo.errors import StudyError
from mobo.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[2]


def _snapshot(root: Path) -> dict[str, bytes | None]:
    out: dict[str, bytes | None] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames:
            out[os.path.relpath(os.path.join(dirpath, name), root)] = None
        for name in filenames:
            p = Path(dirpath) / name
            out[os.path.relpath(p, root)] = p.read_bytes()
    return out


@pytest.fixture
def outside(tmp_path: Path) -> Path:
    d = tmp_path / "outside"
    d.mkdir()
    (d / "precious.txt").write_text("keep me\n")
    (d / "0000").mkdir()
    return d


def _plant(study: Path, outside: Path, case: str) -> Path:
    """Replace the ``case`` entry of ``study`` by a link to ``outside`` (or a file in it)."""
    trials = study / "trials"
    entry = {
        ".lock": study / ".lock",
        "trials": trials,
        "trial folder": trials / "0001",
        "trial.log": trials / "0000" / "trial.log",
        "logs": trials / "0000" / "logs",
    }[case]
    if entry.is_dir():
        shutil.rmtree(entry)
    elif entry.exists():
        entry.unlink()
    entry.parent.mkdir(parents=True, exist_ok=True)
    points_to = outside / "precious.txt" if case in (".lock", "trial.log") else outside / "0000"
    entry.symlink_to(points_to if case != "trials" else outside)
    return entry


@pytest.mark.parametrize("case", [".lock", "trials", "trial folder", "trial.log", "logs"])
def test_a_link_in_the_study_is_refused_and_nothing_outside_changes(
    tmp_path, fake_config, outside, case
):
    study = tmp_path / "study"
    run_sweep(study, fake_config("grid", budget=2), out=None)  # a study, as a copy would hold
    link = _plant(study, outside, case)
    (study / "trials" / "0000" / "result.json").unlink(missing_ok=True)  # pending: runs again
    before = _snapshot(outside)
    with pytest.raises(StudyError) as info:
        run_sweep(study, fake_config("grid", budget=2), out=None)
    msg = str(info.value)
    assert str(link) in msg and "symbolic link" in msg and "\n" not in msg
    assert _snapshot(outside) == before


def test_the_cli_names_the_link_in_one_line(tmp_path, fake_config, outside):
    study = tmp_path / "study"
    study.mkdir()
    link = _plant(study, outside, "trials")
    before = _snapshot(outside)
    proc = subprocess.run(
        [sys.executable, "-m", "mobo", "sweep", "--strategy", "grid", "--study", str(study)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(link) in lines[0] and "symbolic link" in lines[0]
    assert _snapshot(outside) == before


def test_a_study_reached_through_a_link_is_fine(tmp_path, fake_config):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "runs").symlink_to(real)
    summary = run_sweep(tmp_path / "runs" / "s", fake_config("grid", budget=2), out=None)
    assert summary.completed == 2 and (real / "s" / "study.json").is_file()
