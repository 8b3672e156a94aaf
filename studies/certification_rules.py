"""How often weights that a rule certifies as feasible turn out infeasible, on a replay table.

The feasibility guard (``feasibility_guard = "monotone"``,
``mobo/strategies/guard.py``) lets a guided trial train only at weights that a
feasible trial *certifies*. This script compares that rule with others on a
three-objective replay table of several seeds (each seed's trials a full
lattice grid):

- for each seed ``s``, every feasible trial of ``s`` certifies, by the rule,
  lattice points other than its own;
- each certified point's records of the *other* seeds are new trainings at
  weights the rule vouched for: the share of them that break a constraint is
  the rule's failure rate;
- the certified set's size (lattice points, and those with an energy weight
  below 0.15, where the feasible front's lowest-error points are) is what the
  rule leaves a strategy to search.

The rules, over the weights ``(tracking, energy, wear)`` of a certifying
feasible trial ``f`` and a point ``w``:

- ``monotone`` (the guard): ``w_e >= f_e`` and ``w_d >= f_d``;
- ``energy``: ``w_e >= f_e`` (wear free);
- ``energy, wear no higher``: ``w_e >= f_e`` and ``w_d <= f_d``;
- ``energy, wear bounded``: ``w_e >= f_e`` and ``w_d - f_d <= w_e - f_e``;
- ``monotone, wear/energy ratio``: monotone and ``w_d / w_e <= f_d / f_e``
  (more wear only with proportionally more energy weight: the spinning beam
  is a policy with wear weight but little energy weight);
- ``monotone, with slack``: monotone, from trials whose constrained metrics
  upper bounds are at most half those bounds;
- ``monotone, unrefuted``: monotone, unless an infeasible trial of the seed
  at ``g`` has ``g_e >= w_e`` and ``g_d >= w_d`` (under the assumption it
  would be feasible too).

Usage::

    python studies/certification_rules.py docs/results/three/dense/replay_table.json \\
        --config docs/results/three/study.toml --out docs/results/three/replay/certification_rules.md
"""

from __future__ import annotations

import argparse
import datetime as dt
import sys
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.config import StudyConfig  # noqa: E402
from mobo.objectives import parse_constraint  # noqa: E402
from mobo.replay import ReplayTable  # noqa: E402
from mobo.strategies.base import EPS  # noqa: E402
from mobo.strategies.guard import certifies, effort_axes  # noqa: E402
from records import metric_value  # noqa: E402

Point = tuple[float, ...]
Rule = Callable[[Point, Point], bool]


def _rules(axes: tuple[int, ...]) -> dict[str, tuple[Rule, bool, bool]]:
    """name -> (rule(f, w), certifiers need slack, an infeasible trial can refute)."""
    e, d = axes  # energy, wear

    def mono(f: Point, w: Point) -> bool:
        return certifies(f, w, axes)

    return {
        "monotone (the guard)": (mono, False, False),
        "energy": (lambda f, w: w[e] >= f[e] - EPS, False, False),
        "energy, wear no higher": (
            lambda f, w: w[e] >= f[e] - EPS and w[d] <= f[d] + EPS,
            False,
            False,
        ),
        "energy, wear bounded": (
            lambda f, w: w[e] >= f[e] - EPS and w[d] - f[d] <= w[e] - f[e] + EPS,
            False,
            False,
        ),
        "monotone, wear/energy ratio": (
            lambda f, w: mono(f, w) and w[d] * f[e] <= f[d] * w[e] + EPS,
            False,
            False,
        ),
        "monotone, with slack": (mono, True, False),
        # g refutes w when w certifies g: under the assumption, w is no more feasible than g
        "monotone, unrefuted": (mono, False, True),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("table", type=Path)
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()

    table = ReplayTable.load(args.table)
    config = StudyConfig.from_toml(args.config)
    axes = effort_axes(config.objectives)
    if len(config.objectives) != 3 or len(axes) != 2:
        raise SystemExit(f"{args.config}: needs tracking and two effort objectives")
    constraints = [parse_constraint(c) for c in config.constraints]
    if not constraints:
        raise SystemExit(f"{args.config}: no constraints, nothing to certify")
    e, d = axes

    # point -> seed -> (feasible, slack: every upper bound at least twice the metric)
    by_point: dict[Point, dict[int, tuple[bool, bool]]] = defaultdict(dict)
    for row, p in zip(table.rows, table.points, strict=True):
        if row.status != "completed":
            continue
        ok = not any(c.violation(row) for c in constraints)
        slack = ok and all(
            c.op != "<=" or (v := metric_value(row, c.metric)) is not None and v <= 0.5 * c.bound
            for c in constraints
        )
        by_point[tuple(p)][row.seed] = (ok, slack)
    points = sorted(by_point)
    seeds = sorted({s for v in by_point.values() for s in v})

    rows = []
    for name, (rule, need_slack, refute) in _rules(axes).items():
        checked = failed = 0
        sizes, low = [], []
        for s in seeds:
            here = {p: v[s] for p, v in by_point.items() if s in v}
            certifiers = [f for f, (ok, slack) in here.items() if (slack if need_slack else ok)]
            refuters = [g for g, (ok, _) in here.items() if not ok] if refute else []
            cert = [
                w
                for w in points
                if any(f != w and rule(f, w) for f in certifiers)
                and not any(g != w and certifies(w, g, axes) for g in refuters)
            ]
            sizes.append(len(cert))
            low.append(sum(w[e] < 0.15 for w in cert))
            for w in cert:
                for s2, (ok, _) in by_point[w].items():
                    if s2 != s:
                        checked += 1
                        failed += not ok
        rows.append((name, checked, failed, sizes, low))

    levels = sorted({round(p[j], 6) for p in points for j in axes})
    cmd = " ".join(["python studies/certification_rules.py", *sys.argv[1:]])
    lines = [
        "# Certification rules on the replay table",
        "",
        f"Generated by `{cmd}` on {dt.date.today().isoformat()} from `{args.table}` "
        f"(sha256 {table.sha256[:12]}, {len(points)} points x seeds {', '.join(map(str, seeds))}); "
        f"constraints {', '.join(config.constraints)}.",
        "",
        "Each seed's feasible trials certify lattice points by the rule; a certified point's "
        "records of the other seeds are the trainings the rule vouched for (the rules: this "
        "script's docstring).",
        "",
        "| rule | trainings at certified points | infeasible | share | certified points per seed "
        "| of them with energy weight < 0.15 |",
        "|---|---:|---:|---:|---|---|",
    ]
    for name, checked, failed, sizes, low in rows:
        share = f"{100 * failed / checked:.1f} %" if checked else "-"
        lines.append(
            f"| {name} | {checked} | {failed} | {share} | {', '.join(map(str, sizes))} "
            f"| {', '.join(map(str, low))} |"
        )
    lines += [
        "",
        "Feasible seeds per lattice point (energy weight down, wear weight across; "
        f"of {len(seeds)} seeds):",
        "",
        "| energy \\ wear | " + " | ".join(f"{x:g}" for x in levels) + " |",
        "|---|" + "---|" * len(levels),
    ]
    feasible = {
        (round(p[e], 6), round(p[d], 6)): sum(ok for ok, _ in v.values())
        for p, v in by_point.items()
    }
    for x in levels:
        cells = [str(feasible.get((x, y), "")) for y in levels]
        lines.append(f"| {x:g} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
