"""Each strategy's typed section (mobo.settings): what it holds, where it is read from, what
it refuses and when."""

from __future__ import annotations

import pytest

from mobo.config import StudyConfig
from mobo.errors import StudyConfigError
from mobo.settings import (
    STRATEGY_FIELDS,
    ConditionedSettings,
    GridSettings,
    MoboSettings,
    PerAlphaSettings,
)
from mobo.sweep import check_executor


def test_each_strategy_has_the_section_of_the_fields_it_reads():
    expected = {
        "grid": {"grid_points"},
        "grid-coarse": {"grid_points"},
        "mobo": {"n_sobol", "feasibility_guard", "reseed"},
        "extremes": {"min_spacing", "feasibility_guard", "reseed"},
        "ols": {"min_spacing", "feasibility_guard", "reseed"},
        "mobo-extremes": {"min_spacing", "feasibility_guard", "reseed"},
        "conditioned": {
            "conditioning",
            "finetune_strategy",
            "finetune_timesteps",
            "lowend_timesteps",
            "min_spacing",
            "restarts",
            "restart_error_deg",
            "finetunes",
        },
    }
    assert {name: set(fields) for name, fields in STRATEGY_FIELDS.items()} == expected
    kinds = {
        "grid": GridSettings,
        "mobo": MoboSettings,
        "ols": PerAlphaSettings,
        "conditioned": ConditionedSettings,
    }
    for name, kind in kinds.items():
        assert type(StudyConfig(strategy=name, budget=6).settings) is kind


def test_the_section_holds_the_study_values():
    c = StudyConfig(strategy="conditioned", budget=6, finetunes=2, min_spacing=0.1)
    assert c.settings == ConditionedSettings(
        min_spacing=0.1,
        conditioning=None,
        finetune_strategy="extremes",
        finetune_timesteps=102_400,
        lowend_timesteps=None,
        restarts=0,
        restart_error_deg=10.0,
        finetunes=2,
    )
    assert StudyConfig(n_sobol=3).settings == MoboSettings("none", 0, 3)


def test_a_strategy_table_is_the_same_study_as_the_flat_fields():
    flat = StudyConfig.from_dict({"strategy": "conditioned", "budget": 5, "finetunes": 3})
    table = StudyConfig.from_dict(
        {"strategy": "conditioned", "budget": 5, "conditioned": {"finetunes": 3}}
    )
    assert table == flat
    assert table.identity() == flat.identity()
    assert table.to_dict() == flat.to_dict()  # study.json stays flat
    same = StudyConfig.from_dict({"n_sobol": 2, "mobo": {"n_sobol": 2}})
    assert same.n_sobol == 2


def test_a_strategy_table_read_from_toml(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text('strategy = "mobo"\nbudget = 7\n[mobo]\nn_sobol = 4\n', encoding="utf-8")
    assert StudyConfig.from_toml(path).settings == MoboSettings("none", 0, 4)


@pytest.mark.parametrize(
    ("data", "field", "words"),
    [
        ({"mobo": {"min_spacing": 0.1}}, "mobo.min_spacing", "not a field of the mobo strategy"),
        ({"mobo": 3}, "mobo", "must be a table"),
        ({"n_sobol": 2, "mobo": {"n_sobol": 3}}, "mobo.n_sobol", "given twice"),
        (
            {"extremes": {"min_spacing": 0.1}, "conditioned": {"min_spacing": 0.2}},
            "conditioned.min_spacing",
            "given twice",
        ),
    ],
)
def test_a_bad_strategy_table_is_one_error_naming_the_key(tmp_path, data, field, words):
    with pytest.raises(StudyConfigError) as err:
        StudyConfig.from_dict(data, source=tmp_path / "s.toml")
    assert err.value.field == field
    assert words in str(err.value)
    assert "s.toml" in str(err.value)


def test_values_are_checked_whatever_the_strategy_and_the_rest_only_when_chosen():
    # a bad value of another strategy's field is refused (a --strategy override keeps it)
    for bad in ({"finetunes": -1}, {"n_sobol": 0}, {"min_spacing": 0.9}, {"grid_points": 1}):
        with pytest.raises(StudyConfigError) as err:
            StudyConfig(strategy="ols", budget=6, **bad)
        assert err.value.field == next(iter(bad))
    # checks against the study apply to the study's own strategy only
    StudyConfig(strategy="grid", budget=3, finetunes=5)  # 1 + 5 trials > 3: not conditioned
    with pytest.raises(StudyConfigError) as err:
        StudyConfig(strategy="conditioned", budget=3, finetunes=5)
    assert err.value.field == "budget"
    StudyConfig(strategy="ols", budget=3, n_sobol=5)  # n_sobol > budget: not mobo
    with pytest.raises(StudyConfigError) as err:
        StudyConfig(strategy="mobo", budget=3, n_sobol=5)
    assert err.value.field == "n_sobol"
    StudyConfig(strategy="mobo", budget=6, grid_points=2)  # the 2-point grid has 2 < 6 points
    with pytest.raises(StudyConfigError) as err:
        StudyConfig(strategy="grid", budget=6, grid_points=2)
    assert err.value.field == "budget"


def test_only_the_conditioned_strategy_starts_trials_from_other_trials():
    assert StudyConfig(strategy="conditioned", budget=2).warm_starts
    assert not StudyConfig(strategy="conditioned", budget=1).warm_starts
    assert not StudyConfig(strategy="ols", budget=2).warm_starts
    assert StudyConfig(strategy="ols", budget=2, warm_start="nearest").warm_starts

    class NoLineage:
        refuses_lineage = "this executor cannot carry a policy between trials"

    with pytest.raises(StudyConfigError) as err:
        check_executor(StudyConfig(strategy="conditioned", budget=1), NoLineage())
    assert err.value.field == "strategy"
    check_executor(StudyConfig(strategy="ols", budget=2), NoLineage())
