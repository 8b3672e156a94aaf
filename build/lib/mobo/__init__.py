"""mobo: sweeps over the reward weight alpha (grid, MOBO, per-alpha strategies), fronts, benchmarks.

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
    Normalization,
    best_point_share,
    front_metrics,
    hypervolume,
    hypervolume_normalized,
    igd_plus,
    maximum_spread,
    pareto_front,
    pareto_mask,
    progression,
    spacing,
    trials_to_reach,
)
from .normalization import MetricBasis, ReferenceFrontError, metric_basis
from .ray_executor import RayExecutor, RayUnavailableError
from .repeat import run_repeat
from .replay import ReplayExecutor, ReplayTable, ReplayTableError, build_dense
from .strategies import STRATEGIES, Strategy, Suggestion, make_strategy
from .study import Study, TrialRecord
from .sweep import SweepSummary, run_sweep

__all__ = [
    "DEFAULT_TRIAL_COMMAND",
    "Completion",
    "StudyConfigError",
    "Executor",
    "FrontMetrics",
    "LocalExecutor",
    "MetricBasis",
    "MoboError",
    "Normalization",
    "RayExecutor",
    "RayUnavailableError",
    "ReferenceFrontError",
    "ReplayExecutor",
    "ReplayTable",
    "ReplayTableError",
    "STRATEGIES",
    "Strategy",
    "Study",
    "StudyConfig",
    "StudyError",
    "StudyLockedError",
    "StudyMismatchError",
    "SweepError",
    "SweepInterrupted",
    "SweepSummary",
    "Suggestion",
    "TrialHandle",
    "TrialRecord",
    "TrialSpec",
    "best_point_share",
    "build_dense",
    "front_metrics",
    "hypervolume",
    "hypervolume_normalized",
    "igd_plus",
    "make_strategy",
    "maximum_spread",
    "metric_basis",
    "pareto_front",
    "pareto_mask",
    "progression",
    "run_repeat",
    "run_sweep",
    "spacing",
    "trials_to_reach",
]
