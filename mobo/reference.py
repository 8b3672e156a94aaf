"""The fixed hypervolume reference point, derived once from the plant.

``r = ((1 + margin) * e0, (1 + margin) * P_max)`` where

* ``e0`` is the tracking error [deg] of the zero-voltage policy (``u = 0``)
  on the validation profile, simulated with :class:`twin.simulator.PythonPlant`
  (a policy that does nothing is the worst useful one: any learned policy worth
  its name tracks better),
* ``P_max = 2 u_max i_max`` [W] (96 W), the most electrical power the two
  current-limited motors can draw (``2 u_max^2 / R_m`` with the env's
  ``power_model = "stall"``),
* with the voltage's total variation as an objective (``voltage_tv_v_per_s``),
  ``TV_max = 2 u_max / dt`` [V/s] (480 V/s): a command switching between the
  two amplifier limits at every step.

The sweep stores the point in ``study.json``; both strategies of a comparison
derive the same point from the same plant, and the report refuses studies with
different points.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from records import OBJECTIVE_NAMES

__all__ = ["derive_reference_point", "zero_voltage_error_deg"]


def zero_voltage_error_deg(dt: float = 0.1, params: dict[str, float] | None = None) -> float:
    """Mean ``|theta - theta_ref|`` [deg] of ``u = 0`` on the validation profile, from rest."""
    from twin.closed_loop import run_profile
    from twin.references import validation_profile
    from twin.simulator import PythonPlant

    trace = run_profile(
        PythonPlant(dt=dt, params=params),
        lambda theta, omega, theta_ref: 0.0,
        validation_profile(dt),
    )
    return trace.mean_abs_error_deg


def derive_reference_point(
    margin: float = 0.1,
    env: dict[str, Any] | None = None,
    objectives: Sequence[str] = OBJECTIVE_NAMES,
) -> dict[str, Any]:
    """The reference point as stored in ``study.json`` (values and how they were derived).

    Args:
        margin: relative margin on every coordinate.
        env: the study's env config; its ``dt``, ``params`` (plant parameters)
            and ``power_model`` (``"stall"``: ``P_max = 2 u_max^2 / R_m``) are used.
        objectives: the study's objectives: one value each (see the module docstring).
    """
    from twin.plant import Aero2Params

    env = env or {}
    dt = float(env.get("dt", 0.1))
    params = dict(env.get("params") or {})
    p = Aero2Params(**params)
    out: dict[str, Any] = {}
    parts = []
    if "tracking_error_deg" in objectives:
        e0 = zero_voltage_error_deg(dt, params)
        out["tracking_error_deg"] = round((1.0 + margin) * e0, 6)
        parts.append(f"zero-voltage tracking error on the validation profile = {e0:.4f} deg")
    if "power_w" in objectives:
        stall = env.get("power_model") == "stall"
        p_max = 2.0 * p.u_max**2 / p.R_m if stall else 2.0 * p.u_max * p.i_max
        out["power_w"] = round((1.0 + margin) * p_max, 6)
        parts.append(f"{'2 u_max^2 / R_m' if stall else '2 u_max i_max'} = {p_max:.1f} W")
    if "voltage_tv_v_per_s" in objectives:
        tv_max = 2.0 * p.u_max / dt
        out["voltage_tv_v_per_s"] = round((1.0 + margin) * tv_max, 6)
        parts.append(f"2 u_max / dt = {tv_max:.1f} V/s")
    missing = [n for n in objectives if n not in out]
    if missing:
        raise ValueError(f"no derivation of a reference value for {missing}: give reference_point")
    return {
        **{n: out[n] for n in objectives},
        "source": "derived",
        "derivation": (
            f"(1 + {margin}) x ({', '.join(parts)}), dt = {dt} s, "
            f"twin.simulator.PythonPlant, plant parameters {params or 'nominal'}"
        ),
    }
