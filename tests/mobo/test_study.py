"""The study folder's integrity: results that answer their request, no links out, ids matching
folders, ``--study .``, and the lock race with ``--fresh``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mobo_helpers import FAKE_TRIAL, calls

from mobo.errors import StudyError, StudyLockedError
from mobo.study import Study
from mobo.sweep import run_sweep
from records import TrialResult, read_request, read_result, write_result

ROOT = Path(__file__).resolve().parents[2]


def _swap_result(d: Path, **changes) -> None:
    """Replace the result in ``d`` by a completed one for another request (trial id / alpha)."""
    r = read_result(d)
    write_result(d, TrialResult.model_validate({**r.model_dump(by_alias=True), **changes}))


@pytest.mark.parametrize("changes", [{"alpha": 0.9}, {"trial_id": "0000"}])
def test_a_result_for_another_request_is_not_accepted_on_resume(tmp_path, fake_config, changes):
    """As if the sweep was killed between a trial writing a wrong result and its check."""
    config = fake_config("grid", budget=2)
    run_sweep(tmp_path / "s", config, out=None)
    d = tmp_path / "s" / "trials" / "0001"
    _swap_result(d, **changes)
    rec = Study.load(tmp_path / "s").records()[1]
    assert rec.result is None and not rec.final  # pending, and why
    assert "the request" in rec.result_error and "result.json" in rec.result_error
    run_sweep(tmp_path / "s", config, out=None)
    r = read_result(d)
    assert (r.trial_id, r.alpha, r.status) == ("0001", 1.0, "completed")
    assert [c for c in calls(tmp_path) if c[0] == "start"].count(("start", "0001")) == 2
    (kept,) = d.glob("result.json.corrupt-*")  # the wrong one kept beside
    assert all(getattr(read_result(kept), k) == v for k, v in changes.items())


def test_a_truncated_result_is_kept_aside_said_and_the_trial_run_again(tmp_path, fake_config):
    """A resumed sweep never trains over a corrupt record without a word."""
    import io

    config = fake_config("grid", budget=2)
    run_sweep(tmp_path / "s", config, out=None)
    d = tmp_path / "s" / "trials" / "0001"
    whole = (d / "result.json").read_bytes()
    (d / "result.json").write_bytes(whole[: len(whole) // 3])
    out = io.StringIO()
    run_sweep(tmp_path / "s", config, out=out)
    (kept,) = d.glob("result.json.corrupt-*")
    assert kept.read_bytes() == whole[: len(whole) // 3]
    (line,) = [ln for ln in out.getvalue().splitlines() if "warning" in ln]
    assert "trial 2 (0001)" in line and "result.json" in line and "not valid JSON" in line
    assert f"kept it as {kept.name}, running the trial again" in line
    assert read_result(d).status == "completed"
    assert [c for c in calls(tmp_path) if c[0] == "start"].count(("start", "0001")) == 2


def test_a_linked_trial_folder_is_refused(tmp_path, fake_config):
    """Another study's trial linked in would be accepted as this study's own."""
    config = fake_config("grid", budget=3)
    run_sweep(tmp_path / "a", config, out=None)
    run_sweep(tmp_path / "b", config, out=None)
    mine = tmp_path / "b" / "trials" / "0002"
    os.rename(mine, tmp_path / "b-0002-moved")
    os.symlink(tmp_path / "a" / "trials" / "0002", mine)
    with pytest.raises(StudyError, match=r"0002: is a symbolic link \(to .*a/trials/0002\)"):
        run_sweep(tmp_path / "b", config, out=None)


def test_a_trial_folder_linked_outside_is_refused_not_a_crash(tmp_path, fake_config):
    config = fake_config("grid", budget=2)
    run_sweep(tmp_path / "s", config, out=None)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "request.json").write_bytes(
        (tmp_path / "s" / "trials" / "0001" / "request.json").read_bytes()
    )
    target = tmp_path / "s" / "trials" / "0001"
    os.rename(target, tmp_path / "moved")
    os.symlink(outside, target)
    with pytest.raises(StudyError, match=r"is a symbolic link \(to .*outside"):
        run_sweep(tmp_path / "s", config, out=None)


def test_a_request_must_be_for_its_folder(tmp_path, fake_config):
    config = fake_config("grid", budget=2)
    run_sweep(tmp_path / "s", config, out=None)
    p = tmp_path / "s" / "trials" / "0001" / "request.json"
    data = json.loads(p.read_text())
    p.write_text(json.dumps({**data, "trial_id": "0007"}))
    with pytest.raises(StudyError, match=r"request is for trial '0007', but lies in folder '0001'"):
        Study.load(tmp_path / "s").records()
    assert read_request(p).trial_id == "0007"


def test_study_dot_and_study_dot_fresh(tmp_path):
    study = tmp_path / "here"
    study.mkdir()
    fmu = tmp_path / "x.fmu"
    fmu.write_bytes(b"x")
    cfg = tmp_path / "c.toml"

    def sweep(budget: int, *extra: str) -> subprocess.CompletedProcess:
        cfg.write_text(
            f'strategy = "grid"\nbudget = {budget}\nfmu = "{fmu}"\nreference_point = [22.0, 105.6]\n'
            f'trial_command = ["{{python}}", "{FAKE_TRIAL}", "{{trial_dir}}"]\n'
        )
        return subprocess.run(
            [sys.executable, "-m", "mobo", "sweep", "--study", ".", "--config", str(cfg), *extra],
            cwd=study,
            capture_output=True,
            text=True,
            timeout=120,
        )

    out = sweep(2, "--quiet")
    assert out.returncode == 0, out.stderr
    meta = json.loads((study / "study.json").read_text())
    assert meta["name"] == "here" and len(Study.load(study).records()) == 2
    out = sweep(3, "--quiet", "--fresh")
    assert out.returncode == 0, out.stderr
    assert len(Study.load(study).records()) == 3
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("here.discarded-")]
    assert len(aside) == 1 and len(Study.load(aside[0]).records()) == 2


def test_a_sweep_waiting_on_a_lock_moved_aside_by_fresh_does_not_run(tmp_path):
    """B waits on the study's lock; meanwhile the study is moved aside (as --fresh does) and a
    fresh one locked. When the old lock frees, B holds a file that is no longer the study's
    .lock: it must keep waiting for the real one, not run beside the fresh sweep."""
    path = tmp_path / "s"
    meta = {"schema": "aero2-study/1", "identity": {}}
    old = Study.create_or_resume(path, meta)
    outcome: dict[str, object] = {}

    def waiter() -> None:
        try:
            outcome["study"] = Study.create_or_resume(path, meta, lock_wait_s=2.0)
        except StudyLockedError as exc:
            outcome["error"] = exc

    b = threading.Thread(target=waiter)
    b.start()
    time.sleep(0.5)  # B has opened the old .lock and waits on it
    os.replace(path, tmp_path / "s.discarded-x")  # what --fresh does, holding the old lock
    fresh = Study.create_or_resume(path, meta)
    old.close()  # the old .lock frees: B's flock on it succeeds
    b.join(10)
    try:
        assert "study" not in outcome, "B runs beside the fresh sweep"
        assert isinstance(outcome.get("error"), StudyLockedError)
        assert f"sweep pid {os.getpid()}" in str(outcome["error"])
    finally:
        fresh.close()
        if "study" in outcome:
            outcome["study"].close()


def test_execution_settings_do_not_block_a_resume_and_old_studies_resume(tmp_path, fake_config):
    base = fake_config("grid", budget=2)
    shown = base.replace(train={**base.train, "progress": "log", "torch_threads": 1})
    run_sweep(tmp_path / "s", shown, out=None)
    quiet = base.replace(
        train={**base.train, "progress": "none", "torch_threads": 2, "max_train_seconds": 99.0}
    )
    run_sweep(tmp_path / "s", quiet, out=None)  # no StudyMismatchError
    assert "progress" not in quiet.identity()["train"]
    # a study.json written before: train with its execution fields, no variable_map_sha256
    p = tmp_path / "s" / "study.json"
    meta = json.loads(p.read_text())
    meta["identity"]["train"] = shown.train
    meta["identity"].pop("variable_map_sha256", None)
    p.write_text(json.dumps(meta))
    run_sweep(tmp_path / "s", quiet, out=None)
    from mobo.errors import StudyMismatchError

    with pytest.raises(StudyMismatchError) as err:  # what the trials compute still counts
        run_sweep(tmp_path / "s", quiet.replace(train={**quiet.train, "n_epochs": 3}), out=None)
    assert set(err.value.differences) == {"train"}


_MAP = '[signals]\ninput = "u"\ntheta = "theta"\nomega = "omega"\n'


def test_the_variable_map_is_recorded_and_part_of_the_identity(tmp_path, fake_config, dummy_fmu):
    from mobo.errors import StudyMismatchError
    from records import sha256_file
    from twin.varmap import DEFAULT_MAP_PATH

    config = fake_config("grid", budget=1)
    run_sweep(tmp_path / "builtin", config, out=None)
    meta = json.loads((tmp_path / "builtin" / "study.json").read_text())
    builtin = Path(DEFAULT_MAP_PATH).resolve()
    assert meta["variable_map"] == str(builtin)
    assert (
        meta["variable_map_sha256"]
        == sha256_file(builtin)
        == meta["identity"]["variable_map_sha256"]
    )
    req = read_request(tmp_path / "builtin" / "trials" / "0000")
    assert req.variable_map is None and req.variable_map_sha256 == sha256_file(builtin)

    beside = dummy_fmu.with_suffix(".toml")  # used implicitly, as twin does
    beside.write_text(_MAP)
    run_sweep(tmp_path / "beside", config, out=None)
    meta = json.loads((tmp_path / "beside" / "study.json").read_text())
    assert meta["variable_map"] == str(beside.resolve())
    req = read_request(tmp_path / "beside" / "trials" / "0000")
    assert req.variable_map is None and req.variable_map_sha256 == sha256_file(beside)
    beside.write_text(_MAP + 'power = "power"\n')  # another map: another study
    with pytest.raises(StudyMismatchError) as err:
        run_sweep(tmp_path / "beside", config.replace(budget=1), out=None)
    assert set(err.value.differences) == {"variable_map_sha256"}
