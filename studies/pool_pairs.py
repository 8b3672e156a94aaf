"""Pool the per-seed finals of several ``cost_pairs.py`` reports into one paired comparison.

Real paired studies grow a few seeds at a time, and their study folders need
not outlive the report that measured them. ``studies/cost_pairs.py`` writes,
per strategy, the line ``final normalized HV per seed (this strategy / the
baseline): <seed>: <x> / <g>, ...``; this script reads that line from each
report given, for the strategies asked for, and prints the pooled comparison:
per seed the strategy's and the baseline's final normalized HV (4 decimals, as
the reports give them), the paired difference's mean with its 95 % Student-t
interval, its median, the wins, and in how many seeds the strategy reaches the
baseline. A report written without a baseline (``cost_pairs.py`` with no
``--baseline``) gives its seeds' finals alone (``final normalized HV per seed
(this strategy): <seed>: <x>, ...``); they count wherever no pairing is
needed. The reports must measure with the same normalization (their
``Normalization`` lines are compared), and a seed may appear in one report
only.

With ``--replayed-goals`` (a ``repeat_runs.csv`` of replayed grid sweeps under
the same normalization) each strategy's seeds are also held against the
grid's final normalized HV in every replayed seed there: how many of those
goals the strategy's median seed reaches, the share of (seed, replayed goal)
pairs in which the strategy is at or above the goal, in how many of its
seeds it reaches the replayed grids' median (with the share's 95 %
Clopper-Pearson interval), the difference of the means with its 95 % Welch
interval, and the difference of the medians with its 95 % percentile
bootstrap interval (each sample resampled on its own). The replayed grids
are other draws of the same kind of front (each point one real training of
the table), so this is an unpaired comparison.

With ``--versus NAME`` every other strategy asked for is also paired seed by
seed with strategy ``NAME`` (both read from the reports, e.g. one strategy
under two env configs): over the seeds both have, the difference's mean with
its 95 % Student-t interval, its median with the 95 % percentile bootstrap
interval of the median difference, and the wins.

Usage::

    python studies/pool_pairs.py docs/results/three/real/sweeps.md \\
        docs/results/three/real/sweeps-s3-5.md --strategy conditioned \\
        --out docs/results/three/real/pooled.md
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import re
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.paired import format_interval  # noqa: E402

SECTION = re.compile(r"^## `(?P<name>[^`]+)`")
FINALS = "- final normalized HV per seed (this strategy / the baseline): "
ALONE = "- final normalized HV per seed (this strategy): "
NUMBER = r"[-+0-9.eE]+|nan"
PAIR = re.compile(rf"^(?P<seed>\d+): (?P<x>{NUMBER}) / (?P<g>{NUMBER})$")
SINGLE = re.compile(rf"^(?P<seed>\d+): (?P<x>{NUMBER})$")
NORMALIZATION = "- Normalization"


def read_report(path: Path) -> tuple[str, dict[str, dict[int, tuple[float, float | None]]]]:
    """A report's normalization line and, per strategy, seed -> (its final nHV, the baseline's,
    None in a report without a baseline)."""
    norm, name, out = "", None, {}
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if line.startswith(NORMALIZATION):
            norm = line
        elif m := SECTION.match(line):
            name = m["name"]
        elif line.startswith((FINALS, ALONE)):
            if name is None:
                raise SystemExit(f"{path}:{n}: a per-seed line outside a strategy's section")
            paired = line.startswith(FINALS)
            form = "'<seed>: <x> / <g>'" if paired else "'<seed>: <x>'"
            for item in line[len(FINALS if paired else ALONE) :].split(", "):
                p = (PAIR if paired else SINGLE).match(item.strip())
                if p is None:
                    raise SystemExit(f"{path}:{n}: cannot read {item!r} as {form}")
                g = float(p["g"]) if paired else None
                out.setdefault(name, {})[int(p["seed"])] = (float(p["x"]), g)
    if not norm:
        raise SystemExit(f"{path}: no '{NORMALIZATION}' line: not a cost_pairs.py report")
    return norm, out


def replayed_goals(path: Path) -> dict[int, float]:
    """Replay seed -> the grid's final normalized HV, from a ``repeat_runs.csv``."""
    with open(path, newline="", encoding="utf-8") as fh:
        goals = {
            int(r["seed"]): float(r["hypervolume_normalized"])
            for r in csv.DictReader(fh)
            if r["strategy"] == "grid" and r["final"] == "True"
        }
    if not goals:
        raise SystemExit(f"{path}: no final grid rows")
    return goals


def _against_goals(xs: list[float], goals: dict[int, float], source: Path) -> list[str]:
    """Seeds' finals against the replayed grids' finals (unpaired)."""
    from scipy import stats

    g = list(goals.values())
    mid, goal_mid = statistics.median(xs), statistics.median(g)
    pairs = sum(x >= y for x in xs for y in g)
    lines = [
        f"- against the grid's final normalized HV in {len(g)} replayed seeds "
        f"(`{source}`, median {goal_mid:.4f}, {min(g):.4f}-{max(g):.4f}): the median seed "
        f"({mid:.4f}) reaches {sum(mid >= y for y in g)} of {len(g)}; "
        f"{pairs} of {len(xs) * len(g)} (seed, replayed goal) pairs at or above the goal",
    ]
    k = sum(x >= goal_mid for x in xs)
    ci = stats.binomtest(k, len(xs)).proportion_ci(0.95)  # Clopper-Pearson
    lines.append(
        f"- at or above the replayed grids' median in {k} of {len(xs)} seeds "
        f"({k / len(xs):.0%} [{ci.low:.0%}, {ci.high:.0%}], 95 % Clopper-Pearson)"
    )
    if len(xs) >= 2 and len(g) >= 2:
        ci = stats.ttest_ind(xs, g, equal_var=False).confidence_interval(0.95)
        diff = statistics.mean(xs) - statistics.mean(g)
        lines.append(
            f"- minus the replayed grids, unpaired: mean {diff:+.4f} "
            f"[{ci.low:+.4f}, {ci.high:+.4f}] (95 % Welch interval)"
        )
        med = stats.bootstrap(
            (xs, g),
            lambda a, b, axis: np.median(a, axis=axis) - np.median(b, axis=axis),
            method="percentile",
            n_resamples=9999,
            random_state=0,
        ).confidence_interval
        lines.append(
            f"- minus the replayed grids, unpaired: median {mid - goal_mid:+.4f} "
            f"[{med.low:+.4f}, {med.high:+.4f}] (95 % percentile bootstrap, 9,999 resamples)"
        )
    return lines


def _versus_lines(base_name: str, xs: dict[int, float], base: dict[int, float]) -> list[str]:
    """``xs`` minus strategy ``base_name``'s finals ``base``, paired by the seeds both have."""
    from scipy import stats

    diffs = [xs[s] - base[s] for s in sorted(set(xs) & set(base))]
    if len(diffs) < 2:
        return [f"- minus `{base_name}`: fewer than 2 seeds in common", ""]
    ci = stats.bootstrap(
        (diffs,), np.median, method="percentile", n_resamples=9999, random_state=0
    ).confidence_interval
    return [
        f"- minus `{base_name}`, paired by seed ({len(diffs)} seeds in common): mean [95 % CI] "
        f"{format_interval(diffs)}; median {statistics.median(diffs):+.4f} "
        f"[{ci.low:+.4f}, {ci.high:+.4f}] (95 % percentile bootstrap, 9,999 resamples)",
        f"- higher than `{base_name}` in {sum(d > 0 for d in diffs)} of {len(diffs)} seeds, "
        f"equal in {sum(d == 0 for d in diffs)}, lower in {sum(d < 0 for d in diffs)}",
        "",
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reports", type=Path, nargs="+", help="cost_pairs.py reports (Markdown)")
    ap.add_argument("--strategy", action="append", required=True, help="a strategy's name")
    ap.add_argument("--replayed-goals", type=Path, help="repeat_runs.csv of replayed grids")
    ap.add_argument("--versus", help="pair every other strategy by seed with this one")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    if args.versus is not None and args.versus not in args.strategy:
        raise SystemExit(f"--versus {args.versus!r} is not one of the --strategy names")
    goals = replayed_goals(args.replayed_goals) if args.replayed_goals else {}

    norms, pooled = {}, {}
    for path in args.reports:
        norm, by_strategy = read_report(path)
        norms[path] = norm
        for name in args.strategy:
            for seed, pair in by_strategy.get(name, {}).items():
                if seed in pooled.setdefault(name, {}):
                    raise SystemExit(f"{path}: seed {seed} of {name!r} is in an earlier report too")
                pooled[name][seed] = (pair, path)
    if len(set(norms.values())) > 1:
        raise SystemExit(
            "the reports measure with different normalizations:\n"
            + "\n".join(f"  {p}: {n}" for p, n in norms.items())
        )
    cmd = " ".join(["python studies/pool_pairs.py", *sys.argv[1:]])
    lines = [
        "# Paired seeds pooled over reports",
        "",
        f"Generated by `{cmd}` on {dt.date.today().isoformat()}.",
        "",
        next(iter(norms.values())),
        "",
    ]
    for name in args.strategy:
        seeds = sorted(pooled.get(name, {}))
        if not seeds:
            raise SystemExit(f"no report has a per-seed line for {name!r}")
        lines += [
            f"## `{name}` ({len(seeds)} seeds)",
            "",
            "| seed | normalized HV | baseline | difference | report |",
            "|---:|---:|---:|---:|---|",
        ]
        diffs = []
        for s in seeds:
            (x, g), path = pooled[name][s]
            if g is None:
                lines.append(f"| {s} | {x:.4f} | - | - | {path} |")
                continue
            diffs.append(x - g)
            lines.append(f"| {s} | {x:.4f} | {g:.4f} | {x - g:+.4f} | {path} |")
        lines.append("")
        if diffs:
            lines += [
                f"- minus the baseline, paired ({len(diffs)} seeds): mean [95 % CI] "
                f"{format_interval(diffs)}, median {statistics.median(diffs):+.4f}",
                f"- higher than the baseline in {sum(d > 0 for d in diffs)} of {len(diffs)} "
                f"seeds, at or above it in {sum(d >= 0 for d in diffs)}",
            ]
        if goals:
            xs = [pooled[name][s][0][0] for s in seeds]
            lines += _against_goals(xs, goals, args.replayed_goals)
        lines.append("")
        if args.versus is not None and name != args.versus:
            finals = {
                n: {s: p[0][0] for s, p in pooled.get(n, {}).items()} for n in (name, args.versus)
            }
            lines += _versus_lines(args.versus, finals[name], finals[args.versus])
    text = "\n".join(lines)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
