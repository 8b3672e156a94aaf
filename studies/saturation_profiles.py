"""How far a trial's saturation share on the validation profile is from the one it trained to.

A constrained training (``train.saturation_share_limit``, ``rl.constrained``)
holds the deterministic policy's share of steps at the voltage limit on the
states of its training rollouts, whose references are random step sequences.
The study's constraint is measured on the validation profile, another
episode. For each completed trial of the given studies (or trial folders)
this prints:

* the validation share recorded in its ``result.json`` and the same share
  recomputed here by rolling the saved policy out on the validation profile
  (a check: they agree);
* the mean, smallest and largest share of the deterministic policy over
  ``--episodes`` training-reference episodes it never trained on (reset seeds
  from 10**6 on, the training env's config);
* with a constrained training: the share its multiplier saw in its last 10
  rollouts (mean of ``constraint/saturation_share`` in ``logs/progress.csv``)
  and the final multiplier.

So it separates the two reasons a validation share can exceed the training
bound: the deterministic policy visits other states than the stochastic one
(training rollouts against training-reference episodes), and the validation
profile is another reference than the training ones (training-reference
episodes against the validation profile).

Usage::

    python studies/saturation_profiles.py runs/three-lag/mobo-s0 runs/three-lag/mobo-s1 \\
        --min-share 0.015 --out docs/results/three/real/saturation_profiles.md
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from records import read_request, read_result  # noqa: E402
from rl.actuator import LIMIT_TOLERANCE  # noqa: E402

#: Reset seeds of the held-out training-reference episodes start here (trainings seed their
#: envs with the trial seed + env index, small numbers).
HELD_OUT_SEED = 10**6


def episode_shares(
    trial_dir: Path, seeds: Sequence[int], env_config: dict[str, Any]
) -> list[float]:
    """The deterministic policy's share of steps at the voltage limit, one episode per seed.

    ``env_config`` is an :class:`twin.env_config.EnvConfig` mapping (the episodes' reference,
    initial pitch and plant draws follow its fields and the reset seed).
    """
    from rl.evaluate import deterministic_actor
    from rl.train import load_policy
    from twin.env import Aero2PitchEnv
    from twin.env_config import EnvConfig

    env = Aero2PitchEnv(EnvConfig.from_dict(env_config))
    try:
        model, normalize = load_policy(trial_dir, env)
        act = deterministic_actor(model)
        limit = env.config.u_max_v * (1.0 - LIMIT_TOLERANCE)
        # its own loop rather than rl.evaluate.rollout + rl.actuator: the recomputed share is a
        # check of the recorded one, so it does not reuse the path that recorded it
        out = []
        for s in seeds:
            obs, _ = env.reset(seed=int(s))
            n = saturated = 0
            done = False
            while not done:
                x = obs if normalize is None else normalize(obs)
                obs, _, terminated, truncated, info = env.step(act(x[None])[0])
                n += 1
                saturated += abs(info["u_v"]) >= limit
                done = terminated or truncated
            out.append(saturated / n)
        return out
    finally:
        env.close()


def multiplier_log(trial_dir: Path, last: int = 10) -> tuple[float, float] | None:
    """``(mean share of the last rollouts, final multiplier)`` from ``logs/progress.csv``,
    or ``None`` for an unconstrained training."""
    path = trial_dir / "logs" / "progress.csv"
    if not path.is_file():
        return None
    with open(path, encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f) if r.get("constraint/saturation_share")]
    if not rows:
        return None
    shares = [float(r["constraint/saturation_share"]) for r in rows[-last:]]
    return float(np.mean(shares)), float(rows[-1]["constraint/lagrange_multiplier"])


def trial_dirs(paths: Sequence[Path]) -> list[Path]:
    """Trial folders: a study folder's ``trials/*`` in order, or the path itself."""
    out: list[Path] = []
    for p in paths:
        out.extend(
            sorted(q for q in (p / "trials").iterdir() if q.is_dir())
            if (p / "trials").is_dir()
            else [p]
        )
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("paths", nargs="+", type=Path, help="study folders or trial folders")
    ap.add_argument("--episodes", type=int, default=20, help="held-out training-reference episodes")
    ap.add_argument(
        "--min-share",
        type=float,
        default=0.0,
        help="only trials whose validation share is at least this",
    )
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    from twin.env_config import VALIDATION_SETTINGS

    lines = [
        "# Saturation share: validation profile against training-reference episodes",
        "",
        f"Generated by `python studies/saturation_profiles.py {' '.join(sys.argv[1:] if argv is None else argv)}` "
        f"on {dt.date.today().isoformat()}. Shares of the validation steps (or episode steps) at the "
        f"voltage limit, of the deterministic policy; training-reference episodes: {args.episodes} "
        f"held-out episodes of the training env (reset seeds {HELD_OUT_SEED} on).",
        "",
        "| trial | weights | validation (record) | validation (recomputed) | training-reference episodes: mean [min, max] | training rollouts, last 10 | final multiplier |",
        "|---|---|---:|---:|---|---:|---:|",
    ]
    ratios = []
    for d in trial_dirs(args.paths):
        try:
            res = read_result(d)
        except Exception:  # a pending or unreadable trial: nothing to measure
            continue
        if res.status != "completed" or res.actuator is None:
            continue
        recorded = res.actuator.saturation_share
        if recorded < args.min_share:
            continue
        env = dict(res.env_config)
        (again,) = episode_shares(d, [0], {**env, **VALIDATION_SETTINGS})
        held = episode_shares(d, range(HELD_OUT_SEED, HELD_OUT_SEED + args.episodes), env)
        log = multiplier_log(d)
        w = read_request(d).weights
        weights = "/".join(f"{v:.3f}" for v in w.values()) if w else f"alpha {res.alpha:.3f}"
        ratios.append(recorded / np.mean(held) if np.mean(held) > 0 else np.nan)
        lines.append(
            f"| {d} | {weights} | {recorded:.4f} | {again:.4f} | {np.mean(held):.4f} [{min(held):.4f}, {max(held):.4f}] "
            f"| {log[0]:.4f} | {log[1]:.3f} |"
            if log is not None
            else f"| {d} | {weights} | {recorded:.4f} | {again:.4f} | {np.mean(held):.4f} [{min(held):.4f}, {max(held):.4f}] | - | - |"
        )
    if ratios:
        r = np.asarray([x for x in ratios if np.isfinite(x)])
        lines += [
            "",
            f"- {len(ratios)} trials; validation share over the mean training-reference episode's: "
            f"median {np.median(r):.2f}, {r.min():.2f}-{r.max():.2f}",
        ]
    text = "\n".join(lines) + "\n"
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text, encoding="utf-8")
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
