"""Twin benchmark: cost per step of the FMU through the adapter vs the pure-Python plant.

Same process, same input sequence, interleaved passes (the best pass of each
counts; the machine is shared, so CPU time of the process is the figure and
wall time is recorded beside it). Measured paths, each for ``--steps`` steps
of 0.1 s (10 RK4 substeps each):

* ``python_plant``: :class:`twin.simulator.PythonPlant` (:mod:`twin.plant` directly),
* ``fmu_plant``: :class:`twin.simulator.FMUPlant` (variable map + ``Binding``),
  the path the environment uses,
* ``fmu_binding``: :meth:`twin.fmu.FMU.binding` alone (set, doStep, get),
* ``fmu_by_name``: ``FMU.set`` + ``FMU.step`` + ``FMU.get_many`` (the generic path),

plus the cost of one ``reset`` (re-initialization with 16 start values) for
both plants.

Usage::

    nice .venv/bin/python benchmarks/bench_twin.py [--steps 20000] [--repeats 5]

Prints the ratio and writes ``benchmarks/results/twin.json``.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from twin.build import build_fmu  # noqa: E402
from twin.fmu import FMU, fmpy_version  # noqa: E402
from twin.records import write_json_atomic  # noqa: E402
from twin.simulator import FMUPlant, PythonPlant  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "twin.json"
DT = 0.1


def _inputs(n: int) -> list[float]:
    """A deterministic, varied voltage sequence [V] (keeps the beam within +-60 deg)."""
    return [6.0 + 4.0 * math.sin(0.05 * k) + 2.0 * math.sin(0.31 * k) for k in range(n)]


def _timed(fn, *args) -> tuple[float, float]:
    c0, w0 = time.process_time(), time.perf_counter()
    fn(*args)
    return time.process_time() - c0, time.perf_counter() - w0


def _plant_loop(plant, us):
    plant.reset()
    step = plant.step
    for u in us:
        step(u)


def _binding_loop(fmu, io, us):
    fmu.initialize()
    step = io.step
    for u in us:
        step((u,), DT)


def _by_name_loop(fmu, us):
    fmu.initialize()
    for u in us:
        fmu.set("u", u)
        fmu.step(DT)
        fmu.get_many(["theta", "omega", "power"])


def _reset_loop(plant, n):
    for k in range(n):
        plant.reset(theta0=0.01 * (k % 5))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="steps per pass (default 20000)")
    ap.add_argument("--resets", type=int, default=500, help="resets per pass (default 500)")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved passes; the best counts (default 5)")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.repeats < 1 or args.resets < 1:
        ap.error("--steps, --resets and --repeats must be positive")

    built = build_fmu()
    us = _inputs(args.steps)
    py = PythonPlant(dt=DT)
    fp = FMUPlant(built.path, dt=DT)
    raw = FMU(built.path)
    io = raw.binding(["u"], ["theta", "omega", "power"])
    cases = {
        "python_plant": (_plant_loop, py, us),
        "fmu_plant": (_plant_loop, fp, us),
        "fmu_binding": (_binding_loop, raw, io, us),
        "fmu_by_name": (_by_name_loop, raw, us),
    }
    resets = {"python_plant": py, "fmu_plant": fp}
    best: dict[str, tuple[float, float]] = {}
    best_reset: dict[str, tuple[float, float]] = {}
    try:
        for _ in range(args.repeats):
            for name, (fn, *rest) in cases.items():
                cpu, wall = _timed(fn, *rest)
                if name not in best or cpu < best[name][0]:
                    best[name] = (cpu, wall)
            for name, plant in resets.items():
                cpu, wall = _timed(_reset_loop, plant, args.resets)
                if name not in best_reset or cpu < best_reset[name][0]:
                    best_reset[name] = (cpu, wall)
    finally:
        fp.close()
        raw.close()

    per_step = {k: {"cpu_us": 1e6 * c / args.steps, "wall_us": 1e6 * w / args.steps} for k, (c, w) in best.items()}
    per_reset = {k: {"cpu_us": 1e6 * c / args.resets, "wall_us": 1e6 * w / args.resets}
                 for k, (c, w) in best_reset.items()}
    ratio = per_step["fmu_plant"]["cpu_us"] / per_step["python_plant"]["cpu_us"]
    import pythonfmu

    result = {
        "command": " ".join(["nice .venv/bin/python benchmarks/bench_twin.py", *(argv or sys.argv[1:])]).strip(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpus": os.cpu_count(), "load_average_1_5_15": list(os.getloadavg())},
        "versions": {"fmpy": fmpy_version(), "pythonfmu": pythonfmu.__version__},
        "fmu": {"path": str(built.path), "exporter": built.exporter},
        "settings": {"dt_s": DT, "inner_step_s": 0.01, "steps": args.steps, "resets": args.resets,
                     "repeats": args.repeats, "statistic": "best pass, process CPU time"},
        "cost_per_step": per_step,
        "cost_per_reset": per_reset,
        "fmu_over_python": ratio,
    }
    write_json_atomic(RESULTS, result)
    print(f"cost per step (best of {args.repeats} x {args.steps} steps, CPU time):")
    for name, v in per_step.items():
        print(f"  {name:<14} {v['cpu_us']:8.1f} us   (wall {v['wall_us']:.1f} us)")
    print("cost per reset:")
    for name, v in per_reset.items():
        print(f"  {name:<14} {v['cpu_us']:8.1f} us   (wall {v['wall_us']:.1f} us)")
    print(f"FMU through the adapter / pure-Python plant: {ratio:.2f}x")
    print(f"wrote {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
