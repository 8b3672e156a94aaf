"""How long a replayed repeated study takes (timing only: the table is SYNTHETIC).

    .venv/bin/python benchmarks/bench_replay.py [--repeats 3]

Builds, in a temp folder, a synthetic 21 alpha x 3 seed table from the fake
trial's objective function (``2 + 16 a^2``, ``3 + 60 (1 - a)^2``) times a
seeded +-5 % noise, then runs ``run_repeat`` with the paper's budget (grid of
11; MOBO 5 Sobol + 6 qLogNEHVI) against it. The metric values are
meaningless (no PPO was trained) and are not recorded; only wall times are.
Results: ``benchmarks/results/replay.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.config import StudyConfig  # noqa: E402
from mobo.repeat import run_repeat  # noqa: E402
from mobo.replay import ReplayTable  # noqa: E402
from records import Objectives, TrialResult  # noqa: E402


def synthetic_table(path: Path) -> ReplayTable:
    rng = np.random.default_rng(0)
    rows = []
    for k in range(21):
        a = k / 20
        for s in range(3):
            e, p = (
                (2 + 16 * a * a) * rng.uniform(0.95, 1.05),
                (3 + 60 * (1 - a) ** 2) * rng.uniform(0.95, 1.05),
            )
            rows.append(
                TrialResult(
                    trial_id=f"{k:04d}",
                    status="completed",
                    alpha=a,
                    seed=s,
                    objectives=Objectives(tracking_error_deg=e, power_w=p),
                )
            )
    t = ReplayTable(tuple(rows), tuple(f"synthetic-seed{r.seed}" for r in rows), (22.0, 70.0))
    t.save(path)
    return ReplayTable.load(path)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "plant.fmu").write_bytes(b"stand-in")
        table = synthetic_table(d / "table.json")
        cfg = StudyConfig(fmu=str(d / "plant.fmu"))  # the paper's budget: 11, 5 Sobol
        t0 = time.perf_counter()
        res = run_repeat(d / "rep", cfg, args.repeats, replay=table)
        wall = time.perf_counter() - t0
    out = {
        "command": f"benchmarks/bench_replay.py --repeats {args.repeats}",
        "note": "synthetic table (fake objective function + noise): timing only, metric values not recorded",
        "machine": {"cpus": os.cpu_count(), "load_avg_1m": os.getloadavg()[0]},
        "repeats": args.repeats,
        "sweeps": len(res.runs),
        "wall_s": wall,
        "wall_per_grid_plus_mobo_pair_s": wall / args.repeats,
    }
    (ROOT / "benchmarks" / "results").mkdir(parents=True, exist_ok=True)
    (ROOT / "benchmarks" / "results" / "replay.json").write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
