"""Would another study config have asked the same trials? A check over finished studies.

A strategy is a pure function of the records on disk, so a finished study
shows what a changed config (a new strategy setting, e.g. ``restarts``)
would have done on the same seed without training anything again: for each
trial ``i > 0`` of each study this asks the config's strategy (built with the
study's seed and reference point) for its next trial given trials ``0 ..
i-1`` as recorded, and compares what the request would be (weights, training
seed, the ``train`` and ``env`` tables, ``conditioning``, the parent policy)
with the recorded request; after the last trial it asks whether the strategy
would have gone on (below the budget and not :meth:`finished`). A study that
passes is what that config would have produced, trial for trial, on the same
CPU kernels (rl trains a request bit for bit there: docs/rl.md,
``studies/reproduced.py``).

The request fields are built by ``mobo.sweep.request_fields``, as a sweep
builds them; ``budget_steps`` is not checked.

Usage::

    python studies/same_requests.py --config docs/results/three/conditioned-restart.toml \\
        runs/three-cond/s6 runs/three-cond/s7
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mobo.config import StudyConfig, comparable_train  # noqa: E402
from mobo.strategies import make_strategy  # noqa: E402
from mobo.study import Study, TrialRecord  # noqa: E402
from mobo.sweep import request_fields  # noqa: E402

#: The request fields compared.
FIELDS = ("alpha", "weights", "seed", "train", "env", "conditioning", "parent")


def recorded(rec: TrialRecord) -> dict[str, Any]:
    """The compared fields of a recorded request (``train`` without execution fields)."""
    raw = json.loads((rec.path / "request.json").read_text())
    out = {k: raw.get(k) for k in FIELDS}
    out["train"] = comparable_train(out["train"] or {})
    return out


def would_ask(
    config: StudyConfig, study: Study, records: list[TrialRecord], number: int
) -> dict[str, Any] | None:
    """The compared fields of the request the config's strategy makes as trial ``number``
    of ``study`` after ``records[:number]`` (``None``: it would make none)."""
    strategy = make_strategy(config, study.reference_point, study.path)
    got = strategy.suggest(records[:number], 1)
    if not got:
        return None
    fields, _ = request_fields(config, number, got[0], records[:number])
    out = {k: fields.get(k) for k in FIELDS}
    out["train"] = comparable_train(out["train"])
    return out


def check(config_path: Path, study_dir: Path) -> tuple[bool, str]:
    """``(same, what)`` of one study against the config."""
    study = Study.load(study_dir)
    config = StudyConfig.from_toml(config_path, seed=int(study.meta["seed"]))
    records = study.records()
    if not all(r.final for r in records):
        return False, "has trials without a final result"
    for i in range(1, len(records)):
        want = recorded(records[i])
        got = would_ask(config, study, records, i)
        if got != want:
            diff = sorted(k for k in FIELDS if got is None or got[k] != want[k])
            return False, f"trial {records[i].trial_id} differs in {', '.join(diff)}"
    strategy = make_strategy(config, study.reference_point, study.path)
    more = len(records) < config.budget and not strategy.finished(records)
    if more and strategy.suggest(records, 1):
        return False, f"the config would go on after trial {records[-1].trial_id}"
    return True, f"{len(records)} trials, the same requests"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", type=Path, required=True, help="the study config to check")
    ap.add_argument("studies", type=Path, nargs="+", help="finished study folders")
    args = ap.parse_args()
    bad = 0
    for d in args.studies:
        same, what = check(args.config, d)
        bad += not same
        print(f"{d}: {'same' if same else 'DIFFERENT'}: {what}")
    print(f"{len(args.studies) - bad} of {len(args.studies)} studies: the same requests")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
