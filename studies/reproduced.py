"""Whether trainings reproduce: the same weights, seed and config give the same policy's metrics.

Two checks, each printing how many pairs agree exactly (objectives and actuator
metrics, every digit):

* ``trials A B``: the completed trials of study ``A`` paired with those of
  study ``B`` (or the rows of replay table ``B``) by reward weights and seed
  (e.g. a grid-coarse sweep against the grid sweep of the same seed);
* ``front TRIAL_A LABEL_A TRIAL_B LABEL_B``: the points of one policy front of
  conditioned trial ``TRIAL_A`` (``final`` or a checkpoint's step count)
  against one of ``TRIAL_B``, paired by their weights (e.g. a checkpoint of a
  long training against the final policy of a shorter one).

Usage::

    python studies/reproduced.py trials runs/three-real/coarse-s0 runs/dense3/seed0
    python studies/reproduced.py trials runs/repro/s0 docs/results/three/dense/replay_table.json
    python studies/reproduced.py front runs/three-cond/s0/trials/0000 0003000320 runs/cond3/c553/s0 final
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from records import REWARD_TERMS, read_request, read_result  # noqa: E402


def _metrics(x) -> tuple:
    """Objectives and actuator metrics of a result or a front point, as one comparable value."""
    return (x.objectives, x.actuator)


def _key(weights: dict[str, float], seed: int) -> tuple:
    return (tuple(round(v, 9) for v in weights.values()), seed)


def _trials(study: Path) -> dict[tuple, tuple]:
    """Completed trials by weights and seed: a study folder's, or a replay table's rows."""
    if study.is_file():
        from mobo.replay import ReplayTable

        table = ReplayTable.load(study)
        return {
            _key(dict(zip(REWARD_TERMS, point, strict=True)), r.seed): _metrics(r)
            for point, r in zip(table.points, table.rows, strict=True)
            if r.status == "completed"
        }
    out = {}
    for d in sorted((study / "trials").iterdir()):
        try:
            req, res = read_request(d), read_result(d)
        except Exception:  # noqa: BLE001 - a trial without records is not compared
            continue
        if res.status == "completed":
            out[_key(req.reward_weights, req.seed)] = _metrics(res)
    return out


def _front(trial: Path, label: str) -> dict[tuple, tuple]:
    res = read_result(trial)
    fronts = {f.label: f for f in [*res.checkpoint_fronts, res.front] if f is not None}
    if label not in fronts:
        raise SystemExit(f"{trial}: no front {label!r} (has {', '.join(fronts)})")
    return {(p.alpha, p.wear_weight): _metrics(p) for p in fronts[label].points}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("trials")
    t.add_argument("a", type=Path)
    t.add_argument("b", type=Path)
    f = sub.add_parser("front")
    f.add_argument("a", type=Path)
    f.add_argument("label_a")
    f.add_argument("b", type=Path)
    f.add_argument("label_b")
    args = ap.parse_args()
    if args.cmd == "trials":
        a, b = _trials(args.a), _trials(args.b)
        what = f"completed trials of {args.a} with a trial of {args.b} at the same weights and seed"
    else:
        a, b = _front(args.a, args.label_a), _front(args.b, args.label_b)
        what = (
            f"points of {args.a} front {args.label_a} with a point of {args.b} front {args.label_b}"
        )
    shared = sorted(set(a) & set(b))
    same = sum(a[k] == b[k] for k in shared)
    print(f"{len(shared)} of {len(a)} {what}; identical objectives and actuator metrics: {same}")
    return 0 if same == len(shared) else 1


if __name__ == "__main__":
    raise SystemExit(main())
