"""What a request asks beyond one cold-started alpha: conditioning and warm starts.

:func:`plan_trial` resolves a request's ``conditioning`` (one policy over a
range of alpha, :class:`records.ConditioningConfig`) and ``parent`` (a warm
start, :mod:`rl.warmstart`) into a :class:`TrialPlan` before anything is
trained; :func:`rl.trial.run_trial` passes the plan's arguments to
:func:`rl.train.train_policy`, and after the final evaluation
:meth:`TrialPlan.evaluate_fronts` evaluates the final policy and every
checkpoint at the ``eval_alphas`` and forms the non-dominated union. A plain
request gives an empty plan: nothing changes for it.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from records import (
    CONDITIONED_TOTAL_TIMESTEPS,
    DEFAULT_PLANT,
    ConditioningConfig,
    ConditioningConfigError,
    TrialRequest,
    union_front,
)

from .errors import TrialConfigError
from .trial_config import training_env_config

# training_env_config lives in rl/trial_config.py (below rl.front) and is re-exported here
__all__ = ["TrialPlan", "plan_trial", "training_env_config"]


@dataclass(frozen=True)
class TrialPlan:
    """A request's conditioning and warm start, resolved and checked."""

    env_config: Any
    """The training :class:`twin.env.EnvConfig` (observing alpha when conditioned)."""
    train_config: Any = None
    """The :class:`records.TrainConfig` (a conditioned request without ``total_timesteps``
    trains :data:`records.CONDITIONED_TOTAL_TIMESTEPS`)."""
    conditioning: ConditioningConfig | None = None
    parent: Any | None = None
    """A :class:`rl.warmstart.ParentPolicy`, or ``None`` for a cold start."""

    def train_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`rl.train.train_policy`."""
        return {"conditioning": self.conditioning, "parent": self.parent}

    def record_fields(self) -> dict[str, Any]:
        """Result fields known before training (also in a failed record)."""
        out: dict[str, Any] = {}
        if self.conditioning is not None:
            out["conditioning"] = self.conditioning.to_dict()
        if self.parent is not None:
            out["parent"] = self.parent.lineage
        return out

    def total_training_steps(self, own: int) -> int:
        """``own`` plus every ancestor's training steps."""
        return own + (self.parent.lineage.total_training_steps if self.parent is not None else 0)

    def evaluate_fronts(
        self,
        trial_dir: str | os.PathLike[str],
        outcome: Any,
        should_stop: Callable[[], str | None] | None = None,
    ) -> dict[str, Any]:
        """Conditioned: the fronts of the final policy and of each checkpoint, and their union.

        Returns:
            Result fields ``front``, ``checkpoint_fronts``, ``union_front`` (empty when
            not conditioned) and the time taken, ``front_eval_seconds``.
        """
        if self.conditioning is None:
            return {}
        from .evaluate import validation_env_config
        from .front import evaluate_policy_front
        from .scoring import select_policy, test_front
        from .train import checkpoint_dir

        d = Path(trial_dir)
        val = validation_env_config(self.env_config)
        c = self.conditioning
        points = c.eval_points() if c.observes_wear else c.eval_alphas
        t0 = time.perf_counter()
        ckpts = [
            evaluate_policy_front(d, checkpoint_dir(d, n), f"{n:010d}", val, points, n, should_stop)
            for n in outcome.checkpoints
        ]
        final = evaluate_policy_front(d, d, "final", val, points, outcome.timesteps, should_stop)
        # one policy, chosen on validation, is scored on the test set at every eval weight;
        # a 2-DoF front is measured in its own three objectives (no actuator metrics)
        wear = c.observes_wear and hasattr(self.env_config, "observe_wear")
        chosen = select_policy([*ckpts, final], wear=wear)
        selected = next(f for f in [*ckpts, final] if f.label == chosen)
        return {
            "front": final,
            "checkpoint_fronts": ckpts,
            "union_front": union_front([*ckpts, final], wear=wear),
            "selected_policy": chosen,
            "test_front": test_front(d, selected, self.env_config.test_twin(), should_stop),
            "front_eval_seconds": round(time.perf_counter() - t0, 3),
        }

    def score_on_test(
        self,
        trial_dir: str | os.PathLike[str],
        env_cfg: Any,
        selected: str | None = None,
        should_stop: Callable[[], str | None] | None = None,
    ) -> Any:
        """The trial's policy at the trial's own weights on the test set
        (:class:`records.SetObjectives`): the final policy, or for a conditioned trial the
        ``selected`` checkpoint (``None``: the final one); ``None`` for a plant without a test
        set (:attr:`twin.plants.PlantDescription.test_set`)."""
        from twin.plants import plant_of_config

        desc = plant_of_config(env_cfg)
        if not desc.test_set:
            return None  # a plant without a held-out test set
        from .scoring import score_policy
        from .train import checkpoint_dir, load_policy

        d = Path(trial_dir)
        policy_dir = d if selected in (None, "final") else checkpoint_dir(d, int(selected))
        env = desc.make_env(self.env_config.test_twin())
        try:
            model, normalizer = load_policy(policy_dir, env)
            options = None
            if self.conditioning is not None and desc.weights_field is not None:
                options = {"weights": getattr(env_cfg, desc.weights_field)}  # the 2-DoF plant's
            elif self.conditioning is not None:
                options = {"alpha": env_cfg.alpha}
                if self.conditioning.observes_wear:
                    options["wear_weight"] = env_cfg.wear_weight
            return score_policy(model, env, normalizer, should_stop, options)
        finally:
            env.close()


def plan_trial(
    request: TrialRequest, trial_dir: str | os.PathLike[str], cfg: Any, env_cfg: Any
) -> TrialPlan:
    """Resolve and check a request's ``conditioning`` and ``parent``.

    Returns:
        The plan: the training env and train configs to use, the conditioning, the parent.

    Raises:
        TrialConfigError: a bad ``conditioning`` field (``field`` is
            ``"conditioning.<name>"``), ``env.observe_alpha`` false with conditioning, or
            conditioning with ``train.saturation_share_limit``.
        ParentPolicyError: the parent is missing, altered or does not fit (:mod:`rl.warmstart`).
    """
    if request.plant_name != DEFAULT_PLANT:
        from .plant_trial import check_plant_request

        check_plant_request(request, cfg)  # what only the 1-DoF pitch plant's trials do
    conditioning = None
    if request.conditioning is not None:
        try:
            conditioning = ConditioningConfig.from_dict(
                request.conditioning, prefix="conditioning."
            )
        except ConditioningConfigError as exc:
            raise TrialConfigError(exc.field, exc.reason) from None
    env_cfg = training_env_config(request, env_cfg)
    if conditioning is not None and "total_timesteps" not in request.train:
        cfg = cfg.replace(total_timesteps=CONDITIONED_TOTAL_TIMESTEPS)
    parent = None
    if request.parent is not None and cfg.algorithm != "ppo":
        raise TrialConfigError(
            "parent", f'warm starts continue PPO policies: algorithm "{cfg.algorithm}" starts cold'
        )
    if request.parent is not None:
        from .warmstart import resolve_parent

        parent = resolve_parent(
            request.parent,
            trial_dir,
            cfg,
            pitch_observation=env_cfg.pitch_observation,
            observe_extra=env_cfg.observe_extra,
            action_mode=env_cfg.action_mode,
        )
    return TrialPlan(env_config=env_cfg, train_config=cfg, conditioning=conditioning, parent=parent)
