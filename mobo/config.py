"""The study config: a frozen dataclass read from TOML, with the paper's defaults.

A config file holds the study's own fields at top level, its strategy's settings at top
level or in the strategy's table (:mod:`mobo.settings`), and two tables passed verbatim to
every trial request::

    strategy = "mobo"        # a name of STRATEGY_SETTINGS: grid, mobo, extremes, ols, ...
    budget = 11
    seed = 0
    reference_point = [22.0, 105.6]   # optional; default: derived from the plant
    trial_command = ["{python}", "-m", "rl", "train", "{trial_dir}"]

    [mobo]                   # the mobo strategy's own fields (mobo.settings.MoboSettings)
    n_sobol = 5

    [train]                  # rl's training config (records.TrainConfig fields)
    total_timesteps = 150000

    [env]                    # the environment config (twin.EnvConfig fields but alpha, fmu, variable_map)

Bad values raise :class:`mobo.errors.StudyConfigError` naming the field and the
file; with rl's trial command that includes every ``[train]`` and ``[env]``
field (:func:`check_trial_tables`), so a typo fails before any trial runs.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from records import DEFAULT_PLANT, PLANT_OBJECTIVES, plant_metrics

from .errors import StudyConfigError
from .objectives import DEFAULT_OBJECTIVES, check_objectives, parse_constraint
from .settings import (
    FEASIBILITY_GUARDS,
    FINETUNE_STRATEGIES,
    STRATEGY_FIELDS,
    STRATEGY_SETTINGS,
    Settings,
    section_fields,
)

__all__ = [
    "DEFAULT_TRIAL_COMMAND",
    "FEASIBILITY_GUARDS",
    "FINETUNE_STRATEGIES",
    "IDENTITY_FIELDS",
    "STRATEGY_FIELDS",
    "WARM_STARTS",
    "WARM_START_TIMESTEPS",
    "StudyConfig",
    "check_trial_tables",
    "comparable_train",
    "runs_rl",
]

#: The trial command; ``{python}`` is this interpreter, ``{trial_dir}`` the trial folder.
DEFAULT_TRIAL_COMMAND: tuple[str, ...] = ("{python}", "-m", "rl", "train", "{trial_dir}")
#: Fields that define a study's results; resuming with other values is refused.
#: The rest (workers, trial command, timeout, retries) only say how to run it, as do the
#: ``[train]`` fields of :data:`records.EXECUTION_FIELDS` (progress, threads, wall-time bound).
IDENTITY_FIELDS = (
    "strategy",
    "budget",
    "n_sobol",
    "min_spacing",
    "seed",
    "seed_per_trial",
    "reference_point",
    "reference_margin",
    "fmu",
    "variable_map",
    "train",
    "env",
    "conditioning",
    "finetune_strategy",
    "finetune_timesteps",
)
#: ``warm_start`` values: ``"none"`` (every trial from scratch) or ``"nearest"``.
WARM_STARTS = ("none", "nearest")
#: Training steps of a warm-started trial (fine-tuning, ``warm_start = "nearest"``) by default:
#: the budget of :meth:`records.TrainConfig.fast`.
WARM_START_TIMESTEPS = 102_400


@dataclass(frozen=True)
class StudyConfig:
    """One sweep over alpha. Defaults are the paper's experiment (Sect. 4.3)."""

    strategy: str = "mobo"
    """A name of :data:`STRATEGY_FIELDS` (:data:`mobo.strategies.STRATEGIES`): ``"grid"``, ``"mobo"`` (the paper's), ``"extremes"``, ..."""
    budget: int = 11
    """Trials with a final record (completed or failed); interrupted trials are re-run, not counted."""
    n_sobol: int = 5
    """MOBO only: quasi-random Sobol trials before the qLogNEHVI trials."""
    seed: int = 0
    """Seed of the Sobol sequence, of the BO, and of each trial's training."""
    seed_per_trial: bool = False
    """``False``: every trial trains with ``seed`` (alpha is all that differs); ``True``: ``seed + trial number``."""
    workers: int = 1
    """Trials running at once; with ``n`` workers MOBO asks for up to ``n`` candidates at a time."""
    trial_command: tuple[str, ...] = DEFAULT_TRIAL_COMMAND
    """argv of one trial, with ``{python}`` and ``{trial_dir}`` placeholders."""
    trial_timeout_s: float | None = None
    """Kill a trial after this many seconds and record it failed; ``None`` = no limit."""
    max_lost_retries: int = 2
    """How often a trial whose worker was lost (crash, node lost) is re-run before it is recorded failed."""
    reference_point: tuple[float, float] | None = None
    """Hypervolume reference ``(tracking_error_deg, power_w)``; ``None`` = derive from the plant."""
    reference_margin: float = 0.1
    """Relative margin added to a derived reference point."""
    fmu: str | None = None
    """FMU of the plant; ``None`` = the built-in twin (built on demand)."""
    variable_map: str | None = None
    """Variable-map TOML of a vendor FMU; ``None`` = the one beside the FMU."""
    train: dict[str, Any] = field(default_factory=dict)
    """Training config passed verbatim to each trial (empty = rl's defaults, the paper's PPO)."""
    env: dict[str, Any] = field(default_factory=dict)
    """Environment config passed verbatim to each trial."""
    min_spacing: float = 0.05
    """Per-alpha strategies: no new alpha within this distance of a pending (or, if avoidable, any tried) one."""
    ideal_point: tuple[float, ...] | None = None
    """Normalization of the metrics: the ideal ``(tracking_error_deg, power_w)``; with ``nadir_point``."""
    nadir_point: tuple[float, ...] | None = None
    """Normalization of the metrics: the nadir; each coordinate larger than the ideal's."""
    reference_front: str | None = None
    """IGD+ reference front (and the normalization when no ideal/nadir is given): a replay table or a CSV."""
    objectives: tuple[str, ...] = None  # type: ignore[assignment] # the plant's, once constructed
    """2 or 3 names of :data:`records.METRICS` a reward term of the plant trains; a trial's
    weights are a point of their simplex. Unset: the plant's objectives
    (:data:`records.PLANT_OBJECTIVES`; the paper's two for the 1-DoF pitch plant)."""
    constraints: tuple[str, ...] = ()
    """``"<metric> <= <bound>"`` (or ``>=``) over any :data:`records.METRICS` name: feasibility of a trial."""
    grid_points: int | None = None
    """Grid strategies: lattice points per edge of the weight simplex; ``None`` = from the budget."""
    budget_steps: int | None = None
    """Budget in training env steps as well: no trial is started whose requested
    ``total_timesteps`` would take the study's requested steps past it; ``None`` = trials only."""
    warm_start: str = "none"
    """Per-alpha strategies: ``"nearest"`` starts each new trial from the completed trial whose
    alpha is nearest (``warm_start_timesteps`` steps); ``"none"``: every trial from scratch."""
    warm_start_timesteps: int = WARM_START_TIMESTEPS
    """Training steps of a trial warm-started by ``warm_start = "nearest"``."""
    conditioning: dict[str, Any] | None = None
    """Strategy ``conditioned``: the conditioned trial's ``conditioning`` table
    (:class:`records.ConditioningConfig` fields, checked with any strategy, read by
    ``conditioned`` only), passed verbatim; ``None`` = rl's defaults."""
    finetune_strategy: str = "extremes"
    """Strategy ``conditioned``: the per-alpha strategy choosing the fine-tuning alphas after
    alpha 0 (one of :data:`FINETUNE_STRATEGIES`)."""
    finetune_timesteps: int = WARM_START_TIMESTEPS
    """Strategy ``conditioned``: training steps of each fine-tuning trial."""
    lowend_timesteps: int | None = None
    """Strategy ``conditioned``: training steps of the first fine-tuning trial, at the
    low-error end (alpha 0, or the tracking vertex); ``None`` = ``finetune_timesteps``."""
    restarts: int = 0
    """Strategy ``conditioned``: how many times a conditioned trial none of whose rollouts
    tracks (tracking error below ``restart_error_deg``) is trained again with a new seed."""
    restart_error_deg: float = 10.0
    """Strategy ``conditioned``: the tracking error [deg] below which a conditioned trial's
    rollout tracks (``restarts``)."""
    finetunes: int | None = None
    """Strategy ``conditioned``: at most this many fine-tuning trials; ``None`` = the rest of
    the budget. With room for ``restarts``, the sweep may end before the budget."""
    feasibility_guard: str = "none"
    """``"monotone"``: a guided suggestion that no feasible trial certifies is moved to the
    nearest weights one does (:mod:`mobo.strategies.guard`); ``"unrefuted"``: the same, and
    no infeasible trial may refute them; needs ``constraints``. Read by
    the strategies that make guided suggestions (``mobo``, ``mobo-extremes``, ``extremes``,
    ``ols``); the others ignore it."""
    reseed: int = 0
    """The last ``reseed`` trials of ``budget`` train again, each with a training seed new to
    those weights, the weights of the feasible trial that adds the most normalized
    hypervolume on its own (:mod:`mobo.strategies.reseed`). Read by the strategies that
    choose weights from the data (``mobo``, ``mobo-extremes``, ``extremes``, ``ols``); the
    others ignore it. Not with ``budget_steps``."""
    plant: str | None = None
    """The plant the trials train on, a name of :data:`records.PLANT_REWARD_TERMS`
    (``"aero2-2dof"``: the 2-DoF pitch-yaw twin, whose three objectives are then the default
    ``objectives``); ``None`` = the 1-DoF pitch plant."""
    source: str | None = field(default=None, compare=False)
    """The file the config was read from (for error messages); not part of the config."""

    def __post_init__(self) -> None:
        if self.objectives is None:
            own = PLANT_OBJECTIVES.get(self.plant) if isinstance(self.plant, str) else None
            object.__setattr__(self, "objectives", own or DEFAULT_OBJECTIVES)
        self._validate()

    # -- construction -------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str | Path | None = None) -> StudyConfig:
        """A config from a mapping (e.g. parsed TOML); unknown keys are errors."""
        names = {f.name for f in dataclasses.fields(cls)} - {"source"}
        values = _flatten_sections(data, source)
        for key in values:
            if key not in names:
                raise StudyConfigError(
                    key, f"unknown field (known: {', '.join(sorted(names))})", source
                )
        if "trial_command" in values and isinstance(values["trial_command"], list):
            values["trial_command"] = tuple(values["trial_command"])
        for name in ("reference_point", "ideal_point", "nadir_point", "objectives", "constraints"):
            if isinstance(values.get(name), list):
                values[name] = tuple(values[name])
        return cls(**values, source=str(source) if source is not None else None)

    @classmethod
    def from_toml(cls, path: str | Path, **overrides: Any) -> StudyConfig:
        """Read a TOML config; ``overrides`` (not ``None``) win over the file."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise StudyConfigError("<file>", "config file not found", path) from None
        except UnicodeDecodeError as exc:
            raise StudyConfigError(
                "<file>",
                f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}): "
                "TOML files are UTF-8; save it as UTF-8",
                path,
            ) from None
        except OSError as exc:
            raise StudyConfigError(
                "<file>", f"cannot read the config file: {exc.strerror}", path
            ) from None
        except tomllib.TOMLDecodeError as exc:
            raise StudyConfigError("<file>", f"not valid TOML: {exc}", path) from None
        data.update({k: v for k, v in overrides.items() if v is not None})
        return cls.from_dict(data, source=path)

    def replace(self, **changes: Any) -> StudyConfig:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    # -- derived ------------------------------------------------------------------
    def trial_seed(self, number: int) -> int:
        """The training seed of trial ``number`` (0-based)."""
        return self.seed + number if self.seed_per_trial else self.seed

    def identity(self) -> dict[str, Any]:
        """The fields that define the study's results, JSON-ready (see :data:`IDENTITY_FIELDS`)."""
        out = {name: copy.deepcopy(getattr(self, name)) for name in IDENTITY_FIELDS}
        out["train"] = comparable_train(out["train"])
        if out["reference_point"] is not None:
            out["reference_point"] = list(out["reference_point"])
        # added with k objectives: at their defaults they are left out, so a study made
        # before them resumes, and any other value differs from it
        for name, default in (("objectives", DEFAULT_OBJECTIVES), ("constraints", ())):
            if getattr(self, name) != default:
                out[name] = list(getattr(self, name))
        if self.grid_points is not None:
            out["grid_points"] = self.grid_points
        # added with warm starts and budgets in steps: left out at their defaults, as above
        if self.budget_steps is not None:
            out["budget_steps"] = self.budget_steps
        if self.warm_start != "none":
            out["warm_start"] = self.warm_start
            out["warm_start_timesteps"] = self.warm_start_timesteps
        if self.lowend_timesteps is not None:  # added later: left out unset, as above
            out["lowend_timesteps"] = self.lowend_timesteps
        if self.restarts:  # added later: left out at their defaults, as above
            out["restarts"] = self.restarts
            out["restart_error_deg"] = self.restart_error_deg
        if self.finetunes is not None:
            out["finetunes"] = self.finetunes
        if self.plant is not None:  # added later: left out unset, as above
            out["plant"] = self.plant
        if self.feasibility_guard != "none":  # added later: left out at its default, as above
            out["feasibility_guard"] = self.feasibility_guard
        if self.reseed:  # added later: left out at its default, as above
            out["reseed"] = self.reseed
        used = STRATEGY_FIELDS[self.strategy]  # a strategy's own settings: only where it uses them
        for name in {f for fields in STRATEGY_FIELDS.values() for f in fields} - set(used):
            out.pop(name, None)
        return out

    def to_dict(self) -> dict[str, Any]:
        """All fields, JSON-ready (what ``study.json`` stores under ``config``)."""
        out = {f.name: copy.deepcopy(getattr(self, f.name)) for f in dataclasses.fields(self)}
        out.pop("source")
        if self.plant is None:  # a study of the pitch plant: study.json as before
            out.pop("plant")
        out["trial_command"] = list(self.trial_command)
        out["objectives"], out["constraints"] = list(self.objectives), list(self.constraints)
        for name in ("reference_point", "ideal_point", "nadir_point"):
            if getattr(self, name) is not None:
                out[name] = list(getattr(self, name))
        return out

    # -- validation -----------------------------------------------------------------
    def _validate(self) -> None:
        src = self.source

        def bad(name: str, msg: str) -> None:
            raise StudyConfigError(name, msg, src)

        def integer(name: str, lo: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                bad(name, f"must be an integer >= {lo}, got {v!r}")

        if self.strategy not in STRATEGY_FIELDS:
            bad("strategy", f"must be one of {', '.join(STRATEGY_FIELDS)}, got {self.strategy!r}")
        integer("budget", 1)
        integer("seed", 0)
        integer("workers", 1)
        integer("max_lost_retries", 0)
        if not isinstance(self.seed_per_trial, bool):
            bad("seed_per_trial", f"must be true or false, got {self.seed_per_trial!r}")
        cmd = self.trial_command
        if not isinstance(cmd, tuple) or not cmd or not all(isinstance(a, str) and a for a in cmd):
            bad("trial_command", f"must be a non-empty list of non-empty strings, got {cmd!r}")
        if not any("{trial_dir}" in a for a in cmd):
            bad("trial_command", "must contain the placeholder {trial_dir}")
        t = self.trial_timeout_s
        if t is not None and (
            isinstance(t, bool)
            or not isinstance(t, (int, float))
            or not t > 0
            or not math.isfinite(t)
        ):
            bad("trial_timeout_s", f"must be a positive number of seconds, got {t!r}")
        self._validate_objectives(bad)
        k = len(self.objectives)
        r = self.reference_point
        if r is not None:
            ok = (
                isinstance(r, tuple)
                and len(r) == k
                and all(
                    isinstance(x, (int, float))
                    and not isinstance(x, bool)
                    and math.isfinite(x)
                    and x > 0
                    for x in r
                )
            )
            if not ok:
                bad(
                    "reference_point",
                    f"must be [{', '.join(self.objectives)}], {k} positive numbers, got {r!r}",
                )
        m = self.reference_margin
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not (0 <= m <= 10):
            bad("reference_margin", f"must be a number in [0, 10], got {m!r}")
        for name in ("fmu", "variable_map"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, str) or not v):
                bad(name, f"must be a path string, got {v!r}")
        for name in ("train", "env"):
            if not isinstance(getattr(self, name), dict):
                bad(name, f"must be a table, got {getattr(self, name)!r}")
        self._validate_fronts(bad)
        self._validate_warm_starts(bad)
        self._validate_sections(bad)
        check_trial_tables(self)

    def _validate_warm_starts(self, bad: Any) -> None:
        """``budget_steps`` and ``warm_start``."""
        v = self.warm_start_timesteps
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            bad("warm_start_timesteps", f"must be an integer >= 1 (training env steps), got {v!r}")
        b = self.budget_steps
        if b is not None and (isinstance(b, bool) or not isinstance(b, int) or b < 1):
            bad("budget_steps", f"must be an integer >= 1 (training env steps), got {b!r}")
        if self.warm_start not in WARM_STARTS:
            bad("warm_start", f"must be one of {', '.join(WARM_STARTS)}, got {self.warm_start!r}")

    def _validate_sections(self, bad: Any) -> None:
        """Every strategy's section checks its own fields; the study's own strategy's section
        also checks them against the rest of the study (:meth:`mobo.settings.Settings.validate`)."""
        for section in dict.fromkeys(STRATEGY_SETTINGS.values()):
            chosen = section is STRATEGY_SETTINGS[self.strategy]
            section.from_study(self).validate(self, bad, chosen=chosen)

    @property
    def settings(self) -> Settings:
        """The typed section of the study's strategy (:mod:`mobo.settings`)."""
        return STRATEGY_SETTINGS[self.strategy].from_study(self)

    @property
    def warm_starts(self) -> bool:
        """Whether trials of this study may start from another trial's policy."""
        return self.warm_start != "none" or self.settings.warm_starts(self)

    def _validate_fronts(self, bad: Any) -> None:
        """The metrics' normalization (``ideal_point``, ``nadir_point``, ``reference_front``)."""
        points = {}
        for name in ("ideal_point", "nadir_point"):
            v = getattr(self, name)
            if v is None:
                continue
            k = len(self.objectives)
            if not (
                isinstance(v, tuple)
                and len(v) == k
                and all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                    for x in v
                )
            ):
                bad(name, f"must be [{', '.join(self.objectives)}], {k} finite numbers, got {v!r}")
            points[name] = v
        if len(points) == 1:
            missing = ({"ideal_point", "nadir_point"} - set(points)).pop()
            bad(missing, f"must be given with {next(iter(points))} (both or neither)")
        if points and not all(
            n > i for i, n in zip(points["ideal_point"], points["nadir_point"], strict=True)
        ):
            bad(
                "nadir_point", f"must exceed ideal_point {points['ideal_point']} in every objective"
            )
        f = self.reference_front
        if f is not None and (not isinstance(f, str) or not f):
            bad("reference_front", f"must be a path string, got {f!r}")

    def _validate_plant(self, bad: Any) -> None:
        """A plant other than the 1-DoF pitch twin: its trials do not do warm starts or the
        saturation constraint (``rl.plant_trial``), so its ``conditioned`` study is the
        conditioned trial alone (``finetunes = 0``, :class:`mobo.settings.ConditionedSettings`), and they report only its objectives, which
        are all a constraint may bound."""
        why = f"is not supported on plant {self.plant!r} (the 1-DoF plant only)"
        if self.warm_start != "none":
            bad("warm_start", why)
        own = plant_metrics(self.plant)
        for i, text in enumerate(self.constraints):
            metric = text.split()[0] if isinstance(text, str) and text.split() else text
            if metric not in own:
                bad(f"constraints[{i}]", f"plant {self.plant!r} reports {', '.join(own)} only")

    def _validate_objectives(self, bad: Any) -> None:
        """``objectives`` and ``constraints`` (each parsed: ``constraints[i]`` names a bad entry)."""
        p = self.plant
        if p is not None and p not in PLANT_OBJECTIVES:
            bad("plant", f"must be one of {', '.join(PLANT_OBJECTIVES)}, got {p!r}")
        try:
            check_objectives(self.objectives, p)
        except ValueError as exc:
            bad("objectives", str(exc))
        if p is not None and p != DEFAULT_PLANT:
            self._validate_plant(bad)
        if not isinstance(self.constraints, tuple):
            bad("constraints", f"must be a list of strings, got {self.constraints!r}")
        for i, text in enumerate(self.constraints):
            try:
                c = parse_constraint(text)
            except ValueError as exc:
                bad(f"constraints[{i}]", str(exc))
            if c.op == ">=" and c.metric in self.objectives:
                bad(f"constraints[{i}]", f"{c.metric} is a minimized objective: bound it with <=")


def _flatten_sections(data: dict[str, Any], source: str | Path | None) -> dict[str, Any]:
    """``data`` with each strategy's table (``[conditioned]``, ``[mobo]``, ...) merged into the
    top level, where ``study.json`` keeps its fields; a field a table does not hold, or one
    given twice, is an error naming it as ``<table>.<field>``."""
    out = {k: v for k, v in data.items() if k not in STRATEGY_SETTINGS}
    for name in STRATEGY_SETTINGS:
        table = data.get(name)
        if name not in data:
            continue
        own = section_fields(STRATEGY_SETTINGS[name])
        if not isinstance(table, dict):
            raise StudyConfigError(
                name, f"must be a table of the {name} strategy's fields ({', '.join(own)})", source
            )
        for key, value in table.items():
            if key not in own:
                raise StudyConfigError(
                    f"{name}.{key}",
                    f"not a field of the {name} strategy (its: {', '.join(own)})",
                    source,
                )
            if key in out and out[key] != value:
                raise StudyConfigError(
                    f"{name}.{key}", f"given twice, also as {out[key]!r}: keep one", source
                )
            out[key] = value
    return out


def comparable_train(train: dict[str, Any]) -> dict[str, Any]:
    """A ``[train]`` table without the fields that only say how a trial runs."""
    from records import EXECUTION_FIELDS

    return {k: v for k, v in train.items() if k not in EXECUTION_FIELDS}


# -- the [train] and [env] tables of rl's trial command ------------------------------------
#: ``[env]`` fields the sweep sets for each trial itself, and where they come from instead.
_ENV_FROM_SWEEP = {
    "alpha": "the strategy chooses each trial's alpha",
    "fmu": "use the study's top-level fmu",
    "variable_map": "use the study's top-level variable_map",
}


def runs_rl(command: tuple[str, ...]) -> bool:
    """Whether a trial command runs rl's trial (``... -m rl ...``, as the default does)."""
    return any(a == "-m" and b == "rl" for a, b in zip(command, command[1:], strict=False))


def check_trial_tables(config: StudyConfig) -> None:
    """Validate ``[train]`` and ``[env]`` as the trials will read them.

    With rl's trial command, ``[train]`` must hold :class:`records.TrainConfig`
    fields and ``[env]`` :class:`twin.env_config.EnvConfig` fields other than
    the ones the sweep sets itself (``alpha``, ``fmu``, ``variable_map``).
    Neither import loads torch. Another trial command gets the tables verbatim.

    Raises:
        StudyConfigError: ``field`` is ``train.<name>`` or ``env.<name>``.
    """
    if not runs_rl(config.trial_command):
        return
    from records import TrainConfig, TrainConfigError

    src = config.source
    try:
        TrainConfig.from_dict(config.train, prefix="train.")
    except TrainConfigError as exc:
        raise StudyConfigError(exc.field, exc.reason, src) from None
    for key, instead in _ENV_FROM_SWEEP.items():
        if key in config.env:
            raise StudyConfigError(
                f"env.{key}", f"is set by the sweep ({instead}); remove it from [env]", src
            )
    if config.env.get("backend", "fmu") != "fmu":
        raise StudyConfigError(
            "env.backend", "a study's trials run on its FMU: only backend = 'fmu' applies", src
        )
    from twin.env_config import EnvConfig, EnvConfigError

    try:
        if config.plant is None or config.plant == DEFAULT_PLANT:
            EnvConfig.from_dict(
                {**config.env, "alpha": 0.0, "fmu": config.fmu, "variable_map": config.variable_map}
            )
        else:  # the plant's own config, as its trials build it (twin.plants)
            from twin.plants import plant

            plant(config.plant).neutral_config(config.env, config.fmu, config.variable_map)
    except EnvConfigError as exc:
        raise StudyConfigError(f"env.{exc.field}", exc.reason, src) from None
    except (TypeError, ValueError) as exc:  # e.g. a value of a type no check expected
        raise StudyConfigError("env", str(exc), src) from None
