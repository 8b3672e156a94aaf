"""Helpers of the rl tests (importable from test modules, unlike conftest)."""

from __future__ import annotations

import base64
import json
import os
import pickle
import subprocess
import sys
import zipfile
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


class Plant:
    """Unpickling this creates the file ``marker`` (``open(marker, "w")``): code run on load."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def planted(marker: Path) -> bytes:
    """A pickle that creates ``marker`` when unpickled (checked: it does)."""
    payload = pickle.dumps(Plant(marker))
    pickle.loads(payload)  # noqa: S301 - the control: this payload does run code
    assert marker.exists()
    marker.unlink()
    return payload


def sb3_zip_with(payload: bytes, path: Path) -> None:
    """A ``policy.zip`` as SB3 writes it, whose ``data`` holds the planted pickle as SB3's
    cloudpickled entries do (``:serialized:``)."""
    data = {
        "policy_class": {
            ":type:": "<class 'x'>",
            ":serialized:": base64.b64encode(payload).decode(),
        }
    }
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps(data))
        z.writestr("_stable_baselines3_version", "2.9.2")
