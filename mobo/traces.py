"""The validation traces of trials, and the classical controller's objectives, for reports.

* :func:`read_trace_csv`: a trial's ``validation_trace.csv`` (degrees, volts,
  watts; the older radian naming is converted; ``.gz``: gzip-compressed).
* :func:`trace_of`: the trace of a trial record, if it has one.
* :func:`classical_reference`: the objectives of :class:`twin.control.PitchPID`
  on the validation profile (the star of the front figure).
"""

from __future__ import annotations

import csv
import gzip
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from .errors import StudyError
from .study import TrialRecord

__all__ = ["TRACE_NAMES", "classical_reference", "read_trace_csv", "trace_of"]

TRACE_NAMES = ("validation_trace.csv", "validation.csv", "validation_trace.csv.gz")
_RAD_COLUMNS = {
    "time": "time_s",
    "theta": "theta_deg",
    "theta_ref": "theta_ref_deg",
    "u": "u_v",
    "power": "power_w",
}


def read_trace_csv(path: str | Path) -> dict[str, np.ndarray] | None:
    """A validation trace (``time_s, theta_deg, theta_ref_deg, u_v, power_w``; also the
    radian form ``time, theta, theta_ref, u, power``; gzip-compressed when the name ends in
    ``.gz``), or ``None`` if it cannot be opened or lacks those columns.

    Raises:
        StudyError: the file is damaged (a truncated or invalid gzip file, bytes that are
            not UTF-8), naming it: a report must not leave out a trace without a word.
    """
    path = Path(path)
    try:
        f = (
            gzip.open(path, "rt", newline="", encoding="utf-8")
            if path.suffix == ".gz"
            else open(path, newline="", encoding="utf-8")
        )
        with f:
            rows = list(csv.DictReader(f))
    except EOFError:
        raise StudyError(
            path,
            "truncated gzip file (it ends before its end-of-stream marker): restore the "
            "trace, or delete it to report the trial without it",
        ) from None
    except (gzip.BadGzipFile, zlib.error) as exc:  # BadGzipFile is an OSError: before it
        raise StudyError(path, f"not a valid gzip file ({exc}): restore or delete it") from None
    except UnicodeDecodeError as exc:
        raise StudyError(
            path, f"not UTF-8 text (byte offset {exc.start}): restore or delete the trace"
        ) from None
    except OSError:
        return None
    if not rows:
        return None
    cols = set(rows[0])
    try:
        if {"time_s", "theta_deg", "theta_ref_deg", "u_v", "power_w"} <= cols:
            return {k: np.array([float(r[k]) for r in rows]) for k in _RAD_COLUMNS.values()}
        if set(_RAD_COLUMNS) <= cols:
            out = {
                new: np.array([float(r[old]) for r in rows]) for old, new in _RAD_COLUMNS.items()
            }
            out["theta_deg"], out["theta_ref_deg"] = (
                np.degrees(out["theta_deg"]),
                np.degrees(out["theta_ref_deg"]),
            )
            return out
    except ValueError:
        return None
    return None


def trace_of(rec: TrialRecord) -> dict[str, np.ndarray] | None:
    names = []
    if rec.result is not None and "validation_trace" in rec.result.artifacts:
        names.append(rec.result.artifacts["validation_trace"])
    names += list(TRACE_NAMES)
    for name in names:
        if (rec.path / name).exists():
            return read_trace_csv(rec.path / name)
    return None


def classical_reference(dt: float = 0.1, scoring: str = "validation") -> dict[str, Any] | None:
    """Objectives of the classical PID (``twin.control.PitchPID``, its default gains) on the
    validation profile or, with ``scoring="test"``, the mean over the test set; ``None`` if
    unavailable. Scored on the Python plant (the twin's equations)."""
    try:
        from twin.control import PitchPID
        from twin.env_config import EnvConfig
        from twin.references import TEST_SET_NAME, VALIDATION_NAME
        from twin.scoring import score_controller
    except ImportError:
        return None
    name = TEST_SET_NAME if scoring == "test" else VALIDATION_NAME
    cfg = EnvConfig(alpha=0.0, backend="python", dt=dt)
    s = score_controller(PitchPID(dt=dt), cfg, name)
    return {
        "tracking_error_deg": s.tracking_error_deg,
        "power_w": s.power_w,
        "label": "PID (twin.control.PitchPID)",
    }
