"""The three-objective study: strategies against the 66-point simplex grid, paired by seed.

Reads the ``repeat_runs.csv`` of one or more ``python -m mobo repeat`` roots
(replay or real) whose sweeps share seeds, takes the grid's normalized HV
after ``--grid-trials`` trials (the whole lattice) as each seed's goal, and
reports per strategy:

* the normalized HV after each of ``--at`` trials, mean [95 % Student-t
  interval] over seeds, and its difference from the same seed's full grid;
* the trials a sweep needs to reach its seed's full-grid normalized HV: the
  median over seeds (a sweep that never reaches it counts as "more than its
  budget"), with a 95 % interval from the order statistics of the binomial
  distribution, and the share of seeds that reach it within ``--target``
  trials with its 95 % Clopper-Pearson interval (scipy);
* infeasible trials: all, and guided ones (chosen once a feasible trial was
  known, :func:`mobo.feasibility.mark_guided`).

It also draws the normalized HV against trials, median and interquartile
band over seeds, with the full grid's median as a line.

A ``--runs`` entry ``root=label`` names that root's strategies
``<strategy>+<label>`` (not the grid), e.g. the same strategies behind the
feasibility guard; each ``X+label`` is then also paired with ``X``. A label
may hold ``+`` itself (``guard+reseed3``): ``X+guard+reseed3`` is then
paired with ``X+guard``.

Usage::

    python studies/three_objective.py --runs runs/three-replay,runs/three-replay-bo \\
        --out docs/results/three/replay
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import math
import statistics
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.paired import format_interval  # noqa: E402


def _roots(spec: str) -> list[tuple[Path, str]]:
    """``root`` or ``root=label`` entries of ``--runs``: a label names that root's strategies
    ``<strategy>+<label>`` (the grid keeps its name: it is the paired baseline)."""
    out = []
    for entry in filter(None, spec.split(",")):
        root, _, label = entry.partition("=")
        out.append((Path(root), label))
    return out


def _rows(roots: list[tuple[Path, str]]) -> dict[str, dict[int, list[dict]]]:
    """strategy -> seed -> that sweep's progression rows, in trial order (first root wins)."""
    out: dict[str, dict[int, list[dict]]] = defaultdict(dict)
    modes = set()
    for root, label in roots:
        by: dict[tuple[str, int], list[dict]] = defaultdict(list)
        with open(root / "repeat_runs.csv", newline="") as f:
            for r in csv.DictReader(f):
                name = r["strategy"]
                if label and name != "grid":
                    name = f"{name}+{label}"
                by[(name, int(r["seed"]))].append(r)
                modes.add(r["mode"])
        for (strategy, seed), rows in by.items():
            rows.sort(key=lambda r: int(r["trials"]))
            prev = out[strategy].get(seed)
            if prev is None or len(rows) > len(prev):
                out[strategy][seed] = rows
    if len(modes) > 1:
        raise SystemExit(f"the roots mix modes {sorted(modes)}: compare replay with replay")
    return out


def _nhv(rows: list[dict], trials: int) -> float | None:
    """Normalized HV after ``trials`` trials (``None``: the sweep is shorter)."""
    if len(rows) < trials:
        return None
    v = float(rows[trials - 1]["hypervolume_normalized"])
    return v if math.isfinite(v) else 0.0


def _reach(rows: list[dict], goal: float) -> int | None:
    """The first trial count whose normalized HV is at least ``goal``."""
    for k in range(1, len(rows) + 1):
        if (_nhv(rows, k) or 0.0) >= goal - 1e-12:
            return k
    return None


def _median_interval(values: list[float]) -> tuple[float, float, float]:
    """Median and its distribution-free 95 % interval (order statistics, binomial(n, 1/2))."""
    from scipy.stats import binom

    v = sorted(values)
    n = len(v)
    lo_k = int(binom.ppf(0.025, n, 0.5))
    hi_k = int(binom.isf(0.025, n, 0.5))
    lo = v[max(lo_k - 1, 0)]
    hi = v[min(hi_k, n - 1)]
    return statistics.median(v), lo, hi


def _trials(x: float, budget: int) -> str:
    """A trial count, or ``>budget`` for a sweep that never reached the goal."""
    return f">{budget}" if x > budget else f"{x:g}"


def _guided_infeasible(rows: list[dict]) -> tuple[int, int]:
    """(infeasible, all) among the guided final trials of ``rows``."""
    guided = [
        r for r in rows if r.get("guided") == "True" and r.get("feasible") in ("True", "False")
    ]
    return sum(r["feasible"] == "False" for r in guided), len(guided)


def _labelled_pairs(data, target: int) -> list[str]:
    """Each labelled strategy ``X+label`` against ``X`` (``X`` may carry labels of its own):
    nHV after ``target`` paired by seed, and the infeasible guided trials of each over the
    seeds they share."""
    pairs = [(s.rpartition("+")[0], s) for s in data if "+" in s and s.rpartition("+")[0] in data]
    if not pairs:
        return []

    def guided(name: str, seeds: list[int]) -> str:
        bad, n = _guided_infeasible([r for s in seeds for r in data[name][s]])
        return f"{bad} of {n}"

    lines = [
        "",
        f"Labelled runs against the same strategy without their last label, paired by seed (nHV "
        f"after {target}: mean difference [95 % Student-t interval]):",
        "",
        f"| strategy | label | seeds | nHV after {target} | labelled | labelled - strategy | "
        "infeasible guided (the paired seeds) | labelled |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for base, lab in pairs:
        seeds = sorted(set(data[base]) & set(data[lab]))
        a = [_nhv(data[base][s], target) for s in seeds]
        b = [_nhv(data[lab][s], target) for s in seeds]
        ok = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
        if not ok:
            continue
        lines.append(
            f"| {base} | {lab[len(base) + 1 :]} | {len(ok)} | {statistics.mean(x for x, _ in ok):.4f} | "
            f"{statistics.mean(y for _, y in ok):.4f} | {format_interval([y - x for x, y in ok])} | "
            f"{guided(base, seeds)} | {guided(lab, seeds)} |"
        )
    return lines


def _plot(data, goal, grid_trials: int, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for strategy, seeds in data.items():
        n = max(len(r) for r in seeds.values())
        ks = [k for k in range(1, n + 1) if all(len(r) >= k for r in seeds.values())]
        vals = np.array([[_nhv(r, k) for k in ks] for r in seeds.values()], dtype=float)
        med = np.median(vals, axis=0)
        q1, q3 = np.percentile(vals, 25, axis=0), np.percentile(vals, 75, axis=0)
        (line,) = ax.plot(ks, med, label=f"{strategy} ({len(seeds)} seeds)")
        ax.fill_between(ks, q1, q3, color=line.get_color(), alpha=0.2)
    g = sorted(goal.values())
    ax.axhline(statistics.median(g), color="k", ls="--", lw=1, label=f"grid, {grid_trials} trials")
    ax.axhspan(np.percentile(g, 25), np.percentile(g, 75), color="k", alpha=0.08)
    ax.set_xlabel("trials")
    ax.set_ylabel("normalized HV")
    ax.set_title("Normalized HV against trials: median and interquartile range over seeds")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", required=True, help="comma-separated repeat roots")
    ap.add_argument("--out", type=Path, required=True, help="folder for study.md/.json/.png")
    ap.add_argument("--grid-trials", type=int, default=66)
    ap.add_argument("--target", type=int, default=22)
    ap.add_argument("--at", default="6,11,22,33,66")
    ap.add_argument(
        "--tolerance", type=float, default=0.01, help="also report reaching the goal minus this"
    )
    ap.add_argument(
        "--seeds",
        metavar="A-B",
        help="only the seeds A..B (both included), e.g. 0-29 of roots with more",
    )
    args = ap.parse_args()
    from scipy.stats import binomtest

    roots = _roots(args.runs)
    data = _rows(roots)
    if args.seeds:
        try:
            lo, hi = (int(x) for x in args.seeds.split("-"))
        except ValueError:
            raise SystemExit(f"--seeds must be A-B (two integers), got {args.seeds!r}") from None
        data = {
            k: kept
            for k, v in data.items()
            if (kept := {s: r for s, r in v.items() if lo <= s <= hi})
        }
    if "grid" not in data:
        raise SystemExit("no grid sweeps in the roots: the grid is the paired baseline")
    goal = {s: _nhv(r, args.grid_trials) for s, r in data["grid"].items()}
    goal = {s: g for s, g in goal.items() if g is not None}
    if not goal:
        raise SystemExit(f"no grid sweep has {args.grid_trials} trials")
    at = [int(x) for x in args.at.split(",")]
    first = next(iter(next(iter(data.values())).values()))[0]
    mode = first["mode"]
    k = len(first["weights"].split("/")) if first.get("weights") else 2
    what = {2: "Two objectives", 3: "Three objectives"}.get(k, f"{k} objectives")
    grid = "simplex grid" if k > 2 else "grid"
    cmd = " ".join(["python studies/three_objective.py", *sys.argv[1:]])
    lines = [
        f"# {what}: strategies against the {args.grid_trials}-point {grid} ({mode})",
        "",
        f"Generated by `{cmd}` on {dt.date.today().isoformat()} from "
        + ", ".join(f"`{r}/repeat_runs.csv`" for r, _ in roots)
        + ".",
        "",
        f"Goal of each seed: the normalized HV of its grid sweep after {args.grid_trials} trials "
        f"(mean {statistics.mean(goal.values()):.4f} over {len(goal)} seeds). Normalized HV after "
        "a number of trials: mean [95 % Student-t interval] over seeds; difference: minus the same "
        f"seed's goal (of a sweep that ends before {args.target} trials: its final front, "
        "marked with its trial count). Trials to reach the goal: median over seeds with its 95 % interval (order "
        "statistics); a sweep that never reaches it counts as more than its budget (`>B`). "
        f"The last column: the same for the goal minus {args.tolerance:g}.",
        "",
        "| strategy | seeds | budget | "
        + " | ".join(f"nHV after {k}" for k in at)
        + f" | nHV after {args.target} - goal | trials to reach the goal: median [95 %] | "
        f"reach within {args.target} [95 %] | trials to reach the goal - {args.tolerance:g}: median |",
        "|---|---|---|" + "---|" * len(at) + "---|---|---|---|",
    ]
    summary: dict = {"goal": goal, "strategies": {}}
    for strategy, seeds in data.items():
        paired = sorted(s for s in seeds if s in goal)
        budget = min(len(seeds[s]) for s in paired)
        cells = []
        for k in at:
            vals = [_nhv(seeds[s], k) for s in paired]
            cells.append(
                format_interval([v for v in vals if v is not None], sign=False)
                if k <= budget
                else "-"
            )
        # a sweep that ends before the target (a conditioned study of 2 trials) is held against
        # the goal with its final front: it reached what it reaches within the target
        upto = min(args.target, budget)
        diff = [(_nhv(seeds[s], upto) or 0.0) - goal[s] for s in paired]
        ended = f" (after {budget})" if budget < args.target else ""
        reach = {s: _reach(seeds[s], goal[s]) for s in paired}
        big = budget + 1
        med, lo, hi = _median_interval([reach[s] or big for s in paired])

        near = {s: _reach(seeds[s], goal[s] - args.tolerance) for s in paired}
        near_med = statistics.median([near[s] or big for s in paired])
        hits = sum(1 for s in paired if reach[s] is not None and reach[s] <= args.target)
        ci = binomtest(hits, len(paired)).proportion_ci(0.95)
        lines.append(
            f"| {strategy} | {len(paired)} | {budget} | "
            + " | ".join(cells)
            + f" | {format_interval(diff) + ended if diff else '-'} | {_trials(med, budget)} [{_trials(lo, budget)}, {_trials(hi, budget)}] | "
            f"{100 * hits / len(paired):.0f} % [{100 * ci.low:.0f}, {100 * ci.high:.0f}] | "
            f"{_trials(near_med, budget)} |"
        )
        rows = [r for s in paired for r in seeds[s]]
        feas = [r for r in rows if r.get("feasible") in ("True", "False")]
        guided_bad, guided = _guided_infeasible(rows)
        summary["strategies"][strategy] = {
            "seeds": paired,
            "budget": budget,
            "nhv": {k: [_nhv(seeds[s], k) for s in paired] for k in at if k <= budget},
            "reach": reach,
            "reach_within_tolerance": near,
            "infeasible": sum(r["feasible"] == "False" for r in feas),
            "completed": len(feas),
            "guided": guided,
            "guided_infeasible": guided_bad,
        }
    lines += [
        "",
        "Infeasible trials (the study's constraints); guided = chosen from the data once a "
        "feasible trial of the sweep was known:",
        "",
        "| strategy | completed | infeasible | guided | infeasible guided | share of guided |",
        "|---|---|---|---|---|---|",
    ]
    for strategy, s in summary["strategies"].items():
        if not s["completed"]:  # a repeat_runs.csv without the feasibility columns
            lines.append(f"| {strategy} | not recorded | | | | |")
            continue
        share = s["guided_infeasible"] / s["guided"] if s["guided"] else math.nan
        lines.append(
            f"| {strategy} | {s['completed']} | {s['infeasible']} | {s['guided']} | "
            f"{s['guided_infeasible']} | {'-' if math.isnan(share) else f'{100 * share:.1f} %'} |"
        )
    lines += _labelled_pairs(data, args.target)
    args.out.mkdir(parents=True, exist_ok=True)
    _plot(data, goal, args.grid_trials, args.out / "study.png")
    lines += ["", "![normalized HV against trials](study.png)", ""]
    (args.out / "study.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    (args.out / "study.json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
