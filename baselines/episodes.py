"""The episodes a limit front is scored on: a reference and the env that plays it.

An :class:`Episode` pairs a scoring set's reference (:func:`twin.references.reference_set`)
with the env configuration and reset options under which :class:`twin.env.Aero2PitchEnv`
plays exactly that reference from rest at 0: the validation profile
(:meth:`twin.env_config.EnvConfig.validation`) or test episode ``k``
(:meth:`~twin.env_config.EnvConfig.test_twin`, ``reset(options={"episode": k})``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from twin.plant import Aero2Params
from twin.references import TEST_SET_NAME, VALIDATION_NAME, reference_set

from .errors import BaselineInputError

__all__ = ["Episode", "episode_set", "scoring_episodes"]


@dataclass(frozen=True, eq=False)
class Episode:
    """One scoring episode."""

    name: str
    """``"validation-v1"`` or ``"test-v1/<k>"``."""
    reference: np.ndarray = field(repr=False)
    """the reference [rad], one sample per step (read-only)"""
    params: Aero2Params
    """the plant"""
    dt: float
    """step [s]"""
    env_config: Any = field(repr=False)
    """the :class:`twin.env_config.EnvConfig` that plays it"""
    reset_options: Mapping[str, Any] = field(default_factory=dict)
    """``reset(options=...)`` of the env"""

    @property
    def n_steps(self) -> int:
        """Steps of the episode."""
        return len(self.reference)

    def make_env(self, alpha: float = 0.0):
        """A fresh :class:`twin.env.Aero2PitchEnv` of this episode (reset it with
        :attr:`reset_options`); ``alpha`` only sets its reward."""
        from twin.env import Aero2PitchEnv

        return Aero2PitchEnv(replace(self.env_config, alpha=float(alpha)))


def scoring_episodes(
    set_name: str,
    *,
    params: Aero2Params | None = None,
    dt: float = 0.1,
    fmu: str | None = None,
    duration_s: float | None = None,
) -> tuple[Episode, ...]:
    """The episodes of a scoring set: ``"validation-v1"`` (one) or ``"test-v1"`` (16).

    Args:
        set_name: :data:`twin.references.VALIDATION_NAME` or
            :data:`twin.references.TEST_SET_NAME`.
        params: the plant (the env gets all its values as fixed parameters); nominal by
            default.
        dt: step [s].
        fmu: the env's FMU; ``None``: the built-in twin.
        duration_s: play only the first ``duration_s`` seconds of each episode (a whole
            number of steps, at most 80 s); ``None``: all 80 s.

    Raises:
        BaselineInputError: an unknown set name.
        twin.env_config.EnvConfigError: a bad ``duration_s``.
    """
    from twin.env_config import EnvConfig

    if set_name not in (VALIDATION_NAME, TEST_SET_NAME):
        raise BaselineInputError(
            "set_name",
            f"unknown scoring set {set_name!r}; known: {VALIDATION_NAME}, {TEST_SET_NAME}",
        )
    p = params or Aero2Params()
    cfg = EnvConfig.validation(0.0, params=p.as_dict(), dt=dt, fmu=fmu)
    if set_name == TEST_SET_NAME:
        cfg = cfg.test_twin()
    if duration_s is not None:
        cfg = replace(cfg, episode_seconds=duration_s)
    refs = [r[: cfg.n_steps] for r in reference_set(set_name, dt)]
    if set_name == VALIDATION_NAME:
        return (Episode(VALIDATION_NAME, _frozen(refs[0]), p, dt, cfg, {}),)
    return tuple(
        Episode(f"{TEST_SET_NAME}/{k}", _frozen(r), p, dt, cfg, {"episode": k})
        for k, r in enumerate(refs)
    )


def episode_set(
    episodes: str | Sequence[Episode], params: Aero2Params | None = None, dt: float = 0.1
) -> tuple[Episode, ...]:
    """The episodes of a front: a scoring set by name (:func:`scoring_episodes`) or the given
    ones, checked to share one length, plant and step.

    Raises:
        BaselineInputError: no episode, or episodes of different lengths, plants or steps.
    """
    eps = (
        scoring_episodes(episodes, params=params, dt=dt)
        if isinstance(episodes, str)
        else tuple(episodes)
    )
    if not eps:
        raise BaselineInputError("episodes", "needs at least one episode")
    first = eps[0]
    for ep in eps[1:]:
        if (ep.n_steps, ep.params, ep.dt) != (first.n_steps, first.params, first.dt):
            raise BaselineInputError(
                "episodes",
                f"{ep.name}: all episodes of a front need one length, plant and step "
                f"({first.name}: {first.n_steps} steps of {first.dt:g} s)",
            )
    return eps


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a
