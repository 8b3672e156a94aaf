"""Where a PPO trial's time goes: rollout collection vs the PPO update, per setting.

    nice .venv/bin/python benchmarks/bench_ppo.py [--steps 20480] [--repeats 2]

Trains each setting for ``--steps`` steps on the built-in twin (alpha 0.5,
seed 0) through :func:`rl.train.train_policy` (the trial's own code path),
with timers around SB3's ``collect_rollouts`` and ``PPO.train``; settings run
interleaved, ``--repeats`` times, and the fastest run of each counts (the
machine is shared). Reported per setting: steps/s, seconds in collection
and in the update, and the update's cost per minibatch gradient step.

The last figure is the floor that matters for the speed goal: the authors'
update (batch 64, 10 epochs per 2048-sample rollout) makes 320 minibatch
steps per 2048 samples whatever the number of envs, so a budget of ``B``
steps costs at least ``B / 2048 * 320 * ms_per_minibatch`` in the update
alone; the script prints that figure against a quarter of the authors'
measured time. Writes ``benchmarks/results/ppo.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rl.config import TrainConfig  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"


def _settings() -> dict[str, TrainConfig]:
    a = TrainConfig.authors()
    return {
        "authors (stock SB3, 1 env)": a,
        "fast_update, 1 env": a.replace(fast_update=True),
        "fast_update, 2 envs x 1024": a.replace(fast_update=True, n_envs=2, n_steps=1024),
        "fast_update, 4 envs x 512": a.replace(fast_update=True, n_envs=4, n_steps=512),
        "fast_update, 8 envs x 256": a.replace(fast_update=True, n_envs=8, n_steps=256),
        "fast(): 8 envs, 5 epochs": TrainConfig.fast(backend="sb3"),
        "numpy, 1 env": a.replace(backend="numpy"),
        "numpy, 4 envs x 512": a.replace(backend="numpy", n_envs=4, n_steps=512),
        "numpy, 8 envs x 256": a.replace(backend="numpy", n_envs=8, n_steps=256),
    }


class _Timers:
    """Wrap SB3's collection and update methods with cumulative timers (class level)."""

    def __init__(self) -> None:
        from stable_baselines3 import PPO
        from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

        from rl.numpy_backend import NumpyPPO

        self.collect = self.update = 0.0
        self.minibatches = 0
        timers = self

        def timed_collect(orig_collect):
            def collect(algo, *a, **k):
                t = time.perf_counter()
                try:
                    return orig_collect(algo, *a, **k)
                finally:
                    timers.collect += time.perf_counter() - t

            return collect

        def timed(orig_train):
            def train(algo):
                t = time.perf_counter()
                try:
                    return orig_train(algo)
                finally:
                    timers.update += time.perf_counter() - t
                    n = algo.rollout_buffer.buffer_size * algo.rollout_buffer.n_envs
                    timers.minibatches += algo.n_epochs * -(-n // algo.batch_size)

            return train

        # NumpyPPO with SB3's MlpPolicy has its own loop (it does not call SB3's through super())
        OnPolicyAlgorithm.collect_rollouts = timed_collect(OnPolicyAlgorithm.collect_rollouts)
        NumpyPPO.collect_rollouts = timed_collect(NumpyPPO.collect_rollouts)
        PPO.train = timed(PPO.train)
        NumpyPPO.train = timed(NumpyPPO.train)

    def reset(self) -> None:
        self.collect = self.update = 0.0
        self.minibatches = 0


def run(cfg: TrainConfig, steps: int, timers: _Timers) -> dict:
    from rl.train import train_policy
    from twin.env_config import EnvConfig

    timers.reset()
    cfg = cfg.replace(total_timesteps=steps, progress="none", eval_every=0)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        out = train_policy(cfg, EnvConfig(alpha=0.5), 0, d, lambda: None)
        wall = time.perf_counter() - t0
    return {
        "steps": out.timesteps,
        "wall_s": round(wall, 3),
        "steps_per_s": round(out.timesteps / wall),
        "collect_s": round(timers.collect, 3),
        "update_s": round(timers.update, 3),
        "minibatch_steps": timers.minibatches,
        "ms_per_minibatch": round(1e3 * timers.update / timers.minibatches, 3),
        "load": round(os.getloadavg()[0], 2),
    }


def _fmu_exporter() -> str:
    """Which exporter built the twin FMU the trials step (the env's cost depends on it)."""
    from twin.build import build_fmu

    return build_fmu().exporter


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--steps", type=int, default=20_480)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument(
        "--budget",
        type=int,
        default=TrainConfig().total_timesteps,
        help="budget for the update-floor projection (default: the default trial's)",
    )
    a = p.parse_args()
    timers = _Timers()
    settings = _settings()
    best: dict[str, dict] = {}
    for k in range(a.repeats):
        order = list(settings) if k % 2 == 0 else list(reversed(settings))
        for name in order:
            r = run(settings[name], a.steps, timers)
            print(f"round {k} {name}: {json.dumps(r)}", flush=True)
            if name not in best or r["wall_s"] < best[name]["wall_s"]:
                best[name] = r
    authors = best["authors (stock SB3, 1 env)"]
    authors_150k = 150_000 / authors["steps_per_s"]
    print(
        f"\n{'setting':32s} {'steps/s':>8s} {'collect s':>9s} {'update s':>9s} {'ms/minibatch':>12s}"
    )
    for name, r in best.items():
        print(
            f"{name:32s} {r['steps_per_s']:8d} {r['collect_s']:9.2f} {r['update_s']:9.2f} "
            f"{r['ms_per_minibatch']:12.3f}"
        )
    print(
        f"\nauthors' training time at 150k steps (from its steps/s): {authors_150k:.1f} s; a quarter: "
        f"{authors_150k / 4:.1f} s"
    )
    floors = {}
    for backend in ("fast_update", "numpy"):
        fastest = min(r["ms_per_minibatch"] for n, r in best.items() if n.startswith(backend))
        floors[backend] = floor = a.budget / 2048 * 320 * fastest / 1e3
        print(
            f"the authors' update alone at {a.budget} steps ({a.budget / 2048 * 320:.0f} minibatch steps x "
            f"{fastest:.3f} ms, the cheapest {backend} setting): {floor:.1f} s = {floor / authors_150k:.2f} of the "
            "authors' training time"
        )
    out = {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "cpus": os.cpu_count(),
        "twin_fmu_exporter": _fmu_exporter(),
        "best": best,
        "authors_150k_train_s": round(authors_150k, 2),
        "update_floor_s": {k: round(v, 2) for k, v in floors.items()},
        "budget": a.budget,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "ppo.json").write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {RESULTS / 'ppo.json'}")


if __name__ == "__main__":
    main()
