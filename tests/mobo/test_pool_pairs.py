"""studies/pool_pairs.py: per-seed finals of cost_pairs reports pooled into one comparison."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

SCRIPT = Path(__file__).resolve().parents[2] / "studies" / "pool_pairs.py"
NORM = "- Normalization (normalized HV, IGD+): ideal (1, 2), nadir (3, 4)"


def _report(path: Path, pairs: str, norm: str = NORM) -> Path:
    path.write_text(
        "# Front quality against training cost, paired by seed\n\n"
        f"{norm}\n- Baseline: `x` seeds\n\n## `cond` (2 seeds)\n\n"
        "- normalized HV +0.1 [-1, +1] (higher in 1 of 2)\n"
        f"- final normalized HV per seed (this strategy / the baseline): {pairs}\n"
        "- reaches the baseline's final normalized HV in 1 of 2 seeds\n\n"
        "## `other` (1 seeds)\n\n"
        "- final normalized HV per seed (this strategy / the baseline): 0: 9.0000 / 1.0000\n",
        encoding="utf-8",
    )
    return path


def _alone_report(path: Path, name: str, finals: str) -> Path:
    """A report without a baseline: strategy ``name``'s per-seed finals alone."""
    path.write_text(
        f"# Front quality against training cost\n\n{NORM}\n- Baseline: none\n\n"
        f"## `{name}`\n\n- final normalized HV per seed (this strategy): {finals}\n",
        encoding="utf-8",
    )
    return path


def _run(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True
    )


def test_pools_the_seeds_of_two_reports_with_a_t_interval(tmp_path):
    a = _report(tmp_path / "a.md", "0: 1.1000 / 1.0000, 1: 1.0000 / 1.0500")
    b = _report(tmp_path / "b.md", "3: 1.2000 / 1.1000")
    out = tmp_path / "pooled.md"
    res = _run(a, b, "--strategy", "cond", "--out", out)
    assert res.returncode == 0, res.stderr
    text = out.read_text()
    d = np.array([0.1, -0.05, 0.1])
    lo, hi = stats.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
    assert f"+{d.mean():.4f} [{lo:+.4f}, {hi:+.4f}]" in text
    assert "median +0.1000" in text
    assert "higher than the baseline in 2 of 3 seeds" in text
    assert "| 1 | 1.0000 | 1.0500 | -0.0500 |" in text
    assert "9.0000" not in text  # only the strategies asked for


def test_refuses_a_seed_twice_and_other_normalizations(tmp_path):
    a = _report(tmp_path / "a.md", "0: 1.1000 / 1.0000")
    b = _report(tmp_path / "b.md", "0: 1.2000 / 1.1000")
    res = _run(a, b, "--strategy", "cond")
    assert res.returncode != 0 and "seed 0 of 'cond' is in an earlier report" in res.stderr
    c = _report(tmp_path / "c.md", "1: 1.2000 / 1.1000", norm=NORM.replace("(3, 4)", "(3, 5)"))
    res = _run(a, c, "--strategy", "cond")
    assert res.returncode != 0 and "different normalizations" in res.stderr
    res = _run(a, "--strategy", "missing")
    assert res.returncode != 0 and "no report has a per-seed line for 'missing'" in res.stderr


@pytest.mark.parametrize("bad", ["0: 1.1 | 1.0", "zero: 1.1 / 1.0"])
def test_an_unreadable_pair_names_the_file_and_line(tmp_path, bad):
    a = _report(tmp_path / "a.md", bad)
    res = _run(a, "--strategy", "cond")
    assert res.returncode != 0 and f"{a}:" in res.stderr and "cannot read" in res.stderr


def test_replayed_goals_count_the_median_seed_and_every_pair(tmp_path):
    """Seeds 1.1, 1.0, 1.2 (median 1.1) against replayed goals 1.05, 1.15 and a non-final grid
    row (ignored): the median reaches 1 of 2 goals; pairs at or above: 1.1 >= 1.05,
    1.2 >= 1.05, 1.2 >= 1.15, so 3 of 6."""
    a = _report(tmp_path / "a.md", "0: 1.1000 / 1.0000, 1: 1.0000 / 1.0500, 2: 1.2000 / 1.0")
    runs = tmp_path / "repeat_runs.csv"
    runs.write_text(
        "strategy,seed,final,hypervolume_normalized\n"
        "grid,0,True,1.05\ngrid,1,True,1.15\ngrid,2,False,0.5\nmobo,3,True,2.0\n",
        encoding="utf-8",
    )
    res = _run(a, "--strategy", "cond", "--replayed-goals", runs)
    assert res.returncode == 0, res.stderr
    assert "in 2 replayed seeds" in res.stdout and "median 1.1000, 1.0500-1.1500" in res.stdout
    assert (
        "the median seed (1.1000) reaches 1 of 2; 3 of 6 (seed, replayed goal) pairs" in res.stdout
    )


def test_seeds_without_a_baseline_count_against_replayed_goals_only(tmp_path):
    """A paired report (seeds 0, 1) and one without a baseline (seeds 5, 6). The paired
    statistics use seeds 0 and 1 only; the replayed goals use all four. Finals 1.10, 1.00,
    1.20, 1.30 (median 1.15) against goals 1.05, 1.10, 1.15: the median reaches 3 of 3; pairs
    at or above: 2 + 0 + 3 + 3 = 8 of 12; at or above the goals' median (1.10) in 3 of 4. Welch
    interval by hand (the Welch-Satterthwaite degrees of freedom and the t quantile), and the
    share's Clopper-Pearson interval from the beta quantiles."""
    a = _report(tmp_path / "a.md", "0: 1.1000 / 1.0000, 1: 1.0000 / 1.0500")
    b = _alone_report(tmp_path / "b.md", "cond", "5: 1.2000, 6: 1.3000")
    runs = tmp_path / "repeat_runs.csv"
    runs.write_text(
        "strategy,seed,final,hypervolume_normalized\n"
        "grid,0,True,1.05\ngrid,1,True,1.10\ngrid,2,True,1.15\n",
        encoding="utf-8",
    )
    res = _run(a, b, "--strategy", "cond", "--replayed-goals", runs)
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert "| 5 | 1.2000 | - | - |" in out and "## `cond` (4 seeds)" in out
    assert "minus the baseline, paired (2 seeds)" in out and "in 1 of 2 seeds" in out
    assert "the median seed (1.1500) reaches 3 of 3; 8 of 12 (seed, replayed goal)" in out
    lo, hi = stats.beta.ppf(0.025, 3, 4 - 3 + 1), stats.beta.ppf(0.975, 3 + 1, 4 - 3)
    assert (
        f"at or above the replayed grids' median in 3 of 4 seeds (75% [{lo:.0%}, {hi:.0%}]" in out
    )
    x, g = np.array([1.1, 1.0, 1.2, 1.3]), np.array([1.05, 1.10, 1.15])
    vx, vg = x.var(ddof=1) / len(x), g.var(ddof=1) / len(g)
    dof = (vx + vg) ** 2 / (vx**2 / (len(x) - 1) + vg**2 / (len(g) - 1))
    half = stats.t.ppf(0.975, dof) * np.sqrt(vx + vg)
    d = x.mean() - g.mean()
    assert f"mean {d:+.4f} [{d - half:+.4f}, {d + half:+.4f}] (95 % Welch interval)" in out
    assert "median +0.0500 [" in out  # 1.15 - 1.10


def test_the_median_difference_interval_of_constant_samples_is_a_point(tmp_path):
    """Every seed 1.2000, every goal 1.0500: each resample's median difference is 0.15."""
    a = _report(tmp_path / "a.md", "0: 1.2000 / 1.0000, 1: 1.2000 / 1.0500, 2: 1.2000 / 1.0")
    runs = tmp_path / "repeat_runs.csv"
    runs.write_text(
        "strategy,seed,final,hypervolume_normalized\ngrid,0,True,1.05\ngrid,1,True,1.05\n",
        encoding="utf-8",
    )
    res = _run(a, "--strategy", "cond", "--replayed-goals", runs)
    assert res.returncode == 0, res.stderr
    assert "unpaired: median +0.1500 [+0.1500, +0.1500] (95 % percentile bootstrap" in res.stdout


def test_cost_pairs_without_a_baseline_writes_the_finals_pool_pairs_reads(tmp_path):
    """Two hand-made studies measured against the front (1, 10), (3, 2): ideal (1, 2), nadir
    (3, 10), reference 1.1 normalized. Seed 0's one point (2, 6) is (0.5, 0.5) normalized: HV
    0.6^2 = 0.36. Seed 1's points are the front's corners (0, 1) and (1, 0): HV 2 x 1.1 x 0.1 -
    0.1^2 = 0.21. Seed 0's second trial (2.5, 9) breaks its study's constraint power_w <= 8:
    1 of the 4 trials (and points) is infeasible."""
    from mobo_helpers import make_study

    front = tmp_path / "front.csv"
    front.write_text("tracking_error_deg,power_w\n1,10\n3,2\n", encoding="utf-8")
    make_study(
        tmp_path / "cond" / "s0",
        "grid",
        [(0.2, "grid", (2.0, 6.0)), (0.9, "grid", (2.5, 9.0))],
        constraints=("power_w <= 8",),
    )
    make_study(
        tmp_path / "cond" / "s1", "grid", [(0.3, "grid", (1.0, 10.0)), (0.7, "grid", (3.0, 2.0))]
    )
    report = tmp_path / "r.md"
    script = SCRIPT.with_name("cost_pairs.py")
    res = subprocess.run(
        [sys.executable, str(script), "--seeds", "0,1", "--strategy",
         f"cond={tmp_path / 'cond' / 's'}", "--reference-front", str(front), "--out", str(report)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    text = report.read_text()
    assert "- Baseline: none" in text
    assert "- final normalized HV per seed (this strategy): 0: 0.3600, 1: 0.2100" in text
    assert "- infeasible: 1 of 4 completed trials, 1 of 4 evaluated points" in text
    res = _run(report, "--strategy", "cond")
    assert res.returncode == 0, res.stderr
    assert "| 0 | 0.3600 | - | - |" in res.stdout and "paired" not in res.stdout.split("##")[-1]


def test_versus_pairs_two_strategies_by_the_seeds_both_have(tmp_path):
    """`cond` seeds 0, 1, 2 (1.10, 1.00, 1.20) in one report, `alt` seeds 1, 2, 3 (1.05, 1.40,
    9.0) in another without a baseline: seeds 1 and 2 in common, alt - cond = +0.05, +0.20;
    mean 0.125 with its t interval on 1 degree of freedom; median 0.125; higher in 2 of 2."""
    a = _report(tmp_path / "a.md", "0: 1.1000 / 1.0000, 1: 1.0000 / 1.0500, 2: 1.2000 / 1.0")
    b = _alone_report(tmp_path / "b.md", "alt", "1: 1.0500, 2: 1.4000, 3: 9.0000")
    res = _run(a, b, "--strategy", "cond", "--strategy", "alt", "--versus", "cond")
    assert res.returncode == 0, res.stderr
    d = np.array([0.05, 0.2])
    lo, hi = stats.t.interval(0.95, 1, loc=d.mean(), scale=stats.sem(d))
    assert (
        f"- minus `cond`, paired by seed (2 seeds in common): mean [95 % CI] "
        f"+{d.mean():.4f} [{lo:+.4f}, {hi:+.4f}]; median +0.1250 [" in res.stdout
    )
    assert "- higher than `cond` in 2 of 2 seeds, equal in 0, lower in 0" in res.stdout
    assert res.stdout.count("minus `cond`") == 1  # not cond against itself
    res = _run(a, "--strategy", "cond", "--versus", "alt")
    assert res.returncode != 0 and "--versus 'alt' is not one of" in res.stderr
