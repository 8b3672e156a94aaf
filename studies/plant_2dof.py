"""The 2-DoF plant study: the grid, MOBO and the conditioned strategy over the weight simplex
on the pitch-yaw twin, beside the LQI front, on the held-out test set test-2dof-v1.

    python -m mobo sweep --config studies/plant_2dof/grid.toml --study runs/plant-2dof/grid
    python -m mobo sweep --config studies/plant_2dof/mobo.toml --study runs/plant-2dof/mobo
    python -m mobo sweep --config studies/plant_2dof/conditioned.toml \\
        --study runs/plant-2dof/conditioned
    python -m baselines build --plant aero2-2dof --out runs/baselines
    python studies/plant_2dof.py --studies runs/plant-2dof/grid runs/plant-2dof/mobo \\
        runs/plant-2dof/conditioned --baselines runs/baselines/lqi-2dof.json \\
        --out docs/results/plant-2dof

It copies the records it reads (every trial's request and result, the LQI record) into
``<out>/records`` and ``<out>/baselines``, reads the copies through
:func:`mobo.fronts_report.load_plant_front` (each front's test-set points in pitch error,
yaw error and power, and its env steps with every evaluation rollout) and writes
``<out>.md`` (the page), ``<out>/plant_2dof.json`` and ``<out>/fronts.png``. Every
hypervolume is under one normalization: ideal and nadir of the non-dominated points of every
front of the table, the reference point at nadir + 10 % of the range.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
from headline import copy_study  # studies/headline.py, beside this script

from mobo.fronts_report import (
    DOMINATES_TOLERANCE,
    Front,
    add_raises_hv,
    load_plant_front,
)
from mobo.metrics import Normalization, hypervolume, pareto_front
from mobo.study import Study
from records import read_baseline

COMMANDS = (
    "python -m mobo sweep --config studies/plant_2dof/grid.toml --study runs/plant-2dof/grid",
    "python -m mobo sweep --config studies/plant_2dof/mobo.toml --study runs/plant-2dof/mobo",
    "python -m mobo sweep --config studies/plant_2dof/conditioned.toml "
    "--study runs/plant-2dof/conditioned",
    "python -m baselines build --plant aero2-2dof --out runs/baselines",
    "python studies/plant_2dof.py --studies runs/plant-2dof/grid runs/plant-2dof/mobo "
    "runs/plant-2dof/conditioned --baselines runs/baselines/lqi-2dof.json "
    "--out docs/results/plant-2dof",
)
#: The power budgets [W] at which each front's operating point is read off.
POWERS_W = (1.0, 2.0)
#: What each front of the table is.
TITLES = {
    "grid": "grid: 10 PPO trials on the weight-simplex lattice",
    "mobo": "MOBO: 5 Sobol + 5 qLogNEHVI trials",
    "conditioned": "conditioned: one simplex-conditioned PPO, its 66-point front",
    "lqi-2dof": "LQI over yaw emphasis and effort (the classical front)",
}


def best_under_power(points: np.ndarray, power_w: float) -> np.ndarray | None:
    """The operating point of a front at a power budget: among the points ``(pitch error, yaw
    error, power)`` that draw at most ``power_w``, the one with the least pitch + yaw error
    (ties: the first); ``None`` when every point draws more."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    under = p[p[:, 2] <= power_w]
    if not len(under):
        return None
    return under[int(np.argmin(under[:, 0] + under[:, 1]))]


def normalized_hv(points: np.ndarray, norm: Normalization) -> float:
    """The hypervolume of ``points`` scaled by ``norm``, against its reference (1.1 in each)."""
    return hypervolume(norm.scale(points), norm.reference) if len(points) else 0.0


def wall_seconds(source: Path) -> float:
    """A front's wall time: the sum of its trials' ``wall_seconds``, or a baseline record's
    ``seconds``."""
    if source.is_dir():
        recs = Study.load(source).records("test")
        return float(sum(r.result.wall_seconds or 0.0 for r in recs if r.result is not None))
    return float(read_baseline(source).seconds)


def zero_action_errors() -> tuple[float, float]:
    """The zero action's mean pitch and yaw errors on test-2dof-v1 (the beam left level and
    unturned), scored through the env as the LQI is."""
    from twin.env_2dof import PitchYawEnvConfig
    from twin.scoring_2dof import score_controller_2dof

    s = score_controller_2dof(lambda *_: (0.0, 0.0), PitchYawEnvConfig())
    return float(s.pitch_error_deg), float(s.yaw_error_deg)


def normalizations(fronts: list[Front], zero: tuple[float, float]) -> dict[str, Normalization]:
    """``useful``: ideal and nadir of the non-dominated points of every front of the table
    whose errors are both below the zero action's; ``all``: the same over every point (the
    reference point of each at nadir + 10 % of the range)."""
    every = np.vstack([f.points for f in fronts if len(f.points)])
    keep = every[(every[:, 0] < zero[0]) & (every[:, 1] < zero[1])]
    return {
        "useful": Normalization.from_front(
            keep,
            "useful",
            f"ideal and nadir of the non-dominated points of every front with pitch error < "
            f"{zero[0]:.2f} deg and yaw error < {zero[1]:.2f} deg (the zero action's)",
        ),
        "all": Normalization.from_front(
            every, "all", "ideal and nadir of the non-dominated points of every front"
        ),
    }


def summary(fronts: list[Front], classical: str, zero: tuple[float, float]) -> dict:
    """Per front: its HV under each normalization (:func:`normalizations`), what adding the
    classical front raises it by (and the reverse), its operating points, its cost."""
    norms = normalizations(fronts, zero)
    base = next(f for f in fronts if f.name == classical)
    rows = []
    for f in fronts:
        row = {
            "name": f.name,
            "title": TITLES.get(f.name, f.title),
            "kind": f.kind,
            "points": len(f.points),
            "front_points": len(pareto_front(f.points)),
            "hv": {k: normalized_hv(f.points, n) for k, n in norms.items()},
            "env_steps": f.env_steps,
            "eval_steps": f.eval_steps,
            "wall_seconds": wall_seconds(Path(f.source)),
            "at_power": {},
        }
        for pw in POWERS_W:
            pt = best_under_power(f.points, pw)
            row["at_power"][f"{pw:g}"] = None if pt is None else [float(v) for v in pt]
        if f.kind == "rl":
            row["classical_adds"] = {
                k: add_raises_hv(f.points, base.points, n) for k, n in norms.items()
            }
            row["adds_to_classical"] = {
                k: add_raises_hv(base.points, f.points, n) for k, n in norms.items()
            }
        rows.append(row)
    return {
        "objectives": list(fronts[0].objectives),
        "reference_set": fronts[0].reference_set,
        "classical": classical,
        "zero_action_errors_deg": list(zero),
        "worse_than_zero": int(
            sum(np.sum((f.points[:, 0] >= zero[0]) | (f.points[:, 1] >= zero[1])) for f in fronts)
        ),
        "normalizations": {k: n.to_dict() for k, n in norms.items()},
        "dominates_tolerance": DOMINATES_TOLERANCE,
        "fronts": rows,
    }


def _f(v: float | None, nd: int = 2) -> str:
    return "—" if v is None else f"{v:.{nd}f}"


def _at(row: dict, pw: float) -> str:
    pt = row["at_power"][f"{pw:g}"]
    return "—" if pt is None else f"{pt[0]:.2f} / {pt[1]:.2f} ({pt[2]:.2f} W)"


def _pair(by_norm: dict | None) -> str:
    return "—" if by_norm is None else " / ".join(f"{v:.4f}" for v in by_norm.values())


def table(data: dict) -> list[str]:
    powers = " | ".join(f"pitch / yaw error at ≤ {pw:g} W [deg]" for pw in POWERS_W)
    keys = " / ".join(data["normalizations"])
    lines = [
        f"| front | points (non-dominated) | {powers} | HV ({keys}) | the LQI adds ({keys}) "
        f"| adds to the LQI ({keys}) | env steps (of them evaluation) | wall time [s] |",
        "|---|---:|" + "---:|" * len(POWERS_W) + "---:|---:|---:|---:|---:|",
    ]
    for r in data["fronts"]:
        at = " | ".join(_at(r, pw) for pw in POWERS_W)
        lines.append(
            f"| {r['title']} | {r['points']} ({r['front_points']}) | {at} | {_pair(r['hv'])} "
            f"| {_pair(r.get('classical_adds'))} | {_pair(r.get('adds_to_classical'))} "
            f"| {r['env_steps']:,} ({r['eval_steps']:,}) | {r['wall_seconds']:.0f} |"
        )
    return lines


def verdicts(data: dict) -> list[str]:
    """Computed sentences: the HV order under each normalization, and per RL front whether
    it weakly dominates the LQI front under each, and whether the normalization changes it."""
    rows = data["fronts"]
    tol = data["dominates_tolerance"]
    out = []
    orders = {}
    for k in data["normalizations"]:
        order = sorted(rows, key=lambda r: -r["hv"][k])
        orders[k] = [r["name"] for r in order]
        text = " > ".join(f"{r['name']} {r['hv'][k]:.4f}" for r in order)
        out.append(f"- HV under the {k} normalization: {text}.")
    first = next(iter(data["normalizations"]))
    rl = [r for r in rows if r["kind"] == "rl"]
    if rl:
        best = max(rl, key=lambda r: r["hv"][first])
        most = max(rl, key=lambda r: r["adds_to_classical"][first])
        out.append(
            f"- Under the {first} normalization the best RL front is {best['name']} (HV "
            f"{best['hv'][first]:.4f}); adding the LQI front raises its HV by "
            f"{best['classical_adds'][first]:.4f}, while the most any RL front adds to the "
            f"LQI front's is {most['adds_to_classical'][first]:.4f} ({most['name']})."
        )
    if len({tuple(o) for o in orders.values()}) > 1:
        out.append("- The normalization changes the order of the fronts.")
    else:
        out.append("- Both normalizations give the same order of the fronts.")
    for r in rows:
        if r["kind"] != "rl":
            continue
        held = {k: v <= tol for k, v in r["classical_adds"].items()}
        adds = ", ".join(f"{k} +{v:.4f}" for k, v in r["classical_adds"].items())
        if all(held.values()):
            says = f"weakly dominates the LQI front under both normalizations (adding it: {adds})"
        elif not any(held.values()):
            says = f"does not dominate the LQI front under either normalization (adding it: {adds})"
        else:
            yes = ", ".join(k for k, v in held.items() if v)
            says = (
                f"weakly dominates the LQI front (adding it raises the HV by at most {tol}) "
                f"only under the {yes} normalization (adding it: {adds})"
            )
        back = ", ".join(f"{k} +{v:.4f}" for k, v in r["adds_to_classical"].items())
        out.append(f"- **{r['name']}** {says}; added to the LQI front it raises its HV by {back}.")
    return out


def plot(fronts: list[Front], norm: dict, path: Path) -> None:
    """Pitch + yaw error against power (log-log) of every front's non-dominated points inside
    the reference box of ``norm``, each front its own colour and marker."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    ref = np.asarray(norm["reference_point"])
    style = {
        "grid": ("C0", "o"),
        "mobo": ("C1", "s"),
        "conditioned": ("C2", "^"),
        "lqi-2dof": ("C3", "D"),
    }
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, f in enumerate(fronts):
        pts = pareto_front(f.points)
        pts = pts[np.all(pts < ref, axis=1)] if len(pts) else pts
        colour, marker = style.get(f.name, (f"C{3 + k}", "D"))
        pts = pts[np.argsort(pts[:, 2])] if len(pts) else pts
        ax.plot(
            pts[:, 2] if len(pts) else [],
            pts[:, 0] + pts[:, 1] if len(pts) else [],
            marker=marker,
            color=colour,
            linestyle="none",
            label=f"{f.name} ({len(pts)} points)",
            alpha=0.8,
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("mean power [W] (test-2dof-v1)")
    ax.set_ylabel("pitch error + yaw error [deg]")
    ax.set_title("Each front's non-dominated points inside the useful reference box")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _norm_text(n: dict) -> str:
    def fmt(v: list[float]) -> str:
        return "(" + ", ".join(f"{x:.3f}" for x in v) + ")"

    return (
        f"{n['detail']}; ideal {fmt(n['ideal'])}, nadir {fmt(n['nadir'])}, reference point "
        f"{fmt(n['reference_point'])} (deg, deg, W)."
    )


def made_on(sources: list[Path]) -> str:
    """The date of the newest record read (a trial's end, the LQI record's creation)."""
    stamps = []
    for s in sources:
        if s.is_dir():
            recs = Study.load(s).records("test")
            stamps += [r.result.finished_at for r in recs if r.result and r.result.finished_at]
        else:
            stamps.append(read_baseline(s).created_at or "")
    return max(stamps)[:10]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--studies", nargs="+", required=True, help="study folders")
    ap.add_argument("--baselines", required=True, help="the 2-DoF LQI front record")
    ap.add_argument("--out", default="docs/results/plant-2dof")
    a = ap.parse_args(argv)
    out = Path(a.out)
    page = out.with_suffix(".md")
    sources = [copy_study(Path(s), out / "records" / Path(s).name) for s in a.studies]
    bdir = out / "baselines"
    if bdir.exists():
        shutil.rmtree(bdir)
    bdir.mkdir(parents=True)
    lqi = bdir / Path(a.baselines).name
    shutil.copy2(a.baselines, lqi)
    sources.append(lqi)
    fronts = [load_plant_front(s) for s in sources]
    sets = {f.reference_set for f in fronts}
    plants = {f.plant for f in fronts}
    if len(sets) != 1 or len(plants) != 1:
        raise SystemExit(f"the fronts are of plants {plants} and reference sets {sets}")
    data = summary(fronts, classical=fronts[-1].name, zero=zero_action_errors())
    data["sources"] = [str(s) for s in sources]
    (out / "plant_2dof.json").write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    plot(fronts, data["normalizations"]["useful"], out / "fronts.png")
    rel = out.relative_to(page.parent)
    (ref_set,) = sets
    lines = [
        "# The 2-DoF plant: grid, MOBO and the conditioned strategy beside the LQI front",
        "",
        "The three strategies of the study over the reward's weight simplex (pitch, yaw, "
        "energy) on the built-in pitch-yaw twin `twin/Aero2PitchYaw-v0` (C FMU), beside the "
        f"classical LQI front, every point scored on the held-out test set {ref_set} (16 "
        f"episodes of 80 s that nothing trains or selects on). aero2-mobo-rl "
        f"{version('aero2-mobo-rl')}, {made_on(sources)}. Made by:",
        "",
        *("    " + c for c in COMMANDS),
        "",
        "Each grid and MOBO trial is the default trial (PPO, 4 envs x 512 steps, 471,040 "
        "steps); the conditioned strategy is one policy trained 1,500,000 steps on weights "
        "drawn uniformly on the simplex, its selected front at the 66 points of the "
        "11-per-edge lattice ([plant-2dof.md](../plant-2dof.md#the-weight-conditioned-trial));"
        " the configs are in `studies/plant_2dof/`. The records the page is made from are "
        f"committed: every trial's request and result under [{rel}/records/]({rel}/records/),"
        f" the LQI record under [{rel}/baselines/]({rel}/baselines/), the numbers below in "
        f"[{rel}/plant_2dof.json]({rel}/plant_2dof.json).",
        "",
        f"## The fronts on {ref_set}",
        "",
        *table(data),
        "",
        *verdicts(data),
        "",
        "- **Objectives**: mean pitch error [deg], mean yaw error [deg] and mean power [W] "
        f"over the 16 episodes of {ref_set}; every point of a front counts (a grid or MOBO "
        "trial is one point, the conditioned trial's selected front 66).",
        "- **HV**: the 3-objective hypervolume (`mobo.metrics.hypervolume`, exact) of the "
        "normalized points against (1.1, 1.1, 1.1), at most 1.331, each cell under two "
        "normalizations shared by every front of the table, each with the reference point at "
        "nadir + 10 % of the range:",
        *(f"  - **{k}**: {_norm_text(n)}" for k, n in data["normalizations"].items()),
        "  - The zero action (both voltages 0) scores "
        + " and ".join(f"{v:.2f} deg" for v in data["zero_action_errors_deg"])
        + f" (pitch, yaw) at 0 W on the same set; {data['worse_than_zero']} of the "
        f"{sum(r['points'] for r in data['fronts'])} points are worse than it in an error "
        "(a policy that lets an axis spin or drift); the useful normalization leaves them out"
        + (
            ", and the all normalization's nadir is theirs in "
            + ", ".join(
                name
                for name, a, u in zip(
                    data["objectives"],
                    data["normalizations"]["all"]["nadir"],
                    data["normalizations"]["useful"]["nadir"],
                    strict=True,
                )
                if a > u
            )
            if data["normalizations"]["all"]["nadir"] != data["normalizations"]["useful"]["nadir"]
            else ""
        )
        + ".",
        "- **The LQI adds**: how much the HV of an RL front rises when the LQI front's points "
        "are added to it (0 when the RL front weakly dominates every LQI point inside the "
        "box); **adds to the LQI**: the reverse.",
        "- **Operating points**: at a power budget, the point of the front with the least "
        "pitch + yaw error among those drawing at most that mean power (its pitch / yaw error "
        "and its power); — where every point draws more.",
        "- **Env steps**: training and every evaluation rollout (each trial's "
        "`training_steps` + `evaluation_steps`: validation, the test set, the conditioned "
        "trial's checkpoint fronts); for the LQI, its selection on validation and its test "
        "scoring. **Wall time**: the sum of the trials' `wall_seconds` (each trial on one "
        "core), and the LQI record's `seconds`; the three sweeps and the LQI build ran "
        "concurrently on the 2-core machine beside other jobs (load average up to about 7), "
        "so each is longer than on an idle core.",
        "",
        f"![pitch + yaw error against power]({rel}/fronts.png)",
        "",
        "The figure projects each front's non-dominated points (in the three objectives) that "
        "lie inside the useful normalization's reference box onto (power, pitch + yaw error), "
        "both axes logarithmic.",
        "",
    ]
    page.write_text("\n".join(lines))
    print(f"page: {page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
