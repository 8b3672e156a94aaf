"""The 2-DoF plant's LQI front (baselines.lqi_2dof) and its baseline record."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import baselines.lqi_2dof as lqi2
from baselines.build import build_fronts, plant_key
from records import (
    BaselineFront,
    BaselinePoint,
    RecordError,
    ScoredOn,
    read_baseline,
    set_objectives,
    write_baseline,
)
from twin.lqr_2dof import PitchYawLQI, design_model

ROOT = Path(__file__).resolve().parents[2]
SHA = "0" * 64
ON = ScoredOn(fmu_sha256=None, variable_map_sha256=None, power_definition="step_mean")


@pytest.mark.parametrize(("y", "s"), [(1.0, 1.0), (0.25, 30.0), (4.0, 0.3)])
def test_each_design_gain_is_the_discrete_riccati_solution(y, s):
    w = lqi2.design_weights(y, s)
    # the default weights (twin.lqr_2dof) scaled by hand: yaw terms by y, the voltage by s
    assert (w.theta, w.omega, w.z_theta) == (200.0, 5.0, 40.0)
    assert (w.psi, w.r, w.z_psi) == pytest.approx((100.0 * y, 5.0 * y, 20.0 * y))
    assert w.u == pytest.approx(0.02 * s)
    dt = 0.1
    A, B = design_model()
    # an independent discretization (scipy.signal's zero-order hold) and augmentation
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(6), np.zeros((6, 2))), dt, "zoh")
    Aa = np.block([[Ad, np.zeros((6, 2))], [np.zeros((2, 6)), np.eye(2)]])
    Aa[6, 0] = Aa[7, 2] = -dt
    Ba = np.vstack([Bd, np.zeros((2, 2))])
    Q = np.diag([200.0, 5.0, 100.0 * y, 5.0 * y, 0.0, 0.0, 40.0, 20.0 * y])
    R = 0.02 * s * np.eye(2)
    P = scipy.linalg.solve_discrete_are(Aa, Ba, Q, R)
    K = np.linalg.inv(R + Ba.T @ P @ Ba) @ Ba.T @ P @ Aa
    assert np.allclose(PitchYawLQI(dt=dt, weights=w).K, K, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan")])
def test_a_bad_design_factor_is_refused(bad):
    with pytest.raises(lqi2.BaselineInputError):
        lqi2.design_weights(bad, 1.0)
    with pytest.raises(lqi2.BaselineInputError):
        lqi2.design_weights(1.0, bad)


def _set(name, per_episode):
    keys = ("pitch_error_deg", "yaw_error_deg", "power_w")
    return set_objectives(name, SHA, [dict(zip(keys, e, strict=True)) for e in per_episode], 10)


#: validation objectives by (yaw emphasis, effort): by hand, (1, 10) is dominated by (1, 1)
#: (worse in all three) and (2, 1) by (2, 10); the other three trade off.
VALIDATION = {
    (1.0, 1.0): (2.0, 5.0, 3.0),
    (1.0, 10.0): (2.5, 6.0, 3.5),
    (1.0, 100.0): (6.0, 9.0, 0.5),
    (2.0, 1.0): (3.0, 4.0, 4.0),
    (2.0, 10.0): (3.0, 3.0, 2.0),
    (2.0, 100.0): (9.0, 8.0, 0.6),
}


def test_the_front_keeps_the_validation_non_dominated_designs(monkeypatch):
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    scored: list[tuple[str, tuple[float, float]]] = []

    def fake_score(ctrl, _cfg, reference_set="test"):
        w = ctrl._weights_for_test  # noqa: SLF001 - set below
        key = (w.psi / 100.0, w.u / 0.02)
        key = tuple(round(k, 9) for k in key)
        scored.append((reference_set, key))
        v = VALIDATION[key]
        if reference_set == "validation":
            return _set("validation-2dof-v1", [v])
        # 16 test episodes around half the validation values, each one distinct
        eps = [(v[0] / 2 + 0.1 * k, v[1] / 2 - 0.05 * k, v[2] / 2 + 0.01 * k) for k in range(16)]
        return _set("test-2dof-v1", eps)

    class Tagged(PitchYawLQI):
        def __init__(self, params, dt, weights):
            super().__init__(params, dt, weights)
            self._weights_for_test = weights

    monkeypatch.setattr(lqi2, "score_controller_2dof", fake_score)
    monkeypatch.setattr(lqi2, "PitchYawLQI", Tagged)
    from twin.env_2dof import PitchYawEnvConfig

    front = lqi2.lqi_2dof_front(
        PitchYawEnvConfig(backend="python"),
        yaw_emphasis_values=(1.0, 2.0),
        effort_values=(1.0, 10.0, 100.0),
    )
    kept = [(p.params["yaw_emphasis"], p.params["effort"]) for p in front.points]
    assert kept == [(1.0, 1.0), (1.0, 100.0), (2.0, 10.0), (2.0, 100.0)]
    objs = np.array([VALIDATION[k] for k in VALIDATION])
    (first, *_) = NonDominatedSorting().do(objs)
    assert sorted(tuple(objs[i]) for i in first) == sorted(VALIDATION[k] for k in kept)
    # every design on validation, only the kept ones on the test set
    assert [k for r, k in scored if r == "validation"] == list(VALIDATION)
    assert [k for r, k in scored if r == "test"] == kept
    assert front.validation_env_steps == 6 * 10 and front.test_env_steps == 4 * 10
    for p in front.points:
        v = VALIDATION[(p.params["yaw_emphasis"], p.params["effort"])]
        eps = np.array([[e.pitch_error_deg, e.yaw_error_deg, e.power_w] for e in p.test.episodes])
        assert eps.shape == (16, 3)
        # the means by hand: v/2 plus the mean of 0.1 k, -0.05 k, 0.01 k over k = 0..15
        want = (v[0] / 2 + 0.75, v[1] / 2 - 0.375, v[2] / 2 + 0.075)
        assert (p.test.pitch_error_deg, p.test.yaw_error_deg, p.test.power_w) == pytest.approx(want)
        assert np.allclose(eps.mean(axis=0), want)


def _record(points, plant="aero2-2dof"):
    return BaselineFront(
        name="lqi-2dof",
        kind="lqr",
        title="LQI, 2-DoF",
        causal=True,
        plant=plant,
        scored_on=ON,
        points=points,
        selection_env_steps=800,
        test_env_steps=sum(p.test.env_steps for p in points),
        seconds=1.0,
    )


def _point(test=None):
    return BaselinePoint(
        label="yaw emphasis 1, effort 1",
        params={"yaw_emphasis": 1.0, "effort": 1.0},
        test=test or _set("test-2dof-v1", [(1.0, 2.0, 3.0), (3.0, 4.0, 5.0)]),
        validation=_set("validation-2dof-v1", [(2.0, 5.0, 3.0)]),
    )


def test_a_2dof_record_round_trips_and_names_its_plant(tmp_path):
    rec = _record([_point()])
    path = write_baseline(tmp_path / "lqi-2dof.json", rec)
    raw = json.loads(path.read_text())
    assert raw["plant"] == "aero2-2dof" and "tracking_error_deg" not in raw["points"][0]["test"]
    back = read_baseline(path)
    assert back == rec and back.plant_name == "aero2-2dof"
    assert back.test_values == [(2.0, 3.0, 4.0)]  # the means of the two episodes, by hand
    with pytest.raises(ValueError, match="3 objectives"):
        _ = back.test_objectives


def test_a_record_whose_points_are_not_its_plants_is_refused(tmp_path):
    one_dof = set_objectives("test-v1", SHA, [(4.0, 2.0)], 800)
    with pytest.raises(ValueError, match="not plant 'aero2-2dof'"):
        _record([_point(one_dof)])
    with pytest.raises(ValueError, match="not plant 'aero2-1dof'"):
        _record([_point()], plant=None)
    with pytest.raises(ValueError, match="unknown plant"):
        _record([_point()], plant="aero3")
    raw = json.loads(_record([_point()]).model_dump_json(by_alias=True))
    raw["plant"] = None
    (tmp_path / "x.json").write_text(json.dumps(raw))
    with pytest.raises(RecordError):
        read_baseline(tmp_path / "x.json")


def test_the_committed_1dof_baseline_records_are_unchanged():
    paths = sorted((ROOT / "docs/results/headline/baselines").glob("*.json"))
    assert len(paths) >= 7
    for path in paths:
        rec = read_baseline(path)
        assert rec.plant is None and rec.plant_name == "aero2-1dof"
        assert len(rec.test_objectives) == len(rec.points)
        # what the record writes back is the file's content: no new field appears
        assert rec.model_dump(mode="json", by_alias=True) == json.loads(path.read_text())


def test_the_2dof_cache_key_differs_and_the_1dof_key_is_its_own():
    assert plant_key(ON, 0.1) == plant_key(ON, 0.1, "aero2-1dof")
    assert plant_key(ON, 0.1, "aero2-2dof") != plant_key(ON, 0.1)


def test_an_unknown_plant_or_front_is_refused(tmp_path):
    from baselines.errors import BaselineInputError

    with pytest.raises(BaselineInputError, match="unknown plant"):
        build_fronts(["lqi-2dof"], cache=tmp_path, plant="aero3")
    with pytest.raises(BaselineInputError, match="unknown front 'lqi'"):
        build_fronts(["lqi"], cache=tmp_path, plant="aero2-2dof")


def test_fronts_and_compare_refuse_a_2dof_record_in_one_line(tmp_path):
    from mobo.fronts_report import FrontsError, load_front, load_plant_front

    path = write_baseline(tmp_path / "lqi-2dof.json", _record([_point()]))
    with pytest.raises(FrontsError) as exc:
        load_front(path)
    assert "\n" not in str(exc.value) and "aero2-2dof" in str(exc.value)
    # in its plant's objectives it is one point: the means of its two test episodes
    front = load_plant_front(path)
    assert front.plant == "aero2-2dof" and front.kind == "lqr"
    assert front.objectives == ("pitch_error_deg", "yaw_error_deg", "power_w")
    assert front.points.tolist() == [[2.0, 3.0, 4.0]]
    assert (front.env_steps, front.eval_steps) == (800 + 10, 10)  # selection + test


def test_select_reads_a_2dof_record_as_2dof_points(tmp_path):
    from mobo.select import SelectError, candidates

    path = write_baseline(tmp_path / "lqi-2dof.json", _record([_point()]))
    (c,) = candidates([path])
    assert c.plant == "aero2-2dof"
    assert c.values == {"pitch_error_deg": 2.0, "yaw_error_deg": 3.0, "power_w": 4.0}
    one = sorted((ROOT / "docs/results/headline/baselines").glob("lqi.json"))
    with pytest.raises(SelectError, match="plants"):
        candidates([path, *one])


def test_select_chooses_among_2dof_baseline_points_by_hand(tmp_path):
    from mobo.select import PitchYawRequirement, select

    cheap = BaselinePoint(
        label="yaw emphasis 1, effort 100",
        params={"yaw_emphasis": 1.0, "effort": 100.0},
        test=_set("test-2dof-v1", [(6.0, 9.0, 0.5)]),
    )
    path = write_baseline(tmp_path / "lqi-2dof.json", _record([_point(), cheap]))
    # under 1 W only the cheap point meets; under 5 W both, and the least error sum (2 + 3
    # against 6 + 9) is the first point's
    _, rec = select([path], PitchYawRequirement(max_power_w=1.0))
    assert rec["plant"] == "aero2-2dof" and rec["chosen"]["load"]["point"] == 1
    _, rec = select([path], PitchYawRequirement(max_power_w=5.0))
    assert rec["chosen"]["load"]["point"] == 0
    assert rec["chosen"]["test_objectives"]["yaw_error_deg"] == pytest.approx(3.0)


def test_a_small_real_build_is_scored_on_test_2dof_and_cached(tmp_path):
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    small = {"lqi-2dof": {"yaw_emphasis_values": [1.0, 4.0], "effort_values": [1.0, 30.0]}}
    (first,) = build_fronts(["lqi-2dof"], cache=tmp_path, overrides=small, plant="aero2-2dof")
    rec = first.record
    assert not first.cached and rec.plant == "aero2-2dof"
    assert rec.config["designs"] == 4 and 1 <= len(rec.points) <= 4
    # 4 validation flights of 80 s at 0.1 s; 16 test episodes of 800 steps per kept point
    assert rec.selection_env_steps == 4 * 800
    assert rec.test_env_steps == len(rec.points) * 16 * 800
    val = np.array(
        [
            [p.validation.pitch_error_deg, p.validation.yaw_error_deg, p.validation.power_w]
            for p in rec.points
        ]
    )
    nd = NonDominatedSorting().do(val, only_non_dominated_front=True)
    assert sorted(nd) == list(range(len(rec.points)))  # no kept point dominates another
    for p in rec.points:
        assert p.test.reference_set == "test-2dof-v1" and len(p.test.episodes) == 16
        eps = np.array([[e.pitch_error_deg, e.yaw_error_deg, e.power_w] for e in p.test.episodes])
        assert np.allclose(eps.mean(axis=0), rec.test_values[rec.points.index(p)], rtol=1e-12)
    assert read_baseline(first.path) == rec
    (again,) = build_fronts(["lqi-2dof"], cache=tmp_path, overrides=small, plant="aero2-2dof")
    assert again.cached and again.record == rec


def test_the_cli_lists_the_2dof_front_and_refuses_a_1dof_name_for_it(tmp_path):
    import subprocess
    import sys

    run = [sys.executable, "-m", "baselines"]
    p = subprocess.run([*run, "list"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "lqi-2dof" in p.stdout and "--plant aero2-2dof" in p.stdout
    p = subprocess.run(
        [*run, "build", "--plant", "aero2-2dof", "--only", "pid-ff", "--cache", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and p.stdout == "" and p.stderr.strip().count("\n") == 0
    assert "unknown front 'pid-ff' of aero2-2dof" in p.stderr
