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


def _finite_nonneg_or_none(v: float | None) -> float | None:
    if v is not None and (not math.isfinite(v) or v < 0):
        raise ValueError(f"must be a finite non-negative number or null, got {v!r}")
    return v


class ActuatorMetrics(_Record):
    """What the validation rollout asked of the actuator (``records.METRICS`` defines each).

    ``None`` where the plant does not report what a metric needs (e.g. no motor currents).
    """

    voltage_tv_v_per_s: float | None = None
    saturation_share: float | None = None
    current_rms_a: float | None = None
    current_peak_a: float | None = None
    current_limit_s: float | None = None
    max_abs_pitch_deg: float | None = None

    @field_validator("*")
    @classmethod
    def _check(cls, v: float | None) -> float | None:
        return _finite_nonneg_or_none(v)
