"""records: the contract every package shares, importable without torch.

The trial records (``request.json`` / ``result.json``) between the sweep
(:mod:`mobo`) and the trial command (:mod:`rl`), the training configuration
they carry (:class:`TrainConfig`), the objectives and the validation-trace
columns, and the durable file I/O and provenance helpers (atomic writes,
sha256, UTC timestamps, package versions). ``docs/records.md`` documents every
field. Imports only the standard library and pydantic.
"""

from .conditioning import (
    CONDITIONED_TOTAL_TIMESTEPS,
    DEFAULT_BIN_WEIGHTS,
    DEFAULT_CHECKPOINT_EVERY,
    ConditioningConfig,
    parse_alphas,
)
from .errors import (
    ConditioningConfigError,
    ConfigFieldError,
    RecordError,
    RecordsError,
    TrainConfigError,
)
from .front import (
    FRONT_SCHEMA,
    FRONTS_DIR,
    FrontPoint,
    FrontRecord,
    PolicyFront,
    UnionPoint,
    non_dominated,
    read_front,
    union_front,
    write_front,
)
from .io import (
    atomic_text_file,
    package_versions,
    read_json,
    sha256_file,
    utc_now,
    write_json_atomic,
)
from .lineage import Lineage, ParentRef
from .objectives import (
    METRICS,
    OBJECTIVE_NAMES,
    OBJECTIVES,
    REWARD_TERMS,
    TRACE_COLUMNS,
    TRACE_FILE,
    TRACE_OPTIONAL_COLUMNS,
    Metric,
)
from .schema import (
    REQUEST_FILE,
    REQUEST_SCHEMA,
    RESULT_FILE,
    RESULT_SCHEMA,
    RESULT_SCHEMAS,
    ActuatorMetrics,
    Objectives,
    TrialError,
    TrialRequest,
    TrialResult,
    check_result_for,
    dump_result,
    metric_value,
    read_request,
    read_result,
    write_request,
    write_result,
)
from .train_config import EXECUTION_FIELDS, TrainConfig

__all__ = [
    "METRICS",
    "REWARD_TERMS",
    "ActuatorMetrics",
    "Metric",
    "metric_value",
    "EXECUTION_FIELDS",
    "CONDITIONED_TOTAL_TIMESTEPS",
    "DEFAULT_BIN_WEIGHTS",
    "DEFAULT_CHECKPOINT_EVERY",
    "FRONTS_DIR",
    "FRONT_SCHEMA",
    "OBJECTIVES",
    "OBJECTIVE_NAMES",
    "REQUEST_FILE",
    "REQUEST_SCHEMA",
    "RESULT_FILE",
    "RESULT_SCHEMA",
    "RESULT_SCHEMAS",
    "TRACE_COLUMNS",
    "TRACE_FILE",
    "TRACE_OPTIONAL_COLUMNS",
    "ConditioningConfig",
    "ConditioningConfigError",
    "ConfigFieldError",
    "FrontPoint",
    "FrontRecord",
    "Lineage",
    "Objectives",
    "ParentRef",
    "PolicyFront",
    "RecordError",
    "RecordsError",
    "TrainConfig",
    "TrainConfigError",
    "TrialError",
    "TrialRequest",
    "TrialResult",
    "UnionPoint",
    "atomic_text_file",
    "dump_result",
    "check_result_for",
    "package_versions",
    "non_dominated",
    "parse_alphas",
    "read_front",
    "read_json",
    "read_request",
    "read_result",
    "sha256_file",
    "union_front",
    "utc_now",
    "write_front",
    "write_json_atomic",
    "write_request",
    "write_result",
]
