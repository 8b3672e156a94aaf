"""Fixtures of the rl tests: trial folders with requests on the session's twin FMU."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from rl_helpers import TINY

from records import TrialRequest, write_request


@pytest.fixture
def make_trial(tmp_path: Path, twin_fmu: Path) -> Callable[..., Path]:
    """``make_trial(alpha=.., train={..}, **request_fields) -> trial_dir`` with request.json written."""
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
            train=dict(TINY if train is None else train),
            **fields,
        )
        write_request(d, req)
        return d

    return make


def _twin_test_fixtures():
    """The FMI 3.0 "vendor" FMU fixture of tests/twin (loaded under its own module name)."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "twin" / "conftest.py"
    spec = importlib.util.spec_from_file_location("_twin_tests_conftest", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_twin = _twin_test_fixtures()
fmi3_fmu = _twin.fmi3_fmu
pitchdeg_map = _twin.pitchdeg_map
