"""The base of every record model and the objective pair, shared by :mod:`records.schema` and :mod:`records.front`."""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field, field_validator

__all__ = ["Objectives"]


class _Record(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Objectives(_Record):
    """The two minimized objectives, from the raw validation trace."""

    tracking_error_deg: float = Field(
        description="mean |theta - theta_ref| [deg] on the validation profile"
    )
    power_w: float = Field(description="mean electrical power [W] on the validation profile")

    @field_validator("tracking_error_deg", "power_w")
    @classmethod
    def _finite_nonneg(cls, v: float) -> float:
        if not math.isfinite(v) or v < 0:
            raise ValueError(f"must be a finite non-negative number, got {v!r}")
        return v

    def as_tuple(self) -> tuple[float, float]:
        """``(tracking_error_deg, power_w)``."""
        return self.tracking_error_deg, self.power_w
