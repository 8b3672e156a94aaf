"""End to end (slow): ``python -m rl train`` on a few thousand steps, then ``rl evaluate``;
evaluations recorded by processes at the same time all kept."""

from __future__ import annotations

import csv
import multiprocessing as mp
import shutil

import numpy as np
import pytest
from rl_helpers import rl_command

from records import read_result, sha256_file

SMALL = {
    "total_timesteps": 4096,
    "n_envs": 2,
    "n_steps": 512,
    "batch_size": 128,
    "n_epochs": 4,
    "eval_every": 2048,
    "progress": "log",
}


@pytest.fixture(scope="module")
def trained(tmp_path_factory, twin_fmu):
    from records import TrialRequest, write_request

    d = tmp_path_factory.mktemp("e2e") / "0001"
    tmp = tmp_path_factory.mktemp("tmpdir")
    write_request(
        d,
        TrialRequest(
            trial_id="0001",
            alpha=0.5,
            seed=1,
            fmu=str(twin_fmu),
            fmu_sha256=sha256_file(twin_fmu),
            train=SMALL,
        ),
    )
    p = rl_command("train", str(d), tmpdir=tmp)
    out, _ = p.communicate(timeout=300)
    assert p.returncode == 0, out
    return d, tmp, out


@pytest.mark.slow
def test_train_writes_every_artifact(trained):
    d, tmp, out = trained
    r = read_result(d)
    assert r.status == "completed" and r.training_steps == 4096
    assert set(r.artifacts) >= {"policy", "validation_trace", "learning_curve", "validation_curve"}
    for f in r.artifacts.values():
        assert (d / f).is_file(), f
    trace = np.genfromtxt(d / r.artifacts["validation_trace"], delimiter=",", names=True)
    assert trace.dtype.names == (
        "time_s",
        "theta_deg",
        "theta_ref_deg",
        "u_v",
        "power_w",
        "i0_a",
        "i1_a",
        "i0_start_a",
        "i1_start_a",
    )
    assert len(trace) == 800 and trace["time_s"][-1] == pytest.approx(80.0)
    assert r.objectives.tracking_error_deg == pytest.approx(
        np.abs(trace["theta_deg"] - trace["theta_ref_deg"]).mean()
    )
    assert r.objectives.power_w == pytest.approx(trace["power_w"].mean())
    with open(d / "logs" / "progress.csv") as f:
        progress = list(csv.DictReader(f))
    assert len(progress) == 4 and "train/value_loss" in progress[0]  # 4 PPO iterations of 1024
    assert [int(r["time/total_timesteps"]) for r in progress] == [1024, 2048, 3072, 4096]
    assert list(d.joinpath("logs").glob("events.out.tfevents.*"))
    curve = np.genfromtxt(d / "validation_curve.csv", delimiter=",", names=True)
    assert list(curve["timesteps"]) == [0, 2048, 4096]
    assert curve["power_w"][-1] == pytest.approx(r.objectives.power_w)
    assert not list(tmp.glob("SB3-*")), "SB3 left a temp folder"
    assert "steps/s" in out  # plain progress lines when not on a TTY
    assert r.extra["peak_rss_mb"] < 1500


@pytest.mark.slow
def test_rerun_is_a_no_op_and_force_reruns(trained):
    d, tmp, _ = trained
    before = (d / "result.json").read_bytes()
    p = rl_command("train", str(d), tmpdir=tmp)
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 0 and "already completed" in out
    assert (d / "result.json").read_bytes() == before


@pytest.mark.slow
def test_evaluate_on_a_copy_of_the_twin_reproduces_the_objectives(trained, tmp_path):
    d, _, _ = trained
    original = read_result(d)
    copy = tmp_path / "same_twin.fmu"
    shutil.copy2(original.env_config["fmu"], copy)
    p = rl_command("evaluate", str(d), "--fmu", str(copy))
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 0, out
    r = read_result(d)
    assert r.objectives == original.objectives  # original objectives untouched
    (entry,) = [e for e in r.extra["evaluations"] if e["label"] == "same_twin"]
    assert entry["objectives"]["tracking_error_deg"] == pytest.approx(
        original.objectives.tracking_error_deg, rel=1e-9
    )
    assert entry["objectives"]["power_w"] == pytest.approx(original.objectives.power_w, rel=1e-9)
    assert entry["fmu_sha256"] == original.fmu_sha256 and (d / entry["trace"]).is_file()
    # named plant and sets: the same FMU bytes, so the same plant, and the same test scores
    assert entry["scored_on"] == original.scored_on.model_dump(mode="json")
    assert entry["reference_set"] == "validation-v1"
    assert entry["test"]["reference_set"] == "test-v1" and len(entry["test"]["episodes"]) == 16
    assert entry["test"]["tracking_error_deg"] == pytest.approx(
        original.test.tracking_error_deg, rel=1e-9
    )
    for name, value in original.actuator.model_dump().items():
        assert entry["actuator"][name] == pytest.approx(value, rel=1e-9), name


@pytest.mark.slow
def test_evaluate_on_a_vendor_fmi3_fmu(trained, fmi3_fmu, pitchdeg_map):
    """Another exporter, names and units (FMI 3.0, degrees): same physics, same objectives."""
    d, _, _ = trained
    original = read_result(d)
    p = rl_command(
        "evaluate", str(d), "--fmu", str(fmi3_fmu), "--map", str(pitchdeg_map), "--label", "vendor"
    )
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 0, out
    (entry,) = [e for e in read_result(d).extra["evaluations"] if e["label"] == "vendor"]
    assert entry["fmu_sha256"] == sha256_file(fmi3_fmu) != original.fmu_sha256
    assert entry["scored_on"]["fmu_sha256"] == entry["fmu_sha256"]
    assert entry["scored_on"]["variable_map_sha256"] == sha256_file(pitchdeg_map)
    assert entry["objectives"]["tracking_error_deg"] == pytest.approx(
        original.objectives.tracking_error_deg, rel=1e-3
    )
    assert entry["objectives"]["power_w"] == pytest.approx(original.objectives.power_w, rel=1e-3)
    # no currents or rotor speeds in that FMU's map: its current metrics are unknown
    assert (
        entry["actuator"]["current_peak_a"] is None and entry["actuator"]["current_rms_a"] is None
    )
    assert entry["actuator"]["voltage_tv_v_per_s"] == pytest.approx(
        original.actuator.voltage_tv_v_per_s, rel=1e-3
    )


@pytest.mark.slow
def test_evaluate_without_policy_fails_cleanly(make_trial):
    from records import TrialResult, write_result

    d = make_trial()
    write_result(
        d,
        TrialResult(
            trial_id="x",
            status="completed",
            alpha=0.5,
            seed=0,
            objectives={"tracking_error_deg": 1.0, "power_w": 1.0},
        ),
    )
    p = rl_command("evaluate", str(d))
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 1 and "PolicyNotFoundError" in out


@pytest.mark.slow
def test_two_evaluations_started_together_both_land_in_the_record(trained, tmp_path):
    """Two ``rl evaluate`` processes on one trial, other labels: neither entry is lost."""
    d, _, _ = trained
    copy = tmp_path / "twin_copy.fmu"
    shutil.copy2(read_result(d).env_config["fmu"], copy)
    procs = [rl_command("evaluate", str(d), "--fmu", str(copy), "--label", lb) for lb in "LR"]
    for p in procs:
        out, _ = p.communicate(timeout=300)
        assert p.returncode == 0, out
    labels = [e["label"] for e in read_result(d).extra["evaluations"]]
    assert {"L", "R"} <= set(labels) and len(labels) == len(set(labels))


def _record_many(trial_dir: str, prefix: str, start: mp.synchronize.Event) -> None:
    from rl.reevaluate import record_evaluation

    start.wait()
    for i in range(30):
        record_evaluation(trial_dir, {"label": f"{prefix}{i}", "objectives": {}})


def test_evaluations_recorded_by_two_processes_at_once_are_all_kept(tmp_path):
    """The record step of ``rl evaluate`` from two processes started together, many times."""
    from records import TrialResult, write_result

    write_result(
        tmp_path,
        TrialResult(
            trial_id="0001",
            status="completed",
            alpha=0.5,
            seed=0,
            objectives={"tracking_error_deg": 1.0, "power_w": 1.0},
            extra={"evaluations": [{"label": "a0", "objectives": {"old": 1}}]},
        ),
    )
    ctx = mp.get_context("fork")
    start = ctx.Event()
    procs = [ctx.Process(target=_record_many, args=(str(tmp_path), p, start)) for p in "ab"]
    for p in procs:
        p.start()
    start.set()
    for p in procs:
        p.join(timeout=120)
        assert p.exitcode == 0
    evals = read_result(tmp_path).extra["evaluations"]
    assert sorted(e["label"] for e in evals) == sorted(f"{p}{i}" for p in "ab" for i in range(30))
    (a0,) = [e for e in evals if e["label"] == "a0"]
    assert a0["objectives"] == {}  # re-running a label replaces its entry
