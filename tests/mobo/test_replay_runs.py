"""Replay tables of conditioned runs: a replayed conditioned sweep is one of the table's runs.

The stored runs are real sweeps of the fake trial (``tests/mobo/fake_trial.py``):
a conditioned trial with ``eval_alphas = "0:1:0.5"`` and a checkpoint has the
union front (2.5, 63.5), (6.5, 18.5) (final policy) and (18, 3) (checkpoint),
and the one-alpha trial at alpha 0 gives (2, 63). Run ``a`` spins: every
rollout of its conditioned trial is 30 deg worse in tracking error.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from mobo.cli import main
from mobo.repeat import run_repeat
from mobo.replay import ReplayExecutor, ReplayTable, ReplayTableError
from mobo.study import Study
from mobo.sweep import run_sweep
from records import Objectives, read_result

COND = {"eval_alphas": "0:1:0.5", "checkpoint_every": 500}
UNION = [(2.5, 63.5), (6.5, 18.5), (18.0, 3.0)]
REF = (22.0, 105.6)


def conditioned(fake_config, budget=2, spin=False, **fields):
    base = fake_config("grid", budget=budget, **({"spin_ids": ["0000"]} if spin else {}))
    return base.replace(
        strategy="conditioned",
        conditioning=COND,
        finetune_timesteps=100,
        train={**base.train, "total_timesteps": 1000},
        **fields,
    )


@pytest.fixture
def runs(fake_config, tmp_path) -> ReplayTable:
    """Two real (fake) conditioned sweeps of 2 trials: ``a`` spins, ``b`` tracks."""
    for name, spin in (("a", True), ("b", False)):
        assert (
            run_sweep(tmp_path / name, conditioned(fake_config, spin=spin), out=None).completed == 2
        )
    return ReplayTable.from_studies([tmp_path / "a", tmp_path / "b"])


def _replay(cfg, table, study: Path, seed: int):
    summary = run_sweep(
        study, cfg.replace(seed=seed), executor=ReplayExecutor(table, seed, shared=True), out=None
    )
    return summary, [read_result(d) for d in sorted((study / "trials").iterdir())]


def test_a_replayed_conditioned_sweep_is_one_of_the_tables_runs_trial_for_trial(
    runs, fake_config, tmp_path
):
    cfg = conditioned(fake_config)
    stored = {s: Study.load(tmp_path / s).records() for s in ("a", "b")}
    drawn = set()
    for seed in range(8):
        summary, (r0, r1) = _replay(cfg, runs, tmp_path / f"replay-s{seed}", seed)
        run = r0.extra["replay"]["study"]
        drawn.add(run)
        assert r1.extra["replay"]["study"] == run  # the fine-tune of the same run
        src0, src1 = (rec.result for rec in stored[run])
        assert r0.union_front == src0.union_front and r0.front == src0.front
        assert r0.checkpoint_fronts == src0.checkpoint_fronts
        assert r0.conditioning == src0.conditioning and r0.policy_sha256 == src0.policy_sha256
        assert (r0.trial_id, r0.seed, r0.artifacts) == ("0000", seed, {})
        assert r1.objectives == src1.objectives == Objectives(tracking_error_deg=2.0, power_w=63.0)
        # the lineage points to the replayed parent, with the stored parent's policy
        assert r1.parent.trial == str((tmp_path / f"replay-s{seed}" / "trials" / "0000").resolve())
        assert r1.parent.policy_sha256 == src1.parent.policy_sha256
        spin = 30.0 if run == "a" else 0.0
        assert r0.objectives.tracking_error_deg == 2.5 + spin
        # a: the union is outside the reference box (error > 22), only (2, 63) counts:
        # 20 x 42.6; b: (2, 63), (6.5, 18.5), (18, 3): 20 x 42.6 + 15.5 x 44.5 + 4 x 15.5
        assert summary.hypervolume == pytest.approx(852.0 if spin else 1603.75)
    assert drawn == {"a", "b"}


def test_a_restart_replays_the_next_run_and_the_fine_tune_comes_from_the_one_that_tracks(
    runs, fake_config, tmp_path
):
    """Drawn ``a`` first (no rollout below 10 deg): the restart is the other run, ``b``, and
    the fine-tune is ``b``'s, from ``b``'s policy; drawn ``b`` first: no restart."""
    cfg = conditioned(fake_config, budget=3, restarts=1, finetunes=1)
    seen = set()
    for seed in range(8):
        _, recs = _replay(cfg, runs, tmp_path / f"r{seed}", seed)
        studies = [r.extra["replay"]["study"] for r in recs]
        seen.add(studies[0])
        assert studies == (["a", "b", "b"] if studies[0] == "a" else ["b", "b"])
        assert [r.extra["replay"]["trial_id"] for r in recs][-1] == "0001"
        if studies[0] == "a":
            assert recs[2].parent.trial.endswith("0001")  # the restart's policy
    assert seen == {"a", "b"}


def test_a_fine_tune_the_runs_never_trained_is_refused_naming_what_they_hold(
    runs, fake_config, tmp_path
):
    """Budget 3 asks a second fine-tune (alpha 1, from the checkpoint: the union point there)
    that the stored runs of budget 2 do not have."""
    with pytest.raises(
        ReplayTableError,
        match=r"checkpoints/0000000500/policy.zip at weights \[0.0, 1.0, 0.0\] for 100 steps, "
        "which that run never trained",
    ):
        _replay(conditioned(fake_config, budget=3), runs, tmp_path / "more", 0)
    # the trials before it are kept
    assert read_result(tmp_path / "more" / "trials" / "0001").status == "completed"


def test_a_conditioned_request_with_other_conditioning_is_refused(runs, fake_config, tmp_path):
    cfg = conditioned(fake_config).replace(conditioning={**COND, "eval_alphas": "0:1:0.25"})
    with pytest.raises(ReplayTableError, match="no conditioned training with the conditioning"):
        _replay(cfg, runs, tmp_path / "other", 0)


def test_one_alpha_trials_never_get_a_runs_row(fake_config, tmp_path):
    """A table of a 3-point grid and a conditioned run: the grid's replay draws the grid's rows
    only (the run's fine-tune at alpha 0 is no cold training); a table of runs alone refuses."""
    base = fake_config("grid", budget=3)
    grid = base.replace(train={**base.train, "total_timesteps": 1000})
    run_sweep(tmp_path / "grid", grid, out=None)
    run_sweep(tmp_path / "run", conditioned(fake_config), out=None)
    mixed = ReplayTable.from_studies([tmp_path / "grid", tmp_path / "run"])
    assert mixed.describe_points() == "3 alpha values and 1 conditioned training and 1 fine-tune"
    for seed in range(4):
        _, recs = _replay(grid, mixed, tmp_path / f"g{seed}", seed)
        assert {r.extra["replay"]["study"] for r in recs} == {"grid"}
        assert [r.objectives.as_tuple() for r in recs] == [(2.0, 63.0), (6.0, 18.0), (18.0, 3.0)]
    alone = ReplayTable.from_studies([tmp_path / "run"])
    with pytest.raises(ReplayTableError, match="conditioned runs only"):
        _replay(grid, alone, tmp_path / "none", 0)


def test_runs_in_a_table_need_distinct_study_names(runs):
    with pytest.raises(ReplayTableError, match="distinct names"):
        ReplayTable(runs.rows, ("a",) * len(runs.rows), runs.reference_point, weights=runs.weights)


def test_a_gzip_table_round_trips_byte_for_byte_and_a_bad_one_names_the_file(runs, tmp_path):
    path = runs.save(tmp_path / "t.json.gz")
    raw = path.read_bytes()
    assert raw[:2] == b"\x1f\x8b"  # gzip's magic number
    assert json.loads(gzip.decompress(raw))["schema"] == "aero2-replay-table/1"
    back = ReplayTable.load(path)
    assert back.sha256 == runs.sha256 and back.rows == runs.rows
    back.save(tmp_path / "again.json.gz")
    assert (tmp_path / "again.json.gz").read_bytes() == raw  # no time stamp in the header
    bad = tmp_path / "bad.json.gz"
    bad.write_text("{}")
    with pytest.raises(ReplayTableError, match=r"bad.json.gz: not gzip-compressed"):
        ReplayTable.load(bad)


def test_repeat_replays_the_conditioned_strategy_from_the_cli_built_table(
    fake_config, tmp_path, capsys
):
    """``repeat`` checks that the table's runs trained as the config asks (so both track)."""
    for name in ("a", "b"):
        run_sweep(tmp_path / name, conditioned(fake_config), out=None)
    out = tmp_path / "runs.json.gz"
    assert main(["table", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(out)]) == 0
    assert "4 records, 2 conditioned trainings and 2 fine-tunes" in capsys.readouterr().out
    res = run_repeat(
        tmp_path / "bench",
        conditioned(fake_config),
        6,
        strategies=("conditioned",),
        replay=ReplayTable.load(out),
        early=1,
    )
    assert len(res.runs) == 6 and {r.trials for r in res.runs} == {2}
    assert [r.hypervolume for r in res.runs] == pytest.approx([1603.75] * 6)
    assert {r.env_steps for r in res.runs} == {1100}
    assert (
        "each replayed conditioned sweep is one of the table's real runs" in res.report.read_text()
    )
