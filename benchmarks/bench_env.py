"""Environment benchmark: steps/s through the FMU vs the Python plant, and the env's share of PPO time.

Two measurements, in one run:

1. Env steps per second (a fixed random action sequence, one env, no
   learner, best of 5 interleaved passes) for ``backend="fmu"`` (the built-in twin through fmpy) and
   ``backend="python"`` (:class:`twin.simulator.PythonPlant`), plus the bare
   ``FMUPlant.step`` rate, so the env's own overhead shows.
2. The share of PPO training time spent in the env: SB3 PPO (defaults but a
   2048-step rollout split over 4 DummyVecEnv workers, ``torch.set_num_threads(1)``)
   trains a bounded number of steps on the FMU env and on a zero-cost env of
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
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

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


def _env_pass(env: Aero2PitchEnv, actions: np.ndarray, seed: int) -> float:
    env.reset(seed=seed)
    t = time.perf_counter()
    for a in actions:
        _, _, _, trunc, _ = env.step(a)
        if trunc:
            env.reset()
    return len(actions) / (time.perf_counter() - t)


def _plant_pass(plant: FMUPlant, actions: np.ndarray) -> float:
    plant.reset()
    volts = (actions[:, 0].astype(float) * 24.0).tolist()
    t = time.perf_counter()
    for u in volts:
        plant.step(u)
    return len(volts) / (time.perf_counter() - t)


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


def step_rates(actions: np.ndarray, repeats: int = 5) -> dict[str, float]:
    """Best-of-``repeats`` steps/s of the FMU env, the Python env and the bare FMUPlant.

    The three are measured interleaved (fmu, python, bare, fmu, ...) so that
    load from other processes hits all of them alike; the best pass is the
    least disturbed one.
    """
    fmu_env = Aero2PitchEnv(EnvConfig(alpha=0.5))
    py_env = Aero2PitchEnv(EnvConfig(alpha=0.5, backend="python"))
    coarse_env = _with_inner_step(Aero2PitchEnv(EnvConfig(alpha=0.5)), COARSE_INNER_STEP)
    plant = FMUPlant()
    rates: dict[str, list[float]] = {"fmu": [], "python": [], "bare_fmu_plant": [], "fmu_coarse": []}
    try:
        for r in range(repeats):
            rates["fmu"].append(_env_pass(fmu_env, actions, r))
            rates["python"].append(_env_pass(py_env, actions, r))
            rates["bare_fmu_plant"].append(_plant_pass(plant, actions))
            rates["fmu_coarse"].append(_env_pass(coarse_env, actions, r))
    finally:
        fmu_env.close()
        py_env.close()
        coarse_env.close()
        plant.close()
    return {k: max(v) for k, v in rates.items()}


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
    ap.add_argument("--repeats", type=int, default=2, help="PPO runs per env, interleaved; the fastest counts")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)

    actions = np.random.default_rng(0).uniform(-1, 1, (args.env_steps, 1)).astype(np.float32)
    rates = step_rates(actions)
    fmu_rate, py_rate, bare = rates["fmu"], rates["python"], rates["bare_fmu_plant"]
    print(f"env steps/s: fmu {fmu_rate:,.0f}  python {py_rate:,.0f}  (fmu/python = {fmu_rate / py_rate:.2f})")
    print(f"bare FMUPlant.step/s: {bare:,.0f}  -> env overhead {1e6 / fmu_rate - 1e6 / bare:.1f} us/step")
    coarse = rates["fmu_coarse"]
    print(f"what-if FMU inner_step {COARSE_INNER_STEP} s: env {coarse:,.0f} steps/s ({coarse / fmu_rate:.2f}x)")

    runs: dict[str, list[dict[str, float]]] = {"fmu": [], "zero": []}
    for _ in range(args.repeats):  # interleaved, so other load hits both alike
        runs["zero"].append(ppo_time(ZeroCostEnv, args.steps))
        runs["fmu"].append(ppo_time(lambda: Aero2PitchEnv(alpha=0.5), args.steps))
    # the least disturbed run of each (smallest CPU time)
    fmu = min(runs["fmu"], key=lambda r: r["cpu_s"])
    zero = min(runs["zero"], key=lambda r: r["cpu_s"])
    share_diff = (fmu["cpu_s"] - zero["cpu_s"]) / fmu["cpu_s"]
    # each FMU run's own ratio, so a load burst in one run does not skew it; the median of them
    share_meas = float(np.median([r["env_cpu_s"] / r["cpu_s"] for r in runs["fmu"]]))
    print(f"PPO {fmu['timesteps']} steps: fmu env {fmu['cpu_s']:.1f} s CPU ({fmu['wall_s']:.1f} s wall), "
          f"zero-cost env {zero['cpu_s']:.1f} s CPU ({zero['wall_s']:.1f} s wall)")
    print(f"env share of PPO time: {share_meas:.1%} measured inside step (median of runs), "
          f"{share_diff:.1%} by difference of the fastest runs (noisy under load); target <= 15%")
    # the env's time shrinks by the rate ratio, the rest of PPO stays: projected share
    x = share_meas * fmu_rate / coarse
    share_coarse = x / (1.0 - share_meas + x)
    print(f"projected share with inner_step {COARSE_INNER_STEP} s: {share_coarse:.1%}")

    import stable_baselines3
    import torch

    result = {
        "command": "nice .venv/bin/python benchmarks/bench_env.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_average_1_5_15": list(os.getloadavg())},
        "versions": {"numpy": np.__version__, "gymnasium": gym.__version__,
                     "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__},
        "env_steps_per_s": {"fmu": fmu_rate, "python": py_rate, "fmu_over_python": fmu_rate / py_rate},
        "bare_fmu_plant_steps_per_s": bare,
        "what_if_inner_step": {"inner_step_s": COARSE_INNER_STEP, "env_steps_per_s": coarse,
                               "speedup": coarse / fmu_rate, "projected_env_share": share_coarse},
        "ppo": {"settings": "SB3 PPO defaults, n_steps=512 x 4 DummyVecEnv envs, torch threads 1",
                "fmu_env": fmu, "zero_cost_env": zero, "all_runs": runs,
                "env_share_by_difference": share_diff, "env_share_measured": share_meas,
                "target_share": 0.15, "meets_target": bool(share_meas <= 0.15)},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
