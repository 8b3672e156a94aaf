"""Benchmark of the sweep itself (not of training): MOBO suggestion time and sweep overhead.

1. **Time per MOBO suggestion**: ``MoboStrategy.suggest`` (Ax client rebuilt
   from the records, then ``get_next_trials``) on records of the fake
   objective with 5..10 completed trials, i.e. the 6 qLogNEHVI calls of the
   paper's sweep; plus one Sobol suggestion.
2. **Sweep overhead**: a full 11-trial sweep (grid, then MOBO) whose trial
   command is a fake that sleeps ``--trial-seconds`` and writes a result.
   Overhead = sweep wall time minus the trials' own wall times (each from
   process start to exit, as the executor measures it), as a share of the
   sweep's wall time. Goal: under 3 % for realistic trial durations.

    nice .venv/bin/python benchmarks/bench_sweep.py [--trial-seconds 60] [--skip-sweeps]

Prints a summary and writes ``benchmarks/results/sweep.json``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "mobo"))

from mobo_helpers import FAKE_TRIAL, fake_objectives, make_study  # noqa: E402

from mobo.config import StudyConfig  # noqa: E402
from mobo.strategies import MoboStrategy, bo_optimizer  # noqa: E402
from mobo.study import Study  # noqa: E402
from mobo.sweep import run_sweep  # noqa: E402
from records import write_json_atomic  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "sweep.json"  # --out to write elsewhere
REF = (22.0, 105.6)


def bench_suggestions(tmp: Path, repeats: int) -> dict:
    alphas = [0.4751, 0.5601, 0.9878, 0.0395, 0.2459, 0.0, 0.1385, 0.7092, 0.3409, 0.0883]
    gens = ["Sobol"] * 5 + ["BoTorch"] * 5
    make_study(
        tmp / "recs",
        "mobo",
        [(a, g, fake_objectives(a)) for a, g in zip(alphas, gens, strict=True)],
        REF,
    )
    recs = Study.load(tmp / "recs").records()
    strat = MoboStrategy(StudyConfig(budget=11), REF)
    t0 = time.perf_counter()
    strat.suggest([], 1)
    first_sobol = time.perf_counter() - t0  # includes importing Ax
    t0 = time.perf_counter()
    strat.suggest(recs[:5], 1)
    first_bo = time.perf_counter() - t0  # first qLogNEHVI call in the process (extension load)
    per_k = {}
    for k in range(5, 11):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            strat.suggest(recs[:k], 1)
            times.append(time.perf_counter() - t0)
        per_k[k] = times
    sobol = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        strat.suggest(recs[:2], 1)
        sobol.append(time.perf_counter() - t0)
    flat = [t for v in per_k.values() for t in v]
    return {
        "first_sobol_call_s_incl_ax_import": first_sobol,
        "first_bo_call_s": first_bo,
        "bo_seconds_by_completed_trials": {str(k): v for k, v in per_k.items()},
        "bo_median_s": statistics.median(flat),
        "bo_mean_s": statistics.mean(flat),
        "bo_max_s": max(flat),
        "sobol_median_s": statistics.median(sobol),
        "optimizer": bo_optimizer(),
    }


def bench_sweep(tmp: Path, strategy: str, trial_seconds: float) -> dict:
    fmu = tmp / "dummy.fmu"
    fmu.write_bytes(b"x")
    config = StudyConfig(
        strategy=strategy,
        budget=11,
        fmu=str(fmu),
        reference_point=REF,
        trial_command=(sys.executable, str(FAKE_TRIAL), "{trial_dir}"),
        train={"fake": {"sleep_s": trial_seconds}},
    )
    s = run_sweep(tmp / strategy, config, out=None)
    overhead = s.wall_seconds - s.trial_seconds
    return {
        "strategy": strategy,
        "trials": 11,
        "trial_sleep_s": trial_seconds,
        "wall_s": s.wall_seconds,
        "trials_wall_s": s.trial_seconds,
        "overhead_s": overhead,
        "overhead_share": overhead / s.wall_seconds,
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--trial-seconds", type=float, default=60.0, help="sleep of the fake trial (default 60)"
    )
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--skip-sweeps", action="store_true")
    p.add_argument("--strategies", default="grid,mobo", help="sweeps to time (default grid,mobo)")
    p.add_argument("--skip-suggestions", action="store_true")
    p.add_argument(
        "--out",
        type=Path,
        default=RESULTS,
        help="results JSON (default benchmarks/results/sweep.json)",
    )
    args = p.parse_args()
    out: dict = {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "load_before": os.getloadavg(),
        }
    }
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if not args.skip_suggestions:
            out["suggestions"] = sug = bench_suggestions(tmp, args.repeats)
            print(
                f"MOBO suggestion (qLogNEHVI, 5..10 completed trials): median {sug['bo_median_s']:.2f} s, "
                f"max {sug['bo_max_s']:.2f} s; Sobol {sug['sobol_median_s']:.3f} s; first BO call {sug['first_bo_call_s']:.2f} s"
            )
        if not args.skip_sweeps:
            out["sweeps"] = []
            for strategy in args.strategies.split(","):
                r = bench_sweep(tmp, strategy, args.trial_seconds)
                out["sweeps"].append(r)
                print(
                    f"{strategy}: wall {r['wall_s']:.1f} s, trials {r['trials_wall_s']:.1f} s, "
                    f"overhead {r['overhead_s']:.2f} s = {100 * r['overhead_share']:.2f} %"
                )
    out["machine"]["load_after"] = os.getloadavg()
    from importlib import metadata

    out["versions"] = {k: metadata.version(k) for k in ("ax-platform", "botorch", "torch")}
    out["command"] = "nice .venv/bin/python benchmarks/bench_sweep.py " + " ".join(sys.argv[1:])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out, out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
