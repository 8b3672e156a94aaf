"""End to end: both strategies on a tiny budget through the real ``python -m rl train``."""

from __future__ import annotations

import importlib.util

import pytest

from mobo.config import StudyConfig
from mobo.report import compare
from mobo.study import Study
from mobo.sweep import run_sweep


@pytest.mark.slow
@pytest.mark.skipif(
    importlib.util.find_spec("rl.trial") is None, reason="rl/ (the trial command) is not there yet"
)
def test_grid_and_mobo_through_real_ppo(tmp_path, tiny_train):
    results = {}
    for strategy in ("grid", "mobo"):
        train = {**tiny_train, "total_timesteps": 2048}
        config = StudyConfig(strategy=strategy, budget=3, n_sobol=2, seed=0, train=train)
        summary = run_sweep(tmp_path / strategy, config, out=None)
        recs = Study.load(tmp_path / strategy).records()
        errors = [r.result.error.message[:500] for r in recs if r.result and r.result.error]
        assert summary.completed == 3, errors
        for r in recs:
            assert r.result.training_steps >= 2048
            assert (r.path / r.result.artifacts["validation_trace"]).exists()
            e, p = r.objectives
            assert 0 <= e < 180 and 0 <= p <= 96.0 + 1e-9  # power cannot exceed 2 u_max i_max
        results[strategy] = recs
    assert [r.alpha for r in results["grid"]] == [0.0, 0.5, 1.0]
    assert [r.generator for r in results["mobo"]] == ["Sobol", "Sobol", "BoTorch"]
    md = compare(tmp_path / "grid", tmp_path / "mobo", tmp_path / "report")
    assert "| Hypervolume" in md and (tmp_path / "report" / "validation_grid.png").exists()
