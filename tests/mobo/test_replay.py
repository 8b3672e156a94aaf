"""Replay tables: nearest-alpha lookup, seeded draws over seeds, files, the executor, the dense builder."""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

import pytest

from mobo.config import StudyConfig
from mobo.replay import ReplayExecutor, ReplayTable, ReplayTableError, build_dense
from mobo.sweep import run_sweep
from records import Objectives, TrialError, TrialResult, read_result

FAKE = Path(__file__).with_name("fake_trial.py")
REF = (20.0, 70.0)


def row(
    alpha: float, seed: int, e: float | None, p: float | None = None, tid: str = "0000"
) -> TrialResult:
    if e is None:
        return TrialResult(
            trial_id=tid,
            status="failed",
            alpha=alpha,
            seed=seed,
            error=TrialError(type="Boom", message="diverged"),
        )
    return TrialResult(
        trial_id=tid,
        status="completed",
        alpha=alpha,
        seed=seed,
        wall_seconds=100.0 + seed,
        objectives=Objectives(tracking_error_deg=e, power_w=p),
    )


def table(rows: list[TrialResult], path: Path | None = None) -> ReplayTable:
    return ReplayTable(tuple(rows), tuple(f"seed{r.seed}" for r in rows), REF, path=path)


@pytest.fixture
def small() -> ReplayTable:
    """alpha 0, 0.25, 0.5, 1; three seeds at 0.5 (one failed), one elsewhere."""
    return table(
        [
            row(0.0, 0, 2.0, 63.0),
            row(0.25, 0, 3.0, 36.75),
            row(0.5, 0, 6.0, 18.0),
            row(0.5, 1, 8.0, 20.0),
            row(0.5, 2, None),
            row(1.0, 0, 18.0, 3.0),
        ]
    )


@pytest.mark.parametrize(
    ("alpha", "nearest"),
    [
        (0.0, 0.0),
        (0.1, 0.0),
        (0.125, 0.0),
        (0.13, 0.25),
        (0.3, 0.25),
        (0.375, 0.25),
        (0.376, 0.5),
        (0.74, 0.5),
        (0.75, 0.5),
        (0.76, 1.0),
        (1.0, 1.0),
    ],
)
def test_nearest_alpha_ties_go_to_the_smaller(small, alpha, nearest):
    assert small.alphas == [0.0, 0.25, 0.5, 1.0]
    assert small.nearest_alpha(alpha) == nearest


def test_draw_picks_among_the_seeds_of_the_nearest_alpha_reproducibly(small):
    at_half = small.candidates(0.6)
    assert [small.rows[i].seed for i in at_half] == [0, 1, 2]
    draws = [small.draw(0.6, seed=7, key=f"grid/{k:04d}") for k in range(3000)]
    assert draws == [
        small.draw(0.6, seed=7, key=f"grid/{k:04d}") for k in range(3000)
    ]  # reproducible
    counts = Counter(small.rows[i].seed for i in draws)
    assert set(counts) == {0, 1, 2}
    assert all(850 < c < 1150 for c in counts.values()), counts  # uniform: 1000 +- 4.7 sigma
    other = [small.draw(0.6, seed=8, key=f"grid/{k:04d}") for k in range(3000)]
    assert other != draws  # another seed draws differently
    assert {small.draw(0.9, seed=s, key="x") for s in range(50)} == {5}  # one record at alpha 1


def test_save_load_roundtrip_and_errors(small, tmp_path):
    p = small.save(tmp_path / "t.json")
    back = ReplayTable.load(p)
    assert back.rows == small.rows and back.studies == small.studies
    assert back.reference_point == REF and back.sha256 == small.sha256 and back.path == p
    data = json.loads(p.read_text())
    data["rows"][2]["record"]["alpha"] = 2.0
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ReplayTableError, match=r"bad\.json: row 2: not a trial record"):
        ReplayTable.load(tmp_path / "bad.json")
    with pytest.raises(ReplayTableError, match=r"missing\.json: file not found"):
        ReplayTable.load(tmp_path / "missing.json")
    (tmp_path / "other.json").write_text('{"schema": "something-else"}')
    with pytest.raises(ReplayTableError, match="not a replay table"):
        ReplayTable.load(tmp_path / "other.json")
    with pytest.raises(ReplayTableError, match="only final records"):
        interrupted = TrialResult(
            trial_id="0000",
            status="interrupted",
            alpha=0.5,
            seed=0,
            error=TrialError(type="SIGTERM", message="stopped"),
        )
        table([interrupted])


def _config(tmp_path: Path, **kw) -> StudyConfig:
    plant = tmp_path / "plant.fmu"
    plant.write_bytes(b"stand-in")
    base = dict(
        strategy="grid",
        budget=5,
        reference_point=REF,
        fmu=str(plant),
        trial_command=(sys.executable, str(FAKE), "{trial_dir}"),
    )
    return StudyConfig(**{**base, **kw})


def test_replayed_sweep_answers_from_the_table(small, tmp_path):
    """A 5-point grid (0, .25, .5, .75, 1) replayed: nearest alphas 0, .25, .5, .5, 1."""
    cfg = _config(tmp_path)
    summary = run_sweep(
        tmp_path / "g", cfg, executor=ReplayExecutor(small, seed=3, salt="grid"), out=None
    )
    got = [read_result(tmp_path / "g" / "trials" / f"{k:04d}") for k in range(5)]
    assert [r.alpha for r in got] == [0.0, 0.25, 0.5, 0.75, 1.0]  # the request's alpha
    assert [r.extra["replay"]["alpha"] for r in got] == [0.0, 0.25, 0.5, 0.5, 1.0]  # the table's
    for r in got:
        src = next(
            t
            for t in small.rows
            if t.alpha == r.extra["replay"]["alpha"] and t.seed == r.extra["replay"]["seed"]
        )
        assert (r.status, r.objectives, r.error) == (src.status, src.objectives, src.error)
        assert r.extra["replay"]["table_sha256"] == small.sha256
    assert summary.completed + summary.failed == 5
    again = run_sweep(
        tmp_path / "g2", cfg, executor=ReplayExecutor(small, seed=3, salt="grid"), out=None
    )
    assert [
        read_result(tmp_path / "g2" / "trials" / f"{k:04d}").extra["replay"]["seed"]
        for k in range(5)
    ] == [r.extra["replay"]["seed"] for r in got]  # same seed, same draws
    assert again.hypervolume == summary.hypervolume


def test_build_dense_trains_a_grid_per_seed_and_writes_the_table(tmp_path):
    """3 alphas x 2 seeds with the fake trial (objectives 2 + 16 a^2, 3 + 60 (1 - a)^2)."""
    t = build_dense(tmp_path / "dense", _config(tmp_path), alphas=3, seeds=2)
    assert t.path == tmp_path / "dense" / "replay_table.json" and t.path.is_file()
    assert sorted((r.alpha, r.seed) for r in t.rows) == [
        (a, s) for a in (0.0, 0.5, 1.0) for s in (0, 1)
    ]
    by_alpha = {r.alpha: r.objectives.as_tuple() for r in t.rows}
    assert by_alpha == {0.0: (2.0, 63.0), 0.5: (6.0, 18.0), 1.0: (18.0, 3.0)}
    assert sorted(set(t.studies)) == ["seed0", "seed1"] and t.reference_point == REF
    assert [s["study"] for s in t.sources] == ["seed0", "seed1"]
    with pytest.raises(ReplayTableError, match="alphas >= 2"):
        build_dense(tmp_path / "x", _config(tmp_path), alphas=1)


def test_build_dense_starts_at_the_configs_seed(tmp_path):
    """``--seed 5 --seeds 2`` trains seeds 5 and 6, each in its own seed<k> folder."""
    t = build_dense(tmp_path / "dense", _config(tmp_path).replace(seed=5), alphas=2, seeds=2)
    assert sorted({r.seed for r in t.rows}) == [5, 6]
    assert sorted(set(t.studies)) == ["seed5", "seed6"]
    assert sorted(p.name for p in (tmp_path / "dense").iterdir() if p.is_dir()) == [
        "seed5",
        "seed6",
    ]


def test_shared_draws_run_through_an_alphas_seeds_by_visit(small):
    """Visits 0, 1, 2 of alpha 0.5 (three rows) are a permutation of its rows, seeded by the sweep
    seed and the table alpha only (any alpha mapping to 0.5 shares it); visit 3 starts over."""
    rows = [small.draw_visit(0.5, seed=4, visit=k) for k in range(6)]
    assert sorted(rows[:3]) == sorted(small.candidates(0.5)) and rows[3:] == rows[:3]
    assert [small.draw_visit(0.6, seed=4, visit=k) for k in range(3)] == rows[:3]
    perms = {tuple(small.draw_visit(0.5, seed=s, visit=k) for k in range(3)) for s in range(20)}
    assert len(perms) > 1  # other seeds, other orders
    assert {small.draw_visit(0.9, seed=s, visit=0) for s in range(10)} == {5}


def test_shared_draw_executor_counts_visits_from_the_folder(small, tmp_path):
    """A 5-point grid visits table alpha 0.5 twice (0.5 and 0.75): visits 0 and 1."""
    cfg = _config(tmp_path)
    run_sweep(tmp_path / "g", cfg, executor=ReplayExecutor(small, seed=3, shared=True), out=None)
    got = [read_result(tmp_path / "g" / "trials" / f"{k:04d}").extra["replay"] for k in range(5)]
    assert [(r["alpha"], r["visit"], r["draws"]) for r in got] == [
        (0.0, 0, "shared"),
        (0.25, 0, "shared"),
        (0.5, 0, "shared"),
        (0.5, 1, "shared"),
        (1.0, 0, "shared"),
    ]
    seeds = [small.rows[small.draw_visit(0.5, 3, k)].seed for k in (0, 1)]
    assert [got[2]["seed"], got[3]["seed"]] == seeds
