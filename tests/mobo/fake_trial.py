"""A fake trial command for the sweep tests: ``python fake_trial.py <trial_dir>``.

It reads ``request.json`` through :mod:`records` like ``rl`` does, and
writes ``result.json`` with objectives and actuator metrics from a known
function of the reward weights ``(w_t, w_e, w_w)`` (tracking, energy, wear;
``(1 - alpha, alpha, 0)`` for a request without weights), a smooth front over
the whole simplex (each objective falls as its own weight grows)::

    tracking_error_deg = 2 + 16 * (w_e + w_w)**2        # = 2 + 16 alpha^2 on the paper's edge
    power_w            = 3 + 60 * (w_t + w_w)**2        # = 3 + 60 (1 - alpha)^2
    voltage_tv_v_per_s = 5 + 100 * (w_t + w_e)**2       # actuator metrics:
    current_peak_a     = 0.5 + 1.5 * w_t                #   tracking-heavy policies drive hard
    current_rms_a      = 0.2 + 0.8 * w_t
    saturation_share   = 0.6 * w_t**2
    current_limit_s    = 8 * max(0, w_t - 0.9)
    max_abs_pitch_deg  = 30 + 10 * w_t

Behaviour is set by ``request.train["fake"]`` (a dict, default ``{}``):

* ``sleep_s``: seconds to sleep before writing the result (default 0),
* ``sleep_ids``: ``{trial_id: seconds}`` overriding ``sleep_s`` for those trials
  (a slow trial that others finish beside),
* ``fail_ids``: trial ids that write a ``failed`` result,
* ``crash_ids``: trial ids that exit with code 3 and no result,
* ``invalid_ids``: trial ids that write a result that is not a valid record,
* ``selfkill_ids``: trial ids that SIGKILL themselves (a lost worker),
* ``abort_after_ids``: trial ids that write a completed result, then SIGABRT
  themselves (a crash at interpreter exit),
* ``deaf_ids``: trial ids that ignore SIGTERM (a trial stuck where no handler runs),
* ``no_actuator_ids``: trial ids whose completed result has no actuator metrics,
* ``calls_log``: file to which ``start <id>`` and ``done <id>`` lines are appended.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from records import (  # noqa: E402
    ActuatorMetrics,
    Objectives,
    TrialError,
    TrialResult,
    read_request,
    write_result,
)


def objectives(alpha: float) -> tuple[float, float]:
    return 2.0 + 16.0 * alpha**2, 3.0 + 60.0 * (1.0 - alpha) ** 2


def point(w_t: float, w_e: float, w_w: float) -> dict[str, float]:
    """Every metric at reward weights ``(w_t, w_e, w_w)`` (see the module docstring)."""
    return {
        "tracking_error_deg": 2.0 + 16.0 * (w_e + w_w) ** 2,
        "power_w": 3.0 + 60.0 * (w_t + w_w) ** 2,
        "voltage_tv_v_per_s": 5.0 + 100.0 * (w_t + w_e) ** 2,
        "current_peak_a": 0.5 + 1.5 * w_t,
        "current_rms_a": 0.2 + 0.8 * w_t,
        "saturation_share": 0.6 * w_t**2,
        "current_limit_s": 8.0 * max(0.0, w_t - 0.9),
        "max_abs_pitch_deg": 30.0 + 10.0 * w_t,
    }


def _log(path: str | None, text: str) -> None:
    if path:
        with open(path, "a") as f:
            f.write(text + "\n")
            f.flush()
            os.fsync(f.fileno())


def main(trial_dir: str) -> int:
    t0 = time.time()
    d = Path(trial_dir)
    req = read_request(d)
    fake = dict(req.train.get("fake", {}))
    if req.trial_id in fake.get("deaf_ids", []):
        import signal

        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _log(fake.get("calls_log"), f"start {req.trial_id} {os.getpid()}")
    tid = req.trial_id
    time.sleep(float(fake.get("sleep_ids", {}).get(tid, fake.get("sleep_s", 0.0))))
    if tid in fake.get("crash_ids", []):
        print("fake trial: crashing on purpose", file=sys.stderr)
        return 3
    if tid in fake.get("selfkill_ids", []):
        os.kill(os.getpid(), 9)
    if tid in fake.get("invalid_ids", []):
        (d / "result.json").write_text(
            '{"schema": "aero2-trial-result/1", "status": "completed"}\n'
        )
        return 0
    common = dict(
        trial_id=tid,
        alpha=req.alpha,
        seed=req.seed,
        wall_seconds=time.time() - t0,
        train_seconds=time.time() - t0,
    )
    if tid in fake.get("fail_ids", []):
        res = TrialResult(
            status="failed",
            error=TrialError(type="FakeError", message="failed on purpose"),
            **common,
        )
    else:
        w = req.reward_weights
        m = point(w["tracking"], w["energy"], w["wear"])
        e, p = m["tracking_error_deg"], m["power_w"]
        trace = d / "validation_trace.csv"
        with open(trace, "w") as f:
            f.write("time_s,theta_deg,theta_ref_deg,u_v,power_w\n")
            for k in range(50):
                f.write(
                    f"{k * 0.1:.1f},{10 * (1 - req.alpha) * k / 50:.4f},10.0,{12 * (1 - req.alpha):.3f},{p:.3f}\n"
                )
        actuator = None
        if tid not in fake.get("no_actuator_ids", []):
            actuator = ActuatorMetrics(
                **{k: v for k, v in m.items() if k in ActuatorMetrics.model_fields}
            )
        res = TrialResult(
            status="completed",
            objectives=Objectives(tracking_error_deg=e, power_w=p),
            actuator=actuator,
            artifacts={"validation_trace": "validation_trace.csv"},
            **common,
        )
    write_result(d, res)
    _log(fake.get("calls_log"), f"done {tid}")
    if tid in fake.get("abort_after_ids", []):
        os.kill(os.getpid(), 6)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
