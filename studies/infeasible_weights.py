"""Where on the weight simplex trials are infeasible: the replay table's rows and the guided trials.

Reads a three-objective replay table and a study config (its constraints),
and the ``repeat_runs.csv`` files of replayed repeats, and prints per region
of the simplex (energy weight below 0.05, below 0.15, at least 0.15;
wear weight 0, up to 0.25, above) how many table rows, and how many guided trials per strategy, are
infeasible, each strategy's share with its 95 % Clopper-Pearson interval (scipy).
It also splits each strategy's guided trials by whether an earlier
feasible trial of the sweep *certifies* them (had at most their energy and wear
weights: the assumption of ``feasibility_guard = "monotone"``), and counts the
infeasible ones in each part. A ``--runs`` entry ``folder=label`` names that
folder's strategies ``<strategy>+<label>``.

Usage::

    python studies/infeasible_weights.py docs/results/three/dense/replay_table.json \\
        --config docs/results/three/study.toml \\
        --runs docs/results/three/replay/three-replay,docs/results/three/replay/three-replay-bo-a,docs/results/three/replay/three-replay-bo-b \\
        --study real-extremes+guard=runs/three-real/guard-extremes-s0
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import Counter
from pathlib import Path

from scipy.stats import binomtest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.config import StudyConfig  # noqa: E402
from mobo.objectives import parse_constraint  # noqa: E402
from mobo.replay import ReplayTable  # noqa: E402
from mobo.strategies.guard import certifies  # noqa: E402


def _region(energy: float, wear: float) -> str:
    e = "energy < 0.05" if energy < 0.05 else "energy [0.05, 0.15)"
    e = "energy >= 0.15" if energy >= 0.15 else e
    d = "wear 0" if wear < 1e-9 else ("wear > 0.25" if wear > 0.25 else "wear (0, 0.25]")
    return f"{e}, {d}"


def _study_rows(folder: Path) -> list[dict]:
    """A real study's trials as rows of ``repeat_runs.csv`` (the columns read here)."""
    from mobo.feasibility import mark_guided
    from mobo.study import Study

    recs = Study.load(folder).records()
    guided = mark_guided([r.generator for r in recs], [r.feasible for r in recs])
    return [
        {
            "trials": str(i + 1),
            "generator": r.generator,
            "weights": "/".join(f"{w:g}" for w in r.weights),
            "feasible": str(r.feasible),
            "guided": str(g),
        }
        for i, (r, g) in enumerate(zip(recs, guided, strict=True))
    ]


def _count(sweeps, guided, certified, generators) -> None:
    """Add each sweep's guided trials by region, by certification, and its trials by generator."""
    for (name, _), rows in sweeps.items():
        known: list[tuple[float, ...]] = []
        for row in sorted(rows, key=lambda r: int(r["trials"])):
            generators[name, row["generator"]] += 1
            w = tuple(float(x) for x in row["weights"].split("/"))  # (tracking, energy, wear)
            ok = row["feasible"] == "True"
            if row["guided"] == "True" and row["feasible"] in ("True", "False"):
                guided[name, _region(w[1], w[2]), ok] += 1
                cert = any(certifies(f, w, (1, 2)) for f in known)
                certified[name, cert, ok] += 1
            if ok:
                known.append(w)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("table", type=Path)
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument("--runs", default="", help="comma list of folders holding repeat_runs.csv")
    ap.add_argument(
        "--study",
        action="append",
        default=[],
        metavar="NAME=FOLDER",
        help="a real study folder counted as one sweep of strategy NAME (repeatable)",
    )
    args = ap.parse_args()
    cfg = StudyConfig.from_toml(args.config)
    constraints = [parse_constraint(c) for c in cfg.constraints]
    table = ReplayTable.load(args.table)
    rows: Counter[tuple[str, bool]] = Counter()
    for r, w in zip(table.rows, table.weights or (), strict=True):
        ok = r.status == "completed" and not any(c.violation(r) for c in constraints)
        rows[_region(w["energy"], w["wear"]), ok] += 1
    print(
        f"Table {args.table} ({len(table.rows)} rows), constraints: "
        f"{', '.join(c.text for c in constraints)}"
    )
    for region in sorted({k for k, _ in rows}):
        bad, good = rows[region, False], rows[region, True]
        print(f"  {region:32s} infeasible {bad:3d} of {bad + good:3d}")
    guided: Counter[tuple[str, str, bool]] = Counter()
    certified: Counter[tuple[str, bool, bool]] = Counter()
    generators: Counter[tuple[str, str]] = Counter()
    for entry in filter(None, args.runs.split(",")):
        folder, _, label = entry.partition("=")
        sweeps: dict[tuple[str, str], list[dict]] = {}
        with open(Path(folder) / "repeat_runs.csv", newline="", encoding="utf-8") as f:
            for row in csv.DictReader(f):
                name = f"{row['strategy']}+{label}" if label else row["strategy"]
                sweeps.setdefault((name, row["seed"]), []).append(row)
        _count(sweeps, guided, certified, generators)
    for entry in args.study:
        name, _, folder = entry.partition("=")
        _count({(name, folder): _study_rows(Path(folder))}, guided, certified, generators)
    for strategy in sorted({s for s, _, _ in guided}):
        total = sum(v for (s, _, _), v in guided.items() if s == strategy)
        bad = sum(v for (s, _, ok), v in guided.items() if s == strategy and not ok)
        ci = binomtest(bad, total).proportion_ci(0.95)  # Clopper-Pearson
        print(
            f"Guided trials of {strategy}: {bad} of {total} infeasible "
            f"({bad / total:.2%} [{ci.low:.2%}, {ci.high:.2%}], 95 % Clopper-Pearson)"
        )
        gens = sorted((g, v) for (s, g), v in generators.items() if s == strategy)
        print("  trials by generator: " + ", ".join(f"{g} {v}" for g, v in gens))
        for cert in (True, False):
            b, g = certified[strategy, cert, False], certified[strategy, cert, True]
            what = "certified by an earlier feasible trial" if cert else "not certified"
            print(f"  {what:38s} {b + g:4d}, infeasible {b:3d}")
        for region in sorted({r for s, r, _ in guided if s == strategy}):
            b, g = guided[strategy, region, False], guided[strategy, region, True]
            print(f"  {region:32s} infeasible {b:3d} of {b + g:3d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
