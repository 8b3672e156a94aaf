"""Time one default trial against the authors' setup, side by side.

    python benchmarks/bench_trial.py [--alphas 0.5] [--seed 0]

For each alpha, runs ``python -m rl train`` as separate processes, one after
the other: the default ``TrainConfig()``, the default's settings at the
authors' budget (150k), the same settings on the
``sb3`` backend at 141k, the ``TrainConfig.fast()`` candidate and
``TrainConfig.authors()`` (SB3 PPO defaults, 150k steps), and
reports the wall time of each whole process (imports, FMU load, training,
evaluation, record), the ratios to the authors' setup (wall and CPU time),
the trials' objectives, and each process's peak RSS
(``wait4`` rusage). The machine's load average is recorded too: on a shared
machine both runs see the same contention only roughly. Results go to
``benchmarks/results/bench_trial.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from records import TrialRequest, read_result, write_request  # noqa: E402
from rl.config import TrainConfig  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"


def run_trial_process(trial_dir: Path, train: dict, alpha: float, seed: int) -> dict:
    """Run one trial in a fresh process; wall time, peak RSS and its result."""
    write_request(
        trial_dir, TrialRequest(trial_id=trial_dir.name, alpha=alpha, seed=seed, train=train)
    )
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    with open(trial_dir / "trial.log", "w") as log:
        p = subprocess.Popen(
            [sys.executable, "-m", "rl", "train", str(trial_dir), "--force", "--progress", "log"],
            cwd=ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        _, status, usage = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    r = read_result(trial_dir)
    return {
        "status": r.status,
        "exit_code": p.returncode,
        "wall_s": round(wall, 2),
        "train_s": r.train_seconds,
        "eval_s": r.eval_seconds,
        "steps": r.training_steps,
        "steps_per_s": round(r.training_steps / r.train_seconds, 0) if r.train_seconds else None,
        "peak_rss_mb": round(usage.ru_maxrss / 1024.0, 1),
        "cpu_s": round(usage.ru_utime + usage.ru_stime, 2),
        "load_before": round(load0, 2),
        "load_after": round(os.getloadavg()[0], 2),
        "objectives": r.objectives.model_dump() if r.objectives else None,
        "error": r.error.message if r.error else None,
    }


def _fmu_exporter() -> str:
    """Which exporter built the twin FMU the trials step (the env's cost depends on it)."""
    from twin.build import build_fmu

    return build_fmu().exporter


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--alphas", type=lambda s: [float(x) for x in s.split(",")], default=[0.5])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--rounds", type=int, default=1, help="repeat, alternating the order (the load drifts)"
    )
    p.add_argument("--out", default=str(ROOT / "runs" / "bench_trial"))
    a = p.parse_args()
    setups = {
        "default": TrainConfig(),
        "default_150k": TrainConfig(total_timesteps=150_000),
        "sb3_141k": TrainConfig(backend="sb3", total_timesteps=141_312),
        "fast": TrainConfig.fast(),
        "authors": TrainConfig.authors(),
    }
    rows = []
    for alpha in a.alphas:
        row: dict = {"alpha": alpha, "seed": a.seed, "runs": {name: [] for name in setups}}
        for k in range(a.rounds):
            order = list(setups) if k % 2 == 0 else list(reversed(setups))  # alternate: load drifts
            for name in order:
                d = Path(a.out) / f"{name}-a{alpha:g}-s{a.seed}"
                run = run_trial_process(d, setups[name].to_dict(), alpha, a.seed)
                row["runs"][name].append(run)
                print(f"alpha={alpha:g} round {k} {name}: {json.dumps(run)}", flush=True)
        for name in setups:
            runs = row["runs"][name]
            row[name] = {
                key: round(sum(r[key] for r in runs) / len(runs), 2)
                for key in ("wall_s", "cpu_s", "train_s", "peak_rss_mb", "load_before")
            }
            row[name]["objectives"] = runs[-1]["objectives"]
        for name in setups:
            if name != "authors":
                row[f"{name}_wall_ratio"] = round(row[name]["wall_s"] / row["authors"]["wall_s"], 3)
                row[f"{name}_cpu_ratio"] = round(row[name]["cpu_s"] / row["authors"]["cpu_s"], 3)
                print(
                    f"alpha={alpha:g}: mean wall {name}/authors = {row[f'{name}_wall_ratio']:.3f}, "
                    f"cpu {row[f'{name}_cpu_ratio']:.3f}",
                    flush=True,
                )
        rows.append(row)
    out = {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "cpus": os.cpu_count(),
        "twin_fmu_exporter": _fmu_exporter(),
        "configs": {k: v.to_dict() for k, v in setups.items()},
        "runs": rows,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "bench_trial.json").write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {RESULTS / 'bench_trial.json'}")


if __name__ == "__main__":
    main()
