"""``baselines.build``: records from the fronts, the cache by plant, resuming a killed build,
and the open-loop limit over a set of episodes (checked against every combination)."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from baselines.build import FRONTS, _open_loop_record, build_fronts
from records import ScoredOn, non_dominated, read_baseline

ROOT = Path(__file__).resolve().parents[2]
SMALL = {
    "lqi": {
        "r_values": [0.01, 1.0],
        "q_omega_values": [0.0],
        "q_z_values": [0.1],
        "integral_bands": [0.1],
    },
    "mpc-2s": {"alphas": [0.3], "duration_s": 0.5, "jit": False},
    "open-loop": {"bounds": [5.0, 2.0], "duration_s": 0.5, "jit": False},
}


def _line(k: int, bound: float, e: float, p: float) -> dict:
    return {
        "kind": "open_loop",
        "episode": f"test-v1/{k}",
        "power_bound_w": bound,
        "status": "Solve_Succeeded",
        "success": True,
        "iterations": 10,
        "seconds": 1.0,
        "env": {"tracking_error_deg": e, "power_w": p},
        "env_steps": 800,
        "max_start_current_a": 1.0,
    }


def test_the_open_loop_limit_is_the_best_choice_per_episode():
    """Three episodes, three bounds each: every one of the 27 choices of one solution per
    episode is achievable; the front must hold only achievable points, none dominated by
    another choice's supported optimum, and reach the lower convex hull of all 27."""
    rng = np.random.default_rng(3)
    bounds = [6.0, 3.0, 1.0]
    table = {}
    lines = []
    for k in range(3):
        errs = np.sort(rng.uniform(0.5, 8.0, 3))  # less power, more error
        for b, e in zip(bounds, errs, strict=True):
            p = b * rng.uniform(0.8, 1.0)
            table[(k, b)] = (float(e), float(p))
            lines.append(_line(k, b, float(e), float(p)))
    combos = [
        np.mean([table[(k, b)] for k, b in enumerate(choice)], axis=0)
        for choice in itertools.product(bounds, repeat=3)
    ]
    on = ScoredOn(fmu_sha256=None, variable_map_sha256=None, power_definition="step_mean")
    rec = _open_loop_record(FRONTS["open-loop"], {"bounds": bounds}, on, lines, 3, bounds)
    pts = np.array(rec.test_objectives)
    assert len(non_dominated(pts.tolist())) == len(pts)
    for pt in pts:
        assert min(np.abs(c - pt).max() for c in combos) < 1e-12  # achievable
    for lam in np.geomspace(0.01, 100.0, 41):  # the documented price grid
        best = min(c[0] + lam * c[1] for c in combos)
        assert min(pt[0] + lam * pt[1] for pt in pts) == pytest.approx(best, abs=1e-12)
    assert rec.test_env_steps == 9 * 800  # every solve's env scoring, counted once
    assert all(p.test.reference_set == "test-v1" for p in rec.points)


@pytest.mark.slow
def test_a_build_writes_records_takes_them_from_the_cache_and_resumes(tmp_path):
    cache, out = tmp_path / "cache", tmp_path / "out"
    said: list[str] = []
    first = build_fronts(list(SMALL), out=out, cache=cache, overrides=SMALL, progress=said.append)
    assert [r.cached for r in first] == [False] * 3
    for r in first:
        rec = read_baseline(out / f"{r.record.name}.json")
        assert rec == r.record and rec.scored_on.fmu_sha256 is not None
        expect = "test-v1" if r.record.name == "lqi" else "test-v1:0.5s"
        assert {p.test.reference_set for p in rec.points} == {expect}
        assert all(len(p.test.episodes) == 16 for p in rec.points)
    lqi = first[0].record
    assert lqi.selection_env_steps == 3 * 800  # two designs and u = 0 on validation
    mpc = first[1].record.points[0]
    assert mpc.params == {"alpha": 0.3, "horizon_s": 2.0} and mpc.solver["solves"] == 16 * 5

    again = build_fronts(list(SMALL), out=out, cache=cache, overrides=SMALL)
    assert [r.cached for r in again] == [True] * 3
    assert [r.record for r in again] == [r.record for r in first]

    # a build killed in the NMPC's 6th episode: five episodes kept, a torn line dropped
    (key,) = [d for d in cache.iterdir() if d.is_dir()]
    (work,) = key.glob("mpc-2s*.jsonl")
    work.with_suffix(".json").unlink()
    kept = work.read_text().splitlines()[:6]
    work.write_text("\n".join(kept) + '\n{"kind": "mpc", "epis')
    said.clear()
    (resumed,) = build_fronts(["mpc-2s"], cache=cache, overrides=SMALL, progress=said.append)
    assert not resumed.cached
    assert sum("alpha 0.3 test-v1/" in s for s in said) == 11
    got = np.array([p.test.as_tuple() for p in resumed.record.points])
    want = np.array([p.test.as_tuple() for p in first[1].record.points])
    assert np.allclose(got, want, rtol=0, atol=1e-9)  # the same solves, resumed

    # a work file made with other settings is kept aside, not mixed in
    work.with_suffix(".json").unlink()
    lines = work.read_text().splitlines()
    header = json.loads(lines[0])
    header["settings"]["horizon_s"] = 4.0
    work.write_text("\n".join([json.dumps(header), *lines[1:]]) + "\n")
    build_fronts(["mpc-2s"], cache=cache, overrides=SMALL)
    assert work.with_name(work.name + ".stale-0").is_file()


def test_an_unknown_front_is_one_line_and_exit_2(tmp_path):
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "baselines",
            "build",
            "--only",
            "pid-ff,nope",
            "--cache",
            str(tmp_path),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.strip().count("\n") == 0 and "unknown front 'nope'" in p.stderr
