"""``python -m twin run --plant aero2-2dof``: the 2-DoF twin's validation flight under the LQI.

Builds (or reuses) ``Aero2PitchYaw.fmu`` unless ``--fmu`` names a 2-DoF FMU (with ``--map``,
else the TOML beside it), opens it through its map (a bad map or a variable the FMU lacks is
refused before anything else), reports fmpy's validation of it, flies the 80 s validation profiles
of :class:`twin.env_2dof.Aero2PitchYawEnv` (the 1-DoF pitch profile and the yaw setpoints)
through the env on that FMU under :class:`twin.lqr_2dof.PitchYawLQI`, and writes
``summary.json``, ``trace.csv`` and ``twin.png`` into ``--out``, all three or none. Called by
:mod:`twin.cli`, which checks ``--out`` first.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["fly_validation", "run_2dof"]

_COLUMNS = (
    "time_s",
    "theta_rad",
    "theta_ref_rad",
    "psi_rad",
    "psi_ref_rad",
    "u0_V",
    "u1_V",
    "power_W",
)


def fly_validation(
    fmu: str | Path | None, variable_map: str | Path | None, dt: float = 0.1
) -> tuple[np.ndarray, dict[str, Any]]:
    """The validation flight on the env's FMU backend: the trace (rows of :data:`_COLUMNS`)
    and what the env says of its plant."""
    from .env_2dof import Aero2PitchYawEnv
    from .lqr_2dof import PitchYawLQI

    env = Aero2PitchYawEnv(
        reference="validation",
        episode_seconds=80.0,
        dt=dt,
        fmu=None if fmu is None else str(fmu),
        variable_map=None if variable_map is None else str(variable_map),
    )
    try:
        ctrl = PitchYawLQI(env.plant_params, dt)
        env.reset(seed=0)
        th_ref, ps_ref = env.references_rad
        plant = env._plant
        rows = []
        t0 = time.perf_counter()
        for k in range(len(th_ref)):
            u = ctrl(
                plant.theta_measured, plant.omega, plant.psi_measured, plant.r, th_ref[k], ps_ref[k]
            )
            _, _, _, _, info = env.step(np.array(u) / 24.0)
            rows.append(
                (info["time_s"], plant.theta, th_ref[k], plant.psi, ps_ref[k], *u, info["power_w"])
            )
        cost = (time.perf_counter() - t0) / len(th_ref) * 1e6
        about = {
            "backend": env.backend,
            "fmu": str(plant.path.resolve()) if env.backend == "fmu" else None,
            "model_name": plant.fmu.model_name if env.backend == "fmu" else None,
            "fmi_version": plant.fmu.fmi_version if env.backend == "fmu" else None,
            "generation_tool": plant.fmu.generation_tool if env.backend == "fmu" else None,
            "variable_map": str(plant.vmap.source) if env.backend == "fmu" else None,
            "power_definition": env.power_definition,
            "cost_per_step_us": cost,
        }
    finally:
        env.close()
    return np.array(rows), about


def _plot(trace: np.ndarray, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = trace[:, 0]
    fig, ax = plt.subplots(4, 1, figsize=(10, 9), sharex=True, constrained_layout=True)
    for a, (y, ref, name) in zip(ax[:2], ((1, 2, "pitch"), (3, 4, "yaw")), strict=True):
        a.step(
            t, np.degrees(trace[:, ref]), where="pre", color="k", ls="--", lw=1.2, label="reference"
        )
        a.plot(t, np.degrees(trace[:, y]), color="tab:blue", lw=1.5, label=name)
    for col, color, name in (
        (5, "tab:orange", "u0 (pitch rotor)"),
        (6, "tab:green", "u1 (yaw rotor)"),
    ):
        ax[2].step(t, trace[:, col], where="pre", color=color, lw=1.2, label=name)
    ax[3].step(t, trace[:, 7], where="pre", color="tab:red", lw=1.2)
    ax[0].set_title(title)
    ax[3].set_xlabel("time [s]")
    labels = ("pitch [deg]", "yaw [deg]", "voltage [V]", "electrical power [W]")
    for k, (a, label) in enumerate(zip(ax, labels, strict=True)):
        a.set_ylabel(label)
        a.grid(alpha=0.3)
        if k < 3:
            a.legend(loc="upper right")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_2dof(args: argparse.Namespace, validate) -> int:
    """The command; ``validate(fmu_path, args)`` is the CLI's fmpy validation report."""
    from .build import build_fmu
    from .errors import TwinError

    if args.fmu is None:
        built = build_fmu(exporter=args.exporter, plant="aero2-2dof")
        fmu_path, exporter = built.path, built.exporter
        print(f"build:             {built.describe()}")
    else:
        fmu_path, exporter = Path(args.fmu), "external"
    from .simulator_2dof import PitchYawFMUPlant

    # the FMU and its map first: a bad map or a missing variable is one line, before fmpy's report
    PitchYawFMUPlant(fmu_path, args.map).close()
    problems = validate(Path(fmu_path), args)
    trace, about = fly_validation(fmu_path, args.map, args.dt)
    err = np.degrees(np.abs(trace[:, [1, 3]] - trace[:, [2, 4]])).mean(axis=0)
    summary = {
        "plant": "aero2-2dof",
        **about,
        "exporter": exporter,
        "fmpy_validation": problems,
        "controller": "PitchYawLQI (discrete LQR + error integrals at dt, twin/lqr_2dof.py, +-24 V)",
        "dt_s": args.dt,
        "steps": len(trace),
        "duration_s": float(trace[-1, 0]),
        "mean_abs_error_deg": {"pitch": float(err[0]), "yaw": float(err[1])},
        "mean_power_w": float(trace[:, 7].mean()),
    }
    title = (
        f"{about['model_name']} ({exporter}): mean |error| pitch {err[0]:.2f} deg, "
        f"yaw {err[1]:.2f} deg, mean power {summary['mean_power_w']:.2f} W"
    )
    out: Path = args.out
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        np.savetxt(
            stage / "trace.csv",
            trace,
            delimiter=",",
            header=",".join(_COLUMNS),
            comments="",
            fmt="%.9g",
        )
        _plot(trace, stage / "twin.png", title)
        (stage / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
        out.mkdir(exist_ok=True)
        for name in ("trace.csv", "twin.png", "summary.json"):
            os.replace(stage / name, out / name)
    except OSError as exc:
        raise TwinError(f"--out {out}: cannot write the outputs: {exc}") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    print(f"FMU:               {about['fmu']}  ({about['backend']}, exporter: {exporter})")
    print(
        f"profile:           {len(trace)} steps of {args.dt} s ({summary['duration_s']:.0f} s), PitchYawLQI"
    )
    print(f"mean |error|:      pitch {err[0]:.3f} deg, yaw {err[1]:.3f} deg")
    print(f"mean power:        {summary['mean_power_w']:.3f} W ({about['power_definition']})")
    print(f"wrote:             {out / 'summary.json'}, {out / 'trace.csv'}, {out / 'twin.png'}")
    return 0
