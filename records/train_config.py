"""The training configuration of one trial: :class:`TrainConfig`.

A request's ``train`` object holds :class:`TrainConfig` fields (any subset;
missing fields take the defaults below) and the resolved config goes verbatim
into the result record (``result.train_config``). It lives here, beside the
record schema, so that the sweep can validate a study's ``[train]`` table
without importing torch or stable-baselines3; :mod:`rl` re-exports it.

The defaults are chosen by measurement (``docs/results/budget-study.md``): stable-baselines3's
PPO algorithm and hyperparameters, as in :meth:`TrainConfig.authors`, with the
2048-sample rollout collected by 4 envs x 512 steps instead of 1 x 2048 and
computed by the numpy backend (tested equal to stock SB3), for the smallest
budget from which every later evaluation of a long run stays within 5 % of its
plateau at every alpha. :meth:`TrainConfig.fast` is a cheaper candidate for
quick sweeps, with the measured caveats in ``docs/results/budget-study.md``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from .errors import TrainConfigError, config_from_mapping

__all__ = ["EXECUTION_FIELDS", "OFF_POLICY_FIELDS", "PPO_FIELDS", "TrainConfig"]

#: Fields that say how a trial runs, not what it computes: how progress is shown, torch's
#: thread count, the wall-time bound. A study's identity leaves them out, so they may change
#: between runs of a sweep.
EXECUTION_FIELDS: tuple[str, ...] = ("progress", "torch_threads", "max_train_seconds")

Progress = Literal["auto", "bar", "log", "none"]
_PROGRESS = ("auto", "bar", "log", "none")
Backend = Literal["numpy", "sb3"]
_BACKENDS = ("numpy", "sb3")
Algorithm = Literal["ppo", "sac"]
_ALGORITHMS = ("ppo", "sac")

#: Fields only PPO reads: with ``algorithm = "sac"`` each must keep its default (a value given
#: for one is refused, so a config never seems to set something the training ignores).
PPO_FIELDS: tuple[str, ...] = (
    "n_steps",
    "n_epochs",
    "gae_lambda",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "log_std_init",
    "use_sde",
    "sde_sample_freq",
    "saturation_share_limit",
    "lagrange_lr",
)
#: Fields only the off-policy algorithms read: with ``algorithm = "ppo"`` each must keep its
#: default.
OFF_POLICY_FIELDS: tuple[str, ...] = (
    "learning_starts",
    "buffer_size",
    "tau",
    "train_freq",
    "gradient_steps",
)


@dataclass(frozen=True)
class TrainConfig:
    """How one policy is trained (stable-baselines3 ``PPO`` by default, or ``SAC``; ``MlpPolicy``)."""

    total_timesteps: int = 471_040
    """Environment steps of training (rounded up to whole rollouts of ``n_envs * n_steps``).

    The default is the plateau budget of ``docs/results/budget-study.md``: from it on, every
    evaluation of a longer run stays within 5 % of that run's plateau at every
    alpha of the budget study."""
    n_envs: int = 4
    """Parallel training environments (``DummyVecEnv``, one process); env ``i`` is seeded ``seed + i``.

    4 x 512 keeps the authors' 2048-sample rollout and update and batches the
    policy's forward passes; ``docs/results/budget-study.md`` compares it with the authors' 1 x 2048."""
    n_steps: int = 512
    """Steps per environment per rollout; a rollout holds ``n_envs * n_steps`` samples."""
    batch_size: int = 64
    """Minibatch size of the PPO update; must not exceed the rollout size."""
    n_epochs: int = 10
    """Passes over each rollout in the PPO update."""
    learning_rate: float = 3e-4
    """Adam step size (constant)."""
    gamma: float = 0.99
    """Discount factor per 0.1 s step."""
    gae_lambda: float = 0.95
    """GAE bias/variance trade-off."""
    clip_range: float = 0.2
    """PPO's policy-ratio clipping."""
    ent_coef: float = 0.0
    """Entropy bonus coefficient."""
    vf_coef: float = 0.5
    """Value-loss coefficient."""
    max_grad_norm: float = 0.5
    """Gradient-norm clipping."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the actor and of the critic (separate networks)."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian policy (SB3 default 0: std 1 = +-24 V of noise)."""
    use_sde: bool = False
    """Generalized state-dependent exploration (gSDE, SB3 ``use_sde``): smooth, state-dependent
    noise instead of independent Gaussian noise per step."""
    sde_sample_freq: int = -1
    """With ``use_sde``: resample the exploration matrix every this many steps (-1 = once per rollout)."""
    normalize: bool = False
    """Wrap the training envs in ``VecNormalize`` (observations and rewards); its statistics are saved."""
    eval_every: int = 0
    """Validation objectives every this many steps into ``validation_curve.csv`` (0 = only at the end)."""
    torch_threads: int = 1
    """``torch.set_num_threads`` during training (``docs/benchmarks.md`` compares thread counts)."""
    backend: Backend = "numpy"
    """Who computes PPO's forward passes and updates. ``"sb3"``: stock ``stable_baselines3.PPO``
    (torch). ``"numpy"``: :class:`rl.numpy_backend.NumpyPPO`, the same SB3 algorithm with the rollout
    forward pass and the update in numpy (tested equal to stock SB3 up to rounding; the action
    noise comes from a numpy generator), faster per step (``docs/benchmarks.md``); no gSDE.
    ``authors()`` uses ``"sb3"``."""
    fast_update: bool = True
    """With ``backend="sb3"``: the same PPO update, computed faster: torch's fused Adam kernel and
    no argument validation in ``torch.distributions`` (SB3 builds a Normal per forward pass).
    Rounding-level differences only (tested against stock SB3); ``authors()`` turns it off.
    No effect with ``backend="numpy"``."""
    saturation_share_limit: float | None = None
    """Train against the constraint ``saturation_share <= limit`` (a share in [0, 1)): a Lagrangian
    penalty on the steps at the amplifier's voltage limit, its multiplier raised while the
    deterministic policy saturates more often than ``limit`` (:mod:`rl.constrained`).
    ``None`` = unconstrained training. A conditioned trial has one multiplier per cell of its
    weights (:mod:`rl.constrained`)."""
    lagrange_lr: float = 0.1
    """With ``saturation_share_limit``: the multiplier's step per rollout per unit of share over
    the limit (reward units; every reward term lies in [-1, 0] per step)."""
    max_train_seconds: float | None = None
    """Wall-time bound of training [s]; exceeding it fails the trial. ``None`` = bounded by steps only."""
    progress: Progress = "auto"
    """``"bar"`` (tqdm), ``"log"`` (a log line every 10 %), ``"none"``; ``"auto"`` = bar on a TTY, else log."""
    algorithm: Algorithm = "ppo"
    """The RL algorithm: ``"ppo"`` (on-policy, every field above) or ``"sac"`` (stable-baselines3's
    off-policy ``SAC``, ``backend = "sb3"`` only, entropy coefficient tuned automatically). SAC
    shares ``total_timesteps``, ``n_envs``, ``batch_size``, ``learning_rate``, ``gamma``,
    ``net_arch`` (actor and each of its two Q-networks), ``normalize``, ``eval_every`` and the
    execution fields, and reads the five off-policy fields below; the PPO-only fields
    (:data:`PPO_FIELDS`) must keep their defaults with it. ``fast_update`` has no effect on SAC."""
    learning_starts: int = 100
    """SAC: env steps of uniformly random actions before the first gradient step (SB3 default)."""
    buffer_size: int = 1_000_000
    """SAC: transitions the replay buffer keeps (SB3 default)."""
    tau: float = 0.005
    """SAC: Polyak coefficient of the target Q-networks' soft update (SB3 default)."""
    train_freq: int = 1
    """SAC: steps per env between two updates; each collects ``n_envs * train_freq`` env steps."""
    gradient_steps: int = 1
    """SAC: gradient steps per update (-1: as many as env steps collected since the last one)."""

    def __post_init__(self) -> None:
        positive_int = (
            "total_timesteps",
            "n_envs",
            "n_steps",
            "batch_size",
            "n_epochs",
            "torch_threads",
            "buffer_size",
            "train_freq",
        )
        for name in positive_int:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise TrainConfigError(name, f"must be a positive integer, got {v!r}")
        f = self.sde_sample_freq
        if isinstance(f, bool) or not isinstance(f, int) or (f < 1 and f != -1):
            raise TrainConfigError(
                "sde_sample_freq", f"must be a positive integer or -1, got {f!r}"
            )
        g = self.gradient_steps
        if isinstance(g, bool) or not isinstance(g, int) or (g < 1 and g != -1):
            raise TrainConfigError("gradient_steps", f"must be a positive integer or -1, got {g!r}")
        ls = self.learning_starts
        if isinstance(ls, bool) or not isinstance(ls, int) or ls < 0:
            raise TrainConfigError("learning_starts", f"must be a non-negative integer, got {ls!r}")
        if (
            isinstance(self.eval_every, bool)
            or not isinstance(self.eval_every, int)
            or self.eval_every < 0
        ):
            raise TrainConfigError(
                "eval_every", f"must be a non-negative integer, got {self.eval_every!r}"
            )
        floats = {
            "learning_rate": (0.0, math.inf, False),
            "gamma": (0.0, 1.0, True),
            "gae_lambda": (0.0, 1.0, True),
            "clip_range": (0.0, math.inf, False),
            "ent_coef": (0.0, math.inf, True),
            "vf_coef": (0.0, math.inf, True),
            "max_grad_norm": (0.0, math.inf, False),
            "log_std_init": (-20.0, 2.0, True),
            "lagrange_lr": (0.0, math.inf, False),
            "tau": (0.0, 1.0, False),
        }
        for name, (lo, hi, lo_ok) in floats.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise TrainConfigError(name, f"must be a finite number, got {v!r}")
            if v > hi or v < lo or (v == lo and not lo_ok):
                bound = f"[{lo:g}, {hi:g}]" if lo_ok else f"({lo:g}, {hi:g}]"
                raise TrainConfigError(name, f"must lie in {bound}, got {v!r}")
            object.__setattr__(self, name, float(v))
        arch = self.net_arch
        if isinstance(arch, list):
            arch = tuple(arch)
        if (
            not isinstance(arch, tuple)
            or not arch
            or any(isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in arch)
        ):
            raise TrainConfigError(
                "net_arch", f"must be a non-empty list of positive integers, got {self.net_arch!r}"
            )
        object.__setattr__(self, "net_arch", arch)
        for name in ("normalize", "fast_update", "use_sde"):
            if not isinstance(getattr(self, name), bool):
                raise TrainConfigError(name, f"must be true or false, got {getattr(self, name)!r}")
        m = self.max_train_seconds
        if m is not None and (
            isinstance(m, bool)
            or not isinstance(m, int | float)
            or not m > 0
            or not math.isfinite(m)
        ):
            raise TrainConfigError(
                "max_train_seconds", f"must be a positive number of seconds or null, got {m!r}"
            )
        if m is not None:
            object.__setattr__(self, "max_train_seconds", float(m))
        lim = self.saturation_share_limit
        if lim is not None:
            if isinstance(lim, bool) or not isinstance(lim, int | float) or not 0.0 <= lim < 1.0:
                raise TrainConfigError(
                    "saturation_share_limit",
                    f"must be a share in [0, 1) or null (unconstrained), got {lim!r}",
                )
            object.__setattr__(self, "saturation_share_limit", float(lim))
        if self.backend not in _BACKENDS:
            raise TrainConfigError(
                "backend", f"must be one of {', '.join(_BACKENDS)}, got {self.backend!r}"
            )
        if self.algorithm not in _ALGORITHMS:
            raise TrainConfigError(
                "algorithm", f"must be one of {', '.join(_ALGORITHMS)}, got {self.algorithm!r}"
            )
        if self.algorithm != "ppo":
            self._check_off_policy()
            return
        for name in OFF_POLICY_FIELDS:
            if getattr(self, name) != _DEFAULTS[name]:
                raise TrainConfigError(
                    name, 'an off-policy field: algorithm "ppo" does not read it (leave it out)'
                )
        if self.use_sde and self.backend == "numpy":
            raise TrainConfigError(
                "use_sde",
                'gSDE needs backend "sb3" (the numpy backend samples Gaussian noise only)',
            )
        if self.progress not in _PROGRESS:
            raise TrainConfigError(
                "progress", f"must be one of {', '.join(_PROGRESS)}, got {self.progress!r}"
            )
        if self.batch_size > self.rollout_size:
            raise TrainConfigError(
                "batch_size",
                f"{self.batch_size} exceeds the rollout size n_envs * n_steps = {self.rollout_size}",
            )
        if self.rollout_size < 2:
            raise TrainConfigError(
                "n_steps", "n_envs * n_steps must be at least 2 (advantage normalization)"
            )

    def _check_off_policy(self) -> None:
        algo = self.algorithm
        if self.backend != "sb3":
            raise TrainConfigError(
                "backend",
                f'algorithm "{algo}" runs on backend "sb3" only (the numpy backend computes PPO): '
                'set backend = "sb3"',
            )
        for name in PPO_FIELDS:
            if getattr(self, name) != _DEFAULTS[name]:
                raise TrainConfigError(
                    name, f'a PPO field: algorithm "{algo}" does not read it (leave it out)'
                )
        if self.progress not in _PROGRESS:
            raise TrainConfigError(
                "progress", f"must be one of {', '.join(_PROGRESS)}, got {self.progress!r}"
            )

    @property
    def rollout_size(self) -> int:
        """Env steps between two updates: ``n_envs * n_steps`` (PPO's rollout) or
        ``n_envs * train_freq`` (SAC's)."""
        per_env = self.n_steps if self.algorithm == "ppo" else self.train_freq
        return self.n_envs * per_env

    @property
    def trained_timesteps(self) -> int:
        """Steps actually trained: ``total_timesteps`` rounded up to whole rollouts (SAC: to whole
        collections of ``n_envs * train_freq``)."""
        return -(-self.total_timesteps // self.rollout_size) * self.rollout_size

    @classmethod
    def authors(cls, **overrides: Any) -> TrainConfig:
        """The authors' setup: stable-baselines3 PPO defaults, one env, 150k steps."""
        base = dict(
            total_timesteps=150_000,
            n_envs=1,
            n_steps=2048,
            batch_size=64,
            n_epochs=10,
            learning_rate=3e-4,
            backend="sb3",
            fast_update=False,
        )
        base.update(overrides)
        return cls(**base)

    @classmethod
    def fast(cls, **overrides: Any) -> TrainConfig:
        """A cheaper candidate for exploratory sweeps: 8 envs x 256, 5 epochs, 102,400 steps.

        It is not the default: it misses the plateau criterion of ``docs/results/budget-study.md``
        at some alphas (its trade-off differs from the default's).
        """
        base = dict(
            total_timesteps=102_400,
            n_envs=8,
            n_steps=256,
            batch_size=64,
            n_epochs=5,
            learning_rate=3e-4,
        )
        base.update(overrides)
        return cls(**base)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], prefix: str = "") -> TrainConfig:
        """Build from a mapping (e.g. a request's ``train`` object).

        Args:
            data: any subset of the fields; the rest take their defaults.
            prefix: prepended to field names in errors (e.g. ``"train."``).

        Raises:
            TrainConfigError: unknown field, wrong type or out of range; ``field``
                names it.
        """
        return config_from_mapping(cls, data, prefix, TrainConfigError, "train")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping of the fields the algorithm reads (``from_dict`` inverts it).

        A PPO config leaves out ``algorithm`` and the off-policy fields, so its mapping (and every
        PPO record's ``train_config``) is what it was before SAC; a SAC config leaves out the
        PPO-only fields (:data:`PPO_FIELDS`, at their defaults)."""
        d = dataclasses.asdict(self)
        d["net_arch"] = list(self.net_arch)
        for name in OFF_POLICY_FIELDS + ("algorithm",) if self.algorithm == "ppo" else PPO_FIELDS:
            del d[name]
        return d

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)


_DEFAULTS: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(TrainConfig)}
