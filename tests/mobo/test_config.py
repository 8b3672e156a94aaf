"""StudyConfig: the paper's defaults, TOML reading, errors naming the field and the file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mobo.config import DEFAULT_TRIAL_COMMAND, StudyConfig
from mobo.errors import StudyConfigError

ROOT = Path(__file__).resolve().parents[2]


def test_defaults_are_the_paper():
    c = StudyConfig()
    assert (c.strategy, c.budget, c.n_sobol, c.workers) == ("mobo", 11, 5, 1)
    assert (
        c.trial_command == ("{python}", "-m", "rl", "train", "{trial_dir}") == DEFAULT_TRIAL_COMMAND
    )
    assert c.reference_point is None and c.train == {} and c.env == {}


def test_toml_round_trip_and_overrides(tmp_path):
    p = tmp_path / "study.toml"
    p.write_text(
        'strategy = "grid"\nbudget = 7\nseed = 3\nreference_point = [20.0, 100.0]\n'
        'trial_command = ["{python}", "x.py", "{trial_dir}"]\n'
        "[train]\ntotal_timesteps = 5000\n[env]\ndt = 0.1\n"
    )
    c = StudyConfig.from_toml(p, workers=2, budget=None)
    assert (c.strategy, c.budget, c.seed, c.workers) == ("grid", 7, 3, 2)
    assert c.reference_point == (20.0, 100.0)
    assert c.train == {"total_timesteps": 5000} and c.env == {"dt": 0.1}
    assert StudyConfig.from_dict(c.to_dict()) == c
    assert "n_sobol" not in c.identity() and "workers" not in c.identity()


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("budget = 0", "budget"),
        ('budget = "11"', "budget"),
        ('strategy = "random"', "strategy"),
        ("n_sobol = 12", "n_sobol"),
        ("workers = 0", "workers"),
        ("seed = -1", "seed"),
        ('trial_command = ["python", "-m", "rl"]', "trial_command"),
        ("reference_point = [1.0]", "reference_point"),
        ("reference_point = [1.0, -2.0]", "reference_point"),
        ("trial_timeout_s = 0", "trial_timeout_s"),
        ("budgte = 3", "budgte"),
        ("train = 3", "train"),
    ],
)
def test_bad_values_name_field_and_file(tmp_path, text, field):
    p = tmp_path / "bad.toml"
    p.write_text(text + "\n")
    with pytest.raises(StudyConfigError) as info:
        StudyConfig.from_toml(p)
    assert info.value.field == field
    assert info.value.path == p
    assert str(p) in str(info.value) and f"'{field}'" in str(info.value)


def test_missing_and_invalid_files(tmp_path):
    with pytest.raises(StudyConfigError, match="not found"):
        StudyConfig.from_toml(tmp_path / "nope.toml")
    (tmp_path / "x.toml").write_text("budget = = 3\n")
    with pytest.raises(StudyConfigError, match="not valid TOML"):
        StudyConfig.from_toml(tmp_path / "x.toml")


def test_trial_seed():
    assert StudyConfig(seed=4).trial_seed(3) == 4
    assert StudyConfig(seed=4, seed_per_trial=True).trial_seed(3) == 7


# -- [train] and [env]: checked when the config is loaded, for rl's trial command --------
@pytest.mark.parametrize(
    ("text", "field", "says"),
    [
        ("[train]\ntotal_timestep = 5000", "train.total_timestep", "unknown field"),
        ('[train]\nn_envs = "4"', "train.n_envs", "positive integer"),
        ("[train]\nbatch_size = 4096", "train.batch_size", "exceeds the rollout size"),
        ("[env]\nalpha = 1.5", "env.alpha", "set by the sweep"),
        ('[env]\nfmu = "x.fmu"', "env.fmu", "top-level fmu"),
        ("[env]\ndt = -0.1", "env.dt", "must be positive"),
        ('[env]\nreference = "bogus"', "env.reference", "must be one of"),
        ("[env]\ninit_theta_deg = 200", "env.init_theta_deg", "[0, 180]"),
        ("[env]\nparams = { K_spring = 0.01 }", "env.params", "unknown plant parameter"),
        ("[env]\nepisode_secs = 80", "env.episode_secs", "unknown field"),
        ('[env]\nbackend = "python"', "env.backend", "only backend = 'fmu'"),
        ("[train]\nsaturation_share_limit = 1.5", "train.saturation_share_limit", "[0, 1)"),
    ],
)
def test_bad_train_and_env_tables_fail_at_load(tmp_path, text, field, says):
    p = tmp_path / "study.toml"
    p.write_text(f'strategy = "grid"\n{text}\n')
    with pytest.raises(StudyConfigError) as info:
        StudyConfig.from_toml(p)
    assert info.value.field == field and info.value.path == p
    assert says in str(info.value) and str(p) in str(info.value)


def test_good_tables_load_and_other_trial_commands_get_them_verbatim(tmp_path):
    p = tmp_path / "study.toml"
    p.write_text(
        "[train]\ntotal_timesteps = 4096\nnet_arch = [32, 32]\n"
        '[env]\ninit_theta_deg = 0\nparam_ranges = { K_sp = [0.01, 0.02] }\nreference = "sine"\n'
    )
    c = StudyConfig.from_toml(p)
    assert c.train["net_arch"] == [32, 32] and c.env["param_ranges"] == {"K_sp": [0.01, 0.02]}
    own = StudyConfig(trial_command=("my-trial", "{trial_dir}"), train={"lr": "high"})
    assert own.train == {"lr": "high"}  # not rl's trial: not rl's schema


def test_loading_a_config_imports_neither_torch_nor_ax(tmp_path):
    p = tmp_path / "study.toml"
    p.write_text("[train]\ntotal_timesteps = 4096\n[env]\ninit_theta_deg = 10\n")
    code = (
        "import sys\nfrom mobo.config import StudyConfig\n"
        f"StudyConfig.from_toml({str(p)!r})\n"
        "print(sorted(m for m in ('torch', 'ax', 'botorch', 'stable_baselines3', 'rl') "
        "if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


# -- objectives, weights, constraints ----------------------------------------------------------

THREE = ["tracking_error_deg", "power_w", "voltage_tv_v_per_s"]


def test_objectives_and_constraints_are_parsed_at_load(tmp_path):
    p = tmp_path / "k.toml"
    p.write_text(
        'strategy = "grid"\nbudget = 66\n'
        'objectives = ["tracking_error_deg", "power_w", "voltage_tv_v_per_s"]\n'
        'constraints = ["current_peak_a <= 1.8", "saturation_share <= 0.2"]\n'
        "reference_point = [22.0, 105.6, 528.0]\n"
    )
    c = StudyConfig.from_toml(p)
    assert c.objectives == tuple(THREE)
    assert c.constraints == ("current_peak_a <= 1.8", "saturation_share <= 0.2")
    assert c.identity()["objectives"] == THREE
    assert c.identity()["constraints"] == list(c.constraints)
    assert StudyConfig.from_dict(c.to_dict()) == c


def test_old_configs_mean_the_papers_two_objectives(tmp_path):
    p = tmp_path / "old.toml"
    p.write_text('strategy = "grid"\nbudget = 11\nreference_point = [22.0, 105.6]\n')
    c = StudyConfig.from_toml(p)
    assert c.objectives == ("tracking_error_deg", "power_w") and c.constraints == ()
    # at their defaults they stay out of the identity, so a study made before them compares equal
    assert not {"objectives", "constraints", "grid_points"} & set(c.identity())


@pytest.mark.parametrize(
    "body, field, message",
    [
        (
            'objectives = ["tracking_error_deg", "current_peak_a"]',
            "objectives",
            "cannot be objectives",
        ),
        ('objectives = ["power_w"]', "objectives", "2 to 3 distinct"),
        (
            'constraints = ["current_peak_a <= 1.8", "bogus <= 1"]',
            "constraints[1]",
            "unknown metric",
        ),
        ('constraints = ["current_peak_a = 1.8"]', "constraints[0]", "must read"),
        ('constraints = ["power_w >= 2"]', "constraints[0]", "bound it with <="),
        ('constraints = "current_peak_a <= 1.8"', "constraints", "list of strings"),
        (
            "reference_point = [22.0, 105.6]\n" + f"objectives = {THREE!r}".replace("'", '"'),
            "reference_point",
            "3 positive numbers",
        ),
        (
            "ideal_point = [1.0, 1.0]\nnadir_point = [2.0, 2.0]\n"
            + f"objectives = {THREE!r}".replace("'", '"'),
            "ideal_point",
            "3 finite numbers",
        ),
    ],
)
def test_bad_objective_entries_name_the_file_and_the_entry(tmp_path, body, field, message):
    p = tmp_path / "bad.toml"
    p.write_text('strategy = "mobo"\n' + body + "\n")
    with pytest.raises(StudyConfigError, match=message) as err:
        StudyConfig.from_toml(p)
    assert err.value.field == field and err.value.path == p
    assert str(p) in str(err.value) and f"field '{field}'" in str(err.value)


def test_grid_budget_over_the_simplex_is_a_lattice_size(tmp_path):
    c = StudyConfig(strategy="grid", budget=66, objectives=tuple(THREE))
    assert c.grid_points is None
    StudyConfig(strategy="grid", budget=20, objectives=tuple(THREE), grid_points=11)  # a prefix
    with pytest.raises(StudyConfigError, match="not the size of a lattice") as err:
        StudyConfig(strategy="grid", budget=11, objectives=tuple(THREE))
    assert err.value.field == "budget"
    with pytest.raises(StudyConfigError, match="exceeds the 66 points"):
        StudyConfig(strategy="grid", budget=67, objectives=tuple(THREE), grid_points=11)
    with pytest.raises(StudyConfigError, match="grid_points"):
        StudyConfig(strategy="grid", budget=3, grid_points=1)


def test_the_conditioned_strategy_takes_a_constrained_training(tmp_path):
    """A conditioned training holds the constraint with one multiplier per weight cell
    (rl.constrained): the config loads, with the field passed to the trials as written."""
    p = tmp_path / "study.toml"
    for strategy in ("conditioned", "mobo"):
        p.write_text(f'strategy = "{strategy}"\n[train]\nsaturation_share_limit = 0.02\n')
        assert StudyConfig.from_toml(p).train == {"saturation_share_limit": 0.02}
