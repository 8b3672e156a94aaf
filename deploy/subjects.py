"""The chosen controller, rebuilt from a selection's ``load`` and rolled out on the test set.

* :class:`PolicySubject`: a trial's saved policy (the final one or a checkpoint), on the
  test twin of the trial's own env (its FMU, map, plant, power model, safety layer and
  observation), observing the chosen alpha (and wear weight) when it is conditioned.
* :class:`ControllerSubject`: a classical controller of a baseline record
  (:func:`baselines.classical.make_controller`: ``pid_ff``, ``pid_v``, ``lqi``, ``zero``), on
  the test twin of the built-in twin (or ``twin`` given) with the record's fixed plant
  parameters. The controller keeps the plant it was tuned for (its feed-forward and model
  use the nominal parameters) when the plant it drives is changed.

Both give each episode as a :class:`rl.evaluate.ValidationTrace` (time, pitch, reference,
voltage, power and the currents at the start and end of each step), from the same rollouts
the records' test objectives come from.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from records import TRACE_COLUMNS, TRACE_OPTIONAL_COLUMNS, read_request

__all__ = ["ControllerSubject", "DatasheetError", "PolicySubject", "subject_of"]


class DatasheetError(Exception):
    """A datasheet cannot be made (a controller that cannot be rebuilt, a bad option)."""


class _Subject:
    label: str = ""

    def env_config(
        self,
        fmu: str | None = None,
        variable_map: str | None = None,
        params: dict[str, float] | None = None,
    ) -> Any:
        raise NotImplementedError

    def rollouts(self, env_cfg: Any, episodes: range | list[int]) -> tuple[list[Any], dict]:
        """``(traces, amplifier limits)`` of ``episodes`` of the test set on ``env_cfg``."""
        from rl.actuator import amplifier_limits
        from twin.env import Aero2PitchEnv

        env = Aero2PitchEnv(env_cfg)
        try:
            act = self._actor(env)
            traces, limits = [], {}
            for k in episodes:
                traces.append(act(k))
                limits = amplifier_limits(env)
        finally:
            env.close()
        return traces, limits

    def _actor(self, env: Any) -> Any:
        raise NotImplementedError


def _with_params(cfg: Any, params: dict[str, float] | None) -> Any:
    if not params:
        return cfg
    return dataclasses.replace(cfg, params={**(cfg.params or {}), **params})


class PolicySubject(_Subject):
    """A trial's saved policy (``load["type"] == "policy"``)."""

    def __init__(self, load: dict[str, Any], label: str = ""):
        self.load = load
        self.label = label
        self.trial_dir = Path(load["trial_dir"])
        self.slot = (self.trial_dir / load["policy"]).parent
        self.request = read_request(self.trial_dir)
        self.options: dict[str, Any] = {}
        if load.get("conditioned"):
            self.options["alpha"] = float(load["alpha"])
            if load.get("wear_weight"):
                self.options["wear_weight"] = float(load["wear_weight"])

    def env_config(self, fmu=None, variable_map=None, params=None):
        from rl.trial_config import build_env_config, training_env_config

        fmu_s = str(Path(fmu).resolve()) if fmu else None
        map_s = str(Path(variable_map).resolve()) if variable_map else None
        train = training_env_config(
            self.request, build_env_config(self.request, fmu=fmu_s, variable_map=map_s)
        )
        return _with_params(train.test_twin(), params)

    def _actor(self, env):
        from rl.evaluate import rollout
        from rl.train import load_policy

        model, normalizer = load_policy(self.slot, env)

        def act(k: int):
            return rollout(model, env, normalizer, options={**self.options, "episode": k})

        return act

    def how(self) -> str:
        alpha = f" observing alpha {self.options['alpha']:g}" if "alpha" in self.options else ""
        return f"the policy `{self.slot / 'policy.safetensors'}`{alpha}"


def _controller_rollout(controller: Any, env: Any, k: int) -> Any:
    """One test episode of a classical controller, as :func:`twin.scoring.score_controller`
    plays it, with every column the env reports."""
    from rl.evaluate import ValidationTrace
    from twin.env_config import U_MAX_V

    if hasattr(controller, "reset"):
        controller.reset()
    _, info = env.reset(seed=0, options={"episode": k})
    ref = env.reference_rad
    theta, omega = math.radians(info["theta_deg"]), info["omega_rad_s"]
    rows: dict[str, list[float]] = {c: [] for c in TRACE_COLUMNS}
    for i in range(len(ref)):
        u = float(controller(theta, omega, float(ref[i])))
        if not math.isfinite(u):
            raise DatasheetError(f"the controller returned a non-finite voltage {u!r} at step {i}")
        _, _, _, _, info = env.step(np.array([u / U_MAX_V], dtype=np.float64))
        theta, omega = math.radians(info["theta_deg"]), info["omega_rad_s"]
        for c in TRACE_COLUMNS:
            rows[c].append(float(info[c]))
        for c in TRACE_OPTIONAL_COLUMNS:
            if c in info:
                rows.setdefault(c, []).append(float(info[c]))
    return ValidationTrace(**{c: np.asarray(v, dtype=np.float64) for c, v in rows.items()})


class ControllerSubject(_Subject):
    """A classical controller of a baseline record (``load["type"] == "baseline"``)."""

    def __init__(
        self,
        load: dict[str, Any],
        label: str = "",
        twin: str | None = None,
        plant_params: dict[str, float] | None = None,
    ):
        if "controller" not in load:
            raise DatasheetError(
                f"{load.get('name', 'the baseline')} is a {load.get('kind')} front: its points "
                "are not controllers the datasheet can rebuild (classical controllers only: "
                "pid and lqr records)"
            )
        self.load = load
        self.label = label
        self.kind = str(load["controller"])
        self.gains = dict(load.get("gains") or {})
        self.twin = twin
        self.plant_params = dict(plant_params) if plant_params else None
        from twin.env_config import EnvConfig

        self.nominal = EnvConfig(alpha=0.0, fmu=twin, params=self.plant_params)

    def env_config(self, fmu=None, variable_map=None, params=None):
        from twin.env_config import EnvConfig

        if fmu:
            cfg = EnvConfig(alpha=0.0, fmu=str(fmu), variable_map=variable_map)
        else:
            cfg = self.nominal
        return _with_params(cfg.test_twin(), params)

    def _actor(self, env):
        from baselines.classical import make_controller

        controller = make_controller(self.kind, self.gains, self.nominal)  # the nominal plant

        def act(k: int):
            return _controller_rollout(controller, env, k)

        return act

    def how(self) -> str:
        gains = ", ".join(f"{k} = {v:.6g}" for k, v in self.gains.items())
        return f"`baselines.classical.make_controller({self.kind!r}, {{{gains}}}, env_config)`"


def subject_of(selection: dict[str, Any], twin: str | None = None) -> _Subject:
    """The subject of a selection record (:func:`mobo.select.selection_record`).

    Raises:
        DatasheetError: a baseline point that is not a controller.
    """
    chosen = selection["chosen"]
    load = chosen["load"]
    if load["type"] == "policy":
        return PolicySubject(load, chosen.get("label", ""))
    scored = chosen.get("scored_on") or {}
    return ControllerSubject(
        load, chosen.get("label", ""), twin=twin, plant_params=scored.get("plant_params")
    )
