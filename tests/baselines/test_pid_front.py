"""Classical fronts: the controllers by hand, the NSGA-II search on a tiny budget.

Expected values come from hand calculation (the voltage PID's and the prefilter's outputs for
given inputs; the error of ``u = 0`` from rest at 0 is the mean ``|theta_ref|``, the power 0),
from a brute-force dominance check, and from fresh scoring runs of each point's parameters.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from baselines.classical import ClassicalFront, FrontPoint, make_controller
from baselines.errors import BaselineInputError
from baselines.pid_front import search_bounds, tune_pid_front
from records import ScoredOn, set_objectives
from twin.control import Prefiltered, VoltagePID, VoltagePIDGains
from twin.env_config import EnvConfig
from twin.references import (
    TEST_SET_EPISODES,
    TEST_SET_NAME,
    VALIDATION_NAME,
    VALIDATION_SETPOINTS_DEG,
    held_out_set,
    profile_sha256,
)
from twin.scoring import score_controller

# --- the controllers, by hand ---------------------------------------------------------------


def test_voltage_pid_output_for_an_error_sequence():
    # kp = 2, ki = 3, kd = 0.5, dt = 0.1; errors 1, 0.5, -0.25 rad at rates 0, 1, -2 rad/s
    pid = VoltagePID(0.1, VoltagePIDGains(kp=2.0, ki=3.0, kd=0.5))
    # u0 = 2*1 + 3*0 - 0 = 2;          I = 0.1
    # u1 = 2*0.5 + 3*0.1 - 0.5 = 0.8;  I = 0.15
    # u2 = 2*(-0.25) + 3*0.15 + 1 = 0.95
    assert pid(0.0, 0.0, 1.0) == pytest.approx(2.0, abs=1e-12)
    assert pid(0.5, 1.0, 1.0) == pytest.approx(0.8, abs=1e-12)
    assert pid(0.25, -2.0, 0.0) == pytest.approx(0.95, abs=1e-12)
    assert pid.integral == pytest.approx(0.125, abs=1e-12)
    pid.reset()
    assert pid.integral == 0.0


def test_voltage_pid_holds_its_integral_while_saturated_toward_the_error():
    pid = VoltagePID(0.1, VoltagePIDGains(kp=30.0, ki=10.0, kd=0.0))
    for _ in range(20):
        assert pid(0.0, 0.0, 1.0) == 24.0  # 30 V wanted, 24 V given
        assert pid(0.0, 0.0, -1.0) == -24.0
    assert pid.integral == 0.0
    # below the limit it integrates again: 30 * 0.5 = 15 V, then I = 0.05
    assert pid(0.5, 0.0, 1.0) == pytest.approx(15.0)
    assert pid.integral == pytest.approx(0.05)
    # saturated against the error (u > 0, e < 0) it integrates: unwinding is allowed
    pid.integral = 3.0
    assert pid(0.1, 0.0, 0.0) == 24.0  # -3 + 30 = 27 V -> 24 V
    assert pid.integral == pytest.approx(3.0 - 0.01)


def test_voltage_pid_refuses_negative_gains():
    with pytest.raises(ValueError, match="VoltagePIDGains.kd must be finite and >= 0"):
        VoltagePID(0.1, VoltagePIDGains(1.0, 1.0, -1.0))


class _Recorder:
    def __init__(self) -> None:
        self.refs: list[float] = []
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def __call__(self, theta: float, omega: float, theta_ref: float) -> float:
        self.refs.append(theta_ref)
        return 7.0


def test_prefilter_is_a_first_order_lag_from_the_measured_pitch():
    inner = _Recorder()
    tau = 0.1 / math.log(2.0)  # exp(-dt / tau) = 1/2 at dt = 0.1
    f = Prefiltered(inner, tau, 0.1)
    assert inner.resets == 1
    assert f(0.2, 0.0, 1.0) == 7.0  # starts from theta = 0.2: 0.5 * 0.2 + 0.5 * 1 = 0.6
    f(0.0, 0.0, 1.0)  # 0.8
    f(0.0, 0.0, 0.0)  # 0.4
    assert inner.refs == pytest.approx([0.6, 0.8, 0.4], abs=1e-12)
    f.reset()
    assert inner.resets == 2
    f(-1.0, 0.0, 1.0)  # from theta again: 0.5 * -1 + 0.5 * 1 = 0
    assert inner.refs[-1] == pytest.approx(0.0, abs=1e-12)


def test_make_controller_names_a_bad_kind_or_bad_params():
    cfg = EnvConfig(alpha=0.0)
    with pytest.raises(BaselineInputError, match="kind: unknown 'pd'"):
        make_controller("pd", {}, cfg)
    with pytest.raises(BaselineInputError, match="params: pid_v takes kd, ki, kp, tau_prefilter"):
        make_controller("pid_v", {"kp": 1.0, "ki": 1.0}, cfg)
    with pytest.raises(BaselineInputError, match="zero takes no parameters; got kp"):
        make_controller("zero", {"kp": 1.0}, cfg)
    with pytest.raises(BaselineInputError, match="kind: unknown PID kind 'lqi'"):
        search_bounds("lqi", False)
    with pytest.raises(BaselineInputError, match="pop_size: must be a positive integer"):
        tune_pid_front(cfg, pop_size=0)


def test_import_baselines_loads_neither_pymoo_torch_ax_rl_nor_mobo():
    code = (
        "import sys, baselines, baselines.classical, baselines.lqr, baselines.pid_front; "
        "print(sorted(m for m in ('pymoo', 'torch', 'ax', 'rl', 'mobo') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_error_at_power_interpolates_the_non_dominated_points():
    def so(name, e, p):
        return set_objectives(name, "a" * 64, [(e, p)], 800)

    pts = [
        (20.0, 0.0),
        (6.0, 2.0),
        (8.0, 3.0),  # dominated by (6, 2): left out of the interpolation
        (2.0, 6.0),
    ]
    front = ClassicalFront(
        kind="pid_ff",
        prefilter=False,
        points=tuple(
            FrontPoint("pid_ff", {}, so(VALIDATION_NAME, e, p), so(TEST_SET_NAME, e, p))
            for e, p in pts
        ),
        bounds={},
        budget={},
        seed=0,
        search_env_steps=0,
        test_env_steps=0,
        search_seconds=0.0,
        test_seconds=0.0,
        scored_on=ScoredOn(fmu_sha256=None, variable_map_sha256=None, power_definition="step_mean"),
    )
    assert front.error_at_power(1.0) == pytest.approx(13.0)  # halfway from (0, 20) to (2, 6)
    assert front.error_at_power(4.0, VALIDATION_NAME) == pytest.approx(4.0)  # (2, 6) to (6, 2)
    assert math.isnan(front.error_at_power(7.0))


# --- the search on a tiny budget ------------------------------------------------------------

TINY = {"pop_size": 6, "n_gen": 2, "seed": 3}


@pytest.fixture(scope="module")
def cfg(twin_fmu) -> EnvConfig:
    return EnvConfig(alpha=0.0, fmu=str(twin_fmu))


@pytest.fixture(scope="module")
def front(cfg) -> ClassicalFront:
    return tune_pid_front(cfg, kind="pid_ff", **TINY)


def test_the_front_is_non_dominated_on_validation(front):
    f = front.objectives(VALIDATION_NAME)
    assert len(f) >= 2
    for i, a in enumerate(f):
        for j, b in enumerate(f):
            assert i == j or not (np.all(b <= a) and np.any(b < a)), (i, j)
    assert list(f[:, 1]) == sorted(f[:, 1])  # ascending power


def test_every_validation_score_is_a_fresh_scoring_of_its_parameters(front, cfg):
    for p in front.points:
        fresh = score_controller(make_controller(p.controller, p.params, cfg), cfg, VALIDATION_NAME)
        assert p.validation == fresh


def test_the_test_scores_are_on_the_held_out_set(front, cfg):
    for p in front.points:
        assert p.test.reference_set == TEST_SET_NAME
        assert p.test.reference_sha256 == profile_sha256(TEST_SET_NAME)
        assert len(p.test.episodes) == TEST_SET_EPISODES == 16
        assert p.test.env_steps == 16 * 800
        assert p.validation.reference_set == VALIDATION_NAME
    # one point re-scored on the test set gives the same numbers
    p = front.points[-1]
    assert score_controller(make_controller(p.controller, p.params, cfg), cfg) == p.test


def test_the_costs_count_every_rollout(front):
    evaluations = front.budget["evaluations"]
    assert 1 <= evaluations <= TINY["pop_size"] * TINY["n_gen"]
    assert front.budget["pop_size"] == 6 and front.budget["n_gen"] == 2 and front.seed == 3
    assert front.search_env_steps == (evaluations + 1) * 800  # and u = 0
    assert front.test_env_steps == len(front.points) * 16 * 800
    assert front.env_steps == front.search_env_steps + front.test_env_steps
    assert front.search_seconds > 0 and front.test_seconds > 0
    assert front.scored_on.power_definition == "step_mean"


def test_the_parameters_lie_in_their_bounds(front):
    bounds = search_bounds("pid_ff", False)
    for p in front.points:
        if p.controller == "pid_ff":
            assert set(p.params) == set(bounds)
            for name, (lo, hi) in bounds.items():
                assert lo * (1 - 1e-12) <= p.params[name] <= hi * (1 + 1e-12), name


def test_the_low_power_end_is_the_zero_input(front):
    zero = front.points[0]
    assert zero.controller == "zero" and zero.params == {}
    assert zero.validation.power_w == 0.0 and zero.test.power_w == 0.0
    # u = 0 from rest at 0: the beam stays at 0, so the error is the mean |reference|
    assert zero.validation.tracking_error_deg == pytest.approx(
        np.mean(np.abs(VALIDATION_SETPOINTS_DEG)), abs=1e-9
    )
    want = np.mean([np.mean(np.abs(np.degrees(r))) for r in held_out_set()])
    assert zero.test.tracking_error_deg == pytest.approx(want, abs=1e-9)
    assert all(p.validation.power_w > 0 for p in front.points[1:])


def test_same_seed_same_front(front, cfg):
    again = tune_pid_front(cfg, kind="pid_ff", **TINY)

    def strip(d):
        return {k: v for k, v in d.items() if k not in ("search_seconds", "test_seconds")}

    assert strip(again.to_dict()) == strip(front.to_dict())


def test_a_voltage_pid_with_a_prefilter(cfg):
    f = tune_pid_front(cfg, kind="pid_v", prefilter=True, pop_size=4, n_gen=1, seed=1)
    assert f.kind == "pid_v" and f.prefilter
    tuned = [p for p in f.points if p.controller == "pid_v"]
    assert tuned and all(set(p.params) == {"kp", "ki", "kd", "tau_prefilter"} for p in tuned)
    c = make_controller("pid_v", tuned[0].params, cfg)
    assert isinstance(c, Prefiltered) and isinstance(c.controller, VoltagePID)
