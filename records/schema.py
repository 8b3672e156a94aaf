"""Trial records: the versioned contract between ``mobo/`` and ``rl/``.

A study is a folder, a trial is a subfolder holding two JSON records:

* ``request.json`` (:class:`TrialRequest`), written by the sweep,
* ``result.json`` (:class:`TrialResult`), written by the trial command.

Both sides read and write them only through this module, so the contract
lives in one place; ``docs/records.md`` documents every field. Records are
validated on read (pydantic) and an error names the file and the bad field.
Every write is atomic: temp file in the same folder, fsync, ``os.replace``,
fsync of the folder. A reader therefore sees either the old or the new
record, never half of one.

This module imports only the standard library and pydantic, so the sweep can
use it without importing torch or stable-baselines3.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any, Literal

from pydantic import ConfigDict, Field, ValidationError, field_validator

from ._models import Objectives, _Record
from .errors import RecordError
from .front import PolicyFront, UnionPoint
from .io import read_json, write_json_atomic
from .lineage import Lineage, ParentRef

__all__ = [
    "REQUEST_FILE",
    "RESULT_FILE",
    "REQUEST_SCHEMA",
    "RESULT_SCHEMA",
    "RESULT_SCHEMAS",
    "Objectives",
    "TrialError",
    "TrialRequest",
    "TrialResult",
    "read_request",
    "read_result",
    "write_request",
    "write_result",
]

REQUEST_FILE = "request.json"
RESULT_FILE = "result.json"
REQUEST_SCHEMA = "aero2-trial-request/1"
RESULT_SCHEMA = "aero2-trial-result/2"
#: Result versions this reader accepts (a v1 record has none of the v2 fields and loads as is).
RESULT_SCHEMAS = ("aero2-trial-result/1", RESULT_SCHEMA)
_TRIAL_ID = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


class TrialRequest(_Record):
    """What the sweep asks one trial to do."""

    schema_: Literal["aero2-trial-request/1"] = Field(REQUEST_SCHEMA, alias="schema")
    trial_id: str = Field(description="folder-safe id, e.g. '0003'")
    alpha: float = Field(
        ge=0.0, le=1.0, description="reward weight: 0 = tracking only, 1 = energy only"
    )
    seed: int = Field(ge=0, description="seed of training and of the training references")
    fmu: str | None = Field(
        None, description="FMU path; None = the built-in twin (built on demand)"
    )
    fmu_sha256: str | None = Field(None, description="sha256 of the FMU file, checked by the trial")
    variable_map: str | None = Field(None, description="variable-map TOML beside a vendor FMU")
    train: dict[str, Any] = Field(
        default_factory=dict, description="training config (rl.TrainConfig fields)"
    )
    env: dict[str, Any] = Field(
        default_factory=dict, description="env config (twin.EnvConfig fields)"
    )
    study: str | None = Field(None, description="name of the study the trial belongs to")
    conditioning: dict[str, Any] | None = Field(
        None,
        description="train one policy over a range of alpha (records.ConditioningConfig fields); "
        "None = one alpha",
    )
    parent: ParentRef | None = Field(
        None, description="warm start: the policy this trial starts from (None = from scratch)"
    )

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)

    @field_validator("trial_id")
    @classmethod
    def _safe_id(cls, v: str) -> str:
        if not _TRIAL_ID.match(v):
            raise ValueError(f"must match {_TRIAL_ID.pattern} (it names a folder), got {v!r}")
        return v

    @field_validator("alpha")
    @classmethod
    def _finite_alpha(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError("must be finite")
        return v


class TrialError(_Record):
    """Why a trial did not complete."""

    type: str
    message: str
    traceback: str | None = None


class TrialResult(_Record):
    """What a trial reports. ``objectives`` is set exactly when completed."""

    schema_: Literal["aero2-trial-result/1", "aero2-trial-result/2"] = Field(
        RESULT_SCHEMA, alias="schema"
    )
    trial_id: str
    status: Literal["completed", "failed", "interrupted"]
    alpha: float = Field(ge=0.0, le=1.0)
    seed: int = Field(ge=0)
    objectives: Objectives | None = None
    training_steps: int = Field(0, ge=0)
    train_seconds: float = Field(0.0, ge=0.0)
    eval_seconds: float = Field(0.0, ge=0.0)
    wall_seconds: float = Field(0.0, ge=0.0, description="whole trial process, start to record")
    started_at: str | None = Field(None, description="ISO 8601, UTC")
    finished_at: str | None = Field(None, description="ISO 8601, UTC")
    fmu_sha256: str | None = None
    versions: dict[str, str] = Field(default_factory=dict)
    artifacts: dict[str, str] = Field(
        default_factory=dict, description="name -> file in the trial folder"
    )
    train_config: dict[str, Any] = Field(
        default_factory=dict, description="the resolved rl.TrainConfig, every field"
    )
    env_config: dict[str, Any] = Field(
        default_factory=dict, description="the resolved twin.env.EnvConfig, every field"
    )
    error: TrialError | None = None
    extra: dict[str, Any] = Field(
        default_factory=dict, description="free-form, e.g. re-evaluations"
    )
    # -- v2 --------------------------------------------------------------------------------
    policy_sha256: str | None = Field(None, description="sha256 of policy.zip (v2)")
    total_training_steps: int | None = Field(
        None, ge=0, description="training_steps plus those of every ancestor policy (v2)"
    )
    parent: Lineage | None = Field(None, description="warm start: where the policy came from")
    conditioning: dict[str, Any] | None = Field(
        None, description="the resolved records.ConditioningConfig of a conditioned trial"
    )
    front: PolicyFront | None = Field(
        None, description="conditioned: the final policy at every eval alpha"
    )
    checkpoint_fronts: list[PolicyFront] = Field(
        default_factory=list, description="conditioned: each saved checkpoint at every eval alpha"
    )
    union_front: list[UnionPoint] = Field(
        default_factory=list,
        description="conditioned: the non-dominated union of front and checkpoint_fronts",
    )

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)

    def model_post_init(self, __context: Any) -> None:
        if self.schema_ == "aero2-trial-result/1":
            v2 = [name for name in _V2_FIELDS if getattr(self, name)]
            if v2:
                raise ValueError(f"{v2} need schema {RESULT_SCHEMA!r}, not 'aero2-trial-result/1'")
        if self.status == "completed" and self.objectives is None:
            raise ValueError("a completed result needs objectives")
        if self.status != "completed" and self.error is None:
            raise ValueError(f"a {self.status} result needs an error")


_V2_FIELDS = (
    "policy_sha256",
    "total_training_steps",
    "parent",
    "conditioning",
    "front",
    "checkpoint_fronts",
    "union_front",
)


def _validate(model: type[_Record], data: Any, path: Path) -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or None
        if field == "schema_":
            field = "schema"
        more = f" (and {len(exc.errors()) - 1} more)" if len(exc.errors()) > 1 else ""
        raise RecordError(path, f"{err['msg']}{more}", field=field) from None


def _dir_or_file(path: str | os.PathLike[str], name: str) -> Path:
    path = Path(path)
    return path / name if path.is_dir() else path


def read_request(path: str | os.PathLike[str]) -> TrialRequest:
    """Read and validate a request (``path`` is the file or the trial folder)."""
    path = _dir_or_file(path, REQUEST_FILE)
    return _validate(TrialRequest, read_json(path), path)


def read_result(path: str | os.PathLike[str]) -> TrialResult:
    """Read and validate a result (``path`` is the file or the trial folder)."""
    path = _dir_or_file(path, RESULT_FILE)
    return _validate(TrialResult, read_json(path), path)


def write_request(trial_dir: str | os.PathLike[str], request: TrialRequest) -> Path:
    """Write ``request.json`` into ``trial_dir`` atomically; returns its path."""
    path = Path(trial_dir) / REQUEST_FILE
    write_json_atomic(path, request.model_dump(mode="json", by_alias=True))
    return path


def write_result(trial_dir: str | os.PathLike[str], result: TrialResult) -> Path:
    """Write ``result.json`` into ``trial_dir`` atomically; returns its path."""
    path = Path(trial_dir) / RESULT_FILE
    v1 = result.schema_ == "aero2-trial-result/1"  # a v1 record keeps its v1 fields only
    data = result.model_dump(mode="json", by_alias=True, exclude=set(_V2_FIELDS) if v1 else None)
    write_json_atomic(path, data)
    return path
