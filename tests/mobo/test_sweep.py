"""The sweep with a fake trial command: records, failures, budget, resume after a kill, refusals."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mobo_helpers import calls, fake_objectives

from mobo.errors import StudyLockedError, StudyMismatchError
from mobo.study import Study
from mobo.sweep import run_sweep
from records import read_request, read_result

ROOT = Path(__file__).resolve().parents[2]


def test_grid_sweep_writes_the_records(tmp_path, fake_config):
    config = fake_config("grid", budget=5)
    summary = run_sweep(tmp_path / "grid", config, out=None)
    recs = Study.load(tmp_path / "grid").records()
    assert [r.alpha for r in recs] == [0.0, 0.25, 0.5, 0.75, 1.0]
    for r in recs:
        req = read_request(r.path)
        assert (req.trial_id, req.seed, req.study) == (f"{r.number:04d}", 0, "grid")
        assert (
            req.train == config.train
            and req.fmu == str(Path(config.fmu).resolve())
            and len(req.fmu_sha256) == 64
        )
        assert r.objectives == pytest.approx(fake_objectives(r.alpha))
        assert r.generator == "grid"
    assert summary.completed == 5 and summary.failed == 0
    # fronts of f(alpha) = (2 + 16 a^2, 3 + 60 (1-a)^2) at a = 0, .25, .5, .75, 1 -> HV to (22, 105.6), by hand:
    # points (2,63) (3,36.75) (6,18) (11,6.75) (18,3): 1*42.6 + 3*68.85 + 5*87.6 + 7*98.85 + 4*102.6
    assert summary.hypervolume == pytest.approx(42.6 + 206.55 + 438.0 + 691.95 + 410.4)
    meta = json.loads((tmp_path / "grid" / "study.json").read_text())
    assert meta["reference_point"]["tracking_error_deg"] == 22.0 and meta["budget"] == 5
    assert (tmp_path / "grid" / "summary.csv").read_text().count("\n") == 6


def test_failed_trials_are_records_and_count_against_the_budget(tmp_path, fake_config):
    config = fake_config(
        "grid", budget=6, fail_ids=["0001"], crash_ids=["0002"], invalid_ids=["0003"]
    )
    summary = run_sweep(tmp_path / "s", config, out=None)
    recs = Study.load(tmp_path / "s").records()
    assert len(recs) == 6 and all(r.final for r in recs)
    assert (summary.completed, summary.failed) == (3, 3)
    types = {r.trial_id: r.result.error.type for r in recs if r.result.status == "failed"}
    assert types == {"0001": "FakeError", "0002": "TrialCommandError", "0003": "InvalidResult"}
    crash = read_result(recs[2].path).error.message
    assert "code 3" in crash and "crashing on purpose" in crash
    assert (recs[3].path / "result.json.invalid").exists()
    # resuming a finished study runs nothing
    n_calls = len(calls(tmp_path))
    run_sweep(tmp_path / "s", config, out=None)
    assert len(calls(tmp_path)) == n_calls


def test_timeout_and_lost_worker(tmp_path, fake_config):
    config = fake_config("grid", budget=2, timeout=1.5, sleep_s=0.0, selfkill_ids=["0001"]).replace(
        max_lost_retries=1
    )
    slow = config.replace(train={"fake": {**config.train["fake"], "sleep_s": 30}})
    run_sweep(tmp_path / "t", slow.replace(budget=1), out=None)
    r = Study.load(tmp_path / "t").records()[0]
    assert r.result.status == "failed" and r.result.error.type == "TrialTimeout"
    run_sweep(tmp_path / "l", config, out=None)
    recs = Study.load(tmp_path / "l").records()
    assert recs[0].completed and recs[1].result.error.type == "TrialLost"
    assert [c for c in calls(tmp_path) if c == ("start", "0001")] == [
        ("start", "0001")
    ] * 2  # 1 + 1 retry


def test_completed_record_survives_a_crash_at_exit(tmp_path, fake_config):
    """A trial that wrote a completed result and then died by a signal is not re-run."""
    config = fake_config("grid", budget=2, abort_after_ids=["0000"])
    run_sweep(tmp_path / "a", config, out=None)
    recs = Study.load(tmp_path / "a").records()
    assert [r.result.status for r in recs] == ["completed", "completed"]
    assert [c for c in calls(tmp_path) if c == ("start", "0000")] == [("start", "0000")]


def test_resume_with_other_config_is_refused_unless_fresh(tmp_path, fake_config):
    run_sweep(tmp_path / "s", fake_config("grid", budget=2), out=None)
    with pytest.raises(StudyMismatchError) as info:
        run_sweep(tmp_path / "s", fake_config("grid", budget=3), out=None)
    assert set(info.value.differences) == {"budget"} and "refusing to resume" in str(info.value)
    with pytest.raises(StudyMismatchError, match="strategy"):
        run_sweep(tmp_path / "s", fake_config("mobo", budget=2), out=None)
    run_sweep(tmp_path / "s", fake_config("grid", budget=3), fresh=True, out=None)
    assert len(Study.load(tmp_path / "s").records()) == 3
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("s.discarded-")]
    assert len(aside) == 1 and len(Study.load(aside[0]).records()) == 2  # moved aside, not deleted
    # the CLI explains the refusal
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "mobo",
            "sweep",
            "--strategy",
            "mobo",
            "--study",
            str(tmp_path / "s"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1 and "refusing to resume" in out.stderr


def test_a_study_is_locked_while_a_sweep_runs(tmp_path, fake_config):
    meta = {"identity": {}, "schema": "aero2-study/1"}
    s = Study.create_or_resume(tmp_path / "s", meta)
    try:
        with pytest.raises(StudyLockedError):
            Study.create_or_resume(tmp_path / "s", meta, lock_wait_s=0.2)
        with pytest.raises(StudyLockedError):  # --fresh must not move a running study aside
            Study.create_or_resume(tmp_path / "s", meta, fresh=True, lock_wait_s=0.2)
        assert (tmp_path / "s" / "study.json").exists()
    finally:
        s.close()
    Study.create_or_resume(tmp_path / "s", meta).close()


def _start_sweep(tmp_path: Path, config, study: Path) -> subprocess.Popen:
    cfg = tmp_path / "study.toml"
    d = config.to_dict()
    lines = [
        f"{k} = {json.dumps(v)}" for k, v in d.items() if v is not None and not isinstance(v, dict)
    ]
    lines += ["[train.fake]"] + [f"{k} = {json.dumps(v)}" for k, v in d["train"]["fake"].items()]
    cfg.write_text("\n".join(lines) + "\n")
    return subprocess.Popen(
        [sys.executable, "-m", "mobo", "sweep", "--study", str(study), "--config", str(cfg)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def _wait_for(
    tmp_path: Path, event: tuple[str, str], proc: subprocess.Popen, timeout: float = 60
) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        for line in (
            (tmp_path / "calls.log").read_text().splitlines()
            if (tmp_path / "calls.log").exists()
            else []
        ):
            if tuple(line.split()[:2]) == event:
                return int(line.split()[2]) if event[0] == "start" else 0
        assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.05)
    raise AssertionError(f"no {event} within {timeout} s")


def _gone(pid: int, timeout: float = 10) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def test_sigkill_mid_trial_then_resume_repeats_nothing_and_loses_nothing(tmp_path, fake_config):
    config = fake_config("grid", budget=4, sleep_s=1.0)
    proc = _start_sweep(tmp_path, config, tmp_path / "g")
    try:
        _wait_for(tmp_path, ("done", "0000"), proc)
        child = _wait_for(tmp_path, ("start", "0001"), proc)
        proc.kill()  # SIGKILL the sweep while trial 0001 runs
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert _gone(child), "the orphaned trial must die with the sweep"
    recs = Study.load(tmp_path / "g").records()
    assert recs[0].completed and not recs[1].final  # request without result: pending
    run_sweep(tmp_path / "g", config, out=None)
    recs = Study.load(tmp_path / "g").records()
    assert [r.trial_id for r in recs] == ["0000", "0001", "0002", "0003"] and all(
        r.completed for r in recs
    )
    done = [tid for ev, tid in calls(tmp_path) if ev == "done"]
    assert sorted(done) == ["0000", "0001", "0002", "0003"]  # each completed exactly once
    assert [tid for ev, tid in calls(tmp_path) if ev == "start"].count(
        "0001"
    ) == 2  # re-run, same folder


def test_the_lock_error_names_the_trial_that_outlived_its_sweep(tmp_path, fake_config):
    """A trial deaf to SIGTERM keeps the inherited lock after its sweep is killed; a resumed
    sweep's error names that trial and its pid, and says its sweep is gone."""
    config = fake_config("grid", budget=2, sleep_s=60.0, deaf_ids=["0000"])
    proc = _start_sweep(tmp_path, config, tmp_path / "g")
    child = None
    try:
        child = _wait_for(tmp_path, ("start", "0000"), proc)
        sweep_pid = proc.pid
        proc.kill()
        proc.wait(10)
        time.sleep(0.5)  # the parent-death SIGTERM is ignored
        with pytest.raises(StudyLockedError) as err:
            Study.create_or_resume(tmp_path / "g", {"identity": {}}, lock_wait_s=0.3)
        assert ("trial", "0000", child, True) in err.value.holders
        assert ("sweep", None, sweep_pid, False) in err.value.holders
        msg = str(err.value)
        assert f"trial 0000 (pid {child})" in msg and f"sweep pid {sweep_pid}" in msg
        assert "no longer running" in msg
    finally:
        if proc.poll() is None:
            proc.kill()
        if child is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(child, signal.SIGKILL)


def test_sigterm_stops_the_sweep_and_its_trials(tmp_path, fake_config):
    config = fake_config("grid", budget=3, sleep_s=30)
    proc = _start_sweep(tmp_path, config, tmp_path / "g")
    try:
        child = _wait_for(tmp_path, ("start", "0000"), proc)
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 128 + signal.SIGTERM
    finally:
        if proc.poll() is None:
            proc.kill()
    assert b"re-run" in proc.stderr.read()
    assert _gone(child, timeout=2)
    rec = Study.load(tmp_path / "g").records()[0]
    assert not rec.final  # pending: re-run on resume


def test_the_plant_is_opened_before_the_first_trial(tmp_path, twin_fmu):
    """rl's trial command: a map beside the FMU that does not resolve, or an [env] the plant
    cannot run, fails the sweep before any folder is written, naming the field."""
    import shutil

    from mobo.config import StudyConfig
    from mobo.errors import StudyConfigError

    fmu = tmp_path / "vendor.fmu"
    shutil.copy2(twin_fmu, fmu)
    fmu.with_suffix(".toml").write_text('[signals]\ninput = "u"\n')  # theta and omega missing
    with pytest.raises(StudyConfigError) as err:
        run_sweep(tmp_path / "s1", StudyConfig(strategy="grid", fmu=str(fmu), budget=1), out=None)
    assert err.value.field == "variable_map" and "vendor.toml" in str(err.value)
    fmu.with_suffix(".toml").write_text(
        '[signals]\ninput = "u"\ntheta = "theta"\nomega = "omega"\n'  # no [parameters]: no theta0
    )
    with pytest.raises(StudyConfigError) as err:
        run_sweep(tmp_path / "s2", StudyConfig(strategy="grid", fmu=str(fmu), budget=1), out=None)
    assert "theta0" in str(err.value)
    assert not (tmp_path / "s1").exists() and not (tmp_path / "s2").exists()
