"""What any strategy can reach in a replayed study: the ceiling under shared draws, per seed.

In replay mode (``python -m mobo repeat --replay TABLE``) every trial lands on
a table point, and with shared draws the k-th visit of a point in seed ``s``
gets the k-th row of one permutation of that point's records
(:meth:`mobo.replay.ReplayTable.draw_visit`). The grid visits every point once,
so a sweep that visits each point at most once gets a *subset* of the grid's
records, and its hypervolume can reach the grid's only if it holds every grid
front point with a positive exclusive contribution. This script measures, per
replay seed:

1. ``goal``: the grid's normalized HV (all table points, first visits,
   feasible trials), cross-checked against the grid rows of ``--grid-runs``
   when given;
2. ``m``: the number of the grid's feasible trials whose exclusive HV
   contribution is positive (above the relative tolerance of
   :func:`mobo.metrics.trials_to_reach`). With ``m > budget`` no sweep of ``budget``
   distinct points can reach ``goal`` in that seed;
3. ``greedy``: ``budget`` distinct points picked one at a time by HV gain
   among the grid's own draws (what ``budget`` well-chosen weights reach);
4. ``greedy+revisits``: the same when a point may be visited up to as many
   times as it has records, each visit getting its next draw (re-training at
   the same weights with another seed);
5. with ``--runs``: each strategy's normalized HV after ``budget`` trials in
   those ``repeat_runs.csv`` files, against the same seed's goal.

Greedy picks use lazy evaluation (HV is monotone and submodular, so a gain
computed earlier bounds the current one); the result is plain greedy's.

Usage::

    python studies/replay_ceiling.py docs/results/three/dense/replay_table.json \\
        --config docs/results/three/study.toml --seeds 30 --budget 22 \\
        --grid-runs docs/results/three/replay/three-replay-grid/repeat_runs.csv \\
        --runs docs/results/three/replay/three-guard/repeat_runs.csv=guard \\
        --out docs/results/three/replay/ceiling.md
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import heapq
import statistics
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.config import StudyConfig  # noqa: E402
from mobo.metrics import exclusive_contributions, hypervolume_normalized  # noqa: E402
from mobo.normalization import metric_basis  # noqa: E402
from mobo.objectives import parse_constraint  # noqa: E402
from mobo.paired import format_interval  # noqa: E402
from mobo.replay import ReplayTable  # noqa: E402
from records import metric_value  # noqa: E402

Vector = tuple[float, ...]


def lazy_greedy(
    candidates: Sequence[Vector | None],
    budget: int,
    value: Callable[[list[Vector]], float],
    after: Callable[[int], Sequence[int]] | None = None,
) -> float:
    """``value`` of ``budget`` candidates picked one at a time by largest gain.

    ``None`` candidates (infeasible or failed trials) can be picked and add
    nothing. ``after(i)``: candidates that become available once ``i`` is
    picked (a point's next visit); the others are available from the start.
    """
    unlocked = set(range(len(candidates))) if after is None else None
    if unlocked is None:
        locked = {j for i in range(len(candidates)) for j in after(i)}
        unlocked = set(range(len(candidates))) - locked
    chosen: list[Vector] = []
    current = 0.0
    heap = [(-np.inf, i) for i in sorted(unlocked)]
    heapq.heapify(heap)
    for _ in range(budget):
        while heap:
            neg_gain, i = heapq.heappop(heap)
            v = candidates[i]
            gain = 0.0 if v is None else value([*chosen, v]) - current
            if not heap or gain >= -heap[0][0]:
                break
            heapq.heappush(heap, (-gain, i))
        else:
            break
        if candidates[i] is not None:
            chosen.append(candidates[i])
            current += gain
        for j in after(i) if after is not None else ():
            heapq.heappush(heap, (-np.inf, j))
    return value(chosen) if chosen else 0.0


def _strategy_rows(spec: str, budget: int) -> dict[str, dict[int, float]]:
    """``csv[=label]`` -> strategy -> seed -> normalized HV after ``budget`` trials."""
    path, _, label = spec.partition("=")
    out: dict[str, dict[int, float]] = {}
    with open(path, newline="", encoding="utf-8") as fh:
        for r in csv.DictReader(fh):
            if int(r["trials"]) != budget or r["strategy"] == "grid":
                continue
            name = r["strategy"] + (f"+{label}" if label else "")
            out.setdefault(name, {})[int(r["seed"])] = float(r["hypervolume_normalized"])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("table", type=Path)
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument("--seeds", type=int, default=30, help="replay seeds 0..N-1 (default 30)")
    ap.add_argument("--budget", type=int, default=22)
    ap.add_argument("--grid-runs", type=Path, help="repeat_runs.csv holding the full grid")
    ap.add_argument("--runs", action="append", default=[], help="repeat_runs.csv[=label]")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()

    table = ReplayTable.load(args.table)
    config = StudyConfig.from_toml(args.config)
    names = tuple(config.objectives)
    norm = metric_basis(config, None, table).normalization
    constraints = [parse_constraint(c) for c in config.constraints]
    points = table.distinct_points

    def vector(row: int) -> Vector | None:
        r = table.rows[row]
        if r.status != "completed" or any(c.violation(r) for c in constraints):
            return None
        v = [metric_value(r, n) for n in names]
        return None if any(x is None for x in v) else tuple(float(x) for x in v)

    def hv(vs: Sequence[Vector | None]) -> float:
        vs = [v for v in vs if v is not None]
        return hypervolume_normalized(np.array(vs, dtype=float), norm) if vs else 0.0

    grid_final: dict[int, float] = {}
    if args.grid_runs:
        with open(args.grid_runs, newline="", encoding="utf-8") as fh:
            for r in csv.DictReader(fh):
                if r["strategy"] == "grid" and r["final"] == "True":
                    grid_final[int(r["seed"])] = float(r["hypervolume_normalized"])
    strategies: dict[str, dict[int, float]] = {}
    for spec in args.runs:  # roots of one strategy over disjoint seeds merge
        for name, by_seed in _strategy_rows(spec, args.budget).items():
            strategies.setdefault(name, {}).update(by_seed)

    per_seed = []
    for s in range(args.seeds):
        first = [vector(table.draw_visit(p, s, 0)) for p in points]
        goal = hv(first)
        if s in grid_final and abs(grid_final[s] - goal) > 1e-9 * max(1.0, goal):
            raise SystemExit(
                f"seed {s}: the grid's normalized HV in {args.grid_runs} is {grid_final[s]:.6f}, "
                f"the table's first visits give {goal:.6f}: not the same draws"
            )
        feas = [v for v in first if v is not None]
        # the tolerance of mobo.metrics.trials_to_reach: a smaller contribution is not missed
        gains = exclusive_contributions(norm.scale(feas), norm.reference)
        m = int((gains > 1e-9 * goal).sum())
        greedy = lazy_greedy(first, args.budget, hv)
        visits: list[Vector | None] = []
        nxt: dict[int, list[int]] = {}
        for p in points:
            rows = len(table.candidates(p))
            idx = [len(visits) + k for k in range(rows)]
            visits += [vector(table.draw_visit(p, s, k)) for k in range(rows)]
            nxt.update({a: [b] for a, b in zip(idx, idx[1:], strict=False)})
        revisits = lazy_greedy(visits, args.budget, hv, after=lambda i, nxt=nxt: nxt.get(i, []))
        per_seed.append((s, goal, len(feas), m, greedy, revisits))

    summary = format_interval
    cmd = " ".join(["python studies/replay_ceiling.py", *sys.argv[1:]])
    goals = {s: g for s, g, *_ in per_seed}
    lines = [
        f"# What {args.budget} replayed trials can reach against the full grid",
        "",
        f"Generated by `{cmd}` on {dt.date.today().isoformat()} from `{args.table}` "
        f"(sha256 {table.sha256[:12]}, {len(table.distinct_points)} points, "
        f"{len(table.rows)} records); objectives {', '.join(names)}, constraints "
        f"{', '.join(config.constraints) or 'none'}; replay seeds 0..{args.seeds - 1}, shared draws."
        + (f" Goals checked against the grid rows of `{args.grid_runs}`." if grid_final else ""),
        "",
        f"`goal`: the grid's normalized HV (every point, first visit). `m`: the grid's feasible "
        f"trials with a positive exclusive HV contribution; with m > {args.budget} no sweep of "
        f"{args.budget} distinct points can reach the goal. `greedy`: {args.budget} distinct "
        f"points picked by HV gain among the grid's own draws. `greedy + revisits`: the same "
        "when a point can be visited again (its next draw: another training seed).",
        "",
        f"| seed | goal | feasible | m | greedy {args.budget} - goal | "
        f"greedy {args.budget} + revisits - goal |",
        "|---|---|---|---|---|---|",
    ]
    for s, goal, nf, m, g, r in per_seed:
        lines.append(f"| {s} | {goal:.4f} | {nf} | {m} | {g - goal:+.4f} | {r - goal:+.4f} |")
    ms = [m for *_, m, _, _ in per_seed]
    over = sum(m > args.budget for m in ms)
    lines += [
        "",
        f"- m > {args.budget} in {over} of {len(ms)} seeds (median m {statistics.median(ms):g}, "
        f"range {min(ms)}-{max(ms)}).",
        f"- greedy {args.budget} - goal: mean [95 %] "
        f"{summary([g - goal for _, goal, _, _, g, _ in per_seed])}, reaches the goal in "
        f"{sum(g >= goal - 1e-9 * goal for _, goal, _, _, g, _ in per_seed)} of {len(ms)} seeds.",
        f"- greedy {args.budget} + revisits - goal: mean [95 %] "
        f"{summary([r - goal for _, goal, _, _, _, r in per_seed])}, reaches the goal in "
        f"{sum(r >= goal - 1e-9 * goal for _, goal, _, _, _, r in per_seed)} of {len(ms)} seeds.",
    ]
    if strategies:
        lines += [
            "",
            f"Strategies after {args.budget} trials, against the same seed's goal:",
            "",
            "| strategy | seeds | nHV - goal: mean [95 %] | median | reach the goal | "
            "share of the greedy's HV: median |",
            "|---|---|---|---|---|---|",
        ]
        greedy_of = {s: g for s, _, _, _, g, _ in per_seed}
        for name, by_seed in sorted(strategies.items()):
            common = sorted(set(by_seed) & set(goals))
            d = [by_seed[s] - goals[s] for s in common]
            share = [by_seed[s] / greedy_of[s] for s in common]
            lines.append(
                f"| {name} | {len(common)} | {summary(d)} | {statistics.median(d):+.4f} | "
                f"{sum(x >= -1e-9 for x in d)} of {len(d)} | {statistics.median(share):.1%} |"
            )
    text = "\n".join(lines) + "\n"
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
