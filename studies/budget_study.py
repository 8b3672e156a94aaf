"""Training-budget study: validation learning curves of PPO configs over alpha.

Each (config, alpha, seed) is one real trial (``python -m rl train``) with
``eval_every`` set, so ``validation_curve.csv`` holds the validation
objectives every N steps. Because PPO's learning rate is constant, the policy
after ``B`` steps of a longer run is the policy a ``B``-step run returns.

    # run (bounded, niced, in the background if you like)
    python studies/budget_study.py run --config authors --steps 150000 --eval-every 10000
    python studies/budget_study.py run --config default --steps 100000 --eval-every 5000
    # table: the smallest budget of each config within 5 % of the reference
    python studies/budget_study.py report --reference authors
    # against the 500k-step reference, its value = the mean of its last 5 evaluations
    python studies/budget_study.py report --reference authors500k_fu --ref-last 5 --tag 500k

Configs: ``authors`` (SB3 PPO defaults), ``default`` (``rl.TrainConfig()``),
plus ``--set key=value`` overrides under a ``--name``.

Criterion ("within 5 %"): for every alpha and both objectives,
``f(B) <= f_ref + tol`` with ``tol = 0.05 * max(f_ref, 0.1 * span)`` and
``span`` the objective's range over the reference front (max - min over
alphas): 5 % relative, except near zero (power at alpha = 1), where the
floor of 0.5 % of the front's range applies. Being better than the
reference is never penalized. Configs are compared only on the alphas both
ran; the hypervolume of the points (the sweep's reference point) is listed too.

"Front within 5 %" (plant.md: faster settings are welcome when the *front*
they produce is as good): every reference point is matched within ``tol`` in
both objectives by the candidate's point at *some* alpha (alpha is only a
knob; the sweep searches it).
A budget "holds" when the criterion is met there and at every later
evaluation of the run (a plateau, not a lucky point).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from records import TrialRequest, read_result, write_request  # noqa: E402
from rl.config import TrainConfig  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
OBJ = ("tracking_error_deg", "power_w")


def _config(name: str, sets: list[str]) -> TrainConfig:
    base = TrainConfig.authors() if name.startswith("authors") else TrainConfig()
    changes = {}
    for s in sets:
        k, _, v = s.partition("=")
        changes[k] = json.loads(v)
    return base.replace(**changes) if changes else base


def _run_one(
    study: Path, name: str, cfg: TrainConfig, alpha: float, seed: int, limit_s: float
) -> dict:
    d = study / name / f"a{alpha:g}-s{seed}"
    train = {**cfg.to_dict(), "progress": "log", "max_train_seconds": limit_s}
    write_request(
        d,
        TrialRequest(
            trial_id=f"{name}-a{alpha:g}-s{seed}".replace("/", "_")[:64],
            alpha=alpha,
            seed=seed,
            train=train,
            study="budget_study",
        ),
    )
    t0 = time.perf_counter()
    with open(d / "trial.log", "w") as log:
        rc = subprocess.call(
            ["nice", "-n", "10", sys.executable, "-m", "rl", "train", str(d), "--force"],
            cwd=ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    r = read_result(d)
    out = {
        "config": name,
        "alpha": alpha,
        "seed": seed,
        "status": r.status,
        "rc": rc,
        "wall_s": round(time.perf_counter() - t0, 1),
        "train_s": r.train_seconds,
        "steps": r.training_steps,
        **(r.objectives.model_dump() if r.objectives else {}),
    }
    print(json.dumps(out), flush=True)
    return out


def cmd_run(a: argparse.Namespace) -> None:
    cfg = _config(a.config, a.set).replace(total_timesteps=a.steps, eval_every=a.eval_every)
    name = a.name or a.config
    study = Path(a.out)
    (study / name).mkdir(parents=True, exist_ok=True)
    (study / name / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
    jobs = [(al, s) for s in a.seeds for al in a.alphas]
    with ThreadPoolExecutor(a.jobs) as ex:
        list(ex.map(lambda j: _run_one(study, name, cfg, j[0], j[1], a.limit), jobs))


def _curve(path: Path) -> dict[int, tuple[float, float]]:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {int(r["timesteps"]): (float(r[OBJ[0]]), float(r[OBJ[1]])) for r in rows}


def _load(study: Path) -> dict[str, dict[float, dict[int, dict[int, tuple[float, float]]]]]:
    """config -> alpha -> seed -> curve."""
    data: dict = {}
    for cdir in sorted(p for p in study.iterdir() if p.is_dir()):
        for tdir in sorted(cdir.glob("a*-s*")):
            if not (tdir / "result.json").exists() or read_result(tdir).status != "completed":
                continue
            alpha_s, seed_s = tdir.name[1:].split("-s")
            data.setdefault(cdir.name, {}).setdefault(float(alpha_s), {})[int(seed_s)] = _curve(
                tdir / "validation_curve.csv"
            )
    return data


def _mean_curve(seeds: dict[int, dict[int, tuple[float, float]]]) -> dict[int, tuple[float, float]]:
    steps = sorted(set.intersection(*(set(c) for c in seeds.values())))
    return {
        b: tuple(sum(c[b][j] for c in seeds.values()) / len(seeds) for j in range(2)) for b in steps
    }


def _hv2d(points: list[tuple[float, float]], ref: tuple[float, float]) -> float:
    """Hypervolume (both minimized) of 2-D points w.r.t. ``ref``."""
    pts = sorted(p for p in points if p[0] < ref[0] and p[1] < ref[1])
    hv, best_y = 0.0, ref[1]
    for x, y in pts:
        if y < best_y:
            hv += (ref[0] - x) * (best_y - y)
            best_y = y
    return hv


def _hv_reference() -> tuple[float, float]:
    """The sweep's fixed reference point (mobo.reference), so HV figures compare with the studies'."""
    try:
        from mobo.reference import derive_reference_point

        r = derive_reference_point()
        return float(r["tracking_error_deg"]), float(r["power_w"])
    except Exception:  # noqa: BLE001 - fall back to plant.md's values
        return 22.0, 105.6


def cmd_report(a: argparse.Namespace) -> None:
    study = Path(a.out)
    data = _load(study)
    if a.reference not in data:
        sys.exit(f"no completed runs of the reference config '{a.reference}' in {study}")
    ref_curves = {al: _mean_curve(s) for al, s in data[a.reference].items()}
    # the reference value: the mean over the last --ref-last evaluations (1 = the final one). One
    # evaluation is one policy snapshot; on a plateau snapshots scatter by ~10 % (docs/results/budget-study.md)
    ref = {}
    for al, c in ref_curves.items():
        last = sorted(c)[-a.ref_last :]
        ref[al] = tuple(sum(c[b][j] for b in last) / len(last) for j in range(2))
    span = [max(v[j] for v in ref.values()) - min(v[j] for v in ref.values()) for j in range(2)]
    tol = {al: [a.tol * max(ref[al][j], 0.1 * span[j]) for j in range(2)] for al in ref}
    report: dict = {
        "reference": a.reference,
        "reference_last_evaluations": a.ref_last,
        "reference_steps": {str(al): max(c) for al, c in ref_curves.items()},
        "reference_objectives": {str(al): ref[al] for al in ref},
        "tolerance": a.tol,
        "configs": {},
    }
    hv_ref = _hv_reference()
    hv_of_ref = _hv2d(list(ref.values()), hv_ref)
    report["hv_reference_point"] = hv_ref
    report["hv_of_reference"] = hv_of_ref
    which = "final evaluation" if a.ref_last == 1 else f"mean of the last {a.ref_last} evaluations"
    lines = [
        f"Reference: `{a.reference}`, {which} at each alpha (mean over seeds); tolerance {a.tol:.0%} of the reference "
        f"value, at least {a.tol:.0%} of a tenth of the front's span ({span[0]:.3g} deg, {span[1]:.3g} W). "
        f"HV: hypervolume of the 5 points w.r.t. r = ({hv_ref[0]:.3g} deg, {hv_ref[1]:.3g} W); "
        f"reference HV {hv_of_ref:.2f}.",
        "",
    ]
    for name, by_alpha in data.items():
        alphas = sorted(al for al in by_alpha if al in ref)
        curves = {al: _mean_curve(by_alpha[al]) for al in alphas}
        steps = sorted(set.intersection(*(set(c) for c in curves.values()))) if curves else []
        ok = {
            b: all(curves[al][b][j] <= ref[al][j] + tol[al][j] for al in alphas for j in range(2))
            for b in steps
        }
        # front criterion: every reference point is matched (within tol) by some point of this front
        front_ok = {
            b: all(
                any(
                    all(curves[c][b][j] <= ref[al][j] + tol[al][j] for j in range(2))
                    for c in alphas
                )
                for al in alphas
            )
            for b in steps
        }
        first = next((b for b in steps if ok[b]), None)
        holds = next((b for i, b in enumerate(steps) if all(ok[x] for x in steps[i:])), None)
        front_first = next((b for b in steps if front_ok[b]), None)
        seeds = sorted({s for al in alphas for s in by_alpha[al]})
        report["configs"][name] = {
            "alphas": alphas,
            "seeds": seeds,
            "first_within": first,
            "holds_from": holds,
            "front_first_within": front_first,
            "curves": {str(al): {str(b): curves[al][b] for b in steps} for al in alphas},
        }
        hv = {b: _hv2d([curves[al][b] for al in alphas], hv_ref) for b in steps}
        hv_r = _hv2d([ref[al] for al in alphas], hv_ref)
        report["configs"][name]["hv"] = {str(b): hv[b] for b in steps}
        report["configs"][name]["hv_of_reference_same_alphas"] = hv_r
        lines += [
            f"### `{name}` (alphas {alphas}, seeds {seeds})",
            "",
            f"Per alpha within: first at {first}, holds from {holds}. Front within: first at {front_first}. "
            f"Reference HV on these alphas: {hv_r:.1f}.",
            "",
            "| steps | "
            + " | ".join(f"a={al:g} err deg / P W" for al in alphas)
            + " | HV | per alpha | front |",
            "|---|" + "---|" * len(alphas) + "---|---|---|",
        ]
        for b in steps:
            cells = [f"{curves[al][b][0]:.2f} / {curves[al][b][1]:.2f}" for al in alphas]
            lines.append(
                f"| {b} | " + " | ".join(cells) + f" | {hv[b]:.1f} | {'yes' if ok[b] else 'no'} | "
                f"{'yes' if front_ok[b] else 'no'} |"
            )
        lines.append("")
    RESULTS.mkdir(parents=True, exist_ok=True)
    stem = "budget_study" + (f"_{a.tag}" if a.tag else "")
    (RESULTS / f"{stem}.json").write_text(json.dumps(report, indent=2) + "\n")
    (RESULTS / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--config", default="default", help="authors | default (base of --set)")
    r.add_argument("--name", default=None, help="folder name of this variant (default: --config)")
    r.add_argument("--set", action="append", default=[], help="TrainConfig override key=json-value")
    r.add_argument(
        "--alphas", type=lambda s: [float(x) for x in s.split(",")], default=[0, 0.25, 0.5, 0.75, 1]
    )
    r.add_argument("--seeds", type=lambda s: [int(x) for x in s.split(",")], default=[0])
    r.add_argument("--steps", type=int, required=True)
    r.add_argument("--eval-every", type=int, required=True)
    r.add_argument("--jobs", type=int, default=1)
    r.add_argument("--limit", type=float, default=1800.0, help="wall-time bound per trial [s]")
    r.add_argument("--out", default=str(ROOT / "runs" / "budget_study"))
    q = sub.add_parser("report")
    q.add_argument("--reference", default="authors")
    q.add_argument("--tol", type=float, default=0.05)
    q.add_argument(
        "--ref-last",
        type=int,
        default=1,
        help="reference value = mean of the reference's last N evaluations (1 = the final one)",
    )
    q.add_argument("--tag", default="", help="write benchmarks/results/budget_study_TAG.{md,json}")
    q.add_argument("--out", default=str(ROOT / "runs" / "budget_study"))
    a = p.parse_args()
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    {"run": cmd_run, "report": cmd_report}[a.cmd](a)


if __name__ == "__main__":
    main()
