"""stable-baselines3 callbacks of a trial: guard, validation curve, progress.

* :class:`GuardCallback` stops training on SIGTERM/SIGINT (the trial then
  writes an ``interrupted`` record), fails it on a non-finite reward or
  observation, and enforces the wall-time bound.
* :class:`ValidationCurveCallback` measures the validation objectives every
  ``eval_every`` steps (the learning curve the training budget is chosen
  from) into ``validation_curve.csv`` and SB3's logger.
* :class:`ProgressCallback` draws a tqdm bar on a TTY, or logs a plain line
  every 10 % otherwise.
* :class:`CheckpointCallback` saves the policy every ``every`` steps (a
  conditioned trial's checkpoints, whose fronts are evaluated afterwards).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from .errors import NonFiniteError, TrainingTimeoutError

__all__ = [
    "CURVE_COLUMNS",
    "CheckpointCallback",
    "GuardCallback",
    "ProgressCallback",
    "ValidationCurveCallback",
]

log = logging.getLogger("rl")

#: Columns of ``validation_curve.csv``.
CURVE_COLUMNS: tuple[str, ...] = ("timesteps", "train_seconds", "tracking_error_deg", "power_w")


class GuardCallback(BaseCallback):
    """Stop on a signal, fail on NaN, bound the wall time.

    Args:
        should_stop: returns a signal name once the trial must stop.
        max_seconds: wall-time bound of training [s], or ``None``.
    """

    def __init__(self, should_stop: Callable[[], str | None], max_seconds: float | None = None):
        super().__init__()
        self._should_stop = should_stop
        self._max_seconds = max_seconds
        self._t0 = 0.0

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if self._should_stop():
            return False
        rewards = self.locals.get("rewards")
        # (the ndarray methods, not np.all: this runs every step and the function form costs 3x)
        if rewards is not None and not np.isfinite(rewards).all():
            raise NonFiniteError("reward", self.num_timesteps)
        obs = self.locals.get("new_obs")
        if isinstance(obs, np.ndarray) and not np.isfinite(obs).all():
            raise NonFiniteError("observation", self.num_timesteps)
        if self._max_seconds is not None and time.perf_counter() - self._t0 > self._max_seconds:
            raise TrainingTimeoutError(self._max_seconds, self.num_timesteps)
        return True


class ValidationCurveCallback(BaseCallback):
    """Validation objectives every ``every`` steps, appended to ``path`` (CSV).

    The policy changes only between rollouts, so the evaluation runs at the
    start of the first rollout at or past each multiple of ``every`` (and at
    step 0): the policy after exactly ``timesteps`` steps of training, the
    same policy a run with that budget would return.

    Args:
        every: evaluation period [steps], > 0.
        evaluate: ``evaluate(model) -> {"tracking_error_deg": .., "power_w": ..}``.
        path: the CSV (header :data:`CURVE_COLUMNS`), created fresh.
    """

    def __init__(
        self, every: int, evaluate: Callable[[Any], dict[str, float]], path: str | os.PathLike[str]
    ):
        super().__init__()
        self._every = every
        self._evaluate = evaluate
        self._path = Path(path)
        self._next = 0
        self._t0 = 0.0
        self._eval_s = 0.0
        self.rows: list[dict[str, float]] = []

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        with open(self._path, "w", encoding="utf-8") as f:
            f.write(",".join(CURVE_COLUMNS) + "\n")

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next:
            self.measure()
            while self._next <= self.num_timesteps:
                self._next += self._every

    def measure(self) -> dict[str, float]:
        """Evaluate now, append the row, log it; returns the row."""
        t = time.perf_counter()
        obj = self._evaluate(self.model)
        self._eval_s += time.perf_counter() - t
        row = {
            "timesteps": self.model.num_timesteps,
            # training time only: the evaluations themselves are excluded
            "train_seconds": round(time.perf_counter() - self._t0 - self._eval_s, 3),
            **obj,
        }
        self.rows.append(row)
        with open(self._path, "a", encoding="utf-8") as f:
            f.write(
                ",".join(
                    repr(row[c]) if isinstance(row[c], float) else str(row[c])
                    for c in CURVE_COLUMNS
                )
                + "\n"
            )
            f.flush()
        for k, v in obj.items():
            self.logger.record(f"validation/{k}", v)
        return row

    @property
    def eval_seconds(self) -> float:
        """Wall time spent in the periodic evaluations [s]."""
        return self._eval_s

    def _on_step(self) -> bool:
        return True


class ProgressCallback(BaseCallback):
    """A tqdm bar (``bar=True``) or a log line every 10 % of ``total`` steps."""

    def __init__(self, total: int, bar: bool, label: str = "train"):
        super().__init__()
        self._total = total
        self._bar_wanted = bar
        self._label = label
        self._bar: Any = None
        self._t0 = 0.0
        self._next_pct = 10

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        if self._bar_wanted:
            from tqdm import tqdm

            self._bar = tqdm(total=self._total, unit="step", desc=self._label, dynamic_ncols=True)

    def _on_step(self) -> bool:
        n = self.num_timesteps
        if self._bar is not None:
            self._bar.n = min(n, self._total)
            if self.n_calls % 50 == 0:
                self._bar.refresh()
        elif n * 100 >= self._next_pct * self._total:
            dt = max(time.perf_counter() - self._t0, 1e-9)
            rate = n / dt
            eta = (self._total - n) / rate if rate > 0 else float("nan")
            log.info(
                "%s: %d/%d steps (%d%%), %.0f steps/s, eta %.0f s",
                self._label,
                n,
                self._total,
                100 * n // self._total,
                rate,
                max(eta, 0.0),
            )
            while self._next_pct * self._total <= n * 100:
                self._next_pct += 10
        return True

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.n = min(self.num_timesteps, self._total)
            self._bar.close()
            self._bar = None


class CheckpointCallback(BaseCallback):
    """Save the policy at the first rollout boundary at or past each multiple of ``every`` steps.

    As for :class:`ValidationCurveCallback`, the policy saved at ``timesteps``
    is exactly what a run with that budget returns. Step 0 (the untrained
    policy) is not saved, nor the end of training (the trial saves that).

    Args:
        every: checkpoint period [steps], > 0.
        save: ``save(model, timesteps)`` writes the checkpoint.
    """

    def __init__(self, every: int, save: Callable[[Any, int], Any]):
        super().__init__()
        self._every = every
        self._save = save
        self._next = every
        self.saved: list[int] = []

    def _on_rollout_start(self) -> None:
        n = self.num_timesteps
        if n >= self._next:
            self._save(self.model, n)
            self.saved.append(n)
            while self._next <= n:
                self._next += self._every

    def _on_step(self) -> bool:
        return True
