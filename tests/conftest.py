"""Shared fixtures: a built twin FMU (once per session)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def twin_fmu(tmp_path_factory) -> Path:
    """The built-in twin FMU, built by the pythonfmu fallback into a temp folder."""
    from twin.build import build_fmu

    return build_fmu(tmp_path_factory.mktemp("fmu"), exporter="pythonfmu").path
