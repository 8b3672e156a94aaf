"""EnvConfig: defaults from plant.md, validation with typed errors naming the field, JSON round trip."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium
import pytest

from twin.env import ENV_ID, Aero2PitchEnv, EnvConfig, EnvConfigError
from twin.errors import TwinError


def test_validation_config_helper():
    cfg = EnvConfig.validation(0.3)
    assert (cfg.reference, cfg.init_theta_deg, cfg.episode_seconds, cfg.n_steps) == (
        "validation",
        0.0,
        80.0,
        800,
    )
    with pytest.raises(EnvConfigError) as exc:
        EnvConfig(alpha=0.3, reference="validation")  # 200 s of an 80 s profile
    assert exc.value.field == "episode_seconds"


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


def test_gymnasium_make_rejects_bad_alpha(twin_fmu):
    fmu = str(twin_fmu)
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
        (
            {"alpha": 0.5, "params": {"K_sp": 0.02}, "param_ranges": {"K_sp": [0.01, 0.03]}},
            "param_ranges",
        ),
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
    assert (cfg.init_theta_deg, cfg.power_model, cfg.backend, cfg.fmu) == (
        40.0,
        "measured",
        "fmu",
        None,
    )
    assert cfg.p_max_w == 2 * 24 * 2 and cfg.u_max_v == 24.0


def test_to_dict_is_json_and_round_trips():
    cfg = EnvConfig(
        alpha=0.25, fmu=Path("a/b.fmu"), param_ranges={"K_sp": (0.013, 0.025)}, params={"k_f": 3e-6}
    )
    d = json.loads(json.dumps(cfg.to_dict()))
    assert d["fmu"] == "a/b.fmu" and d["param_ranges"] == {"K_sp": [0.013, 0.025]}
    assert EnvConfig.from_dict(d) == cfg
