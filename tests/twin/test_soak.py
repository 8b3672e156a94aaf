"""Soak: thousands of reset + short-episode cycles on one FMU instance.

Training resets the FMU every episode (``fmi2Reset``, no re-instantiation:
fmpy is known to crash after about a thousand instances). This checks that
those cycles neither leak memory nor file descriptors nor drift.

Bound: resident memory may grow at most 2 MB over 2000 cycles after a
200-cycle warm-up, i.e. under 1 KB per episode (measured: 0.2 MB over 3000
cycles). The whole test takes about 7 s.
"""

from __future__ import annotations

import gc

import numpy as np
import psutil

from twin.simulator import FMUPlant

WARMUP, CYCLES, STEPS = 200, 2000, 10
RSS_BOUND = 2 * 1024 * 1024  # bytes


def _episode(plant, k):
    plant.reset(theta0=0.05 * (k % 7), params={"K_sp": 0.0204 if k % 2 else 0.013})
    return [plant.step(4.0 + 0.5 * (k % 7)).theta for _ in range(STEPS)]


def test_thousands_of_resets_do_not_grow_memory(twin_fmu):
    proc = psutil.Process()
    with FMUPlant(twin_fmu) as plant:
        first = [_episode(plant, k) for k in range(14)]  # one of each (theta0, K_sp, u) combination
        for k in range(WARMUP):
            _episode(plant, k)
        gc.collect()
        rss0, fds0 = proc.memory_info().rss, proc.num_fds()
        for k in range(CYCLES):
            last = _episode(plant, k)
        gc.collect()
        grown, fds = proc.memory_info().rss - rss0, proc.num_fds()
        again = [_episode(plant, k) for k in range(14)]
    assert grown < RSS_BOUND, f"RSS grew {grown / 1e6:.2f} MB over {CYCLES} reset+episode cycles"
    assert fds <= fds0
    np.testing.assert_array_equal(np.array(again), np.array(first))  # no drift across resets
    assert last == first[(CYCLES - 1) % 14]
