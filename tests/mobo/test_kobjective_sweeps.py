"""Sweeps over three objectives with the fake trial: every strategy, spacing, seeds, resume, constraints."""

from __future__ import annotations

import io
import itertools
import shutil
import sys

import numpy as np
import pytest
from mobo_helpers import FAKE_TRIAL

import mobo.sweep
from mobo.config import StudyConfig
from mobo.objectives import simplex_distance
from mobo.strategies import MoboExtremesStrategy, MoboStrategy, make_strategy, reward_scale
from mobo.study import Study
from mobo.sweep import run_sweep

THREE = ("tracking_error_deg", "power_w", "voltage_tv_v_per_s")
REF3 = (22.0, 105.6, 528.0)
SLOW_AX = {"mobo", "mobo-extremes"}  # real Ax at every suggestion
E1, E2, E3 = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def fake_point(w):
    """The fake trial's objectives at weights ``(w_t, w_e, w_w)`` (restated from its docstring)."""
    wt, we, ww = w
    return 2 + 16 * (we + ww) ** 2, 3 + 60 * (wt + ww) ** 2, 5 + 100 * (wt + we) ** 2


def fake_peak(w):
    return 0.5 + 1.5 * w[0]


@pytest.fixture
def config3(dummy_fmu, tmp_path):
    def make(strategy, budget, workers=1, seed=0, constraints=(), grid_points=None, **fake):
        fake.setdefault("calls_log", str(tmp_path / "calls.log"))
        return StudyConfig(
            strategy=strategy,
            budget=budget,
            n_sobol=3,
            workers=workers,
            seed=seed,
            trial_command=(sys.executable, str(FAKE_TRIAL), "{trial_dir}"),
            fmu=str(dummy_fmu),
            train={"fake": fake},
            objectives=THREE,
            constraints=tuple(constraints),
            reference_point=REF3,
            grid_points=grid_points,
        )

    return make


def _params(names):
    return [pytest.param(n, marks=[pytest.mark.slow] if n in SLOW_AX else []) for n in names]


def _weights(path):
    return [r.weights for r in Study.load(path).records()]


# -- every strategy -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "strategy", _params(["grid", "grid-coarse", "extremes", "ols", "mobo-extremes", "mobo"])
)
def test_every_strategy_runs_a_three_objective_sweep(tmp_path, config3, strategy):
    budget = 10 if strategy.startswith("grid") else 7  # 10: the lattice with 4 points per edge
    summary = run_sweep(tmp_path / "s", config3(strategy, budget), out=None)
    recs = Study.load(tmp_path / "s").records()
    assert len(recs) == budget and all(r.completed for r in recs) and summary.completed == budget
    for r in recs:
        w = r.weights
        assert len(w) == 3 and min(w) >= 0 and sum(w) == pytest.approx(1.0, abs=1e-12)
        assert r.request.reward_weights == pytest.approx(
            dict(zip(("tracking", "energy", "wear"), w, strict=True))
        )
        assert r.alpha == w[1]  # the energy weight
        assert r.objectives == pytest.approx(fake_point(w))
    ws = [r.weights for r in recs]
    if (
        strategy == "grid"
    ):  # the lattice of resolution 3, ascending in the last weight, then the second
        t = 1 / 3
        expected = [
            (1, 0, 0),
            (2 * t, t, 0),
            (t, 2 * t, 0),
            (0, 1, 0),
            (2 * t, 0, t),
            (t, t, t),
            (0, 2 * t, t),
            (t, 0, 2 * t),
            (0, t, 2 * t),
            (0, 0, 1),
        ]
        assert ws == [tuple(map(float, p)) for p in expected]
    if strategy == "grid-coarse":  # the vertices first, then the rest of the same lattice
        assert ws[:3] == [E1, E2, E3]
        assert sorted(ws) == sorted(_weights_of_grid(tmp_path, config3))
    if strategy in ("extremes", "ols", "mobo-extremes"):
        assert ws[:3] == [E1, E2, E3] and {r.generator for r in recs[:3]} == {"extremes"}
        # the per-weight strategies keep min_spacing between all their trials here
        for a, b in itertools.combinations(ws, 2):
            assert simplex_distance(a, b) >= 0.05 - 1e-9
    if strategy == "mobo":
        assert [r.generator for r in recs] == ["Sobol"] * 3 + ["BoTorch"] * 4
        positions = [r.suggestion["sobol_position"] for r in recs[:3]]
        assert positions == sorted(positions) and len(set(positions)) == 3
    assert summary.hypervolume > 0


def _weights_of_grid(tmp_path, config3):
    run_sweep(tmp_path / "g", config3("grid", 10), out=None)
    return _weights(tmp_path / "g")


def test_extremes_bisects_an_edge_after_the_vertices(tmp_path, config3):
    """The vertices of the fake front are (2, 63, 105), (18, 3, 105), (18, 63, 5): normalized by
    their range, (0,1,1), (1,0,1), (1,1,0), all sqrt 2 apart: the fourth trial is an edge midpoint."""
    run_sweep(tmp_path / "s", config3("extremes", 4), out=None)
    fourth = Study.load(tmp_path / "s").records()[3]
    assert fourth.generator == "gap"
    assert fourth.weights in [(0.5, 0.5, 0.0), (0.5, 0.0, 0.5), (0.0, 0.5, 0.5)]


def test_ols_trains_the_corner_of_largest_optimistic_gain(tmp_path, config3):
    """After the vertices, OLS's corner maximizes f(w) - sum_j w_j f(e_j) over the simplex,
    f(w) = min_i w . z_i the CCS value (z_i in reward units). Checked on a fine lattice here."""
    run_sweep(tmp_path / "s", config3("ols", 4), out=None)
    recs = Study.load(tmp_path / "s").records()
    Z = np.array([fake_point(v) for v in (E1, E2, E3)]) / np.array(reward_scale(THREE))
    n = 300
    W = np.array([(i, j, n - i - j) for i in range(n + 1) for j in range(n + 1 - i)]) / n
    f = (W @ Z.T).min(axis=1)
    gain = f - W @ np.diag(Z)  # f(e_j) = the lowest j-th cost: the trial at e_j's own
    best = W[np.argmax(gain)]
    fourth = recs[3]
    assert fourth.generator == "corner"
    assert simplex_distance(fourth.weights, best) <= 2.0 / n
    assert fourth.suggestion["improvement_bound"] == pytest.approx(gain.max(), abs=1e-3)


# -- seeds, resume, workers -----------------------------------------------------------------


@pytest.mark.parametrize(
    "strategy", _params(["grid-coarse", "extremes", "ols", "mobo-extremes", "mobo"])
)
def test_three_objective_sweeps_are_reproducible_and_resume_after_a_cut(
    tmp_path, config3, strategy
):
    grid = {"grid_points": 4} if strategy.startswith("grid") else {}  # the first 7 of 10 points
    # Ax's strategies: 3 Sobol + 3 guided trials (each guided one fits qLogNEHVI's model)
    config = config3(strategy, 6 if strategy in SLOW_AX else 7, seed=2, **grid)
    run_sweep(tmp_path / "full", config, out=None)
    full = _weights(tmp_path / "full")
    run_sweep(tmp_path / "again", config, out=None)
    assert _weights(tmp_path / "again") == full  # same seed, same weights
    shutil.copytree(tmp_path / "full", tmp_path / "cut")
    for d in sorted((tmp_path / "cut" / "trials").iterdir())[5:]:
        shutil.rmtree(d)
    (tmp_path / "cut" / "trials" / "0004" / "result.json").unlink()
    run_sweep(tmp_path / "cut", config, out=None)
    np.testing.assert_allclose(_weights(tmp_path / "cut"), full, rtol=0, atol=1e-9)
    if strategy == "mobo":  # a seed is a seed: another one draws other Sobol points
        # its Sobol trials only: the guided ones follow from them
        run_sweep(tmp_path / "other", config.replace(seed=3, budget=3), out=None)
        assert _weights(tmp_path / "other")[:3] != full[:3]


@pytest.mark.parametrize("strategy", _params(["extremes", "ols", "mobo-extremes"]))
def test_two_workers_keep_min_spacing_in_simplex_distance(tmp_path, config3, monkeypatch, strategy):
    seen = []

    def checked(config, ref, d):
        inner = make_strategy(config, ref, d)

        class Check:
            def suggest(self, records, n):
                out = inner.suggest(records, n)
                pending = [r.weights for r in records if not r.final]
                for k, s in enumerate(out):
                    others = pending + [x.point for x in out[:k]]
                    assert all(
                        simplex_distance(s.point, w) >= config.min_spacing - 1e-9 for w in others
                    )
                seen.append((len(pending), len(out)))
                return out

        return Check()

    monkeypatch.setattr(mobo.sweep, "make_strategy", checked)
    config = config3(
        strategy, 8, workers=2, sleep_s=0.1, sleep_ids={"0001": 3.0}, fail_ids=["0004"]
    )
    run_sweep(tmp_path / "s", config, out=None)
    rs = Study.load(tmp_path / "s").records()
    assert len(rs) == 8 and all(r.final for r in rs) and not rs[4].completed
    # the failed weights are not tried again
    assert all(simplex_distance(r.weights, rs[4].weights) >= 0.05 - 1e-9 for r in rs[5:])
    assert any(p >= 1 for p, n in seen if n)


# -- constraints ----------------------------------------------------------------------------

ALL = ["grid", "grid-coarse", "extremes", "ols", "mobo-extremes", "mobo"]


@pytest.mark.parametrize("strategy", _params(ALL))
def test_every_strategy_reports_infeasible_trials(tmp_path, fake_config, strategy):
    """Two objectives, ``current_peak_a <= 1.6``: the fake's peak current 0.5 + 1.5 (1 - alpha)
    violates it for alpha < 4/15; trial 0001 writes no actuator metrics, so it lacks the metric."""
    config = fake_config(strategy, budget=6, no_actuator_ids=["0001"]).replace(
        constraints=("current_peak_a <= 1.6",)
    )
    text = io.StringIO()
    summary = run_sweep(tmp_path / "s", config, out=text)
    recs = Study.load(tmp_path / "s").records()
    expected = {r.trial_id for r in recs if fake_peak(r.weights) > 1.6} | {"0001"}
    assert {r.trial_id for r in recs if r.feasible is False} == expected
    assert summary.infeasible == len(expected) and summary.completed == 6
    log = text.getvalue()
    assert log.count("(infeasible: ") == len(expected)
    assert "(infeasible: current_peak_a missing)" in log
    for r in recs:
        if r.trial_id in expected - {"0001"}:
            assert r.violations == (f"current_peak_a = {fake_peak(r.weights):.4g} (needs <= 1.6)",)
    assert f"({len(expected)} infeasible)" in log.splitlines()[-1]
    # the hypervolume counts the feasible trials only
    from mobo.metrics import hypervolume

    feasible = [r.objectives for r in recs if r.feasible]
    assert summary.hypervolume == pytest.approx(hypervolume(feasible, (22.0, 105.6)))


def test_outcome_constraints_reach_ax(tmp_path, config3):
    """The constraints on other metrics become Ax outcome constraints (raw units); one on an
    objective tightens its threshold; the simplex is a parameter constraint."""
    from ax.core.types import ComparisonOp

    config = config3(
        "mobo", 4, constraints=("current_peak_a <= 1.8", "power_w <= 50", "max_abs_pitch_deg >= 31")
    )
    run_sweep(tmp_path / "s", config.replace(strategy="grid", budget=3, grid_points=3), out=None)
    recs = Study.load(tmp_path / "s").records()
    client = MoboStrategy(config, REF3).build_client(recs)
    exp = client._experiment
    oc = exp.optimization_config
    thresholds = {t.metric_names[0]: (t.op, t.bound, t.relative) for t in oc.objective_thresholds}
    assert thresholds == {
        "tracking_error_deg": (ComparisonOp.LEQ, 22.0, False),
        "power_w": (ComparisonOp.LEQ, 50.0, False),  # min(105.6, 50)
        "voltage_tv_v_per_s": (ComparisonOp.LEQ, 528.0, False),
    }
    outcome = {c.metric_names[0]: (c.op, c.bound, c.relative) for c in oc.outcome_constraints}
    assert outcome == {
        "current_peak_a": (ComparisonOp.LEQ, 1.8, False),
        "max_abs_pitch_deg": (ComparisonOp.GEQ, 31.0, False),
    }
    (pc,) = exp.search_space.parameter_constraints
    assert pc.constraint_dict == {"w_energy": 1.0, "w_wear": 1.0} and pc.bound == 1.0
    df = exp.lookup_data().df
    peaks = df[df["metric_name"] == "current_peak_a"].sort_values("trial_index")["mean"]
    assert list(peaks) == pytest.approx([fake_peak(r.weights) for r in recs])
    # mobo-extremes: objective thresholds in normalized units, the constraint on power_w scaled
    # like it: the data's power range is 3 .. 63 (weights (1,0,0) .. (0,1,0))
    mx = MoboExtremesStrategy(config.replace(strategy="mobo-extremes"), REF3)
    mx._scaling(recs)
    oc2 = mx.build_client(recs)._experiment.optimization_config
    t2 = {t.metric_names[0]: t.bound for t in oc2.objective_thresholds}
    assert t2["tracking_error_deg_norm"] == pytest.approx(1.1)
    assert t2["power_w_norm"] == pytest.approx((50 - 3) / 60)
    assert {c.metric_names[0] for c in oc2.outcome_constraints} == {
        "current_peak_a",
        "max_abs_pitch_deg",
    }


@pytest.mark.slow
def test_three_objective_qlognehvi_with_a_constraint_runs_end_to_end(tmp_path, config3):
    """5 Sobol-free steps: 3 Sobol, then qLogNEHVI over the simplex with an outcome constraint."""
    config = config3("mobo", 7, constraints=("current_peak_a <= 1.6",))
    summary = run_sweep(tmp_path / "s", config, out=None)
    recs = Study.load(tmp_path / "s").records()
    assert [r.generator for r in recs] == ["Sobol"] * 3 + ["BoTorch"] * 4
    assert all(
        r.suggestion["acquisition"] == "qLogNoisyExpectedHypervolumeImprovement" for r in recs[3:]
    )
    assert summary.infeasible == sum(fake_peak(r.weights) > 1.6 for r in recs)
    assert all(abs(sum(r.weights) - 1.0) < 1e-12 for r in recs)


def test_a_trial_lacking_a_constrained_metric_is_failed_in_ax(tmp_path):
    """Ax counts a trial as observed only with every metric of its optimization config: a
    completed trial without the constrained metric is marked failed (its feasibility unknown),
    so the Sobol step is not held forever waiting for its data."""
    from ax.core.trial_status import TrialStatus
    from mobo_helpers import make_study

    entries = [(0.2, "Sobol", (2.6, 41.4)), (0.6, "Sobol", (7.8, 12.6)), (0.9, "Sobol", None)]
    make_study(tmp_path / "s", "mobo", entries, constraints=("current_peak_a <= 1.6",))
    study = Study.load(tmp_path / "s")
    client = MoboStrategy(study.config, (22.0, 105.6)).build_client(study.records())
    trials = client._experiment.trials
    assert [trials[i].status for i in range(3)] == [
        TrialStatus.FAILED,
        TrialStatus.FAILED,
        TrialStatus.RUNNING,
    ]
    assert trials[0].status_reason == "completed without current_peak_a"
    assert client._experiment.lookup_data().df.empty
