"""Scoring a controller on a reference set through the env (twin.scoring).

Expected values come from an independent path (the plant driven directly by
twin.closed_loop, without the env) or by hand: with u = 0 from rest at 0 the beam
stays at 0 (sin 0 = 0, no thrust), so the error is the mean |reference| and the power 0.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from records import RecordsError, SetObjectives, set_objectives
from twin.control import PitchPID
from twin.env_config import EnvConfig
from twin.references import TEST_SET_NAME, VALIDATION_NAME, held_out_set, profile_sha256
from twin.scoring import EpisodeTrace, score_controller, score_inputs, scored_on


def test_zero_input_scores_the_mean_reference(twin_fmu):
    cfg = EnvConfig(alpha=0.0, fmu=str(twin_fmu))
    traces: list[EpisodeTrace] = []
    s = score_inputs([np.zeros(800)] * 16, cfg, TEST_SET_NAME, traces)
    want = [float(np.mean(np.abs(np.degrees(r)))) for r in held_out_set()]
    assert [e.tracking_error_deg for e in s.episodes] == pytest.approx(want, abs=1e-9)
    assert all(e.power_w == 0.0 for e in s.episodes)
    assert s.tracking_error_deg == pytest.approx(np.mean(want), abs=1e-9)
    assert s.env_steps == 16 * 800 and len(traces) == 16
    assert s.reference_set == TEST_SET_NAME and s.reference_sha256 == profile_sha256(TEST_SET_NAME)


def test_pid_through_the_env_equals_the_plant_driven_directly(twin_fmu):
    from twin.closed_loop import run_profile
    from twin.references import validation_profile
    from twin.simulator import FMUPlant

    cfg = EnvConfig(alpha=0.0, fmu=str(twin_fmu))
    for name, refs in ((VALIDATION_NAME, [validation_profile()]), (TEST_SET_NAME, held_out_set())):
        s = score_controller(PitchPID(), cfg, name)
        with FMUPlant(twin_fmu) as plant:
            direct = [run_profile(plant, PitchPID(), r) for r in refs]
        assert [e.tracking_error_deg for e in s.episodes] == pytest.approx(
            [t.mean_abs_error_deg for t in direct], rel=1e-12
        )
        assert [e.power_w for e in s.episodes] == pytest.approx(
            [t.mean_power_w for t in direct], rel=1e-12
        )


def test_score_inputs_refuses_the_wrong_shape(twin_fmu):
    cfg = EnvConfig(alpha=0.0, fmu=str(twin_fmu))
    with pytest.raises(ValueError, match="16 episodes; got 1"):
        score_inputs([np.zeros(800)], cfg, TEST_SET_NAME)
    with pytest.raises(ValueError, match="episode 0: 800 inputs needed"):
        score_inputs([np.zeros(799)], cfg, VALIDATION_NAME)
    with pytest.raises(ValueError, match="unknown reference set"):
        score_inputs([np.zeros(800)], cfg, "train")


def test_scored_on_names_the_fmu_and_map_by_sha256(make):
    env = make(alpha=0.1)
    who = scored_on(env)
    assert who.fmu_sha256 == hashlib.sha256(env._plant.path.read_bytes()).hexdigest()
    assert (
        who.variable_map_sha256 == hashlib.sha256(env._plant.vmap.source.read_bytes()).hexdigest()
    )
    assert who.power_definition == "step_mean" and who.plant_params is None
    py = make(alpha=0.1, backend="python", params={"K_sp": 0.013})
    who = scored_on(py)
    assert who.fmu_sha256 is None and who.plant_params == {"K_sp": 0.013}


def test_set_objectives_must_be_the_mean_of_its_episodes():
    s = set_objectives(TEST_SET_NAME, "a" * 64, [(1.0, 2.0), (3.0, 6.0)], 1600)
    assert s.as_tuple() == (2.0, 4.0)
    data = s.model_dump()
    data["power_w"] = 5.0
    with pytest.raises(ValueError, match="not the mean of its episodes"):
        SetObjectives.model_validate(data)
    assert issubclass(RecordsError, Exception)
