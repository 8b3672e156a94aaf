"""Conditioned-training study: one PPO policy for all alphas, front quality against env steps.

Each (variant, seed) is one real conditioned trial (``python -m rl train`` on
a request with ``conditioning``), run one at a time. The trial saves a
checkpoint every ``--every`` steps and evaluates every checkpoint and the
final policy at the eval alphas, so one run gives the whole budget curve (the
learning rate is constant: the checkpoint at ``B`` steps is the policy a
``B``-step run returns).

    python studies/conditioned_study.py run --name uniform --seeds 0,1,2 --steps 2000000
    python studies/conditioned_study.py run --name scaled --cond reward_scale='"per_alpha"' --seeds 0,1,2
    python studies/conditioned_study.py run --name w128 --train net_arch='[128,128]' --seeds 0
    python studies/conditioned_study.py report [--tag TAG] [--names a,b]
    python studies/conditioned_study.py warm --parent runs/conditioned_study/uniform/s0 ...

Metrics: the normalized HV of the sweeps' reports (:mod:`mobo.metrics`),
objectives scaled by the ideal and nadir of the non-dominated set of the
dense table (``docs/results/dense/replay_table.json``), reference point at
nadir + 10 % of the range. Per checkpoint: the normalized HV of that
policy's front, its lowest tracking error, and the normalized HV of the
union of all checkpoints up to it (what a run of that budget reports as its
union front). The grid baseline is the 11-point grid (alpha 0, 0.1, ..., 1)
on each seed of the dense table.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from records import TrialRequest, read_result, write_request  # noqa: E402

RESULTS = ROOT / "docs" / "results" / "conditioned"
STUDY = Path(os.environ.get("CONDITIONED_STUDY", ROOT / "runs" / "conditioned_study"))
REPLAY = ROOT / "docs" / "results" / "dense" / "replay_table.json"
GRID = [round(0.1 * k, 10) for k in range(11)]


@functools.cache
def _basis():
    """The dense table and the normalization every replayed study of it uses (mobo.normalization)."""
    from mobo.metrics import Normalization
    from mobo.replay import ReplayTable

    table = ReplayTable.load(REPLAY)
    return table, Normalization.from_front(table.front(), "replay", str(REPLAY.relative_to(ROOT)))


def nhv(points: list[tuple[float, float]]) -> float:
    """Normalized hypervolume of objective pairs (deg, W), as the sweeps' reports compute it."""
    from mobo.metrics import hypervolume_normalized

    return hypervolume_normalized(points, _basis()[1]) if points else 0.0


def grid_baseline() -> dict[int, dict[str, float]]:
    """Per seed of the dense table: the 11-point grid's normalized HV, lowest error and env steps."""
    table, _ = _basis()
    out: dict[int, dict[str, float]] = {}
    rows = [r for r in table.rows if r.status == "completed"]
    for seed in sorted({r.seed for r in rows}):
        grid = [r for r in rows if r.seed == seed and any(abs(r.alpha - g) < 1e-9 for g in GRID)]
        pts = [r.objectives.as_tuple() for r in grid]
        out[seed] = {
            "nhv": nhv(pts),
            "min_err": min(p[0] for p in pts),
            "steps": sum(r.training_steps or 0 for r in grid),
        }
    return out


def _parse_sets(sets: list[str]) -> dict:
    out = {}
    for s in sets:
        k, _, v = s.partition("=")
        out[k] = json.loads(v)
    return out


def _run(d: Path, request: TrialRequest, limit_s: float) -> None:
    if (d / "result.json").exists() and read_result(d).status == "completed":
        print(f"{d}: done already", flush=True)
        return
    write_request(d, request)
    t0 = time.time()
    proc = subprocess.run(
        [sys.executable, "-m", "rl", "-q", "train", str(d), "--force"],
        cwd=ROOT,
        timeout=limit_s,
    )
    print(f"{d}: exit {proc.returncode} in {time.time() - t0:.0f} s", flush=True)


def cmd_run(args: argparse.Namespace) -> None:
    cond = {"checkpoint_every": args.every, **_parse_sets(args.cond)}
    train = {"total_timesteps": args.steps, "progress": "none", **_parse_sets(args.train)}
    for seed in [int(s) for s in args.seeds.split(",")]:
        d = STUDY / args.name / f"s{seed}"
        req = TrialRequest(
            trial_id=f"{args.name}-s{seed}"[:64],
            alpha=args.alpha,
            seed=seed,
            train=train,
            env=_parse_sets(args.env),
            conditioning=cond,
            study="conditioned_study",
        )
        _run(d, req, args.limit)


def cmd_warm(args: argparse.Namespace) -> None:
    """Warm-started one-alpha trials from a parent, each with a validation curve (``eval_every``).

    The learning rate is constant, so the curve point at ``B`` steps is the policy a
    ``B``-step warm start returns: one child per (alpha, seed) gives every budget.
    """
    from records import sha256_file

    parent = Path(args.parent).resolve()
    res = read_result(parent)
    sha = sha256_file(parent / args.policy)
    env = {"observe_alpha": True} if res.env_config.get("observe_alpha") else {}
    for alpha in [float(a) for a in args.alphas.split(",")]:
        for seed in [int(s) for s in args.seeds.split(",")]:
            d = STUDY / "warm" / args.name / f"a{alpha:g}-s{seed}"
            train = {
                "total_timesteps": args.steps,
                "eval_every": args.eval_every,
                "progress": "none",
                **_parse_sets(args.train),
            }
            req = TrialRequest(
                trial_id=f"{args.name}-a{alpha:g}-s{seed}"[:64],
                alpha=alpha,
                seed=seed,
                train=train,
                env=env,
                parent={"trial": str(parent), "policy_sha256": sha, "policy": args.policy},
                study="conditioned_study",
            )
            _run(d, req, args.limit)


def cmd_cold(args: argparse.Namespace) -> None:
    """Cold one-alpha trials with the default TrainConfig (parents for warm starts)."""
    for alpha in [float(a) for a in args.alphas.split(",")]:
        for seed in [int(s) for s in args.seeds.split(",")]:
            d = STUDY / "cold" / f"a{alpha:g}-s{seed}"
            req = TrialRequest(
                trial_id=f"cold-a{alpha:g}-s{seed}",
                alpha=alpha,
                seed=seed,
                train={"progress": "none", **_parse_sets(args.train)},
                study="conditioned_study",
            )
            _run(d, req, args.limit)


def cold_reference() -> dict[float, dict[str, float]]:
    """Per alpha of the replay table: the mean objectives of its cold 471,040-step trials."""
    rows = json.loads(REPLAY.read_text())["rows"]
    out: dict[float, dict[str, float]] = {}
    for a in sorted({r["record"]["alpha"] for r in rows}):
        objs = [r["record"]["objectives"] for r in rows if r["record"]["alpha"] == a]
        e = statistics.mean(o["tracking_error_deg"] for o in objs)
        p = statistics.mean(o["power_w"] for o in objs)
        out[a] = {"e": e, "p": p, "J": cost(a, e, p), "n": len(objs)}
    return out


def cost(alpha: float, e_deg: float, p_w: float) -> float:
    """The reward's weighting of validation objectives: ``(1-alpha) e/90 deg + alpha p/96 W``."""
    return (1 - alpha) * e_deg / 90.0 + alpha * p_w / 96.0


def _warm_children(pattern: str) -> list[tuple[Path, Any, list[tuple[int, float, float]]]]:
    """The completed warm-started children under ``warm/<pattern>`` that have a validation
    curve: ``(folder, result, [(steps, deg, W), ...])``."""
    import csv

    out = []
    for d in sorted((STUDY / "warm").glob(pattern)):
        curve = d / "validation_curve.csv"
        if not (d / "result.json").exists() or not curve.exists():
            continue
        r = read_result(d)
        if r.status != "completed":
            continue
        with open(curve, newline="") as f:
            pts = [
                (int(float(x["timesteps"])), float(x["tracking_error_deg"]), float(x["power_w"]))
                for x in csv.DictReader(f)
            ]
        out.append((d, r, pts))
    return out


def _low_end_section() -> list[str]:
    """The alpha = 0 fine-tuning of each seed's conditioned training (``warm/lowend_s<k>``)
    against the same seed's cold alpha = 0 trial of the dense table: the lowest-error target."""

    table, _ = _basis()
    cold0 = {
        r.seed: r.objectives.tracking_error_deg
        for r in table.rows
        if r.status == "completed" and r.alpha == 0.0
    }
    rows = []
    for _, r, pts in _warm_children("lowend_s*/a0-s*"):
        parent = read_result(Path(r.parent.trial))
        union = [p.objectives.tracking_error_deg for p in parent.union_front]
        rows.append((r.seed, min(union), pts, cold0.get(r.seed)))
    if not rows:
        return []
    budgets = (0, 51_200, 102_400, 204_800, 307_200)
    out = [
        "",
        "## The low-error end: fine-tuning each seed's conditioned training at alpha = 0",
        "",
        "Parent: the final policy of the conditioned trial of `runs/cond-sweeps/s<k>` (1.5M steps); child: one",
        "alpha = 0 trial warm-started from it, seed k. Tracking error [deg] of the child after",
        "each budget (the first curve evaluation at or past it), against the same seed's cold",
        "alpha = 0 trial of the dense table (471,040 steps); `within 0.2` counts the budgets'",
        "seeds whose error is at most the cold trial's + 0.2 deg.",
        "",
        "| seed | cold alpha 0 | parent's lowest | "
        + " | ".join(f"{b // 1000}k" for b in budgets[1:])
        + " |",
        "|---|---|---|" + "---|" * (len(budgets) - 1),
    ]
    ok = dict.fromkeys(budgets[1:], 0)
    for seed, parent_min, pts, cold in rows:
        cells = []
        for b in budgets[1:]:
            row = next((x for x in pts if x[0] >= b), pts[-1])
            cells.append(f"{row[1]:.2f}")
            if cold is not None and row[1] <= cold + 0.2:
                ok[b] += 1
        out.append(
            f"| {seed} | {'-' if cold is None else f'{cold:.2f}'} | {parent_min:.2f} | "
            + " | ".join(cells)
            + " |"
        )
    out.append(
        "| within 0.2 | | | " + " | ".join(f"{ok[b]} of {len(rows)}" for b in budgets[1:]) + " |"
    )
    return out


def cmd_warm_report(args: argparse.Namespace) -> None:

    cold = cold_reference()
    lines = [
        "# Warm starts: env steps until a fine-tuned trial matches a cold one",
        "",
        f"Generated by `python studies/conditioned_study.py warm-report` on {time.strftime('%Y-%m-%d')}.",
        "Cold reference: the mean over the replay table's seeds of the default one-alpha trial",
        "(471,040 steps) at that alpha. `J` = (1-alpha) e/90 deg + alpha p/96 W, the reward's",
        "weighting of the validation objectives. A child matches at B steps when",
        "J(B) <= 1.05 J_cold; `holds` = from B on at every later evaluation.",
        "",
        "Objectives (deg / W) after 0, 20,480, 51,200, 102,400 and 204,800 steps of fine-tuning",
        "(the first curve evaluation at or past each).",
        "",
        "| parent | alpha | seed | first match | holds from | 0 | 20k | 51k | 102k | 205k | cold |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    data = []
    for d, r, rows in _warm_children("*/a*-s*"):
        ref = cold[min(cold, key=lambda a: abs(a - r.alpha))]
        ok = [cost(r.alpha, e, p) <= 1.05 * ref["J"] for _, e, p in rows]
        first = next((n for (n, _, _), k in zip(rows, ok, strict=True) if k), None)
        holds = next((rows[i][0] for i in range(len(rows)) if all(ok[i:])), None)
        lin = r.parent
        label = f"{d.parent.name} ({'conditioned' if lin.conditioned else 'alpha ' + format(lin.alpha, 'g')}, {lin.training_steps:,} steps)"
        data.append(
            {
                "dir": str(d.relative_to(STUDY)),
                "alpha": r.alpha,
                "seed": r.seed,
                "curve": rows,
                "first": first,
                "holds": holds,
                "cold": ref,
            }
        )
        at = []
        for b in (0, 20_480, 51_200, 102_400, 204_800):
            row = next((x for x in rows if x[0] >= b), rows[-1])
            at.append(f"{row[1]:.2f} / {row[2]:.2f}")
        lines.append(
            f"| {label} | {r.alpha:g} | {r.seed} | "
            f"{'-' if first is None else f'{first:,}'} | {'-' if holds is None else f'{holds:,}'} | "
            + " | ".join(at)
            + f" | {ref['e']:.2f} / {ref['p']:.2f} |"
        )
    lines += _low_end_section()
    RESULTS.mkdir(parents=True, exist_ok=True)
    tag = f"_{args.tag}" if args.tag else ""
    (RESULTS / f"warm-start{tag}.md").write_text("\n".join(lines) + "\n")
    (RESULTS / f"warm-start{tag}.json").write_text(json.dumps(data, indent=1) + "\n")
    print("\n".join(lines))


def cmd_scales(args: argparse.Namespace) -> None:
    """The reward scale across alphas: a trained policy's own training episodes at each alpha.

    The stochastic policy (as in training) runs ``--episodes`` training episodes at each alpha;
    per alpha: the mean reward per step, the std of the discounted return (gamma 0.99) over
    all steps, and the ratio of that std to the one at alpha 0.5.
    """
    from rl.train import load_policy
    from twin.env import Aero2PitchEnv, EnvConfig

    d = Path(args.trial).resolve()
    r = read_result(d)
    cfg = EnvConfig.from_dict({**r.env_config, "observe_alpha": True})
    env = Aero2PitchEnv(cfg)
    model, norm = load_policy(d, env)
    rows = []
    for alpha in [float(a) for a in args.alphas.split(",")]:
        rewards, returns = [], []
        for ep in range(args.episodes):
            obs, _ = env.reset(seed=1000 + ep, options={"alpha": alpha})
            rs, done = [], False
            while not done:
                a, _ = model.predict(norm(obs) if norm else obs, deterministic=False)
                obs, rew, term, trunc, _ = env.step(a)
                rs.append(rew)
                done = term or trunc
            g, gs = 0.0, []
            for x in reversed(rs):
                g = x + 0.99 * g
                gs.append(g)
            rewards += rs
            returns += gs
        rows.append(
            {
                "alpha": alpha,
                "mean_reward": float(np.mean(rewards)),
                "reward_std": float(np.std(rewards)),
                "return_std": float(np.std(returns)),
            }
        )
    env.close()
    mid = next((x["return_std"] for x in rows if x["alpha"] == 0.5), rows[0]["return_std"])
    lines = [
        f"# Reward scale across alpha: `{d.relative_to(ROOT)}` ({r.training_steps:,} steps)",
        "",
        f"`python studies/conditioned_study.py scales --trial {d.relative_to(ROOT)} "
        f"--alphas {args.alphas} --episodes {args.episodes}` ({time.strftime('%Y-%m-%d')}): the stochastic",
        f"policy, {args.episodes} training episodes (200 s) per alpha, seeds 1000+.",
        "",
        "| alpha | mean reward per step | reward std | discounted-return std | return std / at alpha 0.5 |",
        "|---|---|---|---|---|",
    ]
    for x in rows:
        lines.append(
            f"| {x['alpha']:g} | {x['mean_reward']:.4f} | {x['reward_std']:.4f} | "
            f"{x['return_std']:.3f} | {x['return_std'] / mid:.2f} |"
        )
    tag = f"_{args.tag}" if args.tag else ""
    (RESULTS / f"reward-scale{tag}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def _variant_rows(name: str) -> list[dict]:
    rows = []
    for d in sorted((STUDY / name).glob("s*")):
        if not (d / "result.json").exists():
            continue
        r = read_result(d)
        if r.status != "completed":
            continue
        fronts = sorted([*r.checkpoint_fronts, r.front], key=lambda f: f.timesteps)
        seen: list[tuple[float, float]] = []
        curve = []
        for f in fronts:
            pts = [p.objectives.as_tuple() for p in f.points]
            seen += pts
            curve.append(
                {
                    "steps": f.timesteps,
                    "nhv": nhv(pts),
                    "min_err": min(p[0] for p in pts),
                    "union_nhv": nhv(seen),
                    "union_min_err": min(p[0] for p in seen),
                }
            )
        rows.append(
            {
                "seed": r.seed,
                "train_seconds": r.train_seconds,
                "front_eval_seconds": r.extra.get("front_eval_seconds"),
                "conditioning": r.conditioning,
                "train": {k: r.train_config[k] for k in ("net_arch", "total_timesteps")},
                "curve": curve,
            }
        )
    return rows


def _fmt(xs: list[float]) -> str:
    if not xs:
        return "-"
    if len(xs) == 1:
        return f"{xs[0]:.3f}"
    return f"{statistics.mean(xs):.3f} ± {statistics.stdev(xs):.3f}"


def _ci95(xs: list[float]) -> str:
    """Mean and 95 % Student-t interval (:func:`mobo.paired.mean_interval`)."""
    from mobo.paired import mean_interval

    m = mean_interval(xs)
    if m["n"] < 2:
        return f"{m['mean']:+.4f}"
    return f"{m['mean']:+.4f} [{m['low']:+.4f}, {m['high']:+.4f}]"


def cmd_report(args: argparse.Namespace) -> None:
    grid = grid_baseline()
    grid_mean = statistics.mean(g["nhv"] for g in grid.values())
    grid_steps = round(statistics.mean(g["steps"] for g in grid.values()))
    _, norm = _basis()
    names = (
        args.names.split(",")
        if args.names
        else sorted(
            p.name for p in STUDY.iterdir() if p.is_dir() and p.name not in ("warm", "cold")
        )
    )
    data = {"grid": grid, "grid_mean_nhv": grid_mean, "grid_steps": grid_steps, "variants": {}}
    lines = [
        "# Conditioned training: front quality against env steps",
        "",
        f"Generated by `python studies/conditioned_study.py report"
        f"{' --names ' + args.names if args.names else ''}` on {time.strftime('%Y-%m-%d')}.",
        f"Normalized HV (mobo.metrics): {norm.describe(['deg', 'W'])}.",
        f"The 11-trial grid (alpha 0, 0.1, ..., 1) on each seed of the dense table "
        f"({grid_steps:,} env steps): "
        + ", ".join(
            f"seed {s} {g['nhv']:.4f} (lowest error {g['min_err']:.2f} deg)"
            for s, g in grid.items()
        )
        + f"; mean {grid_mean:.4f}.",
        "",
        "Per budget (the checkpoint at that many steps; the learning rate is constant, so it is "
        "the policy a run of that budget returns): mean ± sd over seeds of the normalized HV of "
        "that policy's front (`front`) and of the union of the fronts of every checkpoint up to "
        "it (`union`, what a run of that budget reports), the lowest error of the union [deg], "
        "and the difference union - grid paired by seed index with its 95 % interval "
        "(seed s of the conditioned runs against seed s of the dense table).",
        "",
    ]
    for name in names:
        rows = _variant_rows(name)
        if not rows:
            continue
        data["variants"][name] = rows
        cfg = rows[0]["conditioning"]
        diff = {k: v for k, v in cfg.items() if k not in ("eval_alphas",)}
        lines += [
            f"## `{name}` ({len(rows)} seed(s): {', '.join(str(r['seed']) for r in rows)})",
            "",
            f"conditioning {json.dumps(diff)}, net_arch {rows[0]['train']['net_arch']}, "
            f"{len(cfg['eval_alphas'])} eval alphas; train time "
            f"{_fmt([r['train_seconds'] for r in rows])} s, front evaluation "
            f"{_fmt([r['front_eval_seconds'] or 0.0 for r in rows])} s",
            "",
            "| steps | % of grid | front nHV | union nHV | union lowest error | union - grid [95 % CI] | seeds above their grid |",
            "|---|---|---|---|---|---|---|",
        ]
        steps = sorted({c["steps"] for r in rows for c in r["curve"]})
        for n in steps:
            at = [(r["seed"], c) for r in rows for c in r["curve"] if c["steps"] == n]
            if len(at) < len(rows):
                continue
            paired = [c["union_nhv"] - grid[s]["nhv"] for s, c in at if s in grid]
            wins = sum(d > 0 for d in paired)
            lines.append(
                f"| {n:,} | {100 * n / grid_steps:.0f} % | {_fmt([c['nhv'] for _, c in at])} | "
                f"{_fmt([c['union_nhv'] for _, c in at])} | "
                f"{_fmt([c['union_min_err'] for _, c in at])} | "
                f"{_ci95(paired) if paired else '-'} | {wins} of {len(paired)} |"
            )
        lines.append("")
    tag = f"_{args.tag}" if args.tag else ""
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"study{tag}.md").write_text("\n".join(lines) + "\n")
    (RESULTS / f"study{tag}.json").write_text(json.dumps(data, indent=1) + "\n")
    print("\n".join(lines))


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--name", required=True)
    r.add_argument("--seeds", default="0")
    r.add_argument("--steps", type=int, default=2_000_000)
    r.add_argument("--every", type=int, default=250_000)
    r.add_argument(
        "--alpha", type=float, default=0.0, help="the trial's own alpha (top-level objectives)"
    )
    r.add_argument("--cond", action="append", default=[], help="ConditioningConfig field=JSON")
    r.add_argument("--train", action="append", default=[], help="TrainConfig field=JSON")
    r.add_argument("--env", action="append", default=[], help="EnvConfig field=JSON")
    r.add_argument("--limit", type=float, default=1800.0, help="seconds per trial")
    w = sub.add_parser("warm")
    w.add_argument("--name", required=True)
    w.add_argument("--parent", required=True)
    w.add_argument("--policy", default="policy.safetensors")
    w.add_argument("--alphas", required=True)
    w.add_argument("--seeds", default="0")
    w.add_argument("--steps", type=int, default=204_800)
    w.add_argument("--eval-every", type=int, default=10_240)
    w.add_argument("--train", action="append", default=[])
    w.add_argument("--limit", type=float, default=1800.0)
    c = sub.add_parser("cold")
    c.add_argument("--alphas", required=True)
    c.add_argument("--seeds", default="0")
    c.add_argument("--train", action="append", default=[])
    c.add_argument("--limit", type=float, default=1800.0)
    sc = sub.add_parser("scales")
    sc.add_argument("--trial", required=True)
    sc.add_argument("--alphas", default="0,0.1,0.25,0.5,0.75,0.9,1")
    sc.add_argument("--episodes", type=int, default=4)
    sc.add_argument("--tag", default="")
    wr = sub.add_parser("warm-report")
    wr.add_argument("--tag", default="")
    rep = sub.add_parser("report")
    rep.add_argument("--names", default="")
    rep.add_argument("--tag", default="")
    args = p.parse_args()
    os.nice(5)
    {
        "run": cmd_run,
        "warm": cmd_warm,
        "warm-report": cmd_warm_report,
        "scales": cmd_scales,
        "cold": cmd_cold,
        "report": cmd_report,
    }[args.cmd](args)


if __name__ == "__main__":
    main()
