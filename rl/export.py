"""``python -m rl export <trial_dir> --format onnx|fmu [--out FILE] [--policy FILE]``.

Export a trial's deterministic policy as a self-contained controller, from the
raw observation vector to the voltage [V]: ONNX (:func:`rl.exported_policy.onnx_model`)
or an FMI 2.0 co-simulation FMU in C (:mod:`rl.export_fmu`). What both compute:
:mod:`rl.exported_policy`; docs/rl.md, "Export".
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from .exported_policy import ExportError, read_exported_policy, write_onnx

__all__ = ["FORMATS", "export_policy"]

FORMATS = ("onnx", "fmu")


def export_policy(
    trial_dir: str | os.PathLike[str],
    fmt: str,
    out: str | os.PathLike[str] | None = None,
    policy: str | None = None,
) -> dict[str, Any]:
    """Export the trial's policy as ``fmt`` (``"onnx"`` or ``"fmu"``) to ``out``.

    ``out`` defaults to ``<trial_dir>/policy.onnx`` or ``<trial_dir>/policy_controller.fmu``.
    Returns ``{"format", "path", "trial_id", "policy_file", "policy_sha256", "observations"}``.

    Raises:
        ExportError: an unknown format, a policy the format cannot state, a missing tool
            (``onnx``; a C compiler for the FMU), or the C compiler failed.
        RecordError, PolicyNotFoundError, PolicyFileError: see :func:`read_exported_policy`.
    """
    if fmt not in FORMATS:
        raise ExportError("--format", f"must be one of {', '.join(FORMATS)}, got {fmt!r}")
    d = Path(trial_dir)
    pol = read_exported_policy(d, policy)
    if fmt == "onnx":
        path = write_onnx(pol, out if out is not None else d / "policy.onnx")
    else:
        from .export_fmu import build_controller_fmu

        path = build_controller_fmu(pol, out if out is not None else d / "policy_controller.fmu")
    return {
        "format": fmt,
        "path": str(path),
        "trial_id": pol.trial_id,
        "policy_file": pol.policy_file,
        "policy_sha256": pol.policy_sha256,
        "observations": list(pol.observation_names),
    }
