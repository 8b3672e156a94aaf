"""One variable of an FMU's model description: :class:`Variable`.

Shared by the adapter (:mod:`twin.fmu`, which reads the model description and re-exports the
class) and its hot loop (:mod:`twin.fmu_binding`), below both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["Variable"]

_REAL_TYPES = {"Real", "Float64", "Float32"}


@dataclass(frozen=True)
class Variable:
    """One model variable as the model description declares it."""

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str | None
    unit: str | None
    description: str | None
    start: Any

    @property
    def is_real(self) -> bool:
        return self.type in _REAL_TYPES
