"""benchmarks/conditioned_health.py: spinning rollouts and the first tracking policy, by hand."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import SimpleNamespace as NS

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "conditioned_health.py"


@pytest.fixture(scope="module")
def health():
    spec = importlib.util.spec_from_file_location("conditioned_health", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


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
