"""records.schema: result versions (v1 still loads and stays v1; v2 carries the power definition)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from records import (
    RESULT_SCHEMA,
    RecordError,
    TrialResult,
    dump_result,
    read_result,
    write_result,
)

_V1 = {
    "schema": "aero2-trial-result/1",
    "trial_id": "0003",
    "status": "completed",
    "alpha": 0.3,
    "seed": 0,
    "objectives": {"tracking_error_deg": 4.0, "power_w": 3.0},
}


def test_a_v1_result_loads_reads_as_sampled_power_and_is_rewritten_as_v1(tmp_path):
    (tmp_path / "result.json").write_text(json.dumps(_V1))
    r = read_result(tmp_path)
    assert r.schema_ == "aero2-trial-result/1" and r.power_definition is None
    assert r.power_kind == "sampled"
    write_result(tmp_path, r)
    back = json.loads((tmp_path / "result.json").read_text())
    assert back["schema"] == "aero2-trial-result/1" and "power_definition" not in back


def test_new_results_are_v3_and_carry_the_power_definition(tmp_path):
    r = TrialResult(**{**_V1, "schema": RESULT_SCHEMA}, power_definition="step_mean")
    assert RESULT_SCHEMA == "aero2-trial-result/3"
    write_result(tmp_path, r)
    assert read_result(tmp_path).power_kind == "step_mean"
    assert dump_result(r)["power_definition"] == "step_mean"


def test_a_v1_record_cannot_claim_a_v2_field(tmp_path):
    (tmp_path / "result.json").write_text(json.dumps({**_V1, "power_definition": "step_mean"}))
    with pytest.raises(RecordError, match="power_definition"):
        read_result(tmp_path)


def test_a_real_v1_record_still_loads():
    """A result.json written by the v1 trial command (a real trial of the 2026-12-13 table)."""
    r = read_result(Path(__file__).parent / "data" / "v1_result.json")
    assert r.schema_ == "aero2-trial-result/1" and r.status == "completed"
    assert r.power_kind == "sampled" and r.objectives is not None


def test_reward_weights_default_to_the_two_term_alpha_case():
    from records import TrialRequest

    assert TrialRequest(trial_id="0001", alpha=0.25, seed=0).reward_weights == {
        "tracking": 0.75,
        "energy": 0.25,
        "wear": 0.0,
    }


@pytest.mark.parametrize(
    ("weights", "match"),
    [
        ({"tracking": 0.5, "energy": 0.2, "noise": 0.3}, "unknown reward term"),
        ({"tracking": 0.9, "energy": 0.2, "wear": -0.1}, "finite number >= 0"),
        ({"tracking": 0.5, "energy": 0.2, "wear": 0.2}, "sum to 1"),
        ({"tracking": 0.5, "energy": 0.3, "wear": 0.2}, "must equal alpha"),
    ],
)
def test_bad_reward_weights_are_refused_naming_the_problem(tmp_path, weights, match):
    request = {"schema": "aero2-trial-request/1", "trial_id": "0001", "alpha": 0.2, "seed": 0}
    (tmp_path / "request.json").write_text(json.dumps({**request, "weights": weights}))
    from records import read_request

    with pytest.raises(RecordError, match=match):
        read_request(tmp_path)


def test_metric_values_come_from_objectives_and_actuator():
    from records import METRICS, ActuatorMetrics, metric_value

    r = TrialResult(
        **{**_V1, "schema": RESULT_SCHEMA},
        actuator=ActuatorMetrics(voltage_tv_v_per_s=12.5, current_peak_a=2.0),
    )
    assert metric_value(r, "power_w") == 3.0 and metric_value(r, "voltage_tv_v_per_s") == 12.5
    assert metric_value(r, "current_rms_a") is None
    assert {m.reward_term for m in METRICS.values()} >= {"tracking", "energy", "wear"}
    with pytest.raises(KeyError):
        metric_value(r, "nonsense")


@pytest.mark.parametrize(
    ("alpha", "match"),
    [
        (float("nan"), "alpha must be a finite number, got nan"),
        (float("inf"), "alpha must be a finite number, got inf"),
        ("0.5", "alpha must be a number, got str '0.5'"),
        (True, "alpha must be a number, got bool True"),
        (None, "alpha must be a number, got NoneType None"),
    ],
)
@pytest.mark.parametrize("record", ["request", "result"])
def test_alpha_must_be_a_finite_json_number(tmp_path, alpha, match, record):
    """NaN is not "out of range", and a string or a bool is not silently read as a number."""
    from records import read_request

    fields = {"trial_id": "0001", "alpha": alpha, "seed": 0}
    if record == "request":
        data, read = {"schema": "aero2-trial-request/1", **fields}, read_request
    else:
        data = {**_V1, **fields, "schema": RESULT_SCHEMA}
        read = read_result
    # Python's json writes NaN and Infinity, as a hand-edited or foreign record may hold them
    (tmp_path / f"{record}.json").write_text(json.dumps(data))
    with pytest.raises(RecordError, match=match) as err:
        read(tmp_path)
    assert err.value.field == "alpha" and f"{record}.json" in str(err.value)
    assert "less than" not in str(err.value) and "greater than" not in str(err.value)


@pytest.mark.parametrize("alpha", [0, 1, 0.25])
def test_alpha_as_an_int_or_a_float_is_accepted(alpha):
    from records import TrialRequest

    r = TrialRequest(trial_id="0001", alpha=alpha, seed=0)
    assert r.alpha == alpha and isinstance(r.alpha, float)


def test_a_reward_weight_given_as_a_string_is_refused(tmp_path):
    from records import read_request

    request = {"schema": "aero2-trial-request/1", "trial_id": "0001", "alpha": 0.5, "seed": 0}
    weights = {"tracking": "0.5", "energy": 0.5}
    (tmp_path / "request.json").write_text(json.dumps({**request, "weights": weights}))
    with pytest.raises(RecordError, match="weight of 'tracking' must be a number, got str"):
        read_request(tmp_path)
