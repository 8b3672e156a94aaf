"""A trial on the env's levers (``env.observe_extra``, ``env.action_mode``): ``python -m rl
train`` trains it, and its saved policy is re-loaded with the same observation layout for the
validation and test scoring."""

from __future__ import annotations

import numpy as np
import pytest
from rl_helpers import rl_command

from records import TRACE_FILE, read_request, read_result
from rl.evaluate import read_trace
from rl.policy_io import read_policy
from rl.trial_config import build_env_config

LEVERS = {"observe_extra": ["prev_action", "error_integral"], "action_mode": "residual_pid"}


def test_the_request_reaches_the_env_config(make_trial):
    cfg = build_env_config(read_request(make_trial(alpha=0.3, env=LEVERS)))
    assert cfg.observe_extra == ("error_integral", "prev_action")
    assert (cfg.action_mode, cfg.residual_v) == ("residual_pid", 6.0)
    assert cfg.validation_twin().observe_extra == cfg.observe_extra
    assert cfg.test_twin().action_mode == "residual_pid"


def test_a_bad_lever_is_a_config_error_naming_the_env_field(make_trial):
    from rl.errors import TrialConfigError

    req = read_request(make_trial(alpha=0.3, env={"observe_extra": ["integral"]}))
    with pytest.raises(TrialConfigError) as err:
        build_env_config(req)
    assert err.value.field == "env.observe_extra" and "'integral'" in str(err.value)


@pytest.mark.slow
def test_rl_train_on_the_levers_and_the_policy_reloads_with_their_layout(make_trial):
    from rl.reevaluate import evaluate_trial

    d = make_trial(alpha=0.3, seed=1, env=LEVERS)
    proc = rl_command("train", str(d))
    out, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, out
    r = read_result(d)
    assert r.status == "completed", r.error
    assert r.env_config["observe_extra"] == ["error_integral", "prev_action"]
    assert r.env_config["action_mode"] == "residual_pid" and r.env_config["residual_v"] == 6.0
    # theta, omega, ref, the error integral, the previous action
    assert read_policy(d).build_model().observation_space.shape == (5,)
    trace = read_trace(d / TRACE_FILE)
    assert len(trace.u_v) == 800
    # a correction of at most 6 V around the PID (about 2.6 deg alone) still tracks
    assert r.objectives.tracking_error_deg < 10.0
    assert r.test is not None and len(r.test.episodes) == 16
    # re-loaded from the folder (request + policy files): the same layout, the same numbers
    entry = evaluate_trial(d, label="again")
    assert entry["objectives"]["tracking_error_deg"] == pytest.approx(
        r.objectives.tracking_error_deg, abs=1e-12
    )
    assert entry["objectives"]["power_w"] == pytest.approx(r.objectives.power_w, abs=1e-12)
    assert entry["test"]["tracking_error_deg"] == pytest.approx(
        r.test.tracking_error_deg, abs=1e-12
    )
    again = read_trace(d / "validation_trace.again.csv")
    np.testing.assert_array_equal(again.u_v, trace.u_v)
