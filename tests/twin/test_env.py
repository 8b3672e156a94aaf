"""The gymnasium environment: contract, spaces, reward arithmetic, seeding, vector envs, vendor FMUs.

Expected values come from plant.md and hand calculation:

* at rest at theta = 0 with u = 0 the beam stays exactly at 0 (sin 0 = 0);
* a rotor held at voltage u settles (time constant 0.15 s) at
  ``w = k_t u / (R_m k_d + k_t k_m)``, drawing ``i = k_d w / k_t``, so both
  motors draw ``P = 2 u^2 k_d / (R_m k_d + k_t k_m)``;
* the stall bound is ``P = 2 u^2 / R_m``.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

from twin.env import ENV_ID, Aero2PitchEnv, EnvConfig, EnvConfigError
from twin.errors import TwinError

# plant.md parameters, written out (not imported) so the test is independent
R_M, K_T, K_M, K_D, K_SP, J_P = 8.4, 0.042, 0.042, 8e-5, 0.0204, 0.0232
P_MAX = 96.0
VALIDATION_DEG = [10, 30, -20, 0, 40, -35, 15, -10]


@pytest.fixture(scope="module")
def fmu(twin_fmu) -> str:
    return str(twin_fmu)


@pytest.fixture
def make(fmu):
    envs: list[Aero2PitchEnv] = []

    def _make(**kw) -> Aero2PitchEnv:
        if kw.get("backend", "fmu") == "fmu":
            kw.setdefault("fmu", fmu)
        env = Aero2PitchEnv(**kw)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()


def _validation(make, alpha=0.5, **kw) -> Aero2PitchEnv:
    return make(alpha=alpha, reference="validation", init_theta_deg=0.0, episode_seconds=80.0, **kw)


def _hand_reward(alpha, info):
    e = min(abs(math.radians(info["theta_deg"] - info["theta_ref_deg"])) / (math.pi / 2), 1.0)
    p = min(info["power_w"] / P_MAX, 1.0)
    return -(1 - alpha) * e - alpha * p


# -- contract -------------------------------------------------------------------
def test_gymnasium_and_sb3_env_checkers(fmu):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make(ENV_ID, alpha=0.3, fmu=fmu)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
    finally:
        env.close()


def test_make_by_id_and_by_module_string(fmu):
    for env_id in (ENV_ID, "twin.env:twin/Aero2Pitch-v0"):
        env = gymnasium.make(env_id, alpha=0.25, fmu=fmu, episode_seconds=1.0)
        try:
            assert env.unwrapped.config.alpha == 0.25
            env.reset(seed=0)
            steps, trunc = 0, False
            while not trunc:
                _, _, term, trunc, _ = env.step(env.action_space.sample())
                assert not term
                steps += 1
            assert steps == 10
        finally:
            env.close()


def test_import_twin_env_does_not_import_torch():
    code = "import sys, twin, twin.env; print('torch' in sys.modules, 'ax' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_spaces(make):
    env = make(alpha=0.5)
    assert env.action_space.shape == (1,) and env.action_space.dtype == np.float32
    assert env.observation_space.shape == (3,) and env.observation_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    assert np.all(env.observation_space.low == -1) and np.all(env.observation_space.high == 1)
    obs, _ = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == (3,)


# -- scaling ----------------------------------------------------------------------
def test_observation_scaling_and_clipping(make):
    env = _validation(make)
    obs, info = env.reset(options={"theta0_deg": 45.0})
    np.testing.assert_allclose(obs, [0.5, 0.0, 10.0 / 90.0], rtol=1e-6)
    assert info["theta_deg"] == pytest.approx(45.0)
    obs, _ = env.reset(options={"theta0_deg": 120.0})
    assert obs[0] == 1.0
    obs, _ = env.reset(options={"theta0_deg": -150.0})
    assert obs[0] == -1.0


def test_pitch_rate_scale_is_omega_max(make):
    env = _validation(make, omega_max=2.0)
    env.reset(options={"theta0_deg": 40.0})
    for _ in range(5):  # free swing back towards 0: omega < 0
        obs, _, _, _, info = env.step(np.zeros(1, np.float32))
    assert info["omega_rad_s"] < -0.05
    assert obs[1] == pytest.approx(info["omega_rad_s"] / 2.0, rel=1e-6)


@pytest.mark.parametrize(("action", "volts"), [(0.5, 12.0), (-0.25, -6.0), (3.0, 24.0), (-7.0, -24.0)])
def test_action_scaling_and_clipping(make, action, volts):
    env = _validation(make)
    env.reset()
    _, _, _, _, info = env.step(np.array([action], np.float32))
    assert info["u_v"] == pytest.approx(volts)


# -- reward arithmetic --------------------------------------------------------------
@pytest.mark.parametrize("alpha", [0.0, 0.3, 1.0])
def test_reward_at_rest_is_the_tracking_term_only(make, alpha):
    env = _validation(make, alpha=alpha)
    env.reset()
    _, reward, _, _, info = env.step(np.zeros(1, np.float32))
    assert info["theta_deg"] == 0.0 and info["theta_ref_deg"] == pytest.approx(10.0)
    assert info["e_norm"] == pytest.approx(1.0 / 9.0)  # 10 deg of 90
    assert info["power_w"] == 0.0 and info["p_norm"] == 0.0
    assert reward == pytest.approx(-(1 - alpha) / 9.0)


@pytest.mark.parametrize("alpha", [0.0, 0.4, 1.0])
def test_reward_stall_power_with_saturated_error(make, alpha):
    env = _validation(make, alpha=alpha, power_model="stall")
    env.reset(options={"theta0_deg": 180.0})  # 170 deg from the 10 deg reference
    _, reward, _, _, info = env.step(np.array([0.5], np.float32))
    assert info["power_w"] == pytest.approx(2 * 12.0**2 / R_M)  # 34.2857 W
    assert info["e_norm"] == 1.0
    assert info["p_norm"] == pytest.approx(2 * 144 / R_M / 96)  # 0.357142857
    assert reward == pytest.approx(-(1 - alpha) - alpha * 2 * 144 / R_M / 96)
    _, reward, _, _, info = env.step(np.array([1.0], np.float32))
    assert info["power_w"] == pytest.approx(2 * 24.0**2 / R_M)  # 137 W > P_max: p saturates
    assert info["p_norm"] == 1.0
    assert reward == pytest.approx(-1.0)


def test_measured_power_at_rotor_steady_state(make):
    u = 6.0
    expected_w = 2 * u**2 * K_D / (R_M * K_D + K_T * K_M)  # 2.3645 W
    env = _validation(make, alpha=0.7)
    env.reset()
    for _ in range(30):  # 3 s = 20 rotor time constants
        _, reward, _, _, info = env.step(np.array([u / 24.0], np.float32))
    assert info["power_w"] == pytest.approx(expected_w, rel=1e-6)
    assert info["p_norm"] == pytest.approx(expected_w / 96.0, rel=1e-6)
    assert reward == pytest.approx(_hand_reward(0.7, info), rel=1e-6)


@pytest.mark.parametrize("alpha", [0.0, 0.25, 0.8])
def test_reward_matches_the_formula_over_a_training_episode(make, alpha):
    env = make(alpha=alpha, episode_seconds=30.0)
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(300):
        _, reward, _, _, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        assert -1.0 <= reward <= 0.0
        assert reward == pytest.approx(_hand_reward(alpha, info), abs=1e-12)


def test_beam_past_90_degrees_is_not_an_early_end(make):
    env = make(alpha=0.2, reference="validation", init_theta_deg=0.0, episode_seconds=20.0)
    env.reset()
    past, steps, trunc = False, 0, False
    while not trunc:
        obs, reward, term, trunc, info = env.step(np.ones(1, np.float32))
        steps += 1
        assert not term
        if abs(info["theta_deg"]) > 100.0:
            past = True
            assert info["e_norm"] == 1.0 and abs(obs[0]) == 1.0
            assert reward <= -(1 - 0.2)
    assert past and steps == 200


# -- episodes and seeding --------------------------------------------------------------
def test_validation_episode_is_exactly_the_800_step_profile(make):
    env = _validation(make)
    obs, info = env.reset(seed=123)
    assert obs[0] == 0.0 and obs[1] == 0.0 and info["theta_deg"] == 0.0
    refs, times, trunc, steps = [], [], False, 0
    while not trunc:
        _, _, term, trunc, info = env.step(np.array([0.1], np.float32))
        assert not term
        refs.append(info["theta_ref_deg"])
        times.append(info["time_s"])
        steps += 1
    assert steps == 800
    np.testing.assert_allclose(refs, np.repeat(VALIDATION_DEG, 100), atol=1e-12)
    assert times[0] == pytest.approx(0.1) and times[-1] == pytest.approx(80.0)
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(1, np.float32))


def test_validation_config_helper():
    cfg = EnvConfig.validation(0.3)
    assert (cfg.reference, cfg.init_theta_deg, cfg.episode_seconds, cfg.n_steps) == ("validation", 0.0, 80.0, 800)
    with pytest.raises(EnvConfigError) as exc:
        EnvConfig(alpha=0.3, reference="validation")  # 200 s of an 80 s profile
    assert exc.value.field == "episode_seconds"


def _rollout(env, seed, n=150):
    obs, info = env.reset(seed=seed)
    out = [obs.tobytes(), json.dumps(info, sort_keys=True)]
    rng = np.random.default_rng(99)
    for _ in range(n):
        obs, r, _, _, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        out += [obs.tobytes(), repr(r), json.dumps(info, sort_keys=True)]
    return out


@pytest.mark.parametrize("reference", ["train", "sine"])
def test_same_seed_same_episode_bit_for_bit(make, reference):
    ranges = {"K_sp": (0.013, 0.025), "k_f": (2.0e-6, 4.0e-6)}
    a = make(alpha=0.5, reference=reference, param_ranges=ranges)
    b = make(alpha=0.5, reference=reference, param_ranges=ranges)
    assert _rollout(a, 5) == _rollout(b, 5)
    assert _rollout(a, 5) == _rollout(a, 5)  # re-seeding the same instance
    assert _rollout(a, 6) != _rollout(b, 5)


def test_unseeded_resets_continue_the_seeded_stream(make):
    a, b = make(alpha=0.5), make(alpha=0.5)
    a.reset(seed=1)
    b.reset(seed=1)
    ref_a1, ref_b1 = a.reference_rad, b.reference_rad
    a.reset()
    b.reset()
    assert np.array_equal(a.reference_rad, b.reference_rad)
    assert not np.array_equal(a.reference_rad, ref_a1) and np.array_equal(ref_a1, ref_b1)


def test_random_initial_pitch_within_range(make):
    env = make(alpha=0.5, init_theta_deg=40.0)
    thetas = [env.reset(seed=s)[1]["theta_deg"] for s in range(40)]
    assert max(map(abs, thetas)) <= 40.0 and np.std(thetas) > 10.0


# -- plant parameters ---------------------------------------------------------------------
def _first_drop(env) -> float:
    env.reset(options={"theta0_deg": 20.0})
    _, _, _, _, info = env.step(np.zeros(1, np.float32))
    return 20.0 - info["theta_deg"]


def test_fixed_and_randomized_parameters_reach_the_fmu(make):
    # free fall from 20 deg over 0.1 s: drop ~ K_sp sin(20 deg) / J_p * dt^2 / 2, proportional to K_sp
    base = _first_drop(_validation(make))
    hand = math.degrees(K_SP * math.sin(math.radians(20)) / J_P * 0.1**2 / 2)
    assert base == pytest.approx(hand, rel=0.02)
    half = _first_drop(_validation(make, params={"K_sp": K_SP / 2}))
    assert half == pytest.approx(base / 2, rel=0.01)
    drawn = _validation(make, param_ranges={"K_sp": (K_SP / 4, K_SP / 4)})
    assert _first_drop(drawn) == pytest.approx(base / 4, rel=0.01)
    assert drawn.plant_params == {"K_sp": K_SP / 4}


def test_parameter_draws_lie_in_their_ranges(make):
    env = make(alpha=0.5, param_ranges={"J_p": (0.02, 0.03)})
    draws = [env.reset(seed=s)[1]["plant_params"]["J_p"] for s in range(30)]
    assert min(draws) >= 0.02 and max(draws) <= 0.03 and len(set(draws)) == 30


def test_python_backend_matches_the_fmu(make):
    kw = dict(alpha=0.4, episode_seconds=20.0, param_ranges={"K_sp": (0.013, 0.025)})
    a, b = make(**kw), make(backend="python", **kw)
    ra, rb = _rollout(a, 3, 190), _rollout(b, 3, 190)
    assert ra == rb  # same plant code, same floating-point operations


# -- configuration -------------------------------------------------------------------------
@pytest.mark.parametrize("alpha", [-0.01, 1.01, math.nan, math.inf, "0.5", None, True])
def test_alpha_outside_unit_interval_is_rejected(alpha):
    with pytest.raises(EnvConfigError) as exc:
        EnvConfig(alpha=alpha)
    assert exc.value.field == "alpha" and "alpha" in str(exc.value)
    with pytest.raises(EnvConfigError, match="alpha"):
        Aero2PitchEnv(alpha=alpha)


def test_alpha_bounds_are_accepted():
    assert EnvConfig(alpha=0).alpha == 0.0 and EnvConfig(alpha=1).alpha == 1.0
    assert isinstance(EnvConfig(alpha=1).alpha, float)


def test_gymnasium_make_rejects_bad_alpha(fmu):
    with pytest.raises(EnvConfigError, match="alpha"):
        gymnasium.make(ENV_ID, alpha=2.0, fmu=fmu)
    with pytest.raises(EnvConfigError, match="alpha: is required"):
        gymnasium.make(ENV_ID, fmu=fmu)


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"alpha": 0.5, "gamma": 0.9}, "gamma"),
        ({"alpha": 0.5, "dt": "0.1"}, "dt"),
        ({"alpha": 0.5, "dt": -0.1}, "dt"),
        ({"alpha": 0.5, "episode_seconds": 10.05}, "episode_seconds"),
        ({"alpha": 0.5, "reference": "ramp"}, "reference"),
        ({"alpha": 0.5, "power_model": "u2"}, "power_model"),
        ({"alpha": 0.5, "backend": "c"}, "backend"),
        ({"alpha": 0.5, "backend": "python", "fmu": "x.fmu"}, "fmu"),
        ({"alpha": 0.5, "init_theta_deg": -1.0}, "init_theta_deg"),
        ({"alpha": 0.5, "param_ranges": {"mass": [1, 2]}}, "param_ranges"),
        ({"alpha": 0.5, "param_ranges": {"K_sp": [0.03, 0.01]}}, "param_ranges['K_sp']"),
        ({"alpha": 0.5, "param_ranges": {"K_sp": 0.02}}, "param_ranges['K_sp']"),
        ({"alpha": 0.5, "params": {"K_sp": -1.0}}, "params['K_sp']"),
        ({"alpha": 0.5, "params": {"K_sp": 0.02}, "param_ranges": {"K_sp": [0.01, 0.03]}}, "param_ranges"),
        ({"alpha": 0.5, "omega_max": 0}, "omega_max"),
        ({"alpha": 0.5, "fmu": 3}, "fmu"),
    ],
)
def test_from_dict_names_the_bad_field(data, field):
    with pytest.raises(EnvConfigError) as exc:
        EnvConfig.from_dict(data)
    assert exc.value.field == field
    assert isinstance(exc.value, ValueError) and isinstance(exc.value, TwinError)


def test_defaults_follow_plant_md():
    cfg = EnvConfig(alpha=0.5)
    assert (cfg.dt, cfg.episode_seconds, cfg.n_steps, cfg.reference) == (0.1, 200.0, 2000, "train")
    assert (cfg.init_theta_deg, cfg.power_model, cfg.backend, cfg.fmu) == (40.0, "measured", "fmu", None)
    assert cfg.p_max_w == 2 * 24 * 2 and cfg.u_max_v == 24.0


def test_to_dict_is_json_and_round_trips():
    cfg = EnvConfig(alpha=0.25, fmu=Path("a/b.fmu"), param_ranges={"K_sp": (0.013, 0.025)}, params={"k_f": 3e-6})
    d = json.loads(json.dumps(cfg.to_dict()))
    assert d["fmu"] == "a/b.fmu" and d["param_ranges"] == {"K_sp": [0.013, 0.025]}
    assert EnvConfig.from_dict(d) == cfg


def test_kwargs_override_a_config(make):
    env = make(alpha=0.9)
    env2 = Aero2PitchEnv(env.config, alpha=0.1)
    try:
        assert env2.config.alpha == 0.1 and env2.config.fmu == env.config.fmu
    finally:
        env2.close()


def test_close_is_idempotent_and_stepping_a_closed_env_fails(make):
    env = _validation(make)
    env.reset()
    env.close()
    env.close()
    with pytest.raises(TwinError):
        env.step(np.zeros(1, np.float32))


def test_pickling_says_to_build_the_env_in_the_worker(make):
    import pickle

    with pytest.raises(TypeError, match="inside each worker"):
        pickle.dumps(make(alpha=0.5))


@pytest.mark.slow
def test_thousands_of_resets_reuse_one_fmu_instance_without_growing(make):
    import psutil

    env = make(alpha=0.5, episode_seconds=0.1)
    proc = psutil.Process()
    env.reset(seed=0)
    for _ in range(500):
        env.reset()
        env.step(np.zeros(1, np.float32))
    rss = proc.memory_info().rss
    for _ in range(2500):
        env.reset()
        _, _, _, trunc, _ = env.step(np.zeros(1, np.float32))
        assert trunc
    assert proc.memory_info().rss - rss < 8e6  # bytes: no per-episode leak


def test_step_before_reset_fails(make):
    with pytest.raises(ResetNeeded):
        make(alpha=0.5).step(np.zeros(1, np.float32))


# -- vendor-style FMUs with other variable maps ------------------------------------------------
_VENDOR_SLAVE = '''
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from vendor_pitch_plant import Aero2Params, Aero2Plant


class VendorPitch(Fmi2Slave):
    """Same physics, vendor names: pitch in degrees, no power output, currents I_a / I_b."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        self.phi_init, self.rate_init, self.gravity_k = 0.0, 0.0, 0.0204
        for name in ("phi_init", "rate_init", "gravity_k"):
            self.register_variable(Real(name, **fixed))
        self.Vin = 0.0
        self.register_variable(Real("Vin", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for name in ("pitch_deg", "pitch_rate", "I_a", "I_b"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))
        self._p = None

    def exit_initialization_mode(self):
        self._p = Aero2Plant(Aero2Params(K_sp=float(self.gravity_k)), theta0=math.radians(self.phi_init),
                             omega0=float(self.rate_init))
        self._publish()

    def do_step(self, current_time, step_size):
        self._p.step(self.Vin, step_size)
        self._publish()
        return True

    def _publish(self):
        p = self._p
        self.pitch_deg, self.pitch_rate, self.I_a, self.I_b = math.degrees(p.theta), p.omega, p.i0, p.i1
'''

_VENDOR_MAP = """
[signals]
input = "Vin"
theta = { name = "pitch_deg", scale = 0.017453292519943295 }
omega = "pitch_rate"
current0 = "I_a"
current1 = "I_b"

[parameters]
theta0 = "phi_init"
omega0 = "rate_init"
K_sp = "gravity_k"
"""


@pytest.fixture(scope="module")
def vendor_fmu(tmp_path_factory) -> tuple[str, str]:
    """A pythonfmu FMU with vendor names and units, and its variable map."""
    from pythonfmu import FmuBuilder

    import twin.plant

    src = tmp_path_factory.mktemp("vendor_src")
    (src / "vendor_pitch_slave.py").write_text(_VENDOR_SLAVE)
    shutil.copy2(twin.plant.__file__, src / "vendor_pitch_plant.py")
    out = tmp_path_factory.mktemp("vendor")
    try:
        fmu = FmuBuilder.build_FMU(src / "vendor_pitch_slave.py", dest=out, project_files=[src / "vendor_pitch_plant.py"])
    finally:
        for mod in ("vendor_pitch_slave", "vendor_pitch_plant"):
            sys.modules.pop(mod, None)
        while str(src) in sys.path:
            sys.path.remove(str(src))
    vmap = out / "vendor.toml"
    vmap.write_text(_VENDOR_MAP)
    return str(fmu), str(vmap)


def test_vendor_fmu_with_another_variable_map_drives_the_same_env(make, vendor_fmu):
    path, vmap = vendor_fmu
    kw = dict(alpha=0.6, episode_seconds=15.0, param_ranges={"K_sp": (0.013, 0.025)})
    vendor = make(fmu=path, variable_map=vmap, **kw)
    ours = make(backend="python", **kw)
    va, oa = _rollout(vendor, 4, 149), _rollout(ours, 4, 149)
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


def test_fmi3_vendor_fmu_drives_the_same_env(make, fmi3_fmu):
    """The twin engineer's FMI 3.0 FMU (pythonfmu3; degrees, normalized drive, power output)."""
    vmap = Path(__file__).resolve().parent / "data" / "pitchdeg.toml"
    kw = dict(alpha=0.3, episode_seconds=10.0, param_ranges={"K_sp": (0.013, 0.025)})
    vendor = make(fmu=str(fmi3_fmu), variable_map=str(vmap), **kw)
    ours = make(backend="python", **kw)
    vendor.reset(seed=8)
    ours.reset(seed=8)
    assert vendor.plant_params == ours.plant_params
    rng = np.random.default_rng(1)
    for _ in range(100):
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        ov, rv, _, tv, iv = vendor.step(a)
        oo, ro, _, to, io = ours.step(a)
        np.testing.assert_allclose(ov, oo, rtol=1e-5, atol=1e-6)
        assert iv["power_w"] == pytest.approx(io["power_w"], rel=1e-9, abs=1e-12)
        assert rv == pytest.approx(ro, rel=1e-9, abs=1e-12)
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
def test_ppo_trains_on_dummy_vec_env(fmu, tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([_env_fn(fmu, 0), _env_fn(fmu, 1)])
    try:
        _ppo(venv, tmp_path)
    finally:
        venv.close()


@pytest.mark.slow
def test_ppo_trains_on_subproc_vec_env(fmu, tmp_path):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([_env_fn(fmu, 0), _env_fn(fmu, 1)])
    try:
        _ppo(venv, tmp_path)
    finally:
        venv.close()
