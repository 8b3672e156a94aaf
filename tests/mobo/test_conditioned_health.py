"""studies/conditioned_health.py: spinning rollouts and the first tracking policy, by hand."""

from __future__ import annotations

from types import SimpleNamespace as NS

import pytest
from mobo_helpers import load_benchmark


@pytest.fixture(scope="module")
def health():
    return load_benchmark("conditioned_health")


def _front(steps, *points):
    return NS(
        timesteps=steps,
        points=[
            NS(
                objectives=NS(tracking_error_deg=e),
                actuator=NS(max_abs_pitch_deg=pitch),
            )
            for e, pitch in points
        ],
    )


def test_spin_means_past_the_pitch_observations_limit_of_90_deg(health):
    assert health.SPIN_DEG == pytest.approx(90.0)


def test_per_policy_spinning_rollouts_and_lowest_error_in_step_order(health):
    """The final front (3M steps) comes first in the list; it is sorted after the 1M
    checkpoint. 1M: pitches 95 and 400 spin (90.5 does too), 89 does not; lowest error 12."""
    fronts = [
        _front(3_000_000, (4.5, 45.0), (30.0, 89.0)),
        _front(1_000_000, (12.0, 95.0), (500.0, 400.0), (15.0, 90.5), (13.0, 89.0)),
    ]
    h = health.policy_health(fronts)
    assert h == [(1_000_000, 3, 4, 12.0), (3_000_000, 0, 2, 4.5)]
    assert health.first_tracking(h, 10.0) == 3_000_000
    assert health.first_tracking(h, 12.5) == 1_000_000
    assert health.first_tracking(h, 4.0) is None


def test_a_restarted_study_reports_each_conditioned_trial_and_the_fine_tune_on_its_parent(
    health, fake_config, tmp_path, monkeypatch
):
    """A fake three-objective study whose first conditioned trial spins (every tracking error
    30 deg worse): by the fake's formulas its final policy's lowest error is 2 + 0.5 + 30 deg
    at the tracking vertex, the restart's 2.5 deg, its checkpoint at 500 steps 3.0 (tracks);
    the fine-tune at the tracking vertex has error 2.0 and largest pitch 30 + 10 = 40 deg."""
    from mobo.sweep import run_sweep

    base = fake_config("grid", budget=3)
    cfg = base.replace(
        strategy="conditioned",
        objectives=("tracking_error_deg", "power_w", "voltage_tv_v_per_s"),
        conditioning={"eval_grid_points": 3, "checkpoint_every": 500},
        reference_point=(60.0, 250.0, 500.0),
        finetune_timesteps=100,
        restarts=1,
        finetunes=1,
        train={
            **base.train,
            "total_timesteps": 1000,
            "fake": {**base.train["fake"], "spin_ids": ["0000"]},
        },
    )
    run_sweep(tmp_path / "s7", cfg, out=None)
    out = tmp_path / "health.md"
    argv = ["x", "--trials", str(tmp_path / "s"), "--seeds", "7", "--out", str(out)]
    monkeypatch.setattr("sys.argv", argv)
    assert health.main() == 0
    rows = [line for line in out.read_text().splitlines() if line.startswith("| 7 |")]
    assert rows == [
        "| 7 | 0000 | 0 of 6 | 32.50 | 0 at 500 | 0 | never | - | - |",
        "| 7 | 0001 | 0 of 6 | 2.50 | 0 at 500 | 0 | 500 | 2.00 | 40 |",
    ]
    text = out.read_text()
    assert "- never tracks (no conditioned trial): 0 of 1 seeds" in text
    assert "- restarted (the first never tracks): 1 of 1 (7)" in text
