"""The lever study: what each change to the trial does to the front, paired over seeds, on the
held-out test set, beside the tuned PID, the causal NMPC and the open-loop limit.

    make baselines
    for s in 0 1 2; do for c in grid residual obs cond sac sac-g4; do
      python -m mobo sweep --config studies/levers/$c.toml --study runs/levers/$c-s$s --seed $s
    done; done
    python studies/levers.py --runs runs/levers --baselines runs/baselines --out docs/results/levers

Each lever is an 11-point grid over alpha with one change to the default trial
(``studies/levers/<lever>.toml``), or one training conditioned on alpha (``cond``: PPO, ``sac``:
SAC); ``grid`` is the reference of every lever, ``cond`` also of ``sac``. Public commands and
records only: the fronts are read from the study folders' records (test-set objectives) and the
baseline records, every HV under one normalization shared by every front of the table
(ideal and nadir of the union of all of them, seeds, PID and limit included). A lever's
effect is its difference to its reference of the same seed, with a 95 % t-interval over seeds.
Writes ``<out>.md`` (the study's page) and ``<out>/levers.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
from scipy import stats

from mobo.fronts_report import DOMINATES_TOLERANCE, add_raises_hv, error_at_power, load_front
from mobo.metrics import Normalization, hypervolume

POWERS = (2.0, 4.0, 6.0)
LEVERS = {
    "grid": "the default trial (reference)",
    "residual": "a bounded correction (±6 V) on top of the PID with feed-forward",
    "obs": "observes the error's integral, its previous action and the rotor speeds",
    "cond": "one PPO training conditioned on alpha (drawn uniformly), 1.5M steps",
    "sac": "cond with SAC: 100k steps, 4 envs, a gradient step of 256 per step of the 4 envs",
    "sac-g4": "sac with 4 gradient steps per step of the 4 envs (one per env step), 50k steps",
}
#: (lever, reference): the paired differences of the second table.
PAIRS = [(lv, "grid") for lv in LEVERS if lv != "grid"] + [("sac", "cond"), ("sac-g4", "cond")]


def _verdict(hv: tuple[float, float, float], err: tuple[float, float, float], ref: str) -> str:
    """What the paired differences (mean, low, high) show: HV, then the error at 4 W."""

    def side(d: tuple[float, float, float], what: str, better: str, worse: str) -> str | None:
        m, lo, hi = d
        if math.isnan(m):
            return None
        if math.isnan(lo):  # one seed: no interval
            return f"{worse if m > 0 else better} {what} than {ref} (one seed)"
        if lo > 0:
            return f"{worse} {what} than {ref}"
        if hi < 0:
            return f"{better} {what} than {ref}"
        return f"no {what} difference shown"

    hv_side = side((-hv[0], -hv[2], -hv[1]), "HV", "higher", "lower")
    err_side = side(err, "error at 4 W", "lower", "higher")
    return "; ".join(x for x in (hv_side, err_side) if x)


def _hv(points: np.ndarray, norm: Normalization) -> float:
    return hypervolume(norm.scale(points), norm.reference) if len(points) else 0.0


def _ci(x: list[float]) -> tuple[float, float, float]:
    a = np.asarray(x, float)
    m = float(a.mean())
    if len(a) < 2:
        return m, math.nan, math.nan
    h = float(stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a)))
    return m, m - h, m + h


def _f(v: float | None, nd: int = 2) -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{nd}f}"


def _trial_time(study: Path) -> tuple[float | None, str]:
    """The study's trials' own wall times summed [min] (each trial is one process), and the UTC
    date its last trial finished."""
    from records import read_result

    results = [
        read_result(d)
        for d in sorted((study / "trials").iterdir())
        if (d / "result.json").is_file()
    ]
    secs = [r.wall_seconds or 0.0 for r in results]
    last = max((r.finished_at or "" for r in results), default="")
    return (sum(secs) / 60.0 if secs else None), last[:10]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", default="runs/levers", help="folder of <lever>-s<seed> studies")
    ap.add_argument("--grid-s0", default="runs/grid", help="the reference grid of seed 0")
    ap.add_argument("--baselines", default="runs/baselines")
    ap.add_argument("--out", default="docs/results/levers")
    a = ap.parse_args(argv)
    runs = Path(a.runs)
    studies: dict[tuple[str, int], Path] = {}
    for d in sorted(runs.iterdir()):
        lever, _, seed = d.name.rpartition("-s")
        if lever in LEVERS and seed.isdigit():
            studies[(lever, int(seed))] = d
    if Path(a.grid_s0).is_dir():
        studies.setdefault(("grid", 0), Path(a.grid_s0))
    fronts = {}
    for key, d in studies.items():
        try:
            f = load_front(d)
        except Exception as exc:  # an unfinished or unreadable study: named, then left out
            print(f"{d}: left out: {exc}", file=sys.stderr)
            continue
        if len(f.points):
            fronts[key] = f
    base = {
        n: load_front(Path(a.baselines) / f"{n}.json")
        for n in ("pid-ff", "mpc-2s", "open-loop")
        if (Path(a.baselines) / f"{n}.json").is_file()
    }
    seeds = sorted({s for (lv, s) in fronts if lv == "grid"})
    every = np.vstack([f.points for f in fronts.values()] + [b.points for b in base.values()])
    norm = Normalization.from_front(every, "shared", "ideal and nadir of every front of the table")
    limit = base.get("open-loop")
    pid = base.get("pid-ff")
    rows = {}
    finished: dict[tuple[str, int], str] = {}
    for (lever, seed), f in fronts.items():
        hv = _hv(f.points, norm)
        rows[(lever, seed)] = {
            "lever": lever,
            "seed": seed,
            "points": int(len(f.points)),
            "env_steps": f.env_steps,
            "hv": hv,
            "limit_share": hv / _hv(limit.points, norm) if limit is not None else None,
            "pid_raises_hv": add_raises_hv(f.points, pid.points, norm) if pid is not None else None,
            "error_at_power_deg": {f"{p:g}": error_at_power(f.points, p) for p in POWERS},
        }
        rows[(lever, seed)]["trial_minutes"], finished[(lever, seed)] = _trial_time(
            studies[(lever, seed)]
        )
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    lines = [
        "# The lever study: what each change to the trial does to the front (test set, paired "
        "over seeds)",
        "",
        f"aero2-mobo-rl {version('aero2-mobo-rl')}, built-in twin, test-v1 (16 episodes), "
        f"trials finished by {max(finished.values(), default='?')}. "
        f"Seeds of the reference grid: {', '.join(map(str, seeds)) or 'none'}; each lever is "
        "paired with its reference on the seeds both ran. Made by:",
        "",
        *__doc__.split("\n")[3:8],
        "",
        "| lever | what |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in LEVERS.items()),
        "",
        "HV under one normalization shared by every front of the table (ideal "
        f"{_f(norm.ideal[0])} deg, {_f(norm.ideal[1])} W; nadir {_f(norm.nadir[0])} deg, "
        f"{_f(norm.nadir[1])} W; reference at nadir + 10 %). 'PID adds' is how much adding "
        "the tuned PID front (pid-ff) raises the lever's HV: at most "
        f"{DOMINATES_TOLERANCE} means the front weakly dominates the PID. Env steps count "
        "training and every evaluation rollout (validation and test); trial time is the "
        "study's trials' wall times summed (one process each, on a shared machine).",
        "",
        "| lever | seed | error at 2 / 4 / 6 W [deg] | HV | share of the limit | PID adds "
        "| env steps | trial time [min] |",
        "|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    for (lever, seed), r in sorted(
        rows.items(), key=lambda kv: (list(LEVERS).index(kv[0][0]), kv[0][1])
    ):
        e = " / ".join(_f(v) for v in r["error_at_power_deg"].values())
        lines.append(
            f"| {lever} | {seed} | {e} | {_f(r['hv'], 4)} | {_f(r['limit_share'], 3)} | "
            f"{_f(r['pid_raises_hv'], 4)} | {r['env_steps']:,} | {_f(r['trial_minutes'], 1)} |"
        )
    for b in base.values():
        e = " / ".join(_f(error_at_power(b.points, p)) for p in POWERS)
        hv = _hv(b.points, norm)
        share = hv / _hv(limit.points, norm) if limit is not None else None
        lines.append(
            f"| {b.title} | — | {e} | {_f(hv, 4)} | {_f(share, 3)} | — | {b.env_steps:,} | — |"
        )
    lines += ["", "## Paired against the reference of the same seed (mean, 95 % t-interval)", ""]
    lines += [
        "| lever | against | ΔHV | Δ error at 4 W [deg] | seeds | env steps, % of the reference's "
        "| verdict |",
        "|---|---|---|---|---:|---:|---|",
    ]
    summary = {}
    for lever, ref in PAIRS:
        both = [s for (lv, s) in sorted(rows) if lv == lever and (ref, s) in rows]
        if not both:
            continue
        dhv = [rows[(lever, s)]["hv"] - rows[(ref, s)]["hv"] for s in both]
        de = [
            rows[(lever, s)]["error_at_power_deg"]["4"] - rows[(ref, s)]["error_at_power_deg"]["4"]
            for s in both
            if rows[(lever, s)]["error_at_power_deg"]["4"] is not None
            and rows[(ref, s)]["error_at_power_deg"]["4"] is not None
        ]
        m, lo, hi = _ci(dhv)
        me, loe, hie = _ci(de) if de else (math.nan,) * 3
        cost = float(
            np.mean([rows[(lever, s)]["env_steps"] / rows[(ref, s)]["env_steps"] for s in both])
        )
        key = lever if ref == "grid" else f"{lever}-vs-{ref}"
        summary[key] = {
            "d_hv": [m, lo, hi],
            "d_error_4w": [me, loe, hie],
            "seeds": both,
            "env_steps_share": cost,
        }
        lines.append(
            f"| {lever} | {ref} | {m:+.4f} [{_f(lo, 4)}, {_f(hi, 4)}] | "
            f"{_f(me) if math.isnan(me) else f'{me:+.2f}'} [{_f(loe)}, {_f(hie)}] | {len(both)} | "
            f"{100 * cost:.1f} % | {_verdict((m, lo, hi), (me, loe, hie), ref)}; HV lower in "
            f"{sum(d < 0 for d in dhv)} of {len(dhv)} seeds |"
        )
    lines.append("")
    (out / "levers.json").write_text(
        json.dumps(
            {
                "normalization": norm.to_dict(),
                "rows": list(rows.values()),
                "paired": summary,
                "sources": {f"{k[0]}-s{k[1]}": str(v) for k, v in studies.items()},
            },
            indent=2,
        )
        + "\n"
    )
    page = out.with_suffix(".md")
    page.write_text("\n".join(lines))
    print(f"page: {page}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
