"""The env on other FMUs (vendor names and units, FMI 3.0, missing signals) and under SB3 vector envs.

The vendor FMUs run the same physics as the built-in twin under other names,
so the env on them must match the env on the pure-Python plant.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from env_helpers import rollout

from twin.env import Aero2PitchEnv, EnvConfigError

R_M = 8.4  # armature resistance [Ohm], plant.md


# -- vendor-style FMUs with other variable maps (fixture vendor_fmu: tests/conftest.py) -----------
def test_vendor_fmu_with_another_variable_map_drives_the_same_env(make, vendor_fmu):
    """Currents only: the power is sampled at the end of each step (``|u i0| + |u i1|``), the
    built-in plant's ``power_model="sampled"``, and the env says so."""
    path, vmap = vendor_fmu
    kw = dict(alpha=0.6, episode_seconds=15.0, param_ranges={"K_sp": (0.013, 0.025)})
    vendor = make(fmu=path, variable_map=vmap, **kw)
    ours = make(backend="python", power_model="sampled", **kw)
    assert vendor.power_definition == ours.power_definition == "sampled"
    va, oa = rollout(vendor, 4, 149), rollout(ours, 4, 149)
    assert len(va) == len(oa)
    obs_v = np.frombuffer(b"".join(x for x in va if isinstance(x, bytes)), np.float32)
    obs_o = np.frombuffer(b"".join(x for x in oa if isinstance(x, bytes)), np.float32)
    np.testing.assert_allclose(obs_v, obs_o, rtol=1e-6, atol=1e-7)
    vendor.reset(seed=4)
    ours.reset(seed=4)
    for a in np.linspace(-1, 1, 50):
        _, rv, _, _, iv = vendor.step(np.array([a], np.float32))
        _, ro, _, _, io = ours.step(np.array([a], np.float32))
        # power from the vendor's currents, |u i0| + |u i1|, equals the built-in twin's
        assert iv["power_w"] == pytest.approx(io["power_w"], rel=1e-9, abs=1e-12)
        assert iv["theta_deg"] == pytest.approx(io["theta_deg"], rel=1e-9, abs=1e-9)
        assert rv == pytest.approx(ro, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("map_name", ["pitchdeg.toml", "pitchdeg_mean.toml"])
def test_fmi3_vendor_fmu_drives_the_same_env(make, fmi3_fmu, map_name):
    """The twin engineer's FMI 3.0 FMU (pythonfmu3; degrees, normalized drive): the step-mean power
    from its energy output in Wh (``pitchdeg.toml``) or from its step-mean power output
    (``pitchdeg_mean.toml``, ``kind = "mean"``), the sampled one from its power output."""
    vmap = Path(__file__).resolve().parent / "data" / map_name
    kw = dict(alpha=0.3, episode_seconds=10.0, param_ranges={"K_sp": (0.013, 0.025)})
    vendor = make(fmu=str(fmi3_fmu), variable_map=str(vmap), **kw)
    ours = make(backend="python", **kw)
    assert vendor.power_definition == ours.power_definition == "step_mean"
    _, info = vendor.reset(seed=8)
    ours.reset(seed=8)
    assert vendor.plant_params == ours.plant_params and info["power_definition"] == "step_mean"
    rng = np.random.default_rng(1)
    for _ in range(100):
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        ov, rv, _, tv, iv = vendor.step(a)
        oo, ro, _, to, io = ours.step(a)
        np.testing.assert_allclose(ov, oo, rtol=1e-5, atol=1e-6)
        # Wh -> J and back, then a difference over 0.1 s: agreement to well below a nW
        assert iv["power_w"] == pytest.approx(io["power_w"], rel=1e-9, abs=1e-9)
        if map_name == "pitchdeg.toml":
            assert iv["power_sampled_w"] == pytest.approx(io["power_sampled_w"], abs=1e-12)
        else:  # no sampled power mapped
            assert math.isnan(iv["power_sampled_w"])
        assert rv == pytest.approx(ro, rel=1e-9, abs=1e-10)
    assert tv and to


def test_fmu_without_power_signals_needs_the_stall_model(make, fmu, tmp_path):
    vmap = tmp_path / "bare.toml"
    vmap.write_text('[signals]\ninput = "u"\ntheta = "theta"\nomega = "omega"\n')
    with pytest.raises(EnvConfigError) as exc:
        make(alpha=0.5, variable_map=str(vmap), init_theta_deg=0.0)
    assert exc.value.field == "power_model"
    with pytest.raises(EnvConfigError) as exc:
        make(alpha=0.5, variable_map=str(vmap), power_model="stall")
    assert exc.value.field == "init_theta_deg"  # theta0 is not mapped
    env = make(alpha=0.5, variable_map=str(vmap), power_model="stall", init_theta_deg=0.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5], np.float32))
    assert info["power_w"] == pytest.approx(2 * 12.0**2 / R_M)


def test_power_models_that_the_map_cannot_serve(make, vendor_fmu, fmu, tmp_path):
    path, vmap = vendor_fmu  # currents only: no step mean
    with pytest.raises(EnvConfigError, match="'step_mean' needs the variable map") as exc:
        make(alpha=0.5, fmu=path, variable_map=vmap, power_model="step_mean")
    assert exc.value.field == "power_model"
    energy_only = tmp_path / "energy_only.toml"
    energy_only.write_text(
        '[signals]\ninput = "u"\ntheta = "theta"\nomega = "omega"\nenergy = "energy"\n'
        '[parameters]\ntheta0 = "theta0"\nomega0 = "omega0"\n'
    )
    with pytest.raises(EnvConfigError, match="'sampled' needs the variable map") as exc:
        make(alpha=0.5, variable_map=str(energy_only), power_model="sampled")
    env = make(alpha=1.0, variable_map=str(energy_only), power_model="step_mean")
    _, info = env.reset(seed=0)
    assert info["power_w"] == 0.0 and math.isnan(info["power_sampled_w"])  # nothing drawn yet
    full = make(alpha=1.0, reference="validation", init_theta_deg=0.0, episode_seconds=80.0)
    env = make(
        alpha=1.0,
        variable_map=str(energy_only),
        reference="validation",
        init_theta_deg=0.0,
        episode_seconds=80.0,
    )
    full.reset()
    env.reset()
    for a in np.linspace(-1, 1, 30):  # the energy alone gives the same reward as the full map
        _, r_full, _, _, i_full = full.step(np.array([a], np.float32))
        _, r, _, _, info = env.step(np.array([a], np.float32))
        assert (r, info["power_w"]) == (r_full, i_full["power_w"])


def test_a_nan_power_from_the_fmu_is_an_error_naming_fmu_variable_and_time(
    make, vendor_fmu, tmp_path
):
    """Not a silent maximum penalty (min(NaN, 1) reads as 1): the step raises at once."""
    from twin.errors import NonFiniteSignalError

    path, _ = vendor_fmu
    glitch = tmp_path / "glitch.toml"
    glitch.write_text(
        '[signals]\ninput = "Vin"\ntheta = { name = "pitch_deg", scale = 0.017453292519943295 }\n'
        'omega = "pitch_rate"\npower = "P_glitch"\n'
    )
    env = make(alpha=0.5, fmu=path, variable_map=str(glitch), init_theta_deg=0.0)
    env.reset(seed=0)
    env.step(np.array([0.5], np.float32))  # 12 V: a finite power
    env.step(np.array([0.5], np.float32))
    with pytest.raises(NonFiniteSignalError) as err:
        env.step(np.array([1.0], np.float32))  # 24 V: the FMU reports NaN
    e = err.value
    assert (e.variable, e.key, e.fmu) == (
        "P_glitch",
        "signals.power",
        "VendorPitch (VendorPitch.fmu)",
    )
    assert e.time == pytest.approx(0.3) and math.isnan(e.value) and e.map_path == glitch
    assert "at t = 0.3 s: VendorPitch (VendorPitch.fmu): output 'P_glitch'" in str(e)
    assert f"{glitch} [signals.power]" in str(e)


def test_param_ranges_must_be_mapped_in_the_fmu(make, vendor_fmu):
    from twin.errors import VariableMapError

    path, vmap = vendor_fmu
    with pytest.raises(VariableMapError, match="J_p"):
        make(alpha=0.5, fmu=path, variable_map=vmap, param_ranges={"J_p": (0.02, 0.03)})


# -- vector envs ------------------------------------------------------------------------------
def _env_fn(fmu: str, seed: int):
    def _init():
        env = Aero2PitchEnv(alpha=0.5, fmu=fmu, episode_seconds=5.0)
        env.reset(seed=seed)
        return env

    return _init


@pytest.mark.parametrize("vec", ["dummy", "subproc"])
def test_vector_envs_step_and_auto_reset(fmu, vec):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    cls = DummyVecEnv if vec == "dummy" else SubprocVecEnv
    venv = cls([_env_fn(fmu, 0), _env_fn(fmu, 1)])
    try:
        venv.seed(10)
        obs = venv.reset()
        assert obs.shape == (2, 3) and obs.dtype == np.float32
        ends = 0
        for _ in range(120):  # 50 steps per episode: two automatic resets per worker
            obs, rewards, dones, infos = venv.step(np.full((2, 1), 0.2, np.float32))
            assert np.all(rewards <= 0) and "power_w" in infos[0]
            ends += int(dones.sum())
            if dones[0]:
                assert infos[0]["TimeLimit.truncated"] is True
        assert ends == 4
    finally:
        venv.close()


def _ppo(venv, tmp_path):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    torch.set_num_threads(1)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=2, seed=0, device="cpu")
    model.set_logger(configure(str(tmp_path), []))
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    action, _ = model.predict(np.zeros(3, np.float32), deterministic=True)
    assert action.shape == (1,)


@pytest.mark.slow
@pytest.mark.parametrize("vec", ["DummyVecEnv", "SubprocVecEnv"])
def test_ppo_trains_on_vec_env(fmu, tmp_path, vec):
    from stable_baselines3.common import vec_env

    venv = getattr(vec_env, vec)([_env_fn(fmu, 0), _env_fn(fmu, 1)])
    try:
        _ppo(venv, tmp_path)
    finally:
        venv.close()
