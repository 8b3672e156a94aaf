"""Helpers of the rl tests (importable from test modules, unlike conftest)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def rl_command(*args: str, tmpdir: Path | None = None, **kw: Any) -> subprocess.Popen:
    """Start ``python -m rl ARGS`` in the repository (stdout+stderr piped)."""
    env = dict(os.environ)
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)
    return subprocess.Popen(
        [sys.executable, "-m", "rl", *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        **kw,
    )
