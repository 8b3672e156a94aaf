"""Warm starts: a request naming a parent policy (:class:`ParentRef`), and the lineage a result keeps (:class:`Lineage`)."""

from __future__ import annotations

import re

from pydantic import Field, field_validator

from ._models import _Record

__all__ = ["Lineage", "ParentRef"]

_SHA256 = re.compile(r"^[0-9a-f]{64}$")


def _sha(v: str) -> str:
    v = v.lower()
    if not _SHA256.match(v):
        raise ValueError(f"must be a sha256 (64 hex digits), got {v!r}")
    return v


class ParentRef(_Record):
    """The policy a warm-started trial starts from (``request.parent``)."""

    trial: str = Field(
        description="the parent's trial folder; a relative path resolves against this trial's folder"
    )
    policy_sha256: str = Field(description="sha256 of the parent's policy file, checked")
    policy: str = Field(
        "policy.safetensors",
        description="the policy file inside the parent's folder (a checkpoint's, e.g. "
        "'checkpoints/0000491520/policy.safetensors'; 'policy.zip' in requests written "
        "before policies were data only)",
    )

    @field_validator("policy_sha256")
    @classmethod
    def _hex(cls, v: str) -> str:
        return _sha(v)


class Lineage(_Record):
    """Where a warm-started policy came from (``result.parent``), back to a cold start."""

    trial: str = Field(description="the parent's trial folder, absolute")
    trial_id: str
    policy: str = Field(description="the policy file inside it")
    policy_sha256: str
    alpha: float = Field(ge=0.0, le=1.0, description="the parent's alpha")
    seed: int = Field(ge=0)
    conditioned: bool = Field(description="the parent was trained over a range of alpha")
    training_steps: int = Field(ge=0, description="steps the parent policy trained in its trial")
    total_training_steps: int = Field(
        ge=0, description="training_steps plus those of the parent's own ancestors"
    )
    parent: Lineage | None = Field(None, description="the parent's parent, if warm-started")

    @field_validator("policy_sha256")
    @classmethod
    def _hex(cls, v: str) -> str:
        return _sha(v)
