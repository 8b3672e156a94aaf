"""studies/three_objective.py: strategies against each seed's full grid, from repeat CSVs."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parents[2] / "studies" / "three_objective.py"
FIELDS = ("mode", "strategy", "seed", "trials", "hypervolume_normalized", "weights", "feasible")


def _root(path: Path, sweeps: dict[tuple[str, int], list[float]]) -> Path:
    """A repeat root whose ``repeat_runs.csv`` holds these normalized HV progressions."""
    path.mkdir(parents=True)
    with open(path / "repeat_runs.csv", "w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        for (strategy, seed), hv in sweeps.items():
            for k, v in enumerate(hv, start=1):
                row = ("replay", strategy, seed, k, v, "1/0/0", "True")
                w.writerow(dict(zip(FIELDS, row, strict=True)))
    return path


def test_a_sweep_that_ends_before_the_target_is_held_against_the_goal_with_its_final_front(
    tmp_path,
):
    """Grid goals 1.0 after 3 trials; a 2-trial strategy ending at 1.05, 0.95 and 1.2 reaches
    its goal after 2, never, and after 1 trial (2 of 3 within the target of 3): its finals
    minus the goals are +0.05, -0.05 and +0.2."""
    grid = _root(tmp_path / "grid", {("grid", s): [0.5, 0.8, 1.0] for s in range(3)})
    cond = _root(
        tmp_path / "cond",
        {
            ("conditioned", 0): [0.9, 1.05],
            ("conditioned", 1): [0.8, 0.95],
            ("conditioned", 2): [1.1, 1.2],
        },
    )
    out = tmp_path / "out"
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--runs", f"{grid},{cond}", "--out", str(out)]
        + ["--grid-trials", "3", "--target", "3", "--at", "1,2"],
        capture_output=True,
        text=True,
        check=True,
    )
    row = next(x for x in run.stdout.splitlines() if x.startswith("| conditioned |"))
    diffs = np.array([0.05, -0.05, 0.2])
    assert f"+{diffs.mean():.4f}" in row and "(after 2)" in row
    assert "| 67 % [" in row  # 2 of 3 reach the goal within 3 trials
    summary = json.loads((out / "study.json").read_text())
    assert summary["strategies"]["conditioned"]["reach"] == {"0": 2, "1": None, "2": 1}
    assert summary["strategies"]["conditioned"]["budget"] == 2
    grid_row = next(x for x in run.stdout.splitlines() if x.startswith("| grid |"))
    assert "(after" not in grid_row and "+0.0000" in grid_row  # the grid reaches itself


def test_the_grid_is_required(tmp_path):
    cond = _root(tmp_path / "cond", {("conditioned", 0): [1.0]})
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--runs", str(cond), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert run.returncode != 0 and "no grid sweeps" in run.stderr


def test_seeds_keeps_a_range_of_them(tmp_path):
    """Seeds 0-1 of three: the strategy reaches its goal in 1 of those 2 (seed 2's hit is left out)."""
    grid = _root(tmp_path / "grid", {("grid", s): [1.0] for s in range(3)})
    cond = _root(
        tmp_path / "cond",
        {("conditioned", 0): [1.1], ("conditioned", 1): [0.9], ("conditioned", 2): [1.2]},
    )
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--runs", f"{grid},{cond}", "--out", str(tmp_path / "o")]
        + ["--grid-trials", "1", "--target", "1", "--at", "1", "--seeds", "0-1"],
        capture_output=True,
        text=True,
        check=True,
    )
    row = next(x for x in run.stdout.splitlines() if x.startswith("| conditioned |"))
    assert row.startswith("| conditioned | 2 | 1 |") and "| 50 % [" in row
