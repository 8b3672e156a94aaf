"""Fixtures of the mobo tests: a fake trial command and study configs using it."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest
from mobo_helpers import FAKE_TRIAL

from mobo.config import StudyConfig


@pytest.fixture
def dummy_fmu(tmp_path: Path) -> Path:
    """A stand-in FMU file (the fake trial never opens it; the sweep hashes it)."""
    p = tmp_path / "dummy.fmu"
    p.write_bytes(b"not really an FMU")
    return p


@pytest.fixture
def fake_config(dummy_fmu: Path, tmp_path: Path):
    """``fake_config(strategy="grid", budget=4, **fake)``: a config running the fake trial."""

    def make(
        strategy: str = "grid",
        budget: int = 4,
        n_sobol: int = 2,
        workers: int = 1,
        seed: int = 0,
        timeout: float | None = None,
        **fake: Any,
    ) -> StudyConfig:
        fake.setdefault("calls_log", str(tmp_path / "calls.log"))
        return StudyConfig(
            strategy=strategy,
            budget=budget,
            n_sobol=min(n_sobol, budget),
            workers=workers,
            seed=seed,
            trial_command=(sys.executable, str(FAKE_TRIAL), "{trial_dir}"),
            trial_timeout_s=timeout,
            fmu=str(dummy_fmu),
            train={"fake": fake},
            reference_point=(22.0, 105.6),
        )

    return make
