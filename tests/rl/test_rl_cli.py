"""``python -m rl`` as a real subprocess: --help, exit codes, SIGTERM/SIGINT mid-training."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest
from rl_helpers import ROOT, rl_command

from records import read_result


def test_help_is_fast_and_imports_nothing_heavy():
    code = (
        "import sys, time; t = time.perf_counter(); from rl.cli import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit: pass\n"
        "print(time.perf_counter() - t, 'torch' in sys.modules, 'stable_baselines3' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    seconds, torch, sb3 = out.stdout.split()[-3:]
    assert "train" in out.stdout and torch == "False" and sb3 == "False"
    assert float(seconds) < 0.5


def test_defaults_command_prints_the_config():
    out = subprocess.run(
        [sys.executable, "-m", "rl", "defaults", "--authors"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(out.stdout)["total_timesteps"] == 150_000


def test_bad_request_exits_2_naming_the_field(tmp_path):
    (tmp_path / "request.json").write_text('{"trial_id": "1", "alpha": 2.0, "seed": 0}')
    p = rl_command("train", str(tmp_path))
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 2 and "alpha" in out and not (tmp_path / "result.json").exists()


def test_broken_fmu_exits_1_with_failed_record(make_trial, tmp_path):
    bad = tmp_path / "broken.fmu"
    bad.write_bytes(b"\x00" * 100)
    d = make_trial(fmu=str(bad))
    p = rl_command("train", str(d))
    p.communicate(timeout=120)
    assert p.returncode == 1 and read_result(d).status == "failed"


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_mid_training_writes_interrupted_record(make_trial, tmp_path, sig, code, tiny_train):
    d = make_trial(
        train={
            **tiny_train,
            "total_timesteps": 10_000_000,
            "max_train_seconds": 120,
            "progress": "log",
        }
    )
    p = rl_command("train", str(d), tmpdir=tmp_path)
    try:
        progress = d / "logs" / "progress.csv"
        deadline = time.monotonic() + 90
        while not (
            progress.exists() and len(progress.read_text().splitlines()) >= 3
        ):  # 2 PPO iterations done
            assert p.poll() is None, p.stdout.read()
            assert time.monotonic() < deadline, "training did not start"
            time.sleep(0.1)
        p.send_signal(sig)
        out, _ = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == code, out
    r = read_result(d)
    assert r.status == "interrupted" and r.error.type == "TrialInterrupted"
    assert sig.name in r.error.message and r.error.signal == sig.name
    assert 0 < r.training_steps < 10_000_000 and r.objectives is None


def test_progress_none_wins_over_the_request(make_trial, tmp_path, tiny_train):
    d = make_trial(train={**tiny_train, "progress": "log"})
    p = rl_command("train", str(d), "--progress", "none", tmpdir=tmp_path)
    out, _ = p.communicate(timeout=300)
    assert p.returncode == 0, out
    assert "steps/s" not in out  # no progress line
    assert read_result(d).train_config["progress"] == "none"
    d2 = make_trial(train={**tiny_train, "progress": "log"})
    p = rl_command("train", str(d2), tmpdir=tmp_path)
    out, _ = p.communicate(timeout=300)
    assert p.returncode == 0 and "steps/s" in out  # the request's own setting otherwise


@pytest.mark.parametrize("what", ["fmu", "map"])
def test_evaluate_gives_one_line_for_a_bad_fmu_or_map(make_trial, tmp_path, what):
    from records import TrialResult, read_request, write_result

    d = make_trial()
    write_result(
        d,
        TrialResult(
            trial_id=read_request(d).trial_id,
            status="completed",
            alpha=0.5,
            seed=0,
            objectives={"tracking_error_deg": 1.0, "power_w": 2.0},
        ),
    )
    if what == "fmu":
        bad = tmp_path / "broken.fmu"
        bad.write_bytes(b"not a zip")
        args, named = ["--fmu", str(bad)], "NotAnFMUError"
    else:
        bad = tmp_path / "bad.toml"
        bad.write_text("[signals]\ninput = 3\n")
        args, named = ["--map", str(bad)], "VariableMapError"
    p = rl_command("evaluate", str(d), *args)
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 1, out
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1 and named in lines[0] and str(bad) in lines[0], out
    assert "Traceback" not in out


def test_defaults_into_a_closed_pipe_exits_quietly():
    """``python -m rl defaults | head -1``: no BrokenPipe traceback, 128 + SIGPIPE."""
    p = subprocess.Popen(
        [sys.executable, "-m", "rl", "defaults"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    p.stdout.close()  # the reader is gone before the first write
    err = p.stderr.read()
    p.stderr.close()
    assert p.wait(60) == 141 and err == b""


# -- policy files: a planted pickle in any slot runs nothing and gives one line ----------------
CKPT = "checkpoints/0000000128"


@pytest.fixture(scope="module")
def saved_trial(tmp_path_factory, twin_fmu, tiny_train_shared):
    """A tiny conditioned trial with a checkpoint after its first rollout."""
    from records import TrialRequest, write_request
    from rl.trial import run_trial

    d = tmp_path_factory.mktemp("saved") / "t"
    req = TrialRequest(
        trial_id="t",
        alpha=0.5,
        seed=2,
        fmu=str(twin_fmu),
        train=dict(tiny_train_shared),
        conditioning={"eval_alphas": [0.0, 1.0], "checkpoint_every": 128},
    )
    write_request(d, req)
    assert run_trial(d).status == "completed"
    return d


def _plant(saved_trial, tmp_path, slot: str, where: str):
    """A copy of the trial with ``where``'s ``slot`` file planted; ``(trial, marker, policy
    file to name, its sha256)``."""
    import shutil

    from rl_helpers import planted, sb3_zip_with

    from records import sha256_file

    d = tmp_path / "trial"
    shutil.copytree(saved_trial, d)
    marker = tmp_path / "marker"
    payload = planted(marker)
    s = d / where
    if slot in ("policy.zip", "vecnormalize.pkl"):  # a folder of the old format
        (s / "policy.json").unlink()
        (s / "policy.safetensors").unlink()
    if slot == "policy.zip":
        sb3_zip_with(payload, s / slot)
    else:
        (s / slot).write_bytes(payload)
    named = f"{where}/policy.zip" if slot == "policy.zip" else f"{where}/policy.safetensors"
    sha = sha256_file(d / named) if (d / named).is_file() else "1" * 64
    return d, marker, named.removeprefix("./"), sha


def _one_line(p, out: str) -> str:
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert p.returncode == 1 and len(lines) == 1 and "Traceback" not in out, out
    return lines[0]


SLOTS = ["policy.zip", "vecnormalize.pkl", "policy.json", "policy.safetensors"]


@pytest.mark.parametrize("slot", SLOTS)
def test_evaluate_runs_no_planted_pickle(saved_trial, tmp_path, slot):
    d, marker, _, _ = _plant(saved_trial, tmp_path, slot, ".")
    p = rl_command("evaluate", str(d))
    line = _one_line(p, p.communicate(timeout=120)[0])
    assert not marker.exists()
    assert ("PickledPolicyError" if slot in SLOTS[:2] else "PolicyFileError") in line
    if slot in SLOTS[:2]:
        assert f"python -m rl convert {d}`" in line
    else:
        assert str(d / slot) in line and "re-train the trial" in line


@pytest.mark.parametrize("where", [".", CKPT])
@pytest.mark.parametrize("slot", SLOTS)
def test_evaluate_front_runs_no_planted_pickle(saved_trial, tmp_path, slot, where):
    d, marker, named, _ = _plant(saved_trial, tmp_path, slot, where)
    p = rl_command("evaluate-front", str(d), "--alphas", "0,1", "--policy", named)
    line = _one_line(p, p.communicate(timeout=120)[0])
    assert not marker.exists() and str(d / where) in line
    if slot in SLOTS[:2]:
        assert f"python -m rl convert {d}`" in line


@pytest.mark.parametrize("where", [".", CKPT])
@pytest.mark.parametrize("slot", SLOTS)
def test_a_warm_start_runs_no_planted_pickle(
    saved_trial, tmp_path, slot, where, tiny_train, twin_fmu
):
    from records import TrialRequest, write_request

    d, marker, named, sha = _plant(saved_trial, tmp_path, slot, where)
    child = tmp_path / "child"
    parent = {"trial": str(d), "policy": named, "policy_sha256": sha}
    req = TrialRequest(
        trial_id="c",
        alpha=0.2,
        seed=0,
        fmu=str(twin_fmu),
        train=tiny_train,
        env={"observe_alpha": True},
        parent=parent,
    )
    write_request(child, req)
    p = rl_command("train", str(child))
    line = _one_line(p, p.communicate(timeout=120)[0])
    assert not marker.exists() and "ParentPolicyError" in line
    r = read_result(child)
    assert r.status == "failed" and r.error.type == "ParentPolicyError" and r.training_steps == 0
    if slot in SLOTS[:2]:
        assert f"python -m rl convert {d}`" in line


@pytest.mark.parametrize("name", ["policy.safetensors", "policy.json"])
def test_evaluate_gives_one_line_for_a_truncated_policy_file(saved_trial, tmp_path, name):
    import shutil

    d = tmp_path / "trial"
    shutil.copytree(saved_trial, d)
    raw = (d / name).read_bytes()
    (d / name).write_bytes(raw[: len(raw) // 2])
    p = rl_command("evaluate", str(d))
    line = _one_line(p, p.communicate(timeout=120)[0])
    assert f"PolicyFileError: {d / name}: " in line and "re-train the trial" in line


def test_pickles_beside_the_policy_files_are_never_read(saved_trial, tmp_path):
    import shutil

    from rl_helpers import planted, sb3_zip_with

    d = tmp_path / "trial"
    shutil.copytree(saved_trial, d)
    marker = tmp_path / "marker"
    payload = planted(marker)
    (d / "vecnormalize.pkl").write_bytes(payload)
    sb3_zip_with(payload, d / "policy.zip")
    p = rl_command("evaluate", str(d), "--label", "again")
    out, _ = p.communicate(timeout=300)
    assert p.returncode == 0, out
    assert json.loads(out.splitlines()[-1]) == read_result(saved_trial).objectives.model_dump()
    assert not marker.exists()


@pytest.mark.parametrize(
    "command", [("evaluate", "--label", "again"), ("evaluate-front", "--alphas", "0,1")]
)
def test_evaluations_write_nothing_through_a_link_in_the_trial_folder(
    saved_trial, tmp_path, command
):
    """A trial folder from elsewhere holding a link (here ``fronts/`` and the trace an
    evaluation would write) is refused with one line naming the link, exit 2, nothing written."""
    import shutil

    d = tmp_path / "trial"
    shutil.copytree(saved_trial, d)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "precious.csv").write_text("keep me\n")
    shutil.rmtree(d / "fronts", ignore_errors=True)
    (d / "fronts").symlink_to(outside)
    (d / "validation_trace.again.csv").symlink_to(outside / "precious.csv")
    before = (d / "result.json").read_bytes()
    p = rl_command(command[0], str(d), *command[1:])
    out, _ = p.communicate(timeout=120)
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1, out
    assert "symbolic link" in lines[0] and str(d) in lines[0]
    assert [x.name for x in outside.iterdir()] == ["precious.csv"]
    assert (outside / "precious.csv").read_text() == "keep me\n"
    assert (d / "result.json").read_bytes() == before
