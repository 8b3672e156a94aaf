"""The objectives of a trial and the columns of its validation trace: names every package shares.

Both objectives are minimized and come from the raw validation trace
(:data:`TRACE_COLUMNS`), never from the reward:

* ``tracking_error_deg``: mean over the validation steps of ``|theta_deg - theta_ref_deg|``;
* ``power_w``: mean over the validation steps of ``power_w``, the electrical power.
"""

from __future__ import annotations

__all__ = ["OBJECTIVES", "OBJECTIVE_NAMES", "TRACE_COLUMNS", "TRACE_FILE"]

#: The two minimized objectives, in the order of every objective vector.
OBJECTIVES: tuple[dict[str, str], ...] = (
    {
        "name": "tracking_error_deg",
        "unit": "deg",
        "goal": "minimize",
        "definition": "mean |theta - theta_ref| on the validation profile",
    },
    {
        "name": "power_w",
        "unit": "W",
        "goal": "minimize",
        "definition": "mean electrical power on the validation profile",
    },
)

#: ``("tracking_error_deg", "power_w")``.
OBJECTIVE_NAMES: tuple[str, ...] = tuple(o["name"] for o in OBJECTIVES)

#: The validation trace of a trial, one row per 0.1 s step (``docs/records.md``, "Files").
TRACE_FILE = "validation_trace.csv"

#: Columns of the validation trace: ``info`` keys of the env.
TRACE_COLUMNS: tuple[str, ...] = ("time_s", "theta_deg", "theta_ref_deg", "u_v", "power_w")
