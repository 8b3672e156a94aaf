"""Fixtures of the rl tests: trial folders with requests on the session's twin FMU (the vendor
FMU fixtures are shared from ``tests/conftest.py``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from records import TrialRequest, write_request


@pytest.fixture
def make_trial(tmp_path: Path, twin_fmu: Path, tiny_train: dict[str, Any]) -> Callable[..., Path]:
    """``make_trial(alpha=.., train={..}, **request_fields) -> trial_dir`` with request.json
    written; ``train`` defaults to the ``tiny_train`` fixture's config."""
    counter = iter(range(1000))

    def make(
        alpha: float = 0.5, seed: int = 0, train: dict[str, Any] | None = None, **fields: Any
    ) -> Path:
        n = next(counter)
        d = tmp_path / f"trial{n:03d}"
        fields.setdefault("fmu", str(twin_fmu))
        req = TrialRequest(
            trial_id=f"{n:04d}",
            alpha=alpha,
            seed=seed,
            train=dict(tiny_train if train is None else train),
            **fields,
        )
        write_request(d, req)
        return d

    return make
