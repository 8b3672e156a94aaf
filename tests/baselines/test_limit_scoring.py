"""The limit fronts are scored on the twin: the env (the FMU) and the Python plant agree."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from baselines.episodes import Episode, episode_set, scoring_episodes
from baselines.errors import BaselineInputError
from baselines.scoring import score_on_env, score_on_plant
from twin import references
from twin.plant import Aero2Params, Aero2Plant
from twin.references import TEST_SET_EPISODES, validation_profile

ROOT = Path(__file__).resolve().parents[2]


def test_import_baselines_is_light():
    code = (
        "import sys, baselines; heavy = [m for m in ('casadi', 'torch', 'ax') if m in sys.modules];"
        "assert not heavy, heavy"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr


def test_scoring_episodes_are_the_scoring_sets():
    (val,) = scoring_episodes("validation-v1")
    assert val.n_steps == 800 and np.array_equal(val.reference, validation_profile(0.1))
    tests = scoring_episodes("test-v1", duration_s=3.0)
    assert len(tests) == TEST_SET_EPISODES
    for k, ep in enumerate(tests):
        assert ep.name == f"test-v1/{k}" and ep.reset_options == {"episode": k}
        assert np.array_equal(ep.reference, references.held_out_set(0.1)[k][:30])
    with pytest.raises(BaselineInputError, match="set_name"):
        scoring_episodes("train")


@pytest.mark.parametrize("which", ["validation-v1", "test-v1"])
def test_env_and_plant_score_inputs_alike(which):
    """Random inputs, bang-bang among them (currents saturate): the FMU in the env and the
    Python plant give the same objectives, from the same pairing of pitch and reference."""
    ep = scoring_episodes(which, duration_s=5.0)[-1]
    rng = np.random.default_rng(4)
    for u in (rng.uniform(-30, 30, 50), 24.0 * np.sign(rng.uniform(-1, 1, 50))):
        env = score_on_env(u, ep)
        plant, i_start = score_on_plant(u, ep.reference, ep.params, ep.dt)
        assert env.env_steps == 50
        assert env.objectives.tracking_error_deg == pytest.approx(
            plant.tracking_error_deg, rel=1e-12
        )
        assert env.objectives.power_w == pytest.approx(plant.power_w, rel=1e-12)
        assert i_start > 2.0  # these inputs drive the currents into the clip


def test_score_on_plant_by_hand():
    """u = 0 from rest: the beam stays at 0, so the error is the mean |reference|, the power 0."""
    ref = np.radians([5.0, -10.0, 20.0])
    obj, i_start = score_on_plant(np.zeros(3), ref)
    assert obj.tracking_error_deg == pytest.approx(35.0 / 3, rel=1e-12)
    assert obj.power_w == 0.0 and i_start == 0.0
    with pytest.raises(BaselineInputError, match="u"):
        score_on_plant(np.zeros(2), ref)


def test_open_loop_front_scored_on_env_and_plant():
    from baselines.open_loop import open_loop_front

    eps = scoring_episodes("test-v1", duration_s=2.0)[:2]
    points = open_loop_front(eps, bounds=[6.0, 2.0], jit=False)
    assert [pt.power_bound_w for pt in points] == [6.0, 2.0]
    for pt in points:
        assert len(pt.solutions) == 2 and pt.failed_solves == 0
        for s in pt.solutions:
            assert s.success and s.iterations > 0 and s.seconds > 0 and s.env_steps == 20
            assert s.env.tracking_error_deg == pytest.approx(s.plant.tracking_error_deg, rel=1e-12)
            assert s.env.power_w == pytest.approx(s.plant.power_w, rel=1e-12)
            assert s.env.power_w <= pt.power_bound_w + 1e-6
            assert s.max_start_current_a <= 2.0 + 1e-6
            assert len(s.u_v) == 20 and max(abs(v) for v in s.u_v) <= 24.0
        assert pt.tracking_error_deg == pytest.approx(
            np.mean([s.env.tracking_error_deg for s in pt.solutions])
        )
    # less power, no less error (each is an optimum; 1e-3 deg for the solver's tolerance)
    assert points[1].tracking_error_deg >= points[0].tracking_error_deg - 1e-3


def test_mpc_scored_on_env_equals_the_plant():
    from baselines.mpc import CausalMPC, run_mpc_episode

    ep = scoring_episodes("test-v1", duration_s=3.0)[13]  # a ramp
    mpc = CausalMPC(5, ep.params, ep.dt, jit=False)
    for alpha in (0.0, 0.6):
        run = run_mpc_episode(ep, alpha, mpc)
        assert run.env_steps == run.solves == 30 and run.failed_solves == 0
        assert sum(run.statuses.values()) == 30
        assert run.env.tracking_error_deg == pytest.approx(run.plant.tracking_error_deg, rel=1e-12)
        assert run.env.power_w == pytest.approx(run.plant.power_w, rel=1e-12)
        # replaying its inputs reproduces the run and the env's reward, which is the stage cost
        replay = score_on_env(run.u_v, ep, alpha)
        assert replay.objectives.tracking_error_deg == pytest.approx(
            run.env.tracking_error_deg, rel=1e-12
        )
        assert replay.objectives.power_w == pytest.approx(run.env.power_w, rel=1e-12)
        assert replay.mean_reward == pytest.approx(run.mean_reward, rel=1e-12)
        e = run.plant.tracking_error_deg / 90.0  # no error reached 90 deg: min(., 1) inactive
        assert run.error_saturated_steps == 0
        assert run.mean_reward == pytest.approx(
            -(1 - alpha) * e - alpha * run.plant.power_w / 96.0, rel=1e-9
        )


def test_mpc_tracks_and_spends_less_with_alpha():
    from baselines.mpc import mpc_front

    eps = scoring_episodes("validation-v1", duration_s=5.0)
    points = mpc_front(eps, alphas=[0.0, 0.8], horizon_s=0.5, jit=False)
    assert [p.alpha for p in points] == [0.0, 0.8]
    assert points[1].power_w < points[0].power_w
    assert points[1].tracking_error_deg > points[0].tracking_error_deg


def test_bad_arguments_name_themselves():
    from baselines.mpc import CausalMPC, horizon_steps, mpc_front
    from baselines.open_loop import OpenLoopProblem

    problem = OpenLoopProblem(3, jit=False)
    with pytest.raises(BaselineInputError, match="power_bound_w"):
        problem.solve(np.zeros(3), 0.01)
    with pytest.raises(BaselineInputError, match="reference"):
        problem.solve(np.zeros(4), 1.0)
    with pytest.raises(BaselineInputError, match="n_steps"):
        OpenLoopProblem(0)
    with pytest.raises(BaselineInputError, match="horizon_steps"):
        CausalMPC(0)
    with pytest.raises(BaselineInputError, match="horizon_s"):
        horizon_steps(0.25, 0.1)
    with pytest.raises(BaselineInputError, match="alpha"):
        CausalMPC(1, jit=False).step([0, 0, 0, 0], 0.0, 1.5)
    with pytest.raises(BaselineInputError, match="alphas"):
        mpc_front("validation-v1", alphas=[-0.1], jit=False)
    short = scoring_episodes("validation-v1", duration_s=2.0)[0]
    full = scoring_episodes("validation-v1")[0]
    with pytest.raises(BaselineInputError, match="one length"):
        episode_set([short, full])
    other = Episode("x", short.reference, Aero2Params(K_sp=0.013), 0.1, short.env_config)
    with pytest.raises(BaselineInputError, match="plant"):
        from baselines.mpc import run_mpc_episode

        run_mpc_episode(other, 0.0, CausalMPC(1, jit=False))


@pytest.mark.slow
def test_open_loop_limit_beats_every_causal_controller_at_its_power():
    """Physics: with full preview and no causality, the open-loop optimum at a causal
    controller's power has no more error than that controller (the twin's PID and the NMPC,
    on the first 20 s of the validation profile; 1e-3 deg for the solver's tolerance)."""
    from baselines.mpc import CausalMPC, run_mpc_episode
    from baselines.open_loop import OpenLoopProblem
    from twin.control import PitchPID

    ep = scoring_episodes("validation-v1", duration_s=20.0)[0]
    pid = PitchPID(ep.dt)
    plant = Aero2Plant()
    u_pid = []
    for r in ep.reference:
        u_pid.append(pid(plant.theta, plant.omega, float(r)))
        plant.step(u_pid[-1], ep.dt)
    pid_score = score_on_env(u_pid, ep).objectives
    mpc = run_mpc_episode(ep, 0.5, CausalMPC(20, ep.params, ep.dt)).env
    problem = OpenLoopProblem(ep.n_steps, ep.params, ep.dt)
    for causal in (pid_score, mpc):
        u, stats, _, _ = problem.solve(ep.reference, causal.power_w)
        assert stats.success, stats.status
        limit = score_on_env(u, ep).objectives
        assert limit.power_w <= causal.power_w + 1e-6
        assert limit.tracking_error_deg <= causal.tracking_error_deg + 1e-3
