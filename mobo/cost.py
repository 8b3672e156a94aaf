"""A study's points and its cost: what each trial adds to the front, and what it cost to train.

**Points.** A one-alpha trial adds one point, its ``objectives``. A
conditioned trial (a result with a ``union_front``) adds every point of its
union front: each is a real validation rollout of a saved policy (the final
one or a checkpoint), so nothing is interpolated. With ``k > 2`` objectives
(a policy conditioned on the weight simplex) it adds every feasible point of
its fronts, each checked against the constraints on its own rollout. A v1 record, or a
conditioned result without a union front, adds its ``objectives`` alone. The
study's front is the non-dominated set of all points of its completed trials
(:func:`point_progression` gives the metrics after each trial).

**Cost.** A trial costs its own ``training_steps`` plus its ``evaluation_steps``
(every evaluation rollout: validation, learning curve, checkpoint and test fronts) in env
steps, and its ``wall_seconds``. A warm-started trial's ``total_training_steps`` includes its
ancestors', which the study already paid for in their own trials, so the
study's cost is the sum of ``training_steps``, never of
``total_training_steps``. Before a trial runs, its cost is its request's
``train.total_timesteps`` (:func:`requested_steps`); ``budget_steps`` is
charged that way.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .labels import number
from .metrics import FrontMetrics, Normalization, front_metrics
from .study import TrialRecord

__all__ = [
    "CostPoint",
    "StudyPoint",
    "cost_lines",
    "cost_progression",
    "point_progression",
    "requested_steps",
    "study_objectives",
    "trial_points",
]


@dataclass(frozen=True)
class StudyPoint:
    """One point of a study: a validation rollout of a saved policy at one alpha.

    Attributes:
        trial_id: the trial that produced it.
        alpha: the alpha the policy was evaluated at (observed and rewarded).
        objectives: the study's objectives there (``(tracking_error_deg, power_w)``).
        label: ``"trial"`` for a one-alpha trial's own point; a union point's
            ``label`` (``"final"`` or a checkpoint's step count).
        policy: the policy file, relative to the trial folder.
        timesteps: training steps of that policy in its trial.
        wear_weight: the wear weight the policy was evaluated at (a union point of a
            policy conditioned on the weight simplex; else 0).
    """

    trial_id: str
    alpha: float
    objectives: tuple[float, ...]
    label: str = "trial"
    policy: str = "policy.zip"
    timesteps: int = 0
    wear_weight: float = 0.0


def trial_points(rec: TrialRecord, feasible_only: bool = True) -> list[StudyPoint]:
    """The points a trial adds to its study's front.

    Empty unless completed with objectives and, with ``feasible_only``, feasible (a trial that
    violates a constraint is on no front; reports still plot its points).
    """
    res = rec.result
    if rec.objectives is None or res is None:
        return []
    if rec.scoring == "test" and res.test_front is not None:
        return _test_front_points(rec, feasible_only)
    if res.union_front and len(rec.objective_names) > 2 and res.front is not None:
        return _front_points(rec, feasible_only)
    if feasible_only and not rec.feasible:
        return []
    if res.union_front and len(rec.objective_names) == 2:
        return [
            StudyPoint(
                rec.trial_id,
                float(p.alpha),
                p.objectives.as_tuple(),
                p.label,
                p.policy,
                int(p.timesteps),
            )
            for p in res.union_front
        ]
    return [
        StudyPoint(
            rec.trial_id,
            float(rec.alpha),
            tuple(rec.objectives),
            "trial",
            res.artifacts.get("policy", "policy.zip"),
            int(res.training_steps),
        )
    ]


def _front_points(rec: TrialRecord, feasible_only: bool) -> list[StudyPoint]:
    """A conditioned trial's points in ``k > 2`` objectives: every point of its final and
    checkpoint fronts that has the objectives (and, with ``feasible_only``, meets every
    constraint; each point is checked on its own rollout's metrics). Not only the union
    front's: that is non-dominated in rl's objectives, before any constraint."""
    from .objectives import objective_values

    res = rec.result
    assert res is not None and res.front is not None
    out = []
    for f in [*res.checkpoint_fronts, res.front]:
        for p in f.points:
            z = objective_values(p, rec.objective_names)
            if z is None or (feasible_only and any(c.violation(p) for c in rec.constraints)):
                continue
            out.append(
                StudyPoint(
                    rec.trial_id,
                    float(p.alpha),
                    z,
                    f.label,
                    f.policy,
                    int(f.timesteps),
                    float(p.wear_weight),
                )
            )
    return out


def _test_front_points(rec: TrialRecord, feasible_only: bool) -> list[StudyPoint]:
    """A conditioned trial's points on the test set: its selected policy's test front, each
    point feasible as its validation rollout was judged (constraints are a selection)."""
    from .objectives import objective_values, scored_view

    res = rec.result
    assert res is not None and res.test_front is not None
    f = res.test_front
    out = []
    for p in f.points:
        if p.test is None:
            continue
        z = objective_values(scored_view(p.test), rec.objective_names)
        if z is None or (feasible_only and any(c.violation(p) for c in rec.constraints)):
            continue
        out.append(
            StudyPoint(
                rec.trial_id, float(p.alpha), z, f.label, f.policy, int(f.timesteps),
                float(p.wear_weight),
            )
        )  # fmt: skip
    return out


def study_objectives(records: Sequence[TrialRecord]) -> list[tuple[float, ...]]:
    """The objectives of every point of the completed trials, in trial order."""
    return [p.objectives for r in records for p in trial_points(r)]


def point_progression(
    records: Sequence[TrialRecord],
    reference: Sequence[float],
    normalization: Normalization | None = None,
    reference_front: object | None = None,
) -> list[FrontMetrics]:
    """Metrics after each trial, as :func:`mobo.metrics.progression`, each trial adding its points.

    Returns:
        One :class:`~mobo.metrics.FrontMetrics` per record: entry ``k`` covers
        the points of records ``0..k`` (``n_points`` counts points, not trials).
    """
    seen: list[tuple[float, ...]] = []
    out = []
    for rec in records:
        seen.extend(p.objectives for p in trial_points(rec))
        out.append(front_metrics(seen, reference, normalization, reference_front))
    return out


def requested_steps(request: Any) -> int:
    """The training env steps a request asks for (known before the trial runs).

    ``train.total_timesteps`` when given; else rl's default for the kind of
    trial (:data:`records.CONDITIONED_TOTAL_TIMESTEPS` for a conditioned one,
    :class:`records.TrainConfig`'s for a one-alpha one).
    """
    steps = request.train.get("total_timesteps")
    if steps is not None:
        return int(steps)
    from records import CONDITIONED_TOTAL_TIMESTEPS, TrainConfig

    if request.conditioning is not None:
        return int(CONDITIONED_TOTAL_TIMESTEPS)
    return int(TrainConfig().total_timesteps)


@dataclass(frozen=True)
class CostPoint:
    """A study after ``trials`` final trials: what it cost and what front it has.

    Attributes:
        trials: final trials so far (completed or failed).
        env_steps: sum of their ``training_steps`` and ``evaluation_steps``: every env step,
            every evaluation rollout included.
        wall_seconds: sum of their ``wall_seconds`` [s] (trials run side by side add up).
        metrics: the front's metrics after them (:func:`point_progression`).
        eval_steps: the part of ``env_steps`` spent on evaluation rollouts (0 for records
            that predate the count).
    """

    trials: int
    env_steps: int
    wall_seconds: float
    metrics: FrontMetrics
    eval_steps: int = 0


def cost_progression(
    records: Sequence[TrialRecord],
    reference: Sequence[float],
    normalization: Normalization | None = None,
    reference_front: object | None = None,
) -> list[CostPoint]:
    """The cost and the front metrics after each final trial, in trial order."""
    recs = [r for r in records if r.final]
    prog = point_progression(recs, reference, normalization, reference_front)
    out, steps, evals, secs = [], 0, 0, 0.0
    for k, (rec, m) in enumerate(zip(recs, prog, strict=True), start=1):
        if rec.result is not None:
            steps += int(rec.result.training_steps or 0)
            evals += int(rec.result.evaluation_steps or 0)
            secs += float(rec.result.wall_seconds or 0.0)
        out.append(CostPoint(k, steps + evals, secs, m, evals))
    return out


def cost_lines(points: Sequence[CostPoint], title: str | None = None) -> list[str]:
    """A Markdown table of front quality against cost (one row per final trial)."""

    lines = [title, ""] if title else []
    lines += [
        "| trials | env steps | of which evaluation | trial wall time [s] | points | front | "
        "normalized HV | IGD+ | paper HV |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in points:
        m = c.metrics
        lines.append(
            f"| {c.trials} | {c.env_steps} | {c.eval_steps} | {c.wall_seconds:.0f} | {m.n_points} | "
            f"{m.n_front} | "
            f"{number(m.hypervolume_normalized, 4)} | {number(m.igd_plus, 4)} | {number(m.hypervolume, 2)} |"
        )
    return lines
