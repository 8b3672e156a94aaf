"""rl: one trial — train PPO for one alpha (or one policy over a range of alpha) on the twin, evaluate it, write the trial record.

``import rl`` is light (no torch, no stable-baselines3); the names below load
on first use. Knows nothing of sweeps: it reads ``request.json`` and writes
``result.json`` (:mod:`records`).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "ChecksumError",
    "TrialConfigError",
    "FMUChecksumError",
    "NonFiniteError",
    "NotConditionedError",
    "ParentPolicyError",
    "PickledPolicyError",
    "PolicyFileError",
    "PolicyNotFoundError",
    "RLError",
    "TrainConfig",
    "TrainingTimeoutError",
    "TrialInterrupted",
    "ValidationTrace",
    "VariableMapChecksumError",
    "evaluate_front",
    "evaluate_trial",
    "rollout",
    "run_trial",
]

_WHERE = {
    "TrainConfig": "config",
    "ValidationTrace": "evaluate",
    "rollout": "evaluate",
    "run_trial": "trial",
    "evaluate_trial": "reevaluate",
    "evaluate_front": "front",
    **{name: "errors" for name in __all__ if name.endswith(("Error", "Interrupted"))},
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module 'rl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
