"""Actuator benchmark: what the safety layer and the actuator signals cost, and how close the
actuator metrics come to a finely sampled current.

1. Env steps per CPU second on the built-in C twin FMU (built fresh into a
   temporary folder) without and with the safety layer and ``actuator_info``:
   the same fixed random actions, best of ``--passes`` interleaved passes.
2. The validation profile flown by two controllers on ``backend="python"``
   (the classical PID of ``twin.control``, and bang-bang on the sign of the
   error), their actuator metrics (:func:`rl.actuator.actuator_metrics`)
   against a replay of the same voltages through the Python plant at 1 ms
   (RK4 at 1 ms, the current sampled every 1 ms and at the start of each
   step): the fine peak, RMS and time at the current limit, and what the
   end-of-step samples alone give.

Usage::

    nice .venv/bin/python benchmarks/bench_actuator.py [--env-steps 20000] [--passes 5]

Writes ``benchmarks/results/actuator.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from records import TRACE_COLUMNS, TRACE_OPTIONAL_COLUMNS  # noqa: E402
from rl.actuator import actuator_metrics  # noqa: E402
from rl.evaluate import ValidationTrace, validation_env_config  # noqa: E402
from twin.build import build_fmu  # noqa: E402
from twin.control import PitchPID  # noqa: E402
from twin.env import Aero2PitchEnv, EnvConfig  # noqa: E402
from twin.plant import Aero2Plant, outputs  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "actuator.json"
SETTINGS = {
    "off": {},
    "rate_limit": {"voltage_rate_limit_v_per_s": 100.0},
    "current_limit": {"current_limit_a": 1.2},
    "both_limits": {"voltage_rate_limit_v_per_s": 100.0, "current_limit_a": 1.2},
    "actuator_info": {"actuator_info": True},
}


def step_costs(fmu: Path, n: int, passes: int) -> dict[str, float]:
    """CPU microseconds per env step of each setting (best of ``passes`` interleaved passes)."""
    actions = list(np.random.default_rng(0).uniform(-1, 1, (n, 1)).astype(np.float32))
    envs = {
        k: Aero2PitchEnv(EnvConfig(alpha=0.5, fmu=str(fmu), **kw)) for k, kw in SETTINGS.items()
    }
    best = dict.fromkeys(envs, math.inf)
    try:
        for r in range(passes):
            for name, env in envs.items():
                env.reset(seed=r)
                c = time.process_time()
                for a in actions:
                    if env.step(a)[3]:
                        env.reset()
                best[name] = min(best[name], (time.process_time() - c) / n * 1e6)
    finally:
        for env in envs.values():
            env.close()
    return best


def _fly(bang_bang: bool) -> dict[str, np.ndarray]:
    env = Aero2PitchEnv(validation_env_config(EnvConfig(alpha=0.5, backend="python")))
    pid = PitchPID(dt=0.1)
    obs, _ = env.reset(seed=0)
    cols: dict[str, list[float]] = {}
    try:
        for _ in range(env.config.n_steps):
            theta, omega, ref = obs[0] * math.pi / 2, obs[1] * 2 * math.pi, obs[2] * math.pi / 2
            u = (1.0 if ref > theta else -1.0) if bang_bang else pid(theta, omega, ref) / 24.0
            obs, _, _, _, info = env.step(np.array([u], dtype=np.float32))
            for k, v in info.items():
                cols.setdefault(k, []).append(v)
    finally:
        env.close()
    return {k: np.asarray(v, dtype=np.float64) for k, v in cols.items()}


def _fine(volts: np.ndarray, fine: float = 1e-3, i_max: float = 2.0) -> dict[str, float]:
    plant = Aero2Plant(inner_step=fine)
    n = round(0.1 / fine)
    peak, at_limit, sq = 0.0, 0.0, np.zeros(2)
    for u in volts:
        _, s0, s1 = outputs(plant.params, plant.w0, plant.w1, u)
        prev = np.array([s0, s1])
        peak = max(peak, *np.abs(prev))
        for _ in range(n):
            plant.step(u, fine)
            cur = np.array([plant.i0, plant.i1])
            peak = max(peak, *np.abs(cur))
            sq += fine * (prev**2 + cur**2) / 2
            at_limit += fine * (max(np.abs(prev).max(), np.abs(cur).max()) >= i_max)
            prev = cur
    return {"peak_a": peak, "rms_a": math.sqrt(sq.max() / (len(volts) * 0.1)), "limit_s": at_limit}


def metric_accuracy() -> dict[str, dict]:
    out = {}
    for name, bang_bang in (("pid", False), ("bang_bang", True)):
        trace = _fly(bang_bang)
        columns = [c for c in TRACE_COLUMNS + TRACE_OPTIONAL_COLUMNS if c in trace]
        m = actuator_metrics(
            ValidationTrace(**{c: trace[c] for c in columns}), u_max_v=24.0, i_max_a=2.0
        )
        ends = np.maximum(np.abs(trace["i0_a"]), np.abs(trace["i1_a"]))
        out[name] = {
            "metrics": m,
            "fine_replay": _fine(trace["u_v"]),
            "end_samples_only": {
                "peak_a": float(ends.max()),
                "rms_a": float(math.sqrt(np.mean(trace["i0_a"] ** 2))),
                "limit_s": float(0.1 * np.count_nonzero(ends >= 2.0)),
            },
        }
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env-steps", type=int, default=20000)
    ap.add_argument("--passes", type=int, default=5)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_actuator_") as tmp:
        fmu = build_fmu(Path(tmp), exporter="c").path
        costs = step_costs(fmu, args.env_steps, args.passes)
    for name, us in costs.items():
        print(f"C FMU env, {name}: {us:.2f} CPU us/step ({us / costs['off']:.3f}x off)")
    accuracy = metric_accuracy()
    for name, a in accuracy.items():
        m, f, e = a["metrics"], a["fine_replay"], a["end_samples_only"]
        print(
            f"{name}: peak {m['current_peak_a']:.4f} A (fine {f['peak_a']:.4f}, end samples "
            f"{e['peak_a']:.4f}); RMS {m['current_rms_a']:.4f} A (fine {f['rms_a']:.4f}, end "
            f"samples {e['rms_a']:.4f}); at the limit {m['current_limit_s']:.3f} s (fine "
            f"{f['limit_s']:.3f}, end samples {e['limit_s']:.3f})"
        )
    record = {
        "argv": sys.argv[1:] if argv is None else argv,
        "machine": platform.platform(),
        "load_average": list(os.getloadavg()),
        "env_cpu_us_per_step": costs,
        "metric_accuracy": accuracy,
        "measured_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")
    return record


if __name__ == "__main__":
    main()
