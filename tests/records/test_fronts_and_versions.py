"""Result versions (v1 still loads, v2 fields), front records, the non-dominated filter, warm-start refs.

The non-dominated filter is checked against hand-made fronts and pymoo's
non-dominated sorting on random ones.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from records import (
    FrontPoint,
    FrontRecord,
    Lineage,
    ParentRef,
    PolicyFront,
    RecordError,
    TrialRequest,
    TrialResult,
    non_dominated,
    read_front,
    read_request,
    read_result,
    union_front,
    write_front,
    write_result,
)

ROOT = Path(__file__).resolve().parents[2]
#: The v1 result records of the paper run on the sampled-power twin (2026-12-13), kept as
#: the fixture of what a v1 reader must still load.
PAPER = Path(__file__).resolve().parent / "data" / "v1_paper_run"
SHA = "ab" * 32


def _obj(e: float, p: float) -> dict:
    return {"tracking_error_deg": e, "power_w": p}


def _front(label: str, pairs: list[tuple[float, float, float]], steps: int) -> PolicyFront:
    return PolicyFront(
        label=label,
        policy=f"checkpoints/{steps:010d}/policy.zip" if label != "final" else "policy.zip",
        policy_sha256=SHA,
        timesteps=steps,
        points=[
            FrontPoint(alpha=a, objectives=_obj(e, p), trace=f"fronts/{label}/a{a:g}.csv")
            for a, e, p in pairs
        ],
    )


# -- versions ----------------------------------------------------------------------------------
def test_every_committed_v1_record_still_loads():
    files = sorted(PAPER.glob("*/*/result.json"))
    assert len(files) >= 22
    for f in files:
        r = read_result(f)
        assert r.schema_ == "aero2-trial-result/1" and r.front is None and r.parent is None
        assert r.union_front == [] and r.policy_sha256 is None


def test_a_v1_record_rewritten_stays_v1_and_equal(tmp_path):
    src = sorted(PAPER.glob("grid/*/result.json"))[0]
    shutil.copy(src, tmp_path / "result.json")
    r = read_result(tmp_path)
    write_result(tmp_path, r.model_copy(update={"extra": {**r.extra, "note": 1}}))
    back = json.loads((tmp_path / "result.json").read_text())
    assert back["schema"] == "aero2-trial-result/1"
    assert {k: v for k, v in back.items() if k != "extra"} == {
        k: v for k, v in json.loads(src.read_text()).items() if k != "extra"
    }


def test_v1_records_cannot_carry_v2_fields(tmp_path):
    raw = json.loads(sorted(PAPER.glob("grid/*/result.json"))[0].read_text())
    raw["policy_sha256"] = SHA
    (tmp_path / "result.json").write_text(json.dumps(raw))
    with pytest.raises(RecordError, match="aero2-trial-result/2"):
        read_result(tmp_path)


def test_unknown_result_version_is_refused(tmp_path):
    raw = json.loads(sorted(PAPER.glob("grid/*/result.json"))[0].read_text())
    raw["schema"] = "aero2-trial-result/9"
    (tmp_path / "result.json").write_text(json.dumps(raw))
    with pytest.raises(RecordError) as exc:
        read_result(tmp_path)
    assert exc.value.field == "schema"


def test_a_v2_conditioned_result_round_trips(tmp_path):
    final = _front("final", [(0.0, 3.1, 12.0), (0.5, 4.5, 3.0), (1.0, 20.0, 0.0)], 1000)
    ckpt = _front("0000000500", [(0.0, 2.9, 14.0), (0.5, 5.0, 3.5), (1.0, 20.0, 0.0)], 500)
    res = TrialResult(
        trial_id="c",
        status="completed",
        alpha=0.0,
        seed=1,
        objectives=_obj(3.1, 12.0),
        policy_sha256=SHA,
        total_training_steps=1000,
        conditioning={"alpha_low": 0.0},
        front=final,
        checkpoint_fronts=[ckpt],
        union_front=union_front([ckpt, final]),
    )
    write_result(tmp_path, res)
    back = read_result(tmp_path)
    assert back == res and back.schema_ == "aero2-trial-result/3"
    # the union: (2.9, 14) and (3.1, 12) trade off; (5.0, 3.5) is dominated by (4.5, 3.0);
    # the two (20, 0) points are equal: the first (the checkpoint's) is kept
    assert [(p.label, p.alpha) for p in back.union_front] == [
        ("0000000500", 0.0),
        ("final", 0.0),
        ("final", 0.5),
        ("0000000500", 1.0),
    ]
    assert back.union_front[0].policy == "checkpoints/0000000500/policy.zip"


# -- the non-dominated filter ------------------------------------------------------------------
def test_non_dominated_on_hand_made_fronts():
    assert non_dominated([(1, 5), (2, 4), (3, 3)]) == [0, 1, 2]
    assert non_dominated([(3, 3), (1, 5), (2, 6)]) == [1, 0]  # (2, 6) dominated by (1, 5)
    assert non_dominated([(1, 1), (1, 2), (2, 1)]) == [0]  # weak domination removes too
    assert non_dominated([(2, 2), (2, 2)]) == [0]
    assert non_dominated([]) == []


@pytest.mark.parametrize("m", [2, 3])
@pytest.mark.parametrize("seed", range(5))
def test_non_dominated_matches_pymoo(seed, m):
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 1, (60, m))
    pts[::7] = np.round(pts[::7], 1)  # some ties in one objective
    ours = sorted(non_dominated([tuple(p) for p in pts]))
    theirs = sorted(NonDominatedSorting().do(pts, only_non_dominated_front=True).tolist())
    assert ours == theirs


# -- front records -----------------------------------------------------------------------------
def test_front_record_round_trip_and_errors(tmp_path):
    rec = FrontRecord(
        trial_id="c",
        label="dense",
        front=_front("dense", [(0.0, 3.0, 12.0), (0.01, 3.05, 11.0)], 1000),
        env_config={"reference": "validation"},
        evaluated_at="2026-01-01T00:00:00+00:00",
    )
    path = write_front(tmp_path, rec)
    assert path.name == "front.dense.json"
    assert read_front(path) == rec
    raw = json.loads(path.read_text())
    assert raw["schema"] == "aero2-front/1"
    raw["front"]["points"][0]["alpha"] = 1.5
    path.write_text(json.dumps(raw))
    with pytest.raises(RecordError) as exc:
        read_front(path)
    assert exc.value.field == "front.points.0.alpha"
    with pytest.raises(ValueError, match="names files"):
        FrontRecord(trial_id="c", label="../x", front=rec.front)


# -- warm-start references ---------------------------------------------------------------------
def test_parent_ref_in_a_request(tmp_path):
    req = TrialRequest(
        trial_id="w",
        alpha=0.3,
        seed=0,
        parent={"trial": "../0003", "policy_sha256": SHA.upper()},
    )
    assert req.parent == ParentRef(trial="../0003", policy_sha256=SHA, policy="policy.safetensors")
    from records import write_request

    write_request(tmp_path, req)
    assert read_request(tmp_path) == req
    assert json.loads((tmp_path / "request.json").read_text())["schema"] == "aero2-trial-request/1"
    with pytest.raises(ValueError, match="sha256"):
        ParentRef(trial="x", policy_sha256="123")


def test_lineage_nests():
    root = Lineage(
        trial="/a",
        trial_id="a",
        policy="policy.zip",
        policy_sha256=SHA,
        alpha=0.0,
        seed=0,
        conditioned=True,
        training_steps=100,
        total_training_steps=100,
    )
    child = Lineage(
        **{**root.model_dump(exclude={"parent"}), "trial_id": "b", "total_training_steps": 150},
        parent=root,
    )
    assert (
        TrialResult.model_validate(
            {
                "trial_id": "c",
                "status": "failed",
                "alpha": 0.1,
                "seed": 0,
                "error": {"type": "X", "message": "y"},
                "parent": child.model_dump(),
            }
        ).parent.parent
        == root
    )


# -- v3: test objectives, the plant, evaluation steps, the selected policy ---------------


def _set(name, pairs):
    from records import set_objectives

    return set_objectives(name, "b" * 64, pairs, 800 * len(pairs))


def test_a_v3_result_carries_test_objectives_and_round_trips(tmp_path):
    from records import ScoredOn

    res = TrialResult(
        trial_id="t",
        status="completed",
        alpha=0.3,
        seed=0,
        objectives=_obj(4.0, 3.0),
        test=_set("test-v1", [(3.0, 2.0), (5.0, 4.0)]),
        scored_on=ScoredOn(fmu_sha256=SHA, variable_map_sha256=SHA, power_definition="step_mean"),
        evaluation_steps=800 + 1600,
    )
    write_result(tmp_path, res)
    back = read_result(tmp_path)
    assert back == res and back.test.as_tuple() == (4.0, 3.0)  # means of the episodes
    assert [e.episode for e in back.test.episodes] == [0, 1]


def test_a_v2_record_cannot_carry_v3_fields_and_keeps_its_own_on_rewrite(tmp_path):
    raw = {
        "schema": "aero2-trial-result/2",
        "trial_id": "t",
        "status": "completed",
        "alpha": 0.3,
        "seed": 0,
        "objectives": {"tracking_error_deg": 4.0, "power_w": 3.0},
    }
    (tmp_path / "result.json").write_text(json.dumps(raw))
    r = read_result(tmp_path)
    write_result(tmp_path, r)
    assert "test" not in json.loads((tmp_path / "result.json").read_text())
    raw["evaluation_steps"] = 800
    (tmp_path / "result.json").write_text(json.dumps(raw))
    with pytest.raises(RecordError, match="aero2-trial-result/3"):
        read_result(tmp_path)


def test_test_objectives_must_come_from_the_test_set():
    with pytest.raises(ValueError, match="not 'validation-v1'"):
        TrialResult(
            trial_id="t",
            status="completed",
            alpha=0.3,
            seed=0,
            objectives=_obj(4.0, 3.0),
            test=_set("validation-v1", [(4.0, 3.0)]),
        )
