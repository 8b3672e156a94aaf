"""Environment benchmark: steps/s through the twin FMUs vs the Python plant, and the env's share of PPO time.

Both twin FMUs are built fresh into a temporary folder: the C FMU
(``exporter="c"``, the default where a C compiler is found; left out where
none is) and the pythonfmu FMU. Two measurements, in one run:

1. Env steps per second (a fixed random action sequence, one env, no
   learner, best of 5 interleaved passes) for ``backend="fmu"`` on each FMU
   (through fmpy) and ``backend="python"`` (:class:`twin.simulator.PythonPlant`),
   plus the bare ``FMUPlant.step`` rate of each FMU, so the env's own overhead shows.
   Each pass is timed by the wall clock and by the process's CPU time
   (``env_steps_per_cpu_s``: the robust figure on a loaded machine).
2. The share of PPO training time spent in the env: SB3 PPO (defaults but a
   2048-step rollout split over 4 DummyVecEnv workers, ``torch.set_num_threads(1)``)
   trains a bounded number of steps on each FMU env and on a zero-cost env of
   the same spaces, ``--repeats`` times each, interleaved (the fastest run of
   each counts). ``share_by_difference = (T_fmu - T_zero) / T_fmu``; a
   timing wrapper also measures the time inside ``step``/``reset`` directly
   (``share_measured``, the median over the FMU runs of env time / PPO time).
   On a loaded machine the difference is noise (CPU times of identical runs
   vary by 1.5x); the direct measurement is the robust figure. Times are process CPU times (the machine is shared;
   wall times are recorded too). Target: share <= 15 %.

Usage::

    nice .venv/bin/python benchmarks/bench_env.py [--steps 20480] [--env-steps 10000]

Writes ``benchmarks/results/env.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from twin.build import build_fmu, find_c_compiler  # noqa: E402
from twin.env import Aero2PitchEnv, EnvConfig  # noqa: E402
from twin.simulator import FMUPlant  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "env.json"


class ZeroCostEnv(gym.Env):
    """The spaces of :class:`Aero2PitchEnv`, no physics: the PPO-only baseline."""

    def __init__(self, n_steps: int = 2000):
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self._obs = np.zeros(3, np.float32)
        self._n, self._k = n_steps, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._k = 0
        return self._obs, {}

    def step(self, action):
        self._k += 1
        return self._obs, 0.0, False, self._k >= self._n, {}


class Timed(gym.Wrapper):
    """Accumulates the CPU and wall time spent inside ``step`` and ``reset``."""

    cpu = 0.0
    wall = 0.0

    def step(self, action):
        c, w = time.process_time(), time.perf_counter()
        out = self.env.step(action)
        Timed.cpu += time.process_time() - c
        Timed.wall += time.perf_counter() - w
        return out

    def reset(self, **kw):
        c, w = time.process_time(), time.perf_counter()
        out = self.env.reset(**kw)
        Timed.cpu += time.process_time() - c
        Timed.wall += time.perf_counter() - w
        return out


def _env_pass(env: Aero2PitchEnv, actions: np.ndarray, seed: int) -> tuple[float, float]:
    """Steps per wall-clock second and per CPU second of one pass."""
    env.reset(seed=seed)
    t, c = time.perf_counter(), time.process_time()
    for a in actions:
        _, _, _, trunc, _ = env.step(a)
        if trunc:
            env.reset()
    return len(actions) / (time.perf_counter() - t), len(actions) / (time.process_time() - c)


def _plant_pass(plant: FMUPlant, actions: np.ndarray) -> tuple[float, float]:
    """Steps per wall-clock second and per CPU second of one pass."""
    plant.reset()
    volts = (actions[:, 0].astype(float) * 24.0).tolist()
    t, c = time.perf_counter(), time.process_time()
    for u in volts:
        plant.step(u)
    return len(volts) / (time.perf_counter() - t), len(volts) / (time.process_time() - c)


#: What-if: the twin FMU's RK4 substep [s] raised from 0.01 to this (its ``inner_step``
#: parameter; not reachable through a variable map, so set here by hand).
COARSE_INNER_STEP = 0.02


def _with_inner_step(env: Aero2PitchEnv, inner_step: float) -> Aero2PitchEnv:
    """The env with ``inner_step`` added to every FMU initialization (benchmark only)."""
    fmu = env._plant.fmu
    init = fmu.initialize

    def initialize(start_values=None, start_time=0.0):
        return init({**(start_values or {}), "inner_step": inner_step}, start_time)

    fmu.initialize = initialize
    return env


def step_rates(
    actions: np.ndarray, fmus: dict[str, Path], repeats: int = 5
) -> tuple[dict[str, float], dict[str, float]]:
    """Best-of-``repeats`` steps/s of each FMU env, the Python env and each bare FMUPlant:
    per wall-clock second, and per CPU second of the process.

    All are measured interleaved (one pass of each, then again) so that load
    from other processes hits all of them alike; the best pass is the least
    disturbed one. The inner-step what-if runs on the pythonfmu FMU, whose
    cost is the RK4 in Python.
    """
    envs = {
        f"fmu_{ex}": Aero2PitchEnv(EnvConfig(alpha=0.5, fmu=str(path))) for ex, path in fmus.items()
    }
    envs["python"] = Aero2PitchEnv(EnvConfig(alpha=0.5, backend="python"))
    envs["fmu_pythonfmu_coarse"] = _with_inner_step(
        Aero2PitchEnv(EnvConfig(alpha=0.5, fmu=str(fmus["pythonfmu"]))), COARSE_INNER_STEP
    )
    plants = {f"bare_fmu_plant_{ex}": FMUPlant(path) for ex, path in fmus.items()}
    rates: dict[str, list[tuple[float, float]]] = {k: [] for k in (*envs, *plants)}
    try:
        for r in range(repeats):
            for name, env in envs.items():
                rates[name].append(_env_pass(env, actions, r))
            for name, plant in plants.items():
                rates[name].append(_plant_pass(plant, actions))
    finally:
        for obj in (*envs.values(), *plants.values()):
            obj.close()
    wall = {name: max(v[0] for v in vs) for name, vs in rates.items()}
    return wall, {name: max(v[1] for v in vs) for name, vs in rates.items()}


def ppo_time(make_env, steps: int, n_envs: int = 4) -> dict[str, float]:
    """CPU and wall seconds of ``PPO.learn(steps)`` on ``n_envs`` DummyVecEnv copies."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(1)
    venv = DummyVecEnv([lambda: Timed(make_env()) for _ in range(n_envs)])
    model = PPO("MlpPolicy", venv, n_steps=2048 // n_envs, seed=0, device="cpu")
    model.set_logger(Logger(folder=None, output_formats=[]))
    Timed.cpu = Timed.wall = 0.0
    c, w = time.process_time(), time.perf_counter()
    model.learn(total_timesteps=steps)
    out = {
        "cpu_s": time.process_time() - c,
        "wall_s": time.perf_counter() - w,
        "env_cpu_s": Timed.cpu,
        "env_wall_s": Timed.wall,
        "timesteps": int(model.num_timesteps),
    }
    venv.close()
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20480, help="PPO timesteps per run (bounded)")
    ap.add_argument("--env-steps", type=int, default=10000, help="steps per env-rate pass")
    ap.add_argument(
        "--repeats", type=int, default=2, help="PPO runs per env, interleaved; the fastest counts"
    )
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)

    exporters = ["c", "pythonfmu"] if find_c_compiler() is not None else ["pythonfmu"]
    with tempfile.TemporaryDirectory(prefix="bench_env_") as tmp:
        fmus = {ex: build_fmu(Path(tmp) / ex, exporter=ex).path for ex in exporters}
        return _measure(args, argv, fmus)


def _measure(args: argparse.Namespace, argv: list[str] | None, fmus: dict[str, Path]) -> dict:
    actions = np.random.default_rng(0).uniform(-1, 1, (args.env_steps, 1)).astype(np.float32)
    rates, cpu_rates = step_rates(actions, fmus)
    py_rate = rates["python"]
    print(f"env steps/s: python {py_rate:,.0f}")
    for ex in fmus:
        r, bare = rates[f"fmu_{ex}"], rates[f"bare_fmu_plant_{ex}"]
        print(
            f"env steps/s: fmu ({ex}) {r:,.0f} = {1e6 / r:.1f} us/step (fmu/python = {r / py_rate:.2f}); "
            f"bare FMUPlant.step/s {bare:,.0f} -> env overhead {1e6 / r - 1e6 / bare:.1f} us/step"
        )
    print(
        "per CPU second: "
        + ", ".join(f"{k} {v:,.0f} ({1e6 / v:.1f} us)" for k, v in cpu_rates.items())
    )
    coarse, py_fmu = rates["fmu_pythonfmu_coarse"], rates["fmu_pythonfmu"]
    print(
        f"what-if pythonfmu inner_step {COARSE_INNER_STEP} s: env {coarse:,.0f} steps/s ({coarse / py_fmu:.2f}x)"
    )

    runs: dict[str, list[dict[str, float]]] = {"zero": [], **{f"fmu_{ex}": [] for ex in fmus}}
    for _ in range(args.repeats):  # interleaved, so other load hits all alike
        runs["zero"].append(ppo_time(ZeroCostEnv, args.steps))
        for ex, path in fmus.items():
            runs[f"fmu_{ex}"].append(
                ppo_time(lambda p=path: Aero2PitchEnv(alpha=0.5, fmu=str(p)), args.steps)
            )
    # the least disturbed run of each (smallest CPU time)
    zero = min(runs["zero"], key=lambda r: r["cpu_s"])
    ppo: dict[str, dict] = {}
    for ex in fmus:
        fmu = min(runs[f"fmu_{ex}"], key=lambda r: r["cpu_s"])
        share_diff = (fmu["cpu_s"] - zero["cpu_s"]) / fmu["cpu_s"]
        # each FMU run's own ratio, so a load burst in one run does not skew it; the median of them
        share_meas = float(np.median([r["env_cpu_s"] / r["cpu_s"] for r in runs[f"fmu_{ex}"]]))
        ppo[ex] = {
            "fmu_env": fmu,
            "env_share_by_difference": share_diff,
            "env_share_measured": share_meas,
            "meets_target": bool(share_meas <= 0.15),
        }
        print(
            f"PPO {fmu['timesteps']} steps on the {ex} FMU env: {fmu['cpu_s']:.1f} s CPU ({fmu['wall_s']:.1f} s "
            f"wall); env share {share_meas:.1%} measured inside step (median of runs), {share_diff:.1%} by "
            "difference of the fastest runs (noisy under load); target <= 15%"
        )
    print(
        f"PPO {zero['timesteps']} steps on the zero-cost env: {zero['cpu_s']:.1f} s CPU ({zero['wall_s']:.1f} s wall)"
    )
    # the env's time shrinks by the rate ratio, the rest of PPO stays: projected share
    x = ppo["pythonfmu"]["env_share_measured"] * py_fmu / coarse
    share_coarse = x / (1.0 - ppo["pythonfmu"]["env_share_measured"] + x)
    print(
        f"projected share of the pythonfmu env with inner_step {COARSE_INNER_STEP} s: {share_coarse:.1%}"
    )

    import stable_baselines3
    import torch

    from twin.fmu import FMU

    tools = {}
    for ex, path in fmus.items():
        with FMU(path) as f:
            tools[ex] = f.generation_tool
    result = {
        "command": "nice .venv/bin/python benchmarks/bench_env.py "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "load_average_1_5_15": list(os.getloadavg()),
        },
        "versions": {
            "numpy": np.__version__,
            "gymnasium": gym.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
        },
        "fmus": {
            ex: {"generation_tool": tools[ex], "built_in": "a temporary folder"} for ex in fmus
        },
        "env_steps_per_s": {
            **{k: v for k, v in rates.items() if not k.startswith("bare")},
            **{f"fmu_{ex}_over_python": rates[f"fmu_{ex}"] / py_rate for ex in fmus},
        },
        "bare_fmu_plant_steps_per_s": {ex: rates[f"bare_fmu_plant_{ex}"] for ex in fmus},
        "env_steps_per_cpu_s": cpu_rates,
        "what_if_inner_step": {
            "fmu": "pythonfmu",
            "inner_step_s": COARSE_INNER_STEP,
            "env_steps_per_s": coarse,
            "speedup": coarse / py_fmu,
            "projected_env_share": share_coarse,
        },
        "ppo": {
            "settings": "SB3 PPO defaults, n_steps=512 x 4 DummyVecEnv envs, torch threads 1",
            "zero_cost_env": zero,
            "by_fmu": ppo,
            "all_runs": runs,
            "target_share": 0.15,
        },
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
