"""Ray executor costs: local Ray start-up, and the per-trial overhead of RayExecutor vs LocalExecutor.

    .venv/bin/python benchmarks/bench_ray.py [--trials 8] [--repeats 3]

A grid sweep of ``--trials`` fake trials (``tests/mobo/fake_trial.py``, no
sleep: the trial is a Python start-up plus two record writes) runs with one
worker through each executor, interleaved, ``--repeats`` times; the figure is
the sweep's wall time per trial. Ray runs as a local instance started once
(``ray.init(num_cpus=2)``), so the Ray figure includes the task round trip,
the scratch folder and the file transfer back, not the cluster start-up,
which is measured separately. Results: ``benchmarks/results/ray.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.config import StudyConfig  # noqa: E402
from mobo.ray_executor import RayExecutor  # noqa: E402
from mobo.sweep import run_sweep  # noqa: E402

FAKE = ROOT / "tests" / "mobo" / "fake_trial.py"


def _sweep(tmp: Path, name: str, trials: int, executor) -> float:
    (tmp / "plant.fmu").write_bytes(b"stand-in")
    cfg = StudyConfig(
        strategy="grid",
        budget=trials,
        reference_point=(20.0, 70.0),
        fmu=str(tmp / "plant.fmu"),
        trial_command=(sys.executable, str(FAKE), "{trial_dir}"),
    )
    t0 = time.perf_counter()
    run_sweep(tmp / name, cfg, executor=executor, out=None)
    return (time.perf_counter() - t0) / trials


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    import ray

    starts = []
    for _ in range(2):
        t0 = time.perf_counter()
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        ray.get(ray.remote(lambda: 1).remote())  # first task: a worker is up
        starts.append(time.perf_counter() - t0)
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    noop = ray.remote(lambda: None)
    ray.get(noop.remote())
    t0 = time.perf_counter()
    for _ in range(50):
        ray.get(noop.remote())
    task_rt = (time.perf_counter() - t0) / 50
    local, remote = [], []
    with tempfile.TemporaryDirectory() as d:
        for k in range(args.repeats):
            local.append(_sweep(Path(d), f"local{k}", args.trials, None))
            remote.append(_sweep(Path(d), f"ray{k}", args.trials, RayExecutor(address=None)))
    ray.shutdown()
    res = {
        "command": f"benchmarks/bench_ray.py --trials {args.trials} --repeats {args.repeats}",
        "machine": {
            "cpus": os.cpu_count(),
            "load_avg_1m": os.getloadavg()[0],
            "python": platform.python_version(),
            "ray": ray.__version__,
        },
        "ray_init_to_first_task_s": starts,
        "noop_task_round_trip_ms": task_rt * 1e3,
        "sweep_wall_per_trial_s": {"local": local, "ray": remote},
        "median_per_trial_s": {"local": statistics.median(local), "ray": statistics.median(remote)},
        "ray_overhead_per_trial_s": statistics.median(remote) - statistics.median(local),
    }
    out = ROOT / "benchmarks" / "results" / "ray.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
