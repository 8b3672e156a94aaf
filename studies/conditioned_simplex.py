"""One policy for the whole three-objective front: a simplex-conditioned training against the grid.

Each seed ``s`` has one real conditioned trial (``<trials><s>``: a trial folder,
e.g. run by ``studies/conditioned_study.py run --cond distribution='"simplex"'``,
or a ``conditioned`` sweep's study folder, whose first trial it is): one
PPO policy trained with the three reward weights drawn per episode on the
simplex, its final policy and every checkpoint evaluated at the lattice of
the weight simplex. It is paired with the seed's grid study (``<baseline><s>``,
the 66-point simplex grid). Per checkpoint budget ``B`` the front is the
non-dominated union of the feasible points of every policy saved up to ``B``
(what a training of ``B`` steps reports); its normalized HV and IGD+ are
measured against the same normalization and IGD+ front as the grid's
(``--reference-front``), and a point is feasible when it meets the study
config's constraints (``--config``), as a grid trial must.

Per budget: the mean over seeds of the normalized HV and IGD+, the paired
difference from the same seed's grid (mean and 95 % Student-t interval), the
env steps as a share of the grid's, and in how many seeds the union reaches
the grid's normalized HV.

Usage::

    python studies/conditioned_simplex.py --trials runs/cond3/simplex/s --seeds 0,1,2 \\
        --baseline runs/dense3/seed --config docs/results/three/study.toml \\
        --out docs/results/three/conditioned.md
"""

from __future__ import annotations

import argparse
import datetime as dt
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.config import StudyConfig  # noqa: E402
from mobo.cost import cost_progression, study_objectives  # noqa: E402
from mobo.metrics import front_metrics  # noqa: E402
from mobo.normalization import metric_basis  # noqa: E402
from mobo.objectives import parse_constraint  # noqa: E402
from mobo.paired import format_interval  # noqa: E402
from mobo.study import Study  # noqa: E402
from records import metric_value, read_result  # noqa: E402


def trial_dir(path: Path) -> Path:
    """The conditioned trial: ``path`` itself, or a conditioned sweep's first trial."""
    return path / "trials" / "0000" if (path / "study.json").is_file() else path


def budget_curve(trial: Path, names, constraints) -> list[tuple[int, np.ndarray, int, int]]:
    """Per saved policy, ascending steps: ``(steps, feasible union points, points, infeasible)``.

    The union at ``steps`` pools the points of every policy saved up to it.
    """
    r = read_result(trial_dir(trial))
    fronts = sorted([*r.checkpoint_fronts, r.front], key=lambda f: f.timesteps)
    pooled: list[list[float]] = []
    out = []
    n_all = n_bad = 0
    for f in fronts:
        for p in f.points:
            n_all += 1
            if any(c.violation(p) for c in constraints):
                n_bad += 1
                continue
            pooled.append([float(metric_value(p, m)) for m in names])
        out.append((f.timesteps, np.array(pooled), n_all, n_bad))
    return out


def _metrics(points: np.ndarray, norm, ref_front) -> tuple[float, float]:
    """Normalized HV and IGD+ (on normalized values) of ``points``, as the sweeps' reports."""
    if not len(points):
        return 0.0, float("nan")
    m = front_metrics(points, norm.raw_reference, norm, ref_front)
    return m.hypervolume_normalized, m.igd_plus


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", required=True, help="conditioned trial folder prefix")
    ap.add_argument("--seeds", required=True)
    ap.add_argument("--baseline", required=True, help="grid study folder prefix")
    ap.add_argument("--config", type=Path, required=True, help="study config: objectives, front")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    cfg = StudyConfig.from_toml(args.config)
    names = tuple(cfg.objectives)
    constraints = [parse_constraint(c) for c in cfg.constraints]
    basis = metric_basis(cfg, [])
    norm, ref_front = basis.normalization, basis.front
    grid, grid_low = {}, {}
    for s in seeds:
        study = Study.load(Path(f"{args.baseline}{s}"))
        grid[s] = cost_progression(study.records(), study.reference_point, norm, ref_front)[-1]
        grid_low[s] = min(z[0] for z in study_objectives(study.records()))
    curves = {s: budget_curve(Path(f"{args.trials}{s}"), names, constraints) for s in seeds}
    first = read_result(trial_dir(Path(f"{args.trials}{seeds[0]}")))
    cond = first.conditioning or {}
    cmd = " ".join(["python studies/conditioned_simplex.py", *sys.argv[1:]])
    grid_steps = statistics.mean(g.env_steps for g in grid.values())
    lines = [
        "# One simplex-conditioned training against the 66-point grid, paired by seed",
        "",
        f"Generated by `{cmd}` on {dt.date.today().isoformat()}.",
        "",
        *[f"- {x}" for x in basis.describe()],
        f"- Conditioning: distribution {cond.get('distribution')!r}, concentration "
        f"{cond.get('concentration')}, reward scale {cond.get('reward_scale')!r}, front at the "
        f"{cond.get('eval_grid_points')}-per-edge lattice, checkpoints every "
        f"{cond.get('checkpoint_every'):,} steps; train config: "
        f"{first.train_config.get('total_timesteps'):,} steps, {first.train_config.get('n_envs')} "
        f"envs, backend {first.train_config.get('backend')!r}.",
        f"- Feasible points only: {', '.join(c.text for c in constraints) or 'no constraints'}.",
        f"- Baseline: `{args.baseline}` seeds {', '.join(map(str, seeds))}: final normalized HV "
        f"{statistics.mean(g.metrics.hypervolume_normalized for g in grid.values()):.4f} (mean) "
        f"at {grid_steps:,.0f} env steps.",
        "",
        "| env steps | % of grid steps | normalized HV | minus the grid (paired) | IGD+ | "
        "reaches the grid | union points | infeasible points evaluated |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    n_budgets = min(len(c) for c in curves.values())
    for k in range(n_budgets):
        at = {s: curves[s][k] for s in seeds}
        m = {s: _metrics(at[s][1], norm, ref_front) for s in seeds}
        nhv = {s: m[s][0] for s in seeds}
        igd = [m[s][1] for s in seeds]
        diff = [nhv[s] - grid[s].metrics.hypervolume_normalized for s in seeds]
        steps = statistics.mean(at[s][0] for s in seeds)
        lines.append(
            f"| {steps:,.0f} | {100 * steps / grid_steps:.0f} % | "
            f"{statistics.mean(nhv.values()):.4f} | {format_interval(diff)} | "
            f"{statistics.mean(igd):.4f} | {sum(d >= 0 for d in diff)} of {len(seeds)} | "
            f"{statistics.mean(len(at[s][1]) for s in seeds):.0f} | "
            f"{statistics.mean(at[s][3] for s in seeds):.0f} of "
            f"{statistics.mean(at[s][2] for s in seeds):.0f} |"
        )
    lines += [
        "",
        "Per seed, at the final budget: normalized HV of the conditioned union and of the grid, "
        f"and the lowest {names[0]} of their feasible points.",
        "",
        f"| seed | conditioned | grid | difference | lowest {names[0]}: conditioned | grid |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for s in seeds:
        pts = curves[s][n_budgets - 1][1]
        v = _metrics(pts, norm, ref_front)[0]
        g = grid[s].metrics.hypervolume_normalized
        low = f"{pts[:, 0].min():.3f}" if len(pts) else "-"
        lines.append(f"| {s} | {v:.4f} | {g:.4f} | {v - g:+.4f} | {low} | {grid_low[s]:.3f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
