"""Which trainings spin the beam, in two sweeps paired weight by weight.

Each completed trial of study ``A`` is paired with the trial of study ``B``
that has the same reward weights and seed (e.g. the 66-point grid of one seed
under two env configs). A trial *spins* when its validation rollout's largest
|pitch| exceeds 90 deg, the angle where the clipped pitch observation
saturates. Printed: how many trials spin in each study, how many of ``A``'s
spinning ones ``B`` fixes and how many ``B`` spins anew, the infeasible
trials of each, and the paired tracking error of the weights where neither
spins (median and the 95 % bootstrap interval of the median difference,
``scipy.stats.bootstrap``).

Usage::

    python benchmarks/pitch_pairs.py runs/three-envelope/plain-grid-s0 runs/three-sincos/grid-s0
"""

from __future__ import annotations

import argparse
import statistics
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.study import Study  # noqa: E402
from records import REWARD_TERMS  # noqa: E402

#: A rollout spins past this largest |pitch| [deg] (the clipped observation's limit).
SPIN_DEG = 90.0


class Outcome(NamedTuple):
    """What the pairing needs of one trial."""

    max_abs_pitch_deg: float
    tracking_error_deg: float
    feasible: bool | None

    @property
    def spins(self) -> bool:
        return self.max_abs_pitch_deg > SPIN_DEG


def outcomes(path: Path) -> dict[tuple, Outcome]:
    """A study's completed trials by (weights, seed)."""
    out = {}
    for rec in Study.load(path).records():
        if not rec.completed or rec.result.actuator is None:
            continue
        key = (tuple(round(v, 9) for v in rec.request.reward_weights.values()), rec.request.seed)
        out[key] = Outcome(
            rec.result.actuator.max_abs_pitch_deg,
            rec.result.objectives.tracking_error_deg,
            rec.feasible,
        )
    return out


def pair(a: Mapping[tuple, Outcome], b: Mapping[tuple, Outcome]) -> dict[str, object]:
    """Counts over the keys both hold, and the error pairs where neither spins."""
    common = sorted(set(a) & set(b))
    return {
        "pairs": len(common),
        "spin_a": sum(a[k].spins for k in common),
        "spin_b": sum(b[k].spins for k in common),
        "fixed": [k for k in common if a[k].spins and not b[k].spins],
        "new": [k for k in common if b[k].spins and not a[k].spins],
        "infeasible_a": sum(a[k].feasible is False for k in common),
        "infeasible_b": sum(b[k].feasible is False for k in common),
        "errors": [
            (a[k].tracking_error_deg, b[k].tracking_error_deg)
            for k in common
            if not a[k].spins and not b[k].spins
        ],
    }


def _median_difference(errors: list[tuple[float, float]]) -> str:
    from scipy.stats import bootstrap

    diff = [eb - ea for ea, eb in errors]
    if len(diff) < 2:
        return "too few pairs"
    ci = bootstrap(
        (diff,), statistics.median, confidence_level=0.95, random_state=0, method="percentile"
    ).confidence_interval
    return f"{statistics.median(diff):+.3f} deg [{ci.low:+.3f}, {ci.high:+.3f}]"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", type=Path, help="the first study folder")
    ap.add_argument("b", type=Path, help="the second study folder")
    args = ap.parse_args()
    p = pair(outcomes(args.a), outcomes(args.b))

    def weights(keys):
        return ", ".join("(" + ", ".join(f"{v:g}" for v in w) + f") s{s}" for w, s in keys)

    print(f"A = {args.a}, B = {args.b}: {p['pairs']} completed pairs (same weights and seed)")
    print(f"- weights: ({', '.join(REWARD_TERMS)})")
    print(f"- spin (largest |pitch| above {SPIN_DEG:g} deg): A {p['spin_a']}, B {p['spin_b']}")
    print(f"- spin in A, not in B: {len(p['fixed'])}: {weights(p['fixed'])}")
    print(f"- spin in B, not in A: {len(p['new'])}: {weights(p['new'])}")
    print(f"- infeasible: A {p['infeasible_a']}, B {p['infeasible_b']}")
    err = p["errors"]
    if err:
        print(
            f"- tracking error where neither spins ({len(err)} pairs): median A "
            f"{statistics.median(e for e, _ in err):.3f} deg, B "
            f"{statistics.median(e for _, e in err):.3f} deg, B - A median "
            + _median_difference(err)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
