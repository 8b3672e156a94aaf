"""rl.trial.run_trial in-process: completed, failed, no-op, --force, schema errors."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rl_helpers import ROOT

from records import (
    TRACE_FILE,
    ActuatorMetrics,
    RecordError,
    TrialResult,
    read_request,
    read_result,
    sha256_file,
    write_result,
)
from rl.evaluate import read_trace
from rl.trial import run_trial


def test_tiny_trial_completes_and_objectives_match_its_trace(make_trial):
    d = make_trial(alpha=0.3, seed=2)
    r = run_trial(d)
    assert r.status == "completed" and read_result(d) == r
    assert (
        r.training_steps == 256 and r.train_config["n_envs"] == 2 and r.env_config["alpha"] == 0.3
    )
    trace = np.genfromtxt(d / TRACE_FILE, delimiter=",", names=True)
    assert len(trace) == 800
    assert r.objectives.tracking_error_deg == pytest.approx(
        np.mean(np.abs(trace["theta_deg"] - trace["theta_ref_deg"]))
    )
    assert r.objectives.power_w == pytest.approx(np.mean(trace["power_w"]))
    assert r.schema_ == "aero2-trial-result/3" and r.power_definition == "step_mean"
    # the held-out test set: 16 episodes of 800 steps, each its own rollout; the cost counts
    # the validation and every test rollout
    assert r.test.reference_set == "test-v1" and len(r.test.episodes) == 16
    assert r.test.env_steps == 16 * 800 and r.evaluation_steps == 800 + 16 * 800
    assert len({e.tracking_error_deg for e in r.test.episodes}) == 16
    assert r.scored_on.fmu_sha256 == sha256_file(r.env_config["fmu"])
    assert r.scored_on.power_definition == "step_mean"
    assert (d / "policy.safetensors").is_file() and (d / "logs" / "progress.csv").is_file()
    assert r.fmu_sha256 == sha256_file(r.env_config["fmu"])
    assert r.versions["stable-baselines3"] and r.wall_seconds >= r.train_seconds + r.eval_seconds
    assert r.versions["blas"].startswith("openblas ")  # the kernels its numbers depend on
    # the actuator metrics are those of the trace written (its currents included)
    assert r.actuator == ActuatorMetrics(
        **read_trace(d / TRACE_FILE).actuator_metrics(u_max_v=24.0, i_max_a=2.0)
    )
    assert r.actuator.current_peak_a is not None and r.actuator.voltage_tv_v_per_s > 0
    assert r.env_config["wear_weight"] == 0.0


def test_a_trial_trains_the_wear_term_behind_a_safety_layer(make_trial):
    """Reward weights with wear, a voltage-rate and a current limit: the trial trains, and its
    validation trace shows the limits holding and what they clipped."""
    env = {"voltage_rate_limit_v_per_s": 60.0, "current_limit_a": 1.2}
    weights = {"tracking": 0.5, "energy": 0.2, "wear": 0.3}
    d = make_trial(alpha=0.2, weights=weights, env=env)
    r = run_trial(d)
    assert r.status == "completed", r.error
    assert r.env_config["wear_weight"] == 0.3 and r.env_config["current_limit_a"] == 1.2
    trace = read_trace(d / TRACE_FILE)
    assert trace.u_cmd_v is not None and trace.rate_clip_v is not None
    steps = np.abs(np.diff(trace.u_v, prepend=0.0))
    assert steps.max() <= 6.0 * (1 + 1e-12)  # 60 V/s over 0.1 s, from 0 V
    np.testing.assert_allclose(
        trace.u_v, trace.u_cmd_v + trace.rate_clip_v + trace.current_clip_v, atol=1e-12
    )
    currents = np.abs([trace.i0_a, trace.i1_a, trace.i0_start_a, trace.i1_start_a])
    assert currents.max() <= 1.2 * (1 + 1e-12)
    assert r.actuator.current_peak_a <= 1.2 * (1 + 1e-12) and r.actuator.current_limit_s == 0.0
    assert r.actuator.voltage_tv_v_per_s == pytest.approx(steps.sum() / 80.0)


@pytest.mark.parametrize(
    ("conditioning", "shape"), [(None, (4,)), ({"eval_alphas": [0.0, 1.0]}, (5,))]
)
def test_a_trial_trains_and_validates_on_the_pitchs_sine_and_cosine(
    make_trial, conditioning, shape
):
    """The policy sees 3 entries + cos theta (+ alpha), in training and in validation: a
    validation env of another layout could not run the saved policy at all."""
    from rl.policy_io import read_policy

    fields = {} if conditioning is None else {"conditioning": conditioning}
    d = make_trial(alpha=0.3, env={"pitch_observation": "sincos"}, **fields)
    r = run_trial(d)
    assert r.status == "completed", r.error
    assert r.env_config["pitch_observation"] == "sincos"
    assert read_policy(d).build_model().observation_space.shape == shape
    assert len(np.genfromtxt(d / TRACE_FILE, delimiter=",", names=True)) == 800


def test_reward_weights_reach_the_env_config(make_trial):
    from rl.errors import TrialConfigError
    from rl.trial import build_env_config

    weights = {"tracking": 0.5, "energy": 0.3, "wear": 0.2}
    req = read_request(make_trial(alpha=0.3, weights=weights))
    cfg = build_env_config(req)
    assert (cfg.alpha, cfg.wear_weight) == (0.3, 0.2)
    assert build_env_config(read_request(make_trial(alpha=0.3))).wear_weight == 0.0
    same = read_request(make_trial(alpha=0.3, weights=weights, env={"wear_weight": 0.2}))
    assert build_env_config(same).wear_weight == 0.2
    other = read_request(make_trial(alpha=0.3, weights=weights, env={"wear_weight": 0.1}))
    with pytest.raises(TrialConfigError) as err:
        build_env_config(other)
    assert err.value.field == "env.wear_weight" and "weights.wear" in str(err.value)


def test_broken_fmu_gives_failed_record(make_trial, tmp_path):
    bad = tmp_path / "broken.fmu"
    bad.write_bytes(b"this is not a zip archive")
    d = make_trial(fmu=str(bad))
    r = run_trial(d)
    assert r.status == "failed" and read_result(d) == r
    assert r.error.type == "NotAnFMUError" and "broken.fmu" in r.error.message
    assert "Traceback" in r.error.traceback
    assert r.objectives is None and not (d / "policy.safetensors").exists()


def test_missing_fmu_gives_failed_record(make_trial, tmp_path):
    r = run_trial(make_trial(fmu=str(tmp_path / "nowhere.fmu")))
    assert r.status == "failed" and "nowhere.fmu" in r.error.message


def test_sha256_mismatch_fails_before_training(make_trial, twin_fmu):
    d = make_trial(fmu_sha256="0" * 64)
    r = run_trial(d)
    assert r.status == "failed" and r.error.type == "FMUChecksumError"
    assert r.fmu_sha256 == sha256_file(twin_fmu) and not (d / "policy.safetensors").exists()


def test_the_variable_map_used_is_recorded_and_checked(make_trial, twin_fmu, tmp_path):
    import shutil

    from twin.varmap import DEFAULT_MAP_PATH

    r = run_trial(make_trial())  # no map beside the FMU: the built-in names
    builtin = Path(DEFAULT_MAP_PATH).resolve()
    assert (r.variable_map, r.variable_map_sha256) == (str(builtin), sha256_file(builtin))
    fmu = tmp_path / "copy.fmu"
    shutil.copy2(twin_fmu, fmu)
    beside = fmu.with_suffix(".toml")
    beside.write_bytes(builtin.read_bytes())
    d = make_trial(fmu=str(fmu), variable_map_sha256="0" * 64)
    r = run_trial(d)
    assert r.status == "failed" and r.error.type == "VariableMapChecksumError"
    assert r.variable_map == str(beside.resolve()) and "copy.toml" in r.error.message
    assert not (d / "policy.safetensors").exists()


def test_matching_sha256_is_accepted(make_trial, twin_fmu):
    r = run_trial(make_trial(fmu_sha256=sha256_file(twin_fmu).upper()))
    assert r.status == "completed"


@pytest.mark.parametrize(
    ("where", "train", "env", "field"),
    [
        ("train", {"batch_size": "big"}, {}, "train.batch_size"),
        ("train", {"epochs": 3}, {}, "train.epochs"),
        ("env", {}, {"dt": -0.1}, "env.dt"),
        ("env", {}, {"alpha": 0.9}, "env.alpha"),
    ],
)
def test_bad_config_gives_failed_record_naming_the_field(make_trial, where, train, env, field):
    r = run_trial(make_trial(train=train, env=env))
    assert r.status == "failed" and r.error.type == "TrialConfigError"
    assert field in r.error.message


def test_invalid_request_raises_record_error_naming_the_field(tmp_path):
    d = tmp_path / "t"
    d.mkdir()
    (d / "request.json").write_text(
        '{"schema": "aero2-trial-request/1", "trial_id": "1", "alpha": "x", "seed": 0}'
    )
    with pytest.raises(RecordError) as err:
        run_trial(d)
    assert err.value.field == "alpha" and not (d / "result.json").exists()


def test_nan_reward_during_training_gives_failed_record(make_trial, monkeypatch):
    from twin.env import Aero2PitchEnv

    real = Aero2PitchEnv.step

    def step(self, action):
        obs, rew, term, trunc, info = real(self, action)
        return obs, (math.nan if self.elapsed_steps == 40 else rew), term, trunc, info

    monkeypatch.setattr(Aero2PitchEnv, "step", step)
    r = run_trial(make_trial())
    assert r.status == "failed" and r.error.type == "NonFiniteError" and "reward" in r.error.message
    assert 0 < r.training_steps < 256  # the steps done before the NaN, not the budget


def test_nan_power_in_validation_gives_failed_record(make_trial, monkeypatch):
    from twin.env import Aero2PitchEnv

    real = Aero2PitchEnv.step

    def step(self, action):
        out = real(self, action)
        if self.config.reference == "validation" and self.elapsed_steps == 500:
            out[4]["power_w"] = math.nan
        return out

    monkeypatch.setattr(Aero2PitchEnv, "step", step)
    d = make_trial()
    r = run_trial(d)
    assert r.status == "failed" and r.error.type == "NonFiniteError"
    assert "power_w" in r.error.message and "499" in r.error.message
    assert not (d / TRACE_FILE).exists()


def _fake_completed(d, request_alpha: float, trial_id: str | None = None) -> TrialResult:
    fake = TrialResult(
        trial_id=trial_id or read_request(d).trial_id,
        status="completed",
        alpha=request_alpha,
        seed=0,
        objectives={"tracking_error_deg": 1.0, "power_w": 2.0},
    )
    write_result(d, fake)
    return fake


def test_completed_trial_is_a_no_op(make_trial):
    d = make_trial(alpha=0.5)
    fake = _fake_completed(d, 0.5)
    before = (d / "result.json").stat().st_mtime_ns
    assert run_trial(d) == fake
    assert (d / "result.json").stat().st_mtime_ns == before
    assert not (d / "policy.safetensors").exists()


@pytest.mark.parametrize(("alpha", "trial_id"), [(0.9, None), (0.5, "other")])
def test_a_completed_result_for_another_request_does_not_count(make_trial, alpha, trial_id):
    d = make_trial(alpha=0.5)
    _fake_completed(d, alpha, trial_id)
    r = run_trial(d)
    assert r.status == "completed" and (r.alpha, r.trial_id) == (0.5, read_request(d).trial_id)
    assert (d / "policy.safetensors").is_file()


def test_force_reruns_a_completed_trial(make_trial):
    d = make_trial(alpha=0.5)
    fake = _fake_completed(d, 0.5)
    r = run_trial(d, force=True)
    assert r.status == "completed" and r != fake and r.objectives != fake.objectives
    assert read_result(d) == r and (d / "policy.safetensors").is_file()


@pytest.mark.parametrize("status", ["failed", "interrupted"])
def test_failed_or_interrupted_trial_runs_again(make_trial, status):
    d = make_trial()
    write_result(
        d,
        TrialResult(
            trial_id="x", status=status, alpha=0.5, seed=0, error={"type": "E", "message": "m"}
        ),
    )
    assert run_trial(d).status == "completed"


def _corrupt_files(d: Path) -> list[Path]:
    return sorted(d.glob("result.json.corrupt-*"))


def test_a_truncated_result_is_kept_aside_with_a_warning_then_trained_again(make_trial, caplog):
    d = make_trial(alpha=0.5)
    _fake_completed(d, 0.5)
    whole = (d / "result.json").read_bytes()
    (d / "result.json").write_bytes(whole[: len(whole) // 2])  # truncated on disk
    with caplog.at_level("WARNING", logger="rl"):
        r = run_trial(d)
    assert r.status == "completed" and read_result(d) == r
    (kept,) = _corrupt_files(d)
    assert kept.read_bytes() == whole[: len(whole) // 2]  # the bytes as they were
    (warning,) = [m for m in caplog.messages if "corrupt" in m]
    assert "result.json" in warning and "not valid JSON" in warning and kept.name in warning


def test_a_result_for_another_request_is_kept_aside_too(make_trial, caplog):
    d = make_trial(alpha=0.5)
    _fake_completed(d, 0.9)
    before = (d / "result.json").read_bytes()
    with caplog.at_level("WARNING", logger="rl"):
        assert run_trial(d).alpha == 0.5
    (kept,) = _corrupt_files(d)
    assert kept.read_bytes() == before
    assert any("alpha 0.9" in m and kept.name in m for m in caplog.messages)


def test_rl_train_says_so_on_stderr_when_it_keeps_a_corrupt_result(make_trial, tmp_path):
    """The command line: a warning line names the kept file; the trial runs (here it fails
    at once on a missing FMU, so nothing trains) and writes its own record."""
    from rl_helpers import rl_command

    d = make_trial(fmu=str(tmp_path / "nowhere.fmu"))
    (d / "result.json").write_text('{"schema": "aero2-trial-result/2", "trial_')
    p = rl_command("train", str(d))
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 1, out
    (kept,) = _corrupt_files(d)
    assert kept.read_text() == '{"schema": "aero2-trial-result/2", "trial_'
    (line,) = [ln for ln in out.splitlines() if "WARNING" in ln]
    assert f"kept it as {kept.name}, running the trial again" in line
    assert read_result(d).status == "failed"


# -- stopping: SIGTERM during setup, a trial stuck in an FMU call, the exit status -----------
def _trial_process(d, patch: str, grace: float = 1.0) -> subprocess.Popen:
    """``python -m rl train d`` with ``patch`` applied first, in its own session."""
    code = (
        f"import ctypes, sys, time\n{patch}\nfrom rl.cli import main\n"
        f"sys.exit(main(['train', {str(d)!r}, '--stop-grace', '{grace}']))\n"
    )
    return subprocess.Popen(
        [sys.executable, "-c", code],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


def _until(proc: subprocess.Popen, marker: str) -> list[str]:
    seen = []
    for line in proc.stdout:
        seen.append(line)
        if line.strip() == marker:
            return seen
    raise AssertionError(f"{marker!r} never printed:\n{''.join(seen)}")


def _stop_and_time(proc: subprocess.Popen, timeout: float = 20.0) -> tuple[int, float]:
    t0 = time.monotonic()
    os.kill(proc.pid, signal.SIGTERM)
    try:
        rc = proc.wait(timeout)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # the trial's session: any child left
        proc.stdout.close()
    return rc, time.monotonic() - t0


def test_sigterm_during_setup_stops_at_once_with_an_interrupted_record(make_trial):
    d = make_trial()
    proc = _trial_process(
        d,
        "import twin.env\n"
        "def slow_init(self, *a, **k):\n"
        "    print('setup', flush=True)\n"
        "    time.sleep(60)\n"
        "twin.env.Aero2PitchEnv.__init__ = slow_init\n",
    )
    _until(proc, "setup")
    rc, took = _stop_and_time(proc)
    assert rc == 128 + signal.SIGTERM and took < 10.0
    r = read_result(d)
    assert r.status == "interrupted" and r.error.type == "TrialInterrupted"
    assert r.error.signal == "SIGTERM"


def test_a_trial_stuck_in_an_fmu_call_is_killed_after_its_grace(make_trial):
    """SIGTERM cannot run a Python handler while the main thread is inside a C call (here
    libc's system(), which restarts its wait on signals): the watchdog kills the trial."""
    d = make_trial()
    proc = _trial_process(
        d,
        "import twin.fmu\n"
        "def stuck(self, values, dt):\n"
        "    print('stuck', flush=True)\n"
        "    ctypes.CDLL(None).system(b'sleep 60')\n"
        "twin.fmu.Binding.step = stuck\n",
        grace=1.0,
    )
    _until(proc, "stuck")
    time.sleep(0.5)  # let the main thread enter the C call
    rc, took = _stop_and_time(proc)
    assert rc == -signal.SIGKILL and 0.9 < took < 10.0


def test_exit_code_takes_the_signal_from_the_record():
    from records import TrialError
    from rl.trial import exit_code

    def interrupted(sig, message="interrupted by SIGINT"):
        err = TrialError(type="TrialInterrupted", message=message, signal=sig)
        return TrialResult(trial_id="0", status="interrupted", alpha=0.5, seed=0, error=err)

    assert exit_code(interrupted("SIGTERM")) == 143  # whatever the message says
    assert exit_code(interrupted("SIGINT", "interrupted by SIGTERM")) == 130
    assert exit_code(interrupted(None)) == 130


def test_the_record_names_the_blas_kernels_the_cpu_model_chose_or_the_override():
    """threadpoolctl reads which kernels numpy's OpenBLAS loaded; OPENBLAS_CORETYPE picks
    others (Sandybridge: AVX without AVX2 runs on every x86-64 CPU this project meets)."""
    from threadpoolctl import threadpool_info

    from rl.trial import numeric_kernels

    blas = [lib for lib in threadpool_info() if lib["user_api"] == "blas"]
    home = str(Path(np.__file__).resolve().parent)
    (lib,) = [lib for lib in blas if lib["filepath"].startswith(home)]
    assert numeric_kernels()["blas"] == f"openblas {lib['version']} {lib['architecture']}"
    if os.uname().machine != "x86_64":
        pytest.skip("OpenBLAS core types are named for x86-64")
    code = "import numpy; from rl.trial import numeric_kernels; print(numeric_kernels()['blas'])"
    env = {**os.environ, "OPENBLAS_CORETYPE": "Sandybridge"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert out.stdout.split()[-1] == "Sandybridge"
