"""A fake trial command for the sweep tests: ``python fake_trial.py <trial_dir>``.

It reads ``request.json`` through :mod:`records` like ``rl`` does, and
writes ``result.json`` with objectives from a known function of alpha::

    tracking_error_deg = 2 + 16 * alpha**2
    power_w            = 3 + 60 * (1 - alpha)**2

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
* ``calls_log``: file to which ``start <id>`` and ``done <id>`` lines are appended.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from records import Objectives, TrialError, TrialResult, read_request, write_result  # noqa: E402


def objectives(alpha: float) -> tuple[float, float]:
    return 2.0 + 16.0 * alpha**2, 3.0 + 60.0 * (1.0 - alpha) ** 2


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
        e, p = objectives(req.alpha)
        trace = d / "validation_trace.csv"
        with open(trace, "w") as f:
            f.write("time_s,theta_deg,theta_ref_deg,u_v,power_w\n")
            for k in range(50):
                f.write(
                    f"{k * 0.1:.1f},{10 * (1 - req.alpha) * k / 50:.4f},10.0,{12 * (1 - req.alpha):.3f},{p:.3f}\n"
                )
        res = TrialResult(
            status="completed",
            objectives=Objectives(tracking_error_deg=e, power_w=p),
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
