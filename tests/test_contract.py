"""The trial-record contract: the sweep's side writes a request, rl reads it; rl writes the result, the sweep reads it.

The sweep side uses only :mod:`records` and JSON (it never imports rl,
torch or stable-baselines3); the trial side is the real ``python -m rl train``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from records import (
    REQUEST_SCHEMA,
    RESULT_SCHEMA,
    TrialRequest,
    read_request,
    read_result,
    write_request,
)

ROOT = Path(__file__).resolve().parents[1]


def _train(d: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rl", "train", str(d)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_sweep_request_to_rl_result_to_sweep(tmp_path, twin_fmu, tiny_train):
    d = tmp_path / "trials" / "0007"
    req = TrialRequest(
        trial_id="0007",
        alpha=0.25,
        seed=3,
        fmu=str(twin_fmu),
        train=tiny_train,
        env={"episode_seconds": 50.0},
        study="contract",
    )
    write_request(d, req)
    done = _train(d)
    assert done.returncode == 0, done.stderr
    res = read_result(d)  # the sweep's reader validates rl's writing
    assert res.schema_ == RESULT_SCHEMA and res.status == "completed"
    assert (res.trial_id, res.alpha, res.seed) == ("0007", 0.25, 3)
    f1, f2 = res.objectives.as_tuple()
    assert f1 >= 0 and f2 >= 0
    assert {
        k: res.train_config[k] for k in tiny_train
    } == tiny_train  # the request's fields, verbatim
    assert res.env_config["episode_seconds"] == 50.0 and res.env_config["alpha"] == 0.25
    assert read_request(d) == req  # rl does not touch the request


def test_minimal_hand_written_request(tmp_path, twin_fmu, tiny_train):
    """A request as a non-Python sweep would write it: required fields only, plain JSON."""
    d = tmp_path / "t"
    d.mkdir()
    (d / "request.json").write_text(
        json.dumps(
            {
                "schema": REQUEST_SCHEMA,
                "trial_id": "t",
                "alpha": 1.0,
                "seed": 0,
                "fmu": str(twin_fmu),
                "train": tiny_train,
            }
        )
    )
    assert _train(d).returncode == 0
    raw = json.loads((d / "result.json").read_text())
    assert raw["schema"] == RESULT_SCHEMA and raw["status"] == "completed"
    assert set(raw["objectives"]) == {"tracking_error_deg", "power_w"}


def test_failed_result_is_readable_by_the_sweep(tmp_path, tiny_train):
    d = tmp_path / "t"
    write_request(
        d,
        TrialRequest(
            trial_id="t", alpha=0.5, seed=0, fmu=str(tmp_path / "missing.fmu"), train=tiny_train
        ),
    )
    done = _train(d)
    res = read_result(d)
    assert done.returncode == 1 and res.status == "failed" and res.objectives is None
    assert "missing.fmu" in res.error.message


def test_records_module_is_light():
    code = "import sys, records; print(any(m in sys.modules for m in ('torch', 'stable_baselines3', 'rl')))"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "False"


def test_records_are_readable_by_others(tmp_path):
    """Atomic writes must not leave mkstemp's 0600 mode on the record."""
    import os
    import stat

    from records import write_json_atomic

    old = os.umask(0o022)
    try:
        write_json_atomic(tmp_path / "r.json", {"a": 1})
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "r.json").stat().st_mode) == 0o644
