"""Re-seeded trials (``reseed = N``, mobo.strategies.reseed): the last N trials of a budget train
the front's most valuable weights again, with new training seeds."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pytest
from mobo_helpers import FAKE_TRIAL

from mobo.cli import main
from mobo.config import StudyConfig, StudyConfigError
from mobo.metrics import exclusive_contributions
from mobo.policies import status_line
from mobo.repeat import run_repeat
from mobo.replay import ReplayTable
from mobo.strategies import (
    STRATEGIES,
    GuardedStrategy,
    ReseedStrategy,
    Strategy,
    Suggestion,
    make_strategy,
)
from mobo.strategies.reseed import RESEED_VISITS
from mobo.study import Study

TWO = ("tracking_error_deg", "power_w")
THREE = ("tracking_error_deg", "power_w", "voltage_tv_v_per_s")


@dataclass(frozen=True)
class Rec:
    """What the re-seeding reads of a trial record."""

    trial_id: str
    alpha: float
    objectives: tuple[float, ...] | None
    feasible: bool | None = True
    seed: int = 0
    request: SimpleNamespace = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "request", SimpleNamespace(seed=self.seed))

    @property
    def weights(self) -> tuple[float, ...]:
        return (1.0 - self.alpha, self.alpha)


class Scripted(Strategy):
    """Returns ``n`` fill suggestions at alpha 0.25 (and records what it was asked)."""

    name = "scripted"

    def __init__(self):
        self.asked = []

    def suggest(self, records, n):
        self.asked.append((len(records), n))
        return [Suggestion(0.25, "fill") for _ in range(n)]


def _config(**kw):
    # ideal (0, 0), nadir (10, 10): a normalized objective is f / 10, the reference point 1.1
    base = dict(
        objectives=TWO, budget=6, reseed=2, ideal_point=(0.0, 0.0), nadir_point=(10.0, 10.0)
    )
    return StudyConfig(**{**base, **kw})


# A = (0.1, 0.9), B = (0.5, 0.5), C = (0.9, 0.1) normalized; D is dominated by B. By hand
# against (1.1, 1.1): B alone adds (0.9 - 0.5) x (0.9 - 0.5) = 0.16, A (0.5 - 0.1) x (1.1 - 0.9)
# = 0.08, C (1.1 - 0.9) x (0.5 - 0.1) = 0.08; D (0.95, 0.95) adds nothing, with or without B.
RECS = [
    Rec("0000", 0.0, (1.0, 9.0)),
    Rec("0001", 0.5, (5.0, 5.0)),
    Rec("0002", 1.0, (9.0, 1.0)),
    Rec("0003", 0.7, (9.5, 9.5)),
]


def test_exclusive_contributions_by_hand():
    pts = np.array([[0.1, 0.9], [0.5, 0.5], [0.9, 0.1], [0.6, 0.6], [1.2, 0.0]])
    # (0.6, 0.6) is dominated but covers 0.3 x 0.3 of what (0.5, 0.5) adds (0.16) without it;
    # the last point is outside the reference box: it adds nothing
    assert exclusive_contributions(pts, (1.1, 1.1)) == pytest.approx([0.08, 0.07, 0.08, 0, 0])
    # 3-D: boxes of (0, 1, 1) and (1, 0, 1) up to (2, 2, 2) are 2 x 1 x 1 each and share 1 x 1 x 1
    three = np.array([[0.0, 1.0, 1.0], [1.0, 0.0, 1.0]])
    assert exclusive_contributions(three, (2.0, 2.0, 2.0)) == pytest.approx([1.0, 1.0])


def _fresh(seed, k):
    """By hand: numpy's SeedSequence of (seed, k), its first 32-bit word, into [2^20, 2^31)."""
    word = int(np.random.SeedSequence([seed, k]).generate_state(1, dtype=np.uint32)[0])
    return 2**20 + word % (2**31 - 2**20)


def test_the_last_trials_retrain_the_largest_contributions_with_new_seeds():
    inner = Scripted()
    s = ReseedStrategy(inner, _config())
    # trials 4 and 5 of 6 re-seed: B first (0.16), then A (0.08; ties with C, A is earlier);
    # a weight is re-seeded once per batch
    out = s.suggest(RECS, 2)
    assert [(x.alpha, x.generator, x.request) for x in out] == [
        (0.5, "reseed", {"seed": _fresh(0, 4)}),
        (0.0, "reseed", {"seed": _fresh(0, 5)}),
    ]
    assert out[0].extra["reseed"] == {"of": "0001", "contribution": pytest.approx(0.16)}
    assert inner.asked == []


def test_trials_before_the_last_ones_are_the_strategy_own():
    inner = Scripted()
    s = ReseedStrategy(inner, _config(budget=7))
    out = s.suggest(RECS, 3)  # trial 4 is the strategy's, trials 5 and 6 re-seed
    assert [x.generator for x in out] == ["fill", "reseed", "reseed"]
    assert inner.asked == [(4, 1)]


def test_seeds_are_new_to_the_weights_and_visits_are_bounded():
    cfg = _config(budget=9, reseed=5)
    # B re-seeded, still running, with the seed trial 5 would draw: trial 5 draws trial 6's
    recs = RECS + [Rec("0004", 0.5, None, None, seed=_fresh(0, 5))]
    (first,) = ReseedStrategy(Scripted(), cfg).suggest(recs, 1)
    assert (first.alpha, first.request) == (0.5, {"seed": _fresh(0, 6)})
    recs.append(Rec("0005", 0.5, None, None, seed=_fresh(0, 6)))
    # B has had RESEED_VISITS trainings: the next largest, A, is re-seeded
    assert RESEED_VISITS == 3
    (nxt,) = ReseedStrategy(Scripted(), cfg).suggest(recs, 1)
    assert (nxt.alpha, nxt.request) == (0.0, {"seed": _fresh(0, 6)})
    # from the study's seed, with a seed per trial too: no study of another seed trains it
    (own,) = ReseedStrategy(Scripted(), _config(seed_per_trial=True, seed=10)).suggest(RECS, 1)
    assert own.request == {"seed": _fresh(10, 4)} and own.request["seed"] >= 2**20


def test_infeasible_and_dominated_trials_are_not_reseeded():
    recs = [Rec("0000", 0.5, (5.0, 5.0), feasible=False), Rec("0001", 0.7, (6.0, 6.0))]
    recs += [Rec("0002", 0.9, (7.0, 7.0))]  # dominated by 0001, the one feasible front point
    inner = Scripted()
    out = ReseedStrategy(inner, _config(budget=5)).suggest(recs, 2)
    assert [(x.alpha, x.generator) for x in out] == [(0.7, "reseed"), (0.25, "fill")]
    assert inner.asked == [(3, 1)]  # nothing left to re-seed: the strategy chooses


def test_three_objective_suggestions_carry_the_weights():
    cfg = StudyConfig(
        strategy="extremes",
        objectives=THREE,
        budget=3,
        reseed=1,
        ideal_point=(0, 0, 0),
        nadir_point=(1, 1, 1),
    )

    @dataclass(frozen=True)
    class Rec3:
        trial_id: str
        weights: tuple[float, ...]
        objectives: tuple[float, ...]
        feasible: bool = True
        request: SimpleNamespace = field(default_factory=lambda: SimpleNamespace(seed=0))

    recs = [Rec3("0000", (0.2, 0.5, 0.3), (0.5, 0.5, 0.5)), Rec3("0001", (1, 0, 0), (2, 2, 2))]
    (s,) = ReseedStrategy(Scripted(), cfg).suggest(recs, 1)
    assert (s.weights, s.alpha, s.generator, s.request) == (
        (0.2, 0.5, 0.3),
        0.5,
        "reseed",
        {"seed": _fresh(0, 2)},
    )


def test_config_validation_identity_and_wrapping():
    for bad, match in (
        ({"reseed": -1}, "must be an integer >= 0"),
        ({"reseed": 6}, "leave none of the budget of 6"),
        ({"reseed": 2, "budget_steps": 10_000}, "budget_steps"),
        ({"reseed": 2, "warm_start": "nearest"}, "warm_start"),
    ):
        with pytest.raises(StudyConfigError, match=match):
            StudyConfig(strategy="extremes", budget=6, **bad)
    assert StudyConfig(strategy="extremes", budget=6, reseed=2).identity()["reseed"] == 2
    assert (
        "reseed" not in StudyConfig(strategy="extremes", budget=6).identity()
    )  # old studies resume
    assert "reseed" not in StudyConfig(strategy="grid", budget=6, reseed=2).identity()
    users = {n for n, info in STRATEGIES.items() if "reseed" in info.fields}
    assert users == {"mobo", "mobo-extremes", "extremes", "ols"}
    s = make_strategy(
        StudyConfig(
            strategy="extremes",
            budget=6,
            reseed=2,
            feasibility_guard="monotone",
            constraints=("current_peak_a <= 1.8",),
        ),
        (22.0, 105.6),
    )
    assert isinstance(s, ReseedStrategy) and isinstance(s.inner, GuardedStrategy)
    assert s.name == "extremes"
    assert not isinstance(
        make_strategy(StudyConfig(strategy="grid", budget=6, reseed=2), (22.0, 105.6)),
        ReseedStrategy,
    )


@pytest.fixture(scope="module")
def table2(tmp_path_factory):
    """``python -m mobo dense`` of the fake trial over three objectives: 15 points x 2 seeds."""
    tmp = tmp_path_factory.mktemp("dense2")
    fmu = tmp / "dummy.fmu"
    fmu.write_bytes(b"x")
    cfg = tmp / "k.toml"
    cfg.write_text(
        f'trial_command = ["{sys.executable}", "{FAKE_TRIAL}", "{{trial_dir}}"]\n'
        f'fmu = "{fmu}"\n'
        'objectives = ["tracking_error_deg", "power_w", "voltage_tv_v_per_s"]\n'
        "reference_point = [22.0, 105.6, 528.0]\n"
    )
    args = ["dense", "--config", str(cfg), "--alphas", "5", "--seeds", "2"]
    assert main([*args, "--study", str(tmp / "d"), "--quiet"]) == 0
    return ReplayTable.load(tmp / "d" / "replay_table.json")


def test_replayed_reseeds_draw_another_training_of_the_same_weights(tmp_path, table2):
    fmu = tmp_path / "dummy.fmu"
    fmu.write_bytes(b"x")
    config = StudyConfig(
        trial_command=(sys.executable, str(FAKE_TRIAL), "{trial_dir}"),
        fmu=str(fmu),
        objectives=THREE,
        reference_point=(22.0, 105.6, 528.0),
        budget=9,
        reseed=2,
        min_spacing=0.1,
        grid_points=5,
    )
    res = run_repeat(tmp_path / "r", config, 2, strategies=("grid", "extremes"), replay=table2)
    second = 0
    for seed in (0, 1):
        recs = Study.load(tmp_path / "r" / f"extremes-s{seed}").records()
        assert len(recs) == 9 and [r.generator for r in recs[-2:]] == ["reseed", "reseed"]
        for r in recs[-2:]:
            of = next(x for x in recs if x.trial_id == r.suggestion["reseed"]["of"])
            assert of.feasible and of.weights == pytest.approx(r.weights)
            earlier = recs[: r.number]
            same = [x for x in earlier if x.weights == pytest.approx(r.weights)]
            assert r.request.seed not in {x.request.seed for x in same}
            # the replay draws the table point's next training: with 2 seeds a point's second
            # visit gets the other one
            point = table2.nearest(r.weights)
            visits = [x for x in earlier if table2.nearest(x.weights) == point]
            replay = r.result.extra["replay"]
            assert replay["visit"] == len(visits) >= 1
            assert f"re-seeds {of.trial_id} (seed {r.request.seed})" in status_line(r)
            if len(visits) == 1:
                assert replay["seed"] != visits[0].result.extra["replay"]["seed"]
                second += 1
    assert second > 0
    assert "| extremes |" in res.report.read_text()
