"""What numba's compilation costs a trial process: a cold kernel cache against a warm one.

    .venv/bin/python benchmarks/bench_numba_cache.py [--steps 256]

Runs the same short NumpyPPO training (4 envs x 64 steps, 1 epoch) in two
fresh processes that share an empty ``NUMBA_CACHE_DIR``: the first compiles
the kernels of ``rl/numpy_backend/kernels.py`` and writes them to the cache, the second
loads them. Prints both ``learn()`` times and their difference, which is the
one-off compile cost of a fresh clone's first trial.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import sys, time
from stable_baselines3.common.env_util import make_vec_env
from rl.numpy_backend import LeanDummyVecEnv, NumpyPPO
from twin.env import Aero2PitchEnv
from twin.env_config import EnvConfig
vec = make_vec_env(lambda: Aero2PitchEnv(EnvConfig(alpha=0.5)), n_envs=4, seed=0, vec_env_cls=LeanDummyVecEnv)
model = NumpyPPO("MlpPolicy", vec, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
t = time.perf_counter()
model.learn(int(sys.argv[1]))
print(time.perf_counter() - t)
"""


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--steps", type=int, default=256)
    a = p.parse_args()
    with tempfile.TemporaryDirectory(prefix="numba_cache_") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        times = []
        for label in ("cold cache (compiles)", "warm cache (loads)"):
            out = subprocess.run(
                [sys.executable, "-c", _CHILD, str(a.steps)],
                cwd=ROOT,
                env=env,
                check=True,
                capture_output=True,
                text=True,
            ).stdout
            times.append(float(out.split()[-1]))
            print(f"{label}: learn({a.steps}) took {times[-1]:.2f} s")
    print(f"one-off compile cost: {times[0] - times[1]:.2f} s")


if __name__ == "__main__":
    main()
