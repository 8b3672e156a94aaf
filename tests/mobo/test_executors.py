"""The executor contract: a remote-style executor returning the folder content works like the local one."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import pytest
from mobo_helpers import fake_objectives

from mobo.errors import SweepError
from mobo.executors import Completion, Executor, LocalExecutor, TrialHandle, TrialSpec
from mobo.study import Study
from mobo.sweep import materialize_files, run_sweep


class CopyingExecutor(Executor):
    """Like a remote executor without a shared filesystem: runs in a scratch folder, returns its files."""

    def __init__(self, workers: int = 1):
        self.capacity = workers
        self._done: list[Completion] = []
        self._running: list[TrialHandle] = []

    def submit(self, spec: TrialSpec) -> TrialHandle:
        h = TrialHandle(spec, time.monotonic(), "now", worker="scratch")
        with tempfile.TemporaryDirectory() as scratch:
            shutil.copy(spec.trial_dir / "request.json", scratch)
            rc = subprocess.run(spec.argv(scratch), capture_output=True).returncode
            files = {
                str(p.relative_to(scratch)): p.read_bytes()
                for p in Path(scratch).rglob("*")
                if p.is_file()
            }
        files.pop("request.json")
        self._done.append(Completion(h, "exited", rc, time.monotonic() - h.started, files=files))
        return h

    def running(self):
        return [c.handle for c in self._done]

    def wait(self, timeout=None):
        done, self._done = self._done, []
        return done

    def shutdown(self, cancel=True):
        self._done = []


def test_remote_style_executor_gives_the_same_study(tmp_path, fake_config):
    run_sweep(tmp_path / "s", fake_config("grid", budget=3), executor=CopyingExecutor(), out=None)
    recs = Study.load(tmp_path / "s").records()
    assert all(r.completed for r in recs)
    assert [r.objectives for r in recs] == [
        pytest.approx(fake_objectives(a)) for a in (0.0, 0.5, 1.0)
    ]
    assert (recs[0].path / "validation_trace.csv").exists()  # the folder's content came back


def test_materialize_refuses_paths_outside_the_folder(tmp_path):
    with pytest.raises(SweepError, match="outside"):
        materialize_files(tmp_path, {"../evil": b"x"})
    materialize_files(tmp_path, {"sub/a.txt": b"a", "result.json": b'{"x": 1}'})
    assert (tmp_path / "sub" / "a.txt").read_bytes() == b"a" and (tmp_path / "result.json").exists()


def test_local_executor_shutdown_kills_the_trial_group(tmp_path):
    ex = LocalExecutor(workers=1, grace_s=2)
    spec = TrialSpec("0000", tmp_path, ("sh", "-c", "sleep 30 & sleep 30; echo {trial_dir}"))
    ex.submit(spec)
    assert ex.free == 0 and ex.wait(timeout=0.2) == []
    pid = ex._procs["0000"].popen.pid
    ex.shutdown()
    assert ex.running() == []
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # the background sleep is reaped by init shortly after
        try:
            os.killpg(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        raise AssertionError("the trial's process group outlived shutdown()")
    assert "sleep 30" in (tmp_path / "trial.log").read_text()
