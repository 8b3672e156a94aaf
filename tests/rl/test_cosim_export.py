"""``python -m twin cosim`` on an exported controller FMU (``python -m rl export --format fmu``)
and the built-in twin: it reproduces ``python -m rl evaluate``'s validation trace."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from twin.exporters.c import find_c_compiler

pytestmark = pytest.mark.skipif(
    find_c_compiler() is None, reason="no C compiler (cc, gcc or $CC): the FMU cannot be built"
)


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory, twin_fmu, tiny_train_shared):
    """A tiny conditioned trial with VecNormalize (its head as trained), re-evaluated by
    ``rl evaluate``, and its exported controller FMU."""
    from records import TrialRequest, write_request
    from rl.export import export_policy
    from rl.reevaluate import evaluate_trial
    from rl.trial import run_trial

    d = tmp_path_factory.mktemp("cosim") / "t"
    req = TrialRequest(
        trial_id="t",
        alpha=0.3,
        seed=4,
        fmu=str(twin_fmu),
        train={**tiny_train_shared, "normalize": True},
        conditioning={"eval_alphas": [0.0, 1.0]},
    )
    write_request(d, req)
    assert run_trial(d).status == "completed"
    entry = evaluate_trial(d)
    fmu = Path(export_policy(d, "fmu")["path"])
    return d, entry, fmu


def test_cosim_reproduces_rl_evaluate(evaluated, twin_fmu, tmp_path, capsys):
    from rl.evaluate import read_trace
    from twin.cli import main
    from twin.cosim import COSIM_FILE, TRACE_FILE, cosimulate

    d, entry, fmu = evaluated
    result = cosimulate(fmu, plant=twin_fmu)
    ref = read_trace(d / entry["trace"])
    c = result.columns
    assert len(c["time_s"]) == len(ref) == 800
    np.testing.assert_array_equal(c["time_s"], ref.time_s)
    np.testing.assert_array_equal(c["theta_ref_deg"], ref.theta_ref_deg)
    np.testing.assert_allclose(
        np.radians(c["theta_deg"]), np.radians(ref.theta_deg), rtol=0, atol=1e-9
    )
    np.testing.assert_allclose(c["u_v"], ref.u_v, rtol=0, atol=1e-6)
    assert np.ptp(ref.u_v) > 0.01  # the policy does act
    objectives = result.objectives()
    # rl evaluate runs the network in float32, the FMU in float64: u differs in its 8th
    # digit, and the power (about u squared) with it
    assert objectives["tracking_error_deg"] == pytest.approx(
        entry["objectives"]["tracking_error_deg"], rel=1e-9
    )
    assert objectives["power_w"] == pytest.approx(entry["objectives"]["power_w"], rel=1e-6)
    assert result.info["weights"] == {"alpha": 0.3} and result.info["trial_id"] == "t"
    # the command line writes the same trace and objectives
    out = tmp_path / "cosim"
    assert (
        main(["cosim", "--controller", str(fmu), "--plant", str(twin_fmu), "--out", str(out)]) == 0
    )
    assert json.loads(capsys.readouterr().out) == objectives
    written = read_trace(out / TRACE_FILE)
    np.testing.assert_array_equal(written.theta_deg, c["theta_deg"])
    summary = json.loads((out / COSIM_FILE).read_text())
    assert summary["objectives"] == objectives and summary["reference"] == "validation"


def test_cosim_on_a_test_episode_and_another_alpha(evaluated, twin_fmu):
    from twin.cosim import CosimError, cosimulate
    from twin.references import held_out_set

    _, _, fmu = evaluated
    a = cosimulate(fmu, plant=twin_fmu, reference="test", episode=3)
    np.testing.assert_array_equal(a.columns["theta_ref_deg"], held_out_set()[3] * (180.0 / math.pi))
    b = cosimulate(fmu, plant=twin_fmu, reference="test", episode=3, weights={"alpha": 1.0})
    assert b.info["weights"] == {"alpha": 1.0}
    assert not np.array_equal(a.columns["u_v"], b.columns["u_v"])  # alpha is observed
    with pytest.raises(CosimError, match="no parameter 'wear_weight'"):
        cosimulate(fmu, plant=twin_fmu, weights={"wear_weight": 0.1})
    with pytest.raises(CosimError, match="input 'u' is no observation entry"):
        cosimulate(twin_fmu, plant=twin_fmu)
