"""The reference point derived from the plant, checked by hand."""

from __future__ import annotations

import pytest

from mobo.reference import derive_reference_point, zero_voltage_error_deg


def test_zero_voltage_error_is_the_mean_absolute_setpoint():
    # u = 0 from rest at theta = 0: the beam stays at 0, so the error is the mean |setpoint| of
    # (10, 30, -20, 0, 40, -35, 15, -10) deg, each held 10 s: 160 / 8 = 20 deg.
    assert zero_voltage_error_deg() == pytest.approx(20.0, abs=1e-9)


def test_reference_point_values():
    r = derive_reference_point(0.1)
    assert (r["tracking_error_deg"], r["power_w"]) == (
        pytest.approx(22.0),
        pytest.approx(1.1 * 2 * 24 * 2.0),
    )
    stall = derive_reference_point(0.0, {"power_model": "stall"})
    assert stall["power_w"] == pytest.approx(2 * 24**2 / 8.4, rel=1e-6)
    assert "zero-voltage" in r["derivation"]
