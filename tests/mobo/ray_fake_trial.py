"""A fake trial for the Ray executor tests: ``python ray_fake_trial.py <trial_dir>``.

It logs where it runs, then does what :mod:`fake_trial` does (objectives from
a known function of alpha), except for the trial ids listed in
``request.train["fake"]["kill_worker_once"]`` (``{trial_id: marker_file}``):
on the first attempt (no marker yet) it creates the marker and SIGKILLs its
parent, the Ray worker process running the task, as a node loss would end it.
Lines appended to ``calls_log``: ``dir <id> <trial_dir>``, ``fmu <id> <path> <sha256|missing>``, ``killworker <id> <pid>``,
then fake_trial's ``start <id> <pid>`` / ``done <id>``.
"""

from __future__ import annotations

import hashlib
import os
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import fake_trial  # noqa: E402

from records import read_request  # noqa: E402


def main(trial_dir: str) -> int:
    req = read_request(trial_dir)
    fake = dict(req.train.get("fake", {}))
    log = fake.get("calls_log")
    fake_trial._log(log, f"dir {req.trial_id} {Path(trial_dir).resolve()}")
    if req.fmu:
        fmu = Path(req.fmu)
        sha = hashlib.sha256(fmu.read_bytes()).hexdigest() if fmu.is_file() else "missing"
        fake_trial._log(log, f"fmu {req.trial_id} {fmu} {sha}")
    marker = fake.get("kill_worker_once", {}).get(req.trial_id)
    if marker and not Path(marker).exists():
        Path(marker).write_text(str(os.getppid()))
        fake_trial._log(log, f"killworker {req.trial_id} {os.getppid()}")
        os.kill(os.getppid(), signal.SIGKILL)
        time.sleep(60)  # PR_SET_PDEATHSIG ends this process with its worker
        return 9
    return fake_trial.main(trial_dir)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
