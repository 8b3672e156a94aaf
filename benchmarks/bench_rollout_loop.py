"""The numpy backend's own rollout loop against SB3's stock loop on the same numpy forward pass.

    nice .venv/bin/python benchmarks/bench_rollout_loop.py [--rounds 10] [--steps 20480]

Both variants are ``NumpyPPO`` with the default training settings on the
built-in twin (alpha 0.5, seed 0, ``LeanDummyVecEnv``, one torch thread); they
differ only in the loop that collects the rollouts:

- ``numpy loop``: ``NumpyPPO("MlpPolicy")``, whose ``collect_rollouts`` is the
  backend's copy of SB3's loop (the compiled forward pass called on numpy,
  buffer rows written in place);
- ``SB3 loop``: ``NumpyPPO(NumpyForwardPolicy)``, which runs SB3's own
  ``OnPolicyAlgorithm.collect_rollouts``; its ``policy(obs)`` is the same
  compiled forward pass with the same noise, so both fill the same buffer
  (tested), and what differs is only the loop's own cost (``obs_as_tensor``,
  the tensor round trips, ``np.clip``, ``RolloutBuffer.add``).

Each round trains both for ``--steps`` steps, in alternating order, in this
one process (the first round's kernel compilation is excluded by a warm-up
run), timing ``collect_rollouts`` and the whole ``learn()`` in wall time
and in process CPU time (the steadier figure on a shared machine: it does
not count the time other processes hold the cores). Reported per setting:
the median and range over rounds of each time, and of the per-round ratios
SB3 loop / numpy loop (both variants of a round run back to back, so a ratio
sees nearly the same machine state). Writes ``benchmarks/results/rollout_loop.json``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from records import package_versions, utc_now, write_json_atomic  # noqa: E402
from rl.config import TrainConfig  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
VARIANTS = ("numpy loop", "SB3 loop")


def run(variant: str, cfg: TrainConfig, steps: int) -> dict[str, float]:
    """Train one variant for ``steps`` steps; wall time of ``learn()`` and of its rollouts [s]."""
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger

    from rl.backends import ppo_kwargs
    from rl.numpy_backend import LeanDummyVecEnv, NumpyForwardPolicy, NumpyPPO
    from twin.env import Aero2PitchEnv
    from twin.env_config import EnvConfig

    torch.set_num_threads(1)
    env_cfg = EnvConfig(alpha=0.5)
    vec = make_vec_env(
        lambda: Aero2PitchEnv(env_cfg), n_envs=cfg.n_envs, seed=0, vec_env_cls=LeanDummyVecEnv
    )
    policy = "MlpPolicy" if variant == "numpy loop" else NumpyForwardPolicy
    model = NumpyPPO(policy, vec, **ppo_kwargs(cfg, 0))
    model.set_logger(Logger(folder=None, output_formats=[]))  # no SB3-<time> temp folder
    collect = model.collect_rollouts  # the bound method; the timer wraps this model's only
    wall, cpu = [0.0], [0.0]

    def timed(*args, **kwargs):
        t, c = time.perf_counter(), time.process_time()
        try:
            return collect(*args, **kwargs)
        finally:
            wall[0] += time.perf_counter() - t
            cpu[0] += time.process_time() - c

    model.collect_rollouts = timed
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        model.learn(steps)
        train_wall, train_cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        vec.close()
    return {
        "train_s": train_wall,
        "collect_s": wall[0],
        "train_cpu_s": train_cpu,
        "collect_cpu_s": cpu[0],
        "steps": int(model.num_timesteps),
    }


def _spread(xs: list[float]) -> dict[str, float]:
    return {
        "median": round(statistics.median(xs), 4),
        "min": round(min(xs), 4),
        "max": round(max(xs), 4),
    }


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--rounds", type=int, default=10)
    p.add_argument("--steps", type=int, default=20_480)
    p.add_argument(
        "--envs",
        default="4x512,1x2048",
        help="settings as ENVSxSTEPS, comma-separated (default: the default's and the authors')",
    )
    a = p.parse_args()
    settings = {}
    for item in a.envs.split(","):
        n_envs, n_steps = (int(x) for x in item.split("x"))
        settings[item] = TrainConfig(n_envs=n_envs, n_steps=n_steps)
    for cfg in settings.values():  # warm-up: numba's kernels loaded, first-call costs paid
        for v in VARIANTS:
            run(v, cfg, cfg.rollout_size)
    rounds: dict[str, list[dict]] = {name: [] for name in settings}
    for k in range(a.rounds):
        for name, cfg in settings.items():
            order = VARIANTS if k % 2 == 0 else VARIANTS[::-1]
            r = {v: run(v, cfg, a.steps) for v in order}
            r["load"] = round(os.getloadavg()[0], 2)
            rounds[name].append(r)
            print(
                f"round {k} {name}: "
                + ", ".join(
                    f"{v} collect {r[v]['collect_s']:.3f} s train {r[v]['train_s']:.3f} s"
                    for v in VARIANTS
                )
                + f", load {r['load']}",
                flush=True,
            )
    summary = {}
    keys = ("collect_s", "train_s", "collect_cpu_s", "train_cpu_s")
    for name, rs in rounds.items():
        n_vec_steps = a.steps / settings[name].n_envs
        s: dict[str, dict] = {
            v: {k: _spread([r[v][k] for r in rs]) for k in keys} for v in VARIANTS
        }
        for v in VARIANTS:
            s[v]["collect_cpu_us_per_vector_step"] = _spread(
                [1e6 * r[v]["collect_cpu_s"] / n_vec_steps for r in rs]
            )
        s["ratio_sb3_over_numpy"] = {
            k: _spread([r["SB3 loop"][k] / r["numpy loop"][k] for r in rs]) for k in keys
        }
        summary[name] = s
        print(f"\n{name} ({a.rounds} rounds of {a.steps} steps; median [min, max])")
        for v in VARIANTS:
            print(f"  {v}:")
            for k in keys:
                x = s[v][k]
                print(f"    {k:14s} {x['median']:.3f} [{x['min']:.3f}, {x['max']:.3f}]")
            u = s[v]["collect_cpu_us_per_vector_step"]
            print(f"    collection CPU per vector step {u['median']:.1f} us")
        print("  SB3 loop / numpy loop, per round:")
        for k in keys:
            x = s["ratio_sb3_over_numpy"][k]
            print(f"    {k:14s} {x['median']:.3f} [{x['min']:.3f}, {x['max']:.3f}]")
    out = {
        "date": utc_now(),
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "cpus": os.cpu_count(),
        "versions": package_versions(("stable-baselines3", "torch", "numpy", "numba", "fmpy")),
        "twin_fmu_exporter": _fmu_exporter(),
        "steps": a.steps,
        "summary": summary,
        "rounds": rounds,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_json_atomic(RESULTS / "rollout_loop.json", out)
    print(f"wrote {RESULTS / 'rollout_loop.json'}")


def _fmu_exporter() -> str:
    """Which exporter built the twin FMU the envs step (the env's cost depends on it)."""
    from twin.build import build_fmu

    return build_fmu().exporter


if __name__ == "__main__":
    main()
