"""studies/plant_2dof.py: the operating point under a power budget, the 3-objective
hypervolume under the shared normalization, and what adding the LQI front raises it by."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from mobo.fronts_report import Front
from mobo.metrics import Normalization

STUDIES = Path(__file__).resolve().parents[2] / "studies"


@pytest.fixture
def script(monkeypatch):
    monkeypatch.syspath_prepend(str(STUDIES))  # it imports studies/headline.py's copy_study
    spec = importlib.util.spec_from_file_location("plant_2dof", STUDIES / "plant_2dof.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_operating_point_is_the_least_error_sum_under_the_budget(script):
    pts = np.array([[1.0, 9.0, 0.8], [2.0, 3.0, 1.5], [4.0, 2.0, 0.9], [0.5, 1.0, 3.0]])
    # under 1 W: (1, 9) sums 10, (4, 2) sums 6; under 2 W (2, 3) sums 5; under 5 W (0.5, 1)
    assert script.best_under_power(pts, 1.0).tolist() == [4.0, 2.0, 0.9]
    assert script.best_under_power(pts, 2.0).tolist() == [2.0, 3.0, 1.5]
    assert script.best_under_power(pts, 5.0).tolist() == [0.5, 1.0, 3.0]
    assert script.best_under_power(pts, 1.5).tolist() == [2.0, 3.0, 1.5]  # at most: counts
    assert script.best_under_power(pts, 0.7) is None


def test_the_hypervolume_of_two_points_by_hand(script):
    norm = Normalization((1.0, 2.0, 0.0), (3.0, 6.0, 10.0), "test")
    # normalized (0.1, 0.1, 0.6) and (0.6, 0.1, 0.1) against 1.1: boxes 1 x 1 x 0.5 and
    # 0.5 x 1 x 1, overlapping in 0.5 x 1 x 0.5
    pts = np.array([[1.2, 2.4, 6.0], [2.2, 2.4, 1.0]])
    assert script.normalized_hv(pts, norm) == pytest.approx(0.5 + 0.5 - 0.25)
    assert script.normalized_hv(pts[:1], norm) == pytest.approx(0.5)
    assert script.normalized_hv(np.zeros((0, 3)), norm) == 0.0


def _front(name, kind, points):
    return Front(
        name=name,
        title=name,
        kind=kind,
        points=np.array(points, float),
        env_steps=100,
        eval_steps=10,
        scored_on=None,
        reference_set="test-2dof-v1",
        objectives=("pitch_error_deg", "yaw_error_deg", "power_w"),
        plant="aero2-2dof",
    )


def test_the_lqi_adds_under_the_normalizations_of_both_fronts(script, monkeypatch):
    monkeypatch.setattr(script, "wall_seconds", lambda source: 7.0)
    # the second RL point is worse than the zero action (10, 10) in yaw: in the "all"
    # normalization only
    rl = _front("grid", "rl", [[1.0, 3.0, 6.0], [0.5, 50.0, 0.5]])
    lqi = _front("lqi-2dof", "lqr", [[3.0, 2.0, 1.0]])
    data = script.summary([rl, lqi], classical="lqi-2dof", zero=(10.0, 10.0))
    every, useful = data["normalizations"]["all"], data["normalizations"]["useful"]
    assert (every["ideal"], every["nadir"]) == ([0.5, 2.0, 0.5], [3.0, 50.0, 6.0])
    assert data["worse_than_zero"] == 1
    # useful: ideal (1, 2, 1), nadir (3, 3, 6); the first RL point scales to (0, 1, 1), the
    # LQI's to (1, 0, 0); against 1.1 their boxes are 1.1 x 0.1 x 0.1 and 0.1 x 1.1 x 1.1,
    # sharing 0.1 x 0.1 x 0.1 (the second RL point is outside the box)
    assert (useful["ideal"], useful["nadir"]) == ([1.0, 2.0, 1.0], [3.0, 3.0, 6.0])
    g, c = data["fronts"]
    assert g["hv"]["useful"] == pytest.approx(0.011) and c["hv"]["useful"] == pytest.approx(0.121)
    assert g["classical_adds"]["useful"] == pytest.approx(0.131 - 0.011)
    assert g["adds_to_classical"]["useful"] == pytest.approx(0.131 - 0.121)
    assert "classical_adds" not in c
    # at 1 W: the RL front's only point under it is the one that lets the yaw go
    assert g["at_power"] == {"1": [0.5, 50.0, 0.5], "2": [0.5, 50.0, 0.5]}
    assert c["at_power"]["1"] == [3.0, 2.0, 1.0]
    assert g["wall_seconds"] == 7.0
    says = script.verdicts(data)
    assert "useful normalization: lqi-2dof 0.1210 > grid 0.0110" in says[0]
    assert any("**grid** does not dominate the LQI front under either" in v for v in says)


def test_the_committed_page_renders_from_the_committed_records(script, tmp_path):
    """The page, its table and verdicts, from the records committed beside it (the zero
    action is scored again on the built-in FMU)."""
    docs = STUDIES.parent / "docs" / "results"
    rec = docs / "plant-2dof"
    out = tmp_path / "plant-2dof"
    studies = [str(rec / "records" / n) for n in ("grid", "mobo", "conditioned")]
    base = str(rec / "baselines" / "lqi-2dof.json")
    assert script.main(["--studies", *studies, "--baselines", base, "--out", str(out)]) == 0
    assert (tmp_path / "plant-2dof.md").read_text() == (docs / "plant-2dof.md").read_text()
