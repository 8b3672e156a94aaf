"""The per-alpha strategies on small hand-made fronts, the registry, resume, workers and failures."""

from __future__ import annotations

import math
import shutil

import pytest
from mobo_helpers import make_study

import mobo.sweep
from mobo.config import STRATEGY_FIELDS, StudyConfig
from mobo.errors import StudyConfigError, StudyMismatchError
from mobo.strategies import (
    STRATEGIES,
    ExtremesStrategy,
    GridStrategy,
    MoboExtremesStrategy,
    OLSStrategy,
    corner_weights,
    make_strategy,
    reward_scale,
)
from mobo.study import Study
from mobo.sweep import run_sweep

REF = (22.0, 105.6)


def recs(tmp_path, entries, name="s"):
    """Records of a hand-made study: ``(alpha, objectives | "failed" | None)``."""
    make_study(tmp_path / name, "extremes", [(a, "x", o) for a, o in entries], REF)
    return Study.load(tmp_path / name).records()


def alphas(suggestions):
    return [s.alpha for s in suggestions]


# -- extremes -----------------------------------------------------------------------------


def test_extremes_first_then_the_widest_free_stretch(tmp_path):
    s = ExtremesStrategy(0.05)
    assert [(x.alpha, x.generator) for x in s.suggest([], 2)] == [
        (0.0, "extremes"),
        (1.0, "extremes"),
    ]
    # nothing completed yet: the third is the middle of [0, 1] (farthest from 0 and 1)
    assert [(x.alpha, x.generator) for x in s.suggest([], 3)][2] == (0.5, "fill")
    only_zero = recs(tmp_path, [(0.0, (1.0, 10.0))])
    assert alphas(s.suggest(only_zero, 1)) == [1.0]


def test_extremes_bisects_the_largest_normalized_gap(tmp_path):
    """Front (1, 10) @ 0, (2, 4) @ 0.5, (10, 1) @ 1; both objectives span 9, so normalized
    (0, 1), (1/9, 3/9), (1, 0): gaps sqrt(37)/9 and sqrt(73)/9 -> bisect [0.5, 1]."""
    s = ExtremesStrategy(0.05)
    r = recs(tmp_path, [(0.0, (1.0, 10.0)), (0.5, (2.0, 4.0)), (1.0, (10.0, 1.0))])
    (x,) = s.suggest(r, 1)
    assert (x.alpha, x.generator) == (0.75, "gap")
    assert x.extra["gap"] == pytest.approx(math.sqrt(73) / 9) and x.extra["between"] == [0.5, 1.0]
    # then (4, 2) @ 0.75, normalized (3/9, 1/9): the outer gaps tie at sqrt(37)/9 -> the lower alphas
    r2 = recs(tmp_path, [(0.0, (1, 10)), (0.5, (2, 4)), (1.0, (10, 1)), (0.75, (4, 2))], "s2")
    assert alphas(s.suggest(r2, 1)) == [0.25]


def test_extremes_respects_the_minimum_spacing(tmp_path):
    """Front (1, 10) @ 0, (5, 5) @ 0.08, (6, 4.9) @ 1: the largest gap lies between alpha 0 and
    0.08, whose middle 0.04 is closer than 0.05 to both: the next gap, [0.08, 1], is bisected."""
    r = recs(tmp_path, [(0.0, (1.0, 10.0)), (0.08, (5.0, 5.0)), (1.0, (6.0, 4.9))])
    assert alphas(ExtremesStrategy(0.05).suggest(r, 1)) == [pytest.approx(0.54)]
    assert alphas(ExtremesStrategy(0.03).suggest(r, 1)) == [pytest.approx(0.04)]


def test_extremes_never_retries_a_failed_alpha_but_explores_beside_it(tmp_path):
    r = recs(tmp_path, [(0.0, (1.0, 10.0)), (1.0, (10.0, 1.0)), (0.5, "failed")])
    (x,) = ExtremesStrategy(0.05).suggest(r, 1)
    assert x.alpha == 0.25 and x.generator == "gap"  # the free points 0.25 and 0.75 tie: lower


def test_extremes_with_two_workers_splits_pending_gaps(tmp_path):
    """With alpha 0.5 pending, it is believed midway on the segment: the halves tie -> 0.25."""
    r = recs(tmp_path, [(0.0, (1.0, 10.0)), (1.0, (10.0, 1.0))])
    assert alphas(ExtremesStrategy(0.05).suggest(r, 2)) == [0.5, 0.25]
    pending = recs(tmp_path, [(0.0, (1.0, 10.0)), (1.0, (10.0, 1.0)), (0.5, None)], "p")
    assert alphas(ExtremesStrategy(0.05).suggest(pending, 1)) == [0.25]
    # everything within the spacing of pending or tried alphas: wait (no suggestion)
    crowded = [(0.0, None), (1.0, None)] + [(k / 10, None) for k in range(1, 10)]
    assert ExtremesStrategy(0.06).suggest(recs(tmp_path, crowded, "c"), 1) == []


# -- ols ----------------------------------------------------------------------------------


def test_reward_scale_is_the_envs():
    # e = err / (pi/2) -> 90 deg per unit; p = P / (2 u_max i_max) = P / (2 * 24 V * 2 A)
    assert reward_scale() == pytest.approx((90.0, 96.0))


def test_ols_corner_weight_of_two_known_lines(tmp_path):
    """(9 deg, 48 W) @ 0 and (45 deg, 0 W) @ 1 are z = (0.1, 0.5) and (0.5, 0) in reward units:
    the lines 0.1 + 0.4 a and 0.5 - 0.5 a cross at a = 0.4 / 0.9 = 4/9; the chord between the
    costs at the evaluated weights, f(0) = 0.1 and f(1) = 0, is 0.1 (1 - a), so the optimistic
    improvement bound is (0.1 + 0.4 a) - 0.1 (1 - a) = a/2 = 2/9."""
    done = [(0.0, (9.0, 48.0)), (1.0, (45.0, 0.0))]
    (c,) = corner_weights(done, (90.0, 96.0))
    assert c.alpha == pytest.approx(4 / 9) and c.improvement == pytest.approx(2 / 9)
    r = recs(tmp_path, done)
    (x,) = OLSStrategy(0.05, scale=(90.0, 96.0)).suggest(r, 1)
    assert (x.alpha, x.generator) == (pytest.approx(4 / 9), "corner")


def test_ols_orders_corners_by_their_bound_and_falls_back_to_gaps(tmp_path):
    base = [(0.0, (9.0, 48.0)), (1.0, (45.0, 0.0))]
    # a point on the envelope at the corner (0.3, 0.25): no improvement, no corner left -> gap
    flat = recs(tmp_path, [*base, (4 / 9, (27.0, 24.0))], "flat")
    assert corner_weights([(r.alpha, r.objectives) for r in flat], (90, 96)) == []
    assert OLSStrategy(0.05, (90.0, 96.0)).suggest(flat, 1)[0].generator == "gap"
    # a point below it, z = (0.2, 0.2): corners at 0.25 (bound 0.2 - 0.15625 = 0.04375) and
    # 0.6 (bound 0.2 - (0.2 - (0.6 - 4/9) / (5/9) 0.2) = 0.056): 0.6 first
    done = [*base, (4 / 9, (18.0, 19.2))]
    cs = corner_weights(done, (90.0, 96.0))
    assert [c.alpha for c in cs] == [pytest.approx(0.6), pytest.approx(0.25)]
    assert cs[0].improvement == pytest.approx((0.6 - 4 / 9) / (5 / 9) * 0.2)
    assert cs[1].improvement == pytest.approx(0.04375)
    r = recs(tmp_path, done, "below")
    assert alphas(OLSStrategy(0.05, (90.0, 96.0)).suggest(r, 2)) == [
        pytest.approx(0.6),
        pytest.approx(0.25),
    ]


def test_ols_skips_corners_near_pending_or_failed_trials(tmp_path):
    base = [(0.0, (9.0, 48.0)), (1.0, (45.0, 0.0)), (4 / 9, (18.0, 19.2))]
    r = recs(tmp_path, [*base, (0.62, None), (0.27, "failed")])
    (x,) = OLSStrategy(0.05, (90.0, 96.0)).suggest(r, 1)
    assert x.generator != "corner" and min(abs(x.alpha - a) for a in (0.62, 0.27)) >= 0.05


# -- grid-coarse ----------------------------------------------------------------------------


def test_coarse_to_fine_grid_spans_the_range_first():
    g = GridStrategy(11, order="coarse-to-fine")
    want = [0.0, 1.0, 0.5, 0.2, 0.7, 0.3, 0.8, 0.1, 0.4, 0.6, 0.9]  # widest stretch, lower middle
    assert g.alphas == pytest.approx(want)
    assert sorted(g.alphas) == pytest.approx(GridStrategy(11).alphas)
    assert alphas(g.suggest([], 3)) == pytest.approx([0.0, 1.0, 0.5])


# -- mobo-extremes -----------------------------------------------------------------------------


def test_mobo_extremes_normalizes_and_infers_its_reference_point(tmp_path):
    config = StudyConfig(strategy="mobo-extremes", budget=6, seed=3)
    s = MoboExtremesStrategy(config, REF)
    assert [(x.alpha, x.generator) for x in s.suggest([], 2)] == [
        (0.0, "extremes"),
        (1.0, "extremes"),
    ]
    r = recs(tmp_path, [(0.0, (3.0, 13.0)), (1.0, (20.0, 0.5))])
    s._scaling(r)
    client = s.build_client(r)
    df = client._experiment.lookup_data().df
    got = {(row.trial_index, row.metric_name): row["mean"] for _, row in df.iterrows()}
    # the extremes are the data's ideal and nadir: normalized to 0 and 1
    assert got == {
        (0, "tracking_error_deg_norm"): 0.0,
        (0, "power_w_norm"): 1.0,
        (1, "tracking_error_deg_norm"): 1.0,
        (1, "power_w_norm"): 0.0,
    }
    thresholds = {
        t.metric_names[0]: t.bound
        for t in client._experiment.optimization_config.objective_thresholds
    }
    assert thresholds == {"tracking_error_deg_norm": 1.1, "power_w_norm": 1.1}
    (a,) = s.suggest(r, 1)
    assert a.generator == "BoTorch" and 0.0 < a.alpha < 1.0
    assert MoboExtremesStrategy(config, REF).suggest(r, 1)[0].alpha == pytest.approx(a.alpha)


def test_mobo_extremes_waits_for_data_and_fills_after_failures(tmp_path):
    config = StudyConfig(strategy="mobo-extremes", budget=6)
    pending = recs(tmp_path, [(0.0, None), (1.0, None)])
    assert MoboExtremesStrategy(config, REF).suggest(pending, 2) == []
    failed = recs(tmp_path, [(0.0, "failed"), (1.0, "failed")], "f")
    assert [
        (x.alpha, x.generator) for x in MoboExtremesStrategy(config, REF).suggest(failed, 1)
    ] == [(0.5, "fill")]


# -- registry, config, sweeps ---------------------------------------------------------------


def test_registry_builds_every_strategy_and_the_config_names_them():
    # the config's table of names and fields is the registry's, entry for entry, in order
    assert list(STRATEGIES) == list(STRATEGY_FIELDS)
    assert {n: i.fields for n, i in STRATEGIES.items()} == STRATEGY_FIELDS
    for name, info in STRATEGIES.items():
        s = make_strategy(StudyConfig(strategy=name), REF)
        assert s.name == name, name
        # grid_points, lowend_timesteps, restarts, finetunes, feasibility_guard and reseed are in
        # the identity once set (at their defaults they are left out: old studies resume)
        set_ = (("grid_points", 11), ("lowend_timesteps", 5), ("restarts", 1), ("finetunes", 0))
        own = {k: v for k, v in set_ if k in info.fields}
        if "feasibility_guard" in info.fields:
            own.update(feasibility_guard="monotone", constraints=("current_peak_a <= 1.8",))
        if "reseed" in info.fields:
            own.update(reseed=1)
        assert set(info.fields) <= set(StudyConfig(strategy=name, **own).identity())
    with pytest.raises(StudyConfigError, match="must be one of grid, grid-coarse, mobo, extremes"):
        StudyConfig(strategy="bisect")
    # a strategy's own settings are part of the identity of its studies only
    assert "min_spacing" not in StudyConfig(strategy="mobo").identity()
    assert "n_sobol" not in StudyConfig(strategy="ols").identity()
    assert StudyConfig(strategy="ols").identity()["min_spacing"] == 0.05


def test_min_spacing_is_identity_for_the_per_alpha_strategies_only(tmp_path, fake_config):
    run_sweep(tmp_path / "e", fake_config("extremes", budget=3), out=None)
    with pytest.raises(StudyMismatchError, match="min_spacing"):
        run_sweep(
            tmp_path / "e", fake_config("extremes", budget=3).replace(min_spacing=0.1), out=None
        )
    run_sweep(tmp_path / "g", fake_config("grid", budget=3), out=None)
    run_sweep(tmp_path / "g", fake_config("grid", budget=3).replace(min_spacing=0.1), out=None)


SLOW_AX = pytest.param("mobo-extremes", marks=pytest.mark.slow)  # real Ax at every suggestion


@pytest.mark.parametrize("strategy", ["extremes", "ols", SLOW_AX, "grid-coarse"])
def test_killed_sweep_resumes_to_the_same_alphas(tmp_path, fake_config, strategy):
    """A study cut after trial 3 (trial 4 pending, later folders gone) resumes to the same alphas."""
    config = fake_config(strategy, budget=7)
    run_sweep(tmp_path / "full", config, out=None)
    full = [r.alpha for r in Study.load(tmp_path / "full").records()]
    shutil.copytree(tmp_path / "full", tmp_path / "cut")
    for d in sorted((tmp_path / "cut" / "trials").iterdir())[5:]:
        shutil.rmtree(d)
    (tmp_path / "cut" / "trials" / "0004" / "result.json").unlink()
    run_sweep(tmp_path / "cut", config, out=None)
    assert [r.alpha for r in Study.load(tmp_path / "cut").records()] == pytest.approx(
        full, abs=1e-9
    )
    assert len(set(full)) == len(full)


@pytest.mark.parametrize("strategy", ["extremes", "ols", SLOW_AX])
def test_two_workers_respect_pending_trials_and_a_failure(
    tmp_path, fake_config, monkeypatch, strategy
):
    """Every suggestion keeps min_spacing from every pending trial; the failed alpha is not retried."""
    seen = []

    def checked(config, ref, d):
        inner = make_strategy(config, ref, d)

        class Check:
            def suggest(self, records, n):
                out = inner.suggest(records, n)
                pending = [r.alpha for r in records if not r.final]
                for k, s in enumerate(out):
                    others = pending + [x.alpha for x in out[:k]]
                    assert all(abs(s.alpha - a) >= config.min_spacing - 1e-9 for a in others)
                seen.append((len(pending), len(out)))
                return out

        return Check()

    monkeypatch.setattr(mobo.sweep, "make_strategy", checked)
    # Trial 0001 runs long, so the trials after 0000 are suggested while it is pending
    # (equal sleeps let both workers finish together and never test that).
    config = fake_config(
        strategy, budget=8, workers=2, sleep_s=0.1, sleep_ids={"0001": 3.0}, fail_ids=["0002"]
    )
    run_sweep(tmp_path / "s", config, out=None)
    rs = Study.load(tmp_path / "s").records()
    assert len(rs) == 8 and all(r.final for r in rs) and not rs[2].completed
    assert all(abs(r.alpha - rs[2].alpha) >= 0.05 - 1e-9 for r in rs[3:])
    assert any(p >= 1 for p, n in seen if n)  # some suggestions were made beside a running trial
