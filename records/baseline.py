"""Baseline fronts: classical controllers and optimal-control limits, scored like policies.

A :class:`BaselineFront` (``aero2-baseline-front/1``) is a front that no PPO training
made: a tuned PID family, LQR, causal MPC, or the open-loop limit with full preview. Each
point names its parameters (gains, weight and horizon, power bound), its held-out test
objectives (``test-v1``, mean over the episodes and each episode) and, where it was chosen
on it, its validation objectives; the record names the plant it was scored on and what it
cost (env steps of the selection and of the test scoring, wall time, solver statistics).
``mobo compare`` and the front reports read it beside study folders.

Standard library and pydantic only.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationError, field_validator

from ._models import _Record
from .errors import RecordError
from .io import read_json, write_json_atomic
from .scoring import ScoredOn, SetObjectives

__all__ = [
    "BASELINE_KINDS",
    "BASELINE_SCHEMA",
    "BaselineFront",
    "BaselinePoint",
    "read_baseline",
    "write_baseline",
]

BASELINE_SCHEMA = "aero2-baseline-front/1"
#: What made a baseline front. ``pid``: a classical controller's gains tuned on validation;
#: ``lqr``: a linear-quadratic regulator family; ``mpc``: causal model-predictive control
#: (current state and reference only); ``open_loop``: the optimal input sequence with the
#: whole reference known in advance (no controller can do better).
BASELINE_KINDS = ("pid", "lqr", "mpc", "open_loop")
_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


class BaselinePoint(_Record):
    """One point of a baseline front."""

    label: str = Field(description="the point in words, e.g. 'alpha 0.3, horizon 2 s'")
    params: dict[str, Any] = Field(
        default_factory=dict, description="what defines the point (gains, alpha, horizon, bound)"
    )
    test: SetObjectives = Field(description="its objectives on the held-out test set")
    validation: SetObjectives | None = Field(
        None, description="its objectives on the validation profile (where it was chosen on it)"
    )
    solver: dict[str, Any] | None = Field(
        None, description="optimal control: solver status counts, iterations, seconds"
    )

    @field_validator("test")
    @classmethod
    def _on_test(cls, v: SetObjectives) -> SetObjectives:
        if v.reference_set == "validation-v1":
            raise ValueError("a baseline's test objectives must come from the test set")
        return v


class BaselineFront(_Record):
    """``<name>.json``: one baseline front, every point scored on the held-out test set."""

    schema_: Literal["aero2-baseline-front/1"] = Field(BASELINE_SCHEMA, alias="schema")
    name: str = Field(description="file-safe name, e.g. 'pid-ff' or 'mpc-2s'")
    kind: Literal["pid", "lqr", "mpc", "open_loop"]
    title: str = Field(description="the front in words, for tables and legends")
    causal: bool = Field(description="a controller that sees only the present (not open loop)")
    scored_on: ScoredOn
    points: list[BaselinePoint]
    selection_env_steps: int = Field(
        0, ge=0, description="env steps spent choosing the points (a search on validation)"
    )
    test_env_steps: int = Field(ge=0, description="env steps of the test scoring")
    seconds: float = Field(ge=0.0, description="wall time of the whole build [s]")
    config: dict[str, Any] = Field(default_factory=dict, description="how it was built")
    created_at: str | None = Field(None, description="ISO 8601, UTC")
    versions: dict[str, str] = Field(default_factory=dict)

    model_config = {**_Record.model_config, "populate_by_name": True}

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError(f"must match {_NAME.pattern} (it names a file), got {v!r}")
        return v

    @property
    def test_objectives(self) -> list[tuple[float, float]]:
        """``(tracking_error_deg, power_w)`` of every point on the test set, in point order."""
        return [p.test.as_tuple() for p in self.points]

    @property
    def env_steps(self) -> int:
        """Every env step the front cost: its selection and its test scoring."""
        return self.selection_env_steps + self.test_env_steps


def read_baseline(path: str | os.PathLike[str]) -> BaselineFront:
    """Read and validate a baseline front record.

    Raises:
        RecordError: missing, not JSON, or not a valid baseline front (``field`` names it).
    """
    path = Path(path)
    try:
        return BaselineFront.model_validate(read_json(path))
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]).replace("schema_", "schema") or None
        raise RecordError(path, err["msg"], field=field) from None


def write_baseline(path: str | os.PathLike[str], record: BaselineFront) -> Path:
    """Write a baseline front record atomically; returns its path."""
    path = Path(path)
    write_json_atomic(path, record.model_dump(mode="json", by_alias=True))
    return path
