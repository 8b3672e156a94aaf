"""mobo: grid and multi-objective Bayesian sweeps over the reward weight alpha.

The outer loop of the paper: it writes trial requests, launches the trial
command (``python -m rl train <trial_dir>``), reads trial results, and
computes Pareto metrics and reports. It never imports ``rl``,
stable-baselines3 or torch; Ax (and with it torch) is imported only when the
MOBO strategy runs, matplotlib only when a report is built.
"""

from .config import DEFAULT_TRIAL_COMMAND, StudyConfig
from .errors import (
    MoboError,
    StudyConfigError,
    StudyError,
    StudyLockedError,
    StudyMismatchError,
    SweepError,
    SweepInterrupted,
)
from .executors import Completion, Executor, LocalExecutor, TrialHandle, TrialSpec
from .metrics import (
    FrontMetrics,
    front_metrics,
    hypervolume,
    maximum_spread,
    pareto_front,
    pareto_mask,
    progression,
    spacing,
    trials_to_reach,
)
from .ray_executor import RayExecutor, RayUnavailableError
from .repeat import run_repeat
from .replay import ReplayExecutor, ReplayTable, ReplayTableError, build_dense
from .study import Study, TrialRecord
from .sweep import SweepSummary, run_sweep

__all__ = [
    "DEFAULT_TRIAL_COMMAND",
    "Completion",
    "StudyConfigError",
    "Executor",
    "FrontMetrics",
    "LocalExecutor",
    "MoboError",
    "RayExecutor",
    "RayUnavailableError",
    "ReplayExecutor",
    "ReplayTable",
    "ReplayTableError",
    "Study",
    "StudyConfig",
    "StudyError",
    "StudyLockedError",
    "StudyMismatchError",
    "SweepError",
    "SweepInterrupted",
    "SweepSummary",
    "TrialHandle",
    "TrialRecord",
    "TrialSpec",
    "build_dense",
    "front_metrics",
    "hypervolume",
    "maximum_spread",
    "pareto_front",
    "pareto_mask",
    "progression",
    "run_repeat",
    "run_sweep",
    "spacing",
    "trials_to_reach",
]
