"""Choosing a controller for a requirement (``python -m mobo select``) on hand-made records.

Every expected choice is worked out by hand from the test objectives written here; the
validation objectives are set to other values so that a selection reading them would fail.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from mobo_helpers import make_study

from mobo.select import (
    NothingMeets,
    Requirement,
    SelectError,
    candidates,
    choose,
    read_selection,
    select,
)
from records import (
    BaselineFront,
    BaselinePoint,
    FrontPoint,
    Objectives,
    PolicyFront,
    ScoredOn,
    read_result,
    set_objectives,
    write_baseline,
    write_result,
)

ROOT = Path(__file__).resolve().parents[2]
SHA = "ab" * 32
PLANT = ScoredOn(fmu_sha256=SHA, variable_map_sha256=SHA, power_definition="step_mean")


def _test(e: float, p: float):
    return set_objectives("test-v1", "c" * 64, [(e, p), (e, p)], 1600)


def _study(path: Path, tests, conditioned=None):
    """A grid study whose trial k has test objectives ``tests[k]`` (validation: reversed);
    ``conditioned`` = ``{k: [(alpha, e, p), ...]}`` gives trial k a test front instead."""
    vals = list(reversed(tests))
    alphas = [round(k / max(1, len(tests) - 1), 3) for k in range(len(tests))]
    study = make_study(path, "grid", [(a, "grid", v) for a, v in zip(alphas, vals, strict=True)])
    for k, rec in enumerate(study.records()):
        res = read_result(rec.path)
        update = {"test": _test(*tests[k]), "scored_on": PLANT}
        if conditioned and k in conditioned:
            pts = [
                FrontPoint(
                    alpha=a,
                    objectives=Objectives(tracking_error_deg=50.0, power_w=50.0),
                    trace=f"fronts/final/a{a}.csv",
                    test=_test(e, p),
                )
                for a, e, p in conditioned[k]
            ]
            update["test_front"] = PolicyFront(
                label="0000001000",
                policy="checkpoints/0000001000/policy.safetensors",
                policy_sha256="d" * 64,
                timesteps=1000,
                points=pts,
            )
            update["selected_policy"] = "0000001000"
        write_result(rec.path, res.model_copy(update=update))
    return study.path


def _baseline(path: Path, pairs, fmu=SHA, name="pid-ff"):
    points = [
        BaselinePoint(
            label=f"kp {k}",
            params={"controller": "pid_ff", "kp": float(k), "ki": 0.0, "kd": 1.0,
                    "integral_band": 0.1},
            test=set_objectives("test-v1", "c" * 64, [(e, p)], 800),
        )
        for k, (e, p) in enumerate(pairs)
    ]  # fmt: skip
    rec = BaselineFront(
        name=name,
        kind="pid",
        title=name,
        causal=True,
        scored_on=PLANT.model_copy(update={"fmu_sha256": fmu}),
        points=points,
        test_env_steps=800 * len(pairs),
        seconds=1.0,
    )
    return write_baseline(path / f"{name}.json", rec)


@pytest.fixture
def sources(tmp_path):
    # trials: (4, 1), (2, 3), (1, 6); the PID: (3, 1.5), (1.5, 4)
    study = _study(tmp_path / "grid", [(4.0, 1.0), (2.0, 3.0), (1.0, 6.0)])
    pid = _baseline(tmp_path, [(3.0, 1.5), (1.5, 4.0)])
    return [study, pid]


def test_a_power_bound_gives_the_least_error_under_it(sources):
    choice, record = select(sources, Requirement(max_power_w=3.5))
    assert choice.chosen.label == "trial 0001 (alpha 0.5)"  # 2 deg at 3 W; the PID's 3 deg
    assert (choice.meeting, choice.considered) == (3, 5)
    c = record["chosen"]
    assert c["test_objectives"]["tracking_error_deg"] == 2.0 and c["trial_id"] == "0001"
    assert c["load"]["type"] == "policy"
    assert Path(c["load"]["trial_dir"]).name == "0001" and c["load"]["policy"]
    # with 4 W allowed the PID's (1.5, 4) wins
    choice, record = select(sources, Requirement(max_power_w=4.0))
    assert choice.chosen.label == "pid-ff: kp 1" and record["chosen"]["kind"] == "baseline"
    load = record["chosen"]["load"]
    assert (load["kind"], load["controller"], load["point"]) == ("pid", "pid_ff", 1)
    assert load["gains"] == {"kp": 1.0, "ki": 0.0, "kd": 1.0, "integral_band": 0.1}


def test_an_error_bound_gives_the_least_power_under_it(sources):
    choice, _ = select(sources, Requirement(max_error_deg=3.0))
    assert choice.chosen.label == "pid-ff: kp 0"  # (3, 1.5): the trials under 3 deg draw 3 W+
    choice, _ = select(sources, Requirement(max_error_deg=2.9))
    assert choice.chosen.label == "trial 0001 (alpha 0.5)"


def test_both_bounds_give_the_least_error_meeting_both(sources):
    choice, _ = select(sources, Requirement(max_power_w=5.0, max_error_deg=3.5))
    assert choice.chosen.label == "pid-ff: kp 1"  # (1.5, 4); (1, 6) draws too much


@pytest.mark.parametrize(
    "weight, label",
    [
        (0.0, "trial 0002 (alpha 1)"),  # the least error, 1 deg
        (1.0, "trial 0000 (alpha 0)"),  # the least power, 1 W
        # w = 0.5: e/180 + p/192: (4, 1) 0.02743, (2, 3) 0.02674, (1, 6) 0.03681,
        # (3, 1.5) 0.02448, (1.5, 4) 0.02917
        (0.5, "pid-ff: kp 0"),
    ],
)
def test_a_weight_minimizes_the_reward_scaled_sum(sources, weight, label):
    choice, record = select(sources, Requirement(weight=weight))
    assert choice.chosen.label == label
    e, p = choice.chosen.error_deg, choice.chosen.power_w
    assert record["chosen"]["weighted_score"] == pytest.approx(
        (1 - weight) * e / 90.0 + weight * p / 96.0
    )


def test_ties_go_to_the_lower_other_objective_then_to_the_first_read(tmp_path):
    study = _study(tmp_path / "s", [(2.0, 3.0), (2.0, 2.5), (2.0, 2.5)])
    choice, record = select([study], Requirement(max_power_w=3.0))
    # all three at 2 deg: the lower power (2.5 W) first, then the first read (trial 0001)
    assert choice.chosen.trial_id == "0001"
    assert [t.trial_id for t in choice.ties] == ["0002"]
    assert record["ties"] == ["trial 0002 (alpha 1)"]
    # an exact tie in the weighted score: the first read
    pid = _baseline(tmp_path, [(1.0, 2.0), (1.0, 2.0)])
    choice, _ = select([pid], Requirement(weight=0.3))
    assert choice.chosen.label == "pid-ff: kp 0" and len(choice.ties) == 1


def test_nothing_meets_names_the_closest_point_and_its_miss(sources):
    with pytest.raises(NothingMeets) as info:
        select(sources, Requirement(max_power_w=0.5))
    exc = info.value
    assert exc.closest.label == "trial 0000 (alpha 0)"  # 1 W, 0.5 W over
    assert exc.misses == {"power_w": pytest.approx(0.5)}
    assert "0.500 W (100.0 %)" in str(exc)
    # two bounds: the least sum of relative misses. (4, 1) misses 1 deg of 3.5 (0.286);
    # (3, 1.5) misses 0.5 W of 1 (0.5); (2, 3) misses 2 W (2.0)
    with pytest.raises(NothingMeets) as info:
        select(sources, Requirement(max_power_w=1.0, max_error_deg=3.5))
    assert info.value.closest.label == "trial 0000 (alpha 0)"
    assert info.value.misses == {"tracking_error_deg": pytest.approx(0.5)}


def test_a_conditioned_trial_offers_every_point_of_its_test_front(tmp_path):
    study = _study(
        tmp_path / "c",
        [(4.0, 1.0), (9.0, 9.0)],
        conditioned={1: [(0.0, 1.0, 8.0), (0.4, 2.5, 2.5), (1.0, 8.0, 0.5)]},
    )
    pts = candidates([study])
    # trial 0000's own point, then the three of trial 0001's test front (not its own test)
    assert [(c.kind, c.alpha) for c in pts] == [
        ("trial", 0.0), ("front_point", 0.0), ("front_point", 0.4), ("front_point", 1.0)
    ]  # fmt: skip
    choice, record = select([study], Requirement(max_power_w=3.0))
    assert (choice.chosen.trial_id, choice.chosen.alpha) == ("0001", 0.4)
    load = record["chosen"]["load"]
    assert load["policy"] == "checkpoints/0000001000/policy.safetensors"
    assert (load["alpha"], load["conditioned"], load["policy_label"]) == (0.4, True, "0000001000")


def test_a_trial_without_test_objectives_is_not_a_candidate(tmp_path):
    study = make_study(tmp_path / "v", "grid", [(0.0, "grid", (1.0, 1.0)), (1.0, "grid", "failed")])
    study = study.path
    with pytest.raises(SelectError, match="no point"):
        select([study], Requirement(weight=0.5))


def test_points_of_different_plants_are_refused_unless_mixed(tmp_path, sources):
    other = _baseline(tmp_path, [(0.5, 0.5)], fmu="ee" * 32, name="other")
    with pytest.raises(SelectError, match="different plants"):
        select([*sources, other], Requirement(max_power_w=1.0))
    choice, _ = select([*sources, other], Requirement(max_power_w=1.0), mix=True)
    assert choice.chosen.source == str(other)


def test_requirements_are_checked():
    with pytest.raises(SelectError, match="give a requirement"):
        Requirement()
    with pytest.raises(SelectError, match="weight"):
        Requirement(weight=1.5)
    with pytest.raises(SelectError, match="max_power_w"):
        Requirement(max_power_w=-1.0)


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "mobo", "select", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_the_command_prints_json_and_a_line_and_fails_when_nothing_meets(sources, tmp_path):
    out = tmp_path / "selection.json"
    done = _cli(*sources, "--max-power", "3.5", "--out", out)
    assert done.returncode == 0, done.stderr
    record = json.loads(done.stdout)
    assert record["chosen"]["trial_id"] == "0001"
    assert json.loads(out.read_text()) == record
    assert read_selection(out)["chosen"]["label"] == "trial 0001 (alpha 0.5)"
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "chose trial 0001" in lines[0] and "3 of 5 points" in lines[0]
    done = _cli(*sources, "--max-power", "0.5")
    assert done.returncode == 1 and done.stdout == ""
    assert "closest is trial 0000" in done.stderr and "0.500 W" in done.stderr


def test_read_selection_refuses_other_records(tmp_path, sources):
    with pytest.raises(SelectError, match="not a selection record"):
        read_selection(sources[1])
    assert choose(candidates(sources), Requirement(weight=0.0)).chosen.error_deg == 1.0


def test_the_selection_reads_records_only():
    code = (
        "import sys, mobo.select; print(sorted(m for m in ('rl', 'torch', 'baselines', "
        "'matplotlib', 'stable_baselines3', 'ax') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.stdout.strip() == "[]", out.stderr
