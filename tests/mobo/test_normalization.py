"""What the metrics are measured against: declared normalizations, reference front files, fallbacks."""

from __future__ import annotations

import numpy as np
import pytest

from mobo.config import StudyConfig
from mobo.errors import StudyConfigError
from mobo.normalization import ReferenceFrontError, load_front, metric_basis
from mobo.replay import ReplayTable
from records import Objectives, TrialResult

REF = (22.0, 105.6)


def _row(alpha, seed, e, p):
    return TrialResult(
        trial_id="0000",
        status="completed",
        alpha=alpha,
        seed=seed,
        objectives=Objectives(tracking_error_deg=e, power_w=p),
    )


@pytest.fixture
def table(tmp_path):
    rows = (
        _row(0.0, 0, 3.0, 13.0),
        _row(0.0, 1, 3.2, 14.0),
        _row(0.5, 0, 4.0, 3.0),
        _row(1.0, 0, 20.0, 0.5),
    )
    t = ReplayTable(rows, ("s",) * 4, REF)
    return t.save(tmp_path / "table.json")


def test_load_front_from_a_replay_table_and_a_csv(tmp_path, table):
    front, what = load_front(table)
    # (3.2, 14) is dominated by (3, 13)
    np.testing.assert_array_equal(front, [[3.0, 13.0], [4.0, 3.0], [20.0, 0.5]])
    assert "replay table" in what and "3 points" in what
    csv = tmp_path / "front.csv"
    csv.write_text("alpha,tracking_error_deg,power_w\n0,3,13\n0.5,4,3\n0.6,5,4\n")
    front, what = load_front(csv)
    np.testing.assert_array_equal(front, [[3.0, 13.0], [4.0, 3.0]])
    assert "3 rows" in what


def test_load_front_errors_name_the_file(tmp_path):
    with pytest.raises(ReferenceFrontError, match=r"nope\.csv: reference front file not found"):
        load_front(tmp_path / "nope.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("error,power\n1,2\n")
    with pytest.raises(ReferenceFrontError, match=r"bad\.csv: .*tracking_error_deg, power_w"):
        load_front(bad)
    bad.write_text("tracking_error_deg,power_w\n1,x\n")
    with pytest.raises(ReferenceFrontError, match="not a number"):
        load_front(bad)
    (tmp_path / "b.json").write_text("{not json")
    with pytest.raises(ReferenceFrontError, match="not JSON"):
        load_front(tmp_path / "b.json")


def test_declared_normalization_wins_and_is_said(table):
    cfg = StudyConfig(ideal_point=(2.0, 0.0), nadir_point=(20.0, 15.0), reference_front=str(table))
    b = metric_basis(cfg, [(9.0, 9.0)])
    assert (b.normalization.ideal, b.normalization.nadir, b.normalization.source) == (
        (2.0, 0.0),
        (20.0, 15.0),
        "config",
    )
    assert b.declared and len(b.front) == 3 and "replay table" in b.front_source
    # a reference front alone gives the normalization too: its ideal and nadir
    b = metric_basis(StudyConfig(reference_front=str(table)), [(9.0, 9.0)])
    assert (b.normalization.ideal, b.normalization.nadir) == ((3.0, 0.5), (20.0, 13.0))
    assert b.normalization.source == "reference front"


def test_replay_table_then_pooled_results_said_so(table):
    t = ReplayTable.load(table)
    b = metric_basis(StudyConfig(), [(9.0, 9.0)], table=t)
    assert b.declared and (b.normalization.ideal, b.normalization.nadir) == (
        (3.0, 0.5),
        (20.0, 13.0),
    )
    b = metric_basis(StudyConfig(), [(2.0, 10.0), (5.0, 1.0), (6.0, 6.0)], what="two studies")
    assert not b.declared and b.normalization.source == "results"
    assert (b.normalization.ideal, b.normalization.nadir) == ((2.0, 1.0), (5.0, 10.0))
    text = " ".join(b.describe())
    assert (
        "Nothing was declared" in text and "two studies" in text and "after they were seen" in text
    )
    assert metric_basis(StudyConfig(), []) is None  # nothing declared, nothing to fall back on
    declared = metric_basis(StudyConfig(ideal_point=(0, 0), nadir_point=(1, 1)), [])
    assert declared.front is None and declared.normalization.source == "config"


@pytest.mark.parametrize(
    ("fields", "field"),
    [
        ({"ideal_point": (1.0, 2.0)}, "nadir_point"),
        ({"nadir_point": (1.0, 2.0)}, "ideal_point"),
        ({"ideal_point": (1.0, 2.0), "nadir_point": (3.0, 2.0)}, "nadir_point"),
        ({"ideal_point": (1.0,), "nadir_point": (3.0,)}, "ideal_point"),
        ({"ideal_point": (1.0, float("nan")), "nadir_point": (3.0, 4.0)}, "ideal_point"),
        ({"reference_front": ""}, "reference_front"),
        ({"min_spacing": 0.0}, "min_spacing"),
        ({"min_spacing": 0.6}, "min_spacing"),
    ],
)
def test_config_fields_are_validated(fields, field):
    with pytest.raises(StudyConfigError) as err:
        StudyConfig(**fields)
    assert err.value.field == field


def test_config_fields_from_toml(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(
        'ideal_point = [2.0, 0.0]\nnadir_point = [20.0, 15.0]\nreference_front = "f.csv"\n'
    )
    c = StudyConfig.from_toml(p)
    assert (c.ideal_point, c.nadir_point, c.reference_front) == ((2.0, 0.0), (20.0, 15.0), "f.csv")
    assert c.to_dict()["ideal_point"] == [2.0, 0.0]
    assert "ideal_point" not in c.identity()  # how results are measured, not what was run
    p.write_text("nadir_point = [20.0, 15.0]\n")
    with pytest.raises(StudyConfigError, match=r"s\.toml: field 'ideal_point'"):
        StudyConfig.from_toml(p)
