"""The reference point derived from the study's own plant and env, checked by hand."""

from __future__ import annotations

import pytest

from mobo.reference import derive_reference_point, zero_action_error_deg
from twin.errors import NotAnFMUError


def test_zero_voltage_error_is_the_mean_absolute_setpoint():
    # u = 0 from rest at theta = 0: the beam stays at 0, so the error is the mean |setpoint| of
    # (10, 30, -20, 0, 40, -35, 15, -10) deg, each held 10 s: 160 / 8 = 20 deg.
    assert zero_action_error_deg() == pytest.approx(20.0, abs=1e-9)


def test_reference_point_values():
    r = derive_reference_point(0.1)
    assert (r["tracking_error_deg"], r["power_w"]) == (
        pytest.approx(22.0),
        pytest.approx(1.1 * 2 * 24 * 2.0),
    )
    stall = derive_reference_point(0.0, {"power_model": "stall"})
    assert stall["power_w"] == pytest.approx(2 * 24**2 / 8.4, rel=1e-6)
    assert "zero-action" in r["derivation"]


def test_tv_reference_is_the_envs_largest_voltage_variation():
    objectives = ("tracking_error_deg", "power_w", "voltage_tv_v_per_s")
    # 2 u_max / dt = 2 x 24 V / 0.1 s = 480 V/s, + 10 %.
    assert derive_reference_point(0.1, None, objectives)["voltage_tv_v_per_s"] == pytest.approx(
        528.0
    )
    # A safety layer that lets through at most 100 V/s bounds the total variation per second.
    limited = derive_reference_point(0.0, {"voltage_rate_limit_v_per_s": 100.0}, objectives)
    assert limited["voltage_tv_v_per_s"] == pytest.approx(100.0)
    # A limit above 2 u_max / dt changes nothing.
    loose = derive_reference_point(0.0, {"voltage_rate_limit_v_per_s": 1000.0}, objectives)
    assert loose["voltage_tv_v_per_s"] == pytest.approx(480.0)


def test_zero_action_error_runs_the_studys_own_fmu(vendor_fmu, tmp_path):
    fmu, vmap = vendor_fmu
    # The vendor FMU (its own variable names, currents, pitch in its own sign) through its map:
    # the beam stays at rest, so again the mean |setpoint| of the profile.
    assert zero_action_error_deg(None, fmu, vmap) == pytest.approx(20.0, abs=1e-9)
    r = derive_reference_point(0.1, None, fmu=fmu, variable_map=vmap)
    assert r["tracking_error_deg"] == pytest.approx(22.0) and fmu in r["derivation"]
    # A longer step: the same profile sampled at 5 Hz.
    assert zero_action_error_deg({"dt": 0.2}) == pytest.approx(20.0, abs=1e-9)
    # The study's FMU is opened, not a stand-in: a file that is no FMU fails.
    bad = tmp_path / "broken.fmu"
    bad.write_text("not a zip")
    with pytest.raises(NotAnFMUError):
        derive_reference_point(0.1, None, fmu=str(bad))
