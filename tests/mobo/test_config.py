"""StudyConfig: the paper's defaults, TOML reading, errors naming the field and the file."""

from __future__ import annotations

import pytest

from mobo.config import DEFAULT_TRIAL_COMMAND, StudyConfig
from mobo.errors import StudyConfigError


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
