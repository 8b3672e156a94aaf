"""Front quality against training cost, for real sweeps paired by seed with a baseline's.

For each seed ``s`` the study ``<strategy-root>/s<s>`` (or ``<name>-s<s>``)
is paired with the baseline study of the same seed. Per study: the env steps
and trial wall time (sums over its trials, :mod:`mobo.cost`) after each
trial, and the normalized HV, IGD+ and paper HV of its points (a conditioned
trial's union front counts point by point). Per strategy: the mean over
seeds at each trial count, the paired difference from the baseline's final
front with its 95 % Student-t interval, and in how many seeds the strategy
reaches the baseline's final normalized HV and after how many env steps.

Every study of the comparison is measured against one normalization and
IGD+ front, ``--reference-front`` (default: the dense table).

Without ``--baseline`` the report has each strategy's progression and its
per-seed finals only (the line ``final normalized HV per seed (this
strategy): ...``), for seeds that have no baseline of their own;
``studies/pool_pairs.py`` holds such seeds against replayed baselines.

Usage::

    python studies/cost_pairs.py --baseline runs/real-repeat/grid --seeds 0,1,2,3,4 \\
        --strategy conditioned=runs/cond-sweeps/s --out docs/results/conditioned/sweeps.md
"""

from __future__ import annotations

import argparse
import datetime as dt
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.config import StudyConfig  # noqa: E402
from mobo.cost import cost_progression, trial_points  # noqa: E402
from mobo.normalization import metric_basis  # noqa: E402
from mobo.paired import format_interval  # noqa: E402
from mobo.study import Study  # noqa: E402


def _study(prefix: str, seed: int) -> Path:
    p = Path(f"{prefix}{seed}")
    if p.is_dir():
        return p
    return Path(f"{prefix}-s{seed}")


def _progress(path: Path, basis) -> list:
    study = Study.load(path)
    n = basis.normalization
    return cost_progression(study.records(), study.reference_point, n, basis.front)


def _infeasible(paths: list[Path]) -> str:
    """How many of the studies' completed trials, and of the points they evaluated (a
    conditioned trial's every rollout), break a constraint."""
    trials = bad_trials = points = bad_points = 0
    for path in paths:
        for rec in Study.load(path).records():
            if rec.feasible is None:
                continue
            trials += 1
            bad_trials += not rec.feasible
            every = len(trial_points(rec, feasible_only=False))
            points += every
            bad_points += every - len(trial_points(rec))
    return (
        f"- infeasible: {bad_trials} of {trials} completed trials, "
        f"{bad_points} of {points} evaluated points"
    )


def _first_study(specs: list[str], seeds: list[int]) -> Path:
    """The first strategy study that exists (its objectives name the comparison's)."""
    for spec in specs:
        for s in seeds:
            d = _study(spec.partition("=")[2], s)
            if (d / "study.json").is_file():
                return d
    raise SystemExit(f"no study of {', '.join(specs)} for seeds {seeds}")


def _progression(runs: dict, base_steps: float | None = None) -> list[str]:
    """The mean over seeds after each trial (as long as every seed has it), with the env
    steps as a share of the baseline's when there is one."""
    share = base_steps is not None
    lines = [
        "Mean over seeds after each trial:",
        "",
        "| trials | env steps | "
        + ("% of baseline steps | " if share else "")
        + "trial wall time [s] | normalized HV | IGD+ | paper HV |",
        "|---:|---:|---:|---:|---:|---:|" + ("---:|" if share else ""),
    ]
    for k in range(min(len(r) for r in runs.values())):
        at = [r[k] for r in runs.values()]
        steps = statistics.mean(c.env_steps for c in at)
        lines.append(
            f"| {k + 1} | {steps:,.0f} | "
            + (f"{100 * steps / base_steps:.0f} % | " if share else "")
            + f"{statistics.mean(c.wall_seconds for c in at):.0f} | "
            f"{statistics.mean(c.metrics.hypervolume_normalized for c in at):.4f} | "
            f"{statistics.mean(c.metrics.igd_plus for c in at):.4f} | "
            f"{statistics.mean(c.metrics.hypervolume for c in at):.2f} |"
        )
    return lines


def _unpaired(runs: dict, infeasible: str) -> list[str]:
    """A strategy's progression and per-seed finals, with no baseline to pair them with."""
    lines = _progression(runs)
    final = {s: r[-1] for s, r in sorted(runs.items())}
    nhv = [c.metrics.hypervolume_normalized for c in final.values()]
    return lines + [
        "",
        f"- final normalized HV: mean [95 % CI] {format_interval(nhv, sign=False)}, "
        f"median {statistics.median(nhv):.4f}, {min(nhv):.4f}-{max(nhv):.4f}",
        f"- env steps {statistics.mean(c.env_steps for c in final.values()):,.0f} (mean)",
        infeasible,
        "- final normalized HV per seed (this strategy): "
        + ", ".join(f"{s}: {c.metrics.hypervolume_normalized:.4f}" for s, c in final.items()),
        "",
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", help="study folder prefix, e.g. runs/x/grid (optional)")
    ap.add_argument("--seeds", required=True)
    ap.add_argument("--strategy", action="append", required=True, help="name=folder prefix")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--reference-front",
        type=Path,
        default=Path("docs/results/dense/replay_table.json"),
        help="normalization and IGD+ front of every study compared (default: the dense table)",
    )
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    base_dirs = {s: _study(args.baseline, s) for s in seeds} if args.baseline else {}
    first = next(iter(base_dirs.values()), None) or _first_study(args.strategy, seeds)
    names = Study.load(first).objective_names  # the studies' objectives, 2 or 3
    basis = metric_basis(
        StudyConfig(reference_front=str(args.reference_front), objectives=names), []
    )
    base = {s: _progress(d, basis) for s, d in base_dirs.items()}
    cmd = " ".join(["python studies/cost_pairs.py", *sys.argv[1:]])
    if base:
        baseline = (
            f"- Baseline: `{args.baseline}` seeds {', '.join(map(str, seeds))}: "
            "final normalized HV "
            f"{statistics.mean(b[-1].metrics.hypervolume_normalized for b in base.values()):.4f} "
            f"(mean) at {statistics.mean(b[-1].env_steps for b in base.values()):,.0f} env steps."
        )
    else:
        baseline = "- Baseline: none (each strategy's own progression and finals only)."
    lines = [
        "# Front quality against training cost" + (", paired by seed" if base else ""),
        "",
        f"Generated by `{cmd}` on {dt.date.today().isoformat()}.",
        "",
        *[f"- {x}" for x in basis.describe()],
        baseline,
        "",
    ]
    for spec in args.strategy:
        name, _, prefix = spec.partition("=")
        runs, dirs = {}, []
        for s in seeds:
            d = _study(prefix, s)
            if (d / "study.json").is_file():
                runs[s] = _progress(d, basis)
                dirs.append(d)
        if not runs:
            continue
        done = sorted(runs)
        lines += [f"## `{name}` ({len(done)} seeds: {', '.join(map(str, done))})", ""]
        if not base:
            lines += _unpaired(runs, _infeasible(dirs))
            continue
        base_steps = statistics.mean(base[s][-1].env_steps for s in done)
        lines += _progression(runs, base_steps)
        final = {s: runs[s][-1] for s in done}
        d_nhv = [
            final[s].metrics.hypervolume_normalized - base[s][-1].metrics.hypervolume_normalized
            for s in done
        ]
        d_igd = [final[s].metrics.igd_plus - base[s][-1].metrics.igd_plus for s in done]
        d_hv = [final[s].metrics.hypervolume - base[s][-1].metrics.hypervolume for s in done]
        reach = []
        for s in done:
            goal = base[s][-1].metrics.hypervolume_normalized
            hit = next((c for c in runs[s] if c.metrics.hypervolume_normalized >= goal), None)
            reach.append(hit)
        hits = [c for c in reach if c is not None]
        lines += [
            "",
            "Final front minus the baseline's final front, paired by seed (mean [95 % CI]):",
            "",
            f"- normalized HV {format_interval(d_nhv)} (higher in {sum(d > 0 for d in d_nhv)} of {len(done)})",
            f"- IGD+ {format_interval(d_igd)} (lower in {sum(d < 0 for d in d_igd)} of {len(done)})",
            f"- paper HV {format_interval(d_hv, 2)} (the product of the objectives' units)",
            f"- env steps {statistics.mean(final[s].env_steps for s in done):,.0f} against "
            f"{base_steps:,.0f} "
            f"({100 * statistics.mean(final[s].env_steps for s in done) / base_steps:.0f} %)",
            _infeasible(dirs),
            "- final normalized HV per seed (this strategy / the baseline): "
            + ", ".join(
                f"{s}: {final[s].metrics.hypervolume_normalized:.4f} / "
                f"{base[s][-1].metrics.hypervolume_normalized:.4f}"
                for s in done
            ),
            f"- reaches the baseline's final normalized HV in {len(hits)} of {len(done)} seeds"
            + (
                f", after {statistics.mean(c.env_steps for c in hits):,.0f} env steps on average"
                if hits
                else ""
            ),
            "",
        ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
