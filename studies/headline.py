"""The headline results: the paper's grid, the default MOBO sweep and the conditioned strategy
on the held-out test set, beside the tuned PID, the LQI, the causal NMPC and the open-loop limit.

    make sweep-grid sweep-mobo baselines
    make sweep STRATEGY=conditioned CONFIG=configs/conditioned.toml
    python studies/headline.py --studies runs/grid runs/mobo runs/conditioned \\
        --baselines runs/baselines --out docs/results/headline

Public commands only: it copies the raw fronts (every trial's request and result, every
baseline record with every point) into ``--out``, runs ``python -m mobo fronts`` on the
copies, writes ``docs/results/headline.md`` (this study's page) and the short results
tables between the ``<!-- results -->`` markers of ``README.md`` and the
``<!-- headline -->`` markers of ``docs/results/README.md``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = (
    "make sweep-grid sweep-mobo baselines",
    "make sweep STRATEGY=conditioned CONFIG=configs/conditioned.toml",
    "python studies/headline.py --studies runs/grid runs/mobo runs/conditioned "
    "--baselines runs/baselines --out docs/results/headline",
)
POWERS = ("2", "4", "6")


def copy_study(src: Path, dst: Path) -> Path:
    """A study's records (study.json, each trial's request.json and result.json)."""
    if dst.exists():
        shutil.rmtree(dst)
    dst.mkdir(parents=True)
    for f in src.iterdir():
        if f.is_file() and f.suffix in (".json", ".toml"):
            shutil.copy2(f, dst / f.name)
    for t in sorted((src / "trials").iterdir()):
        if (t / "result.json").is_file():
            (dst / "trials" / t.name).mkdir(parents=True)
            for name in ("request.json", "result.json"):
                shutil.copy2(t / name, dst / "trials" / t.name / name)
    return dst


def _row(f: dict) -> str:
    errs = " | ".join(
        "—" if (v := f["error_at_power_deg"].get(p)) is None else f"{v:.2f}" for p in POWERS
    )
    share = (f.get("limit_share") or {}).get("union")
    share_s = "—" if share is None else f"{share:.3f}"
    adds = (f.get("classical_raises_hv") or {}).get("pid-ff", {}).get("union")
    adds_s = "—" if adds is None else f"{adds:.3f}"
    return f"| {f['title']} | {errs} | {share_s} | {adds_s} | {f['env_steps']:,} |"


#: Table rows: RL fronts first, then the classical ones, the NMPC, the limit.
KIND_ORDER = ("rl", "pid", "lqr", "mpc", "open_loop")
#: What each study of the headline is, in the tables.
STUDY_TITLES = {
    "grid": "grid: 11 PPO trials over alpha (the paper's baseline)",
    "mobo": "MOBO: 5 Sobol + 6 qLogNEHVI trials (the default strategy)",
    "conditioned": "conditioned: one alpha-conditioned PPO + 4 fine-tunings",
}


def ordered(summary: dict) -> list[dict]:
    rows = [dict(f) for f in summary["fronts"]]
    for f in rows:
        if f["kind"] == "rl":
            f["title"] = STUDY_TITLES.get(f["name"], f["title"])
    return sorted(rows, key=lambda f: KIND_ORDER.index(f["kind"]))


def table(summary: dict) -> list[str]:
    head = " | ".join(f"error at {p} W [deg]" for p in POWERS)
    lines = [
        f"| front (test-v1, 16 episodes) | {head} | HV share of the limit | the PID adds "
        "| env steps |",
        "|---|" + "---:|" * (len(POWERS) + 3),
    ]
    return lines + [_row(f) for f in ordered(summary)]


def verdict(summary: dict) -> str:
    """One sentence: the best front of each kind at 4 W."""
    best: dict[str, tuple[float, str]] = {}
    for f in ordered(summary):
        e = f["error_at_power_deg"].get("4")
        if e is not None and (f["kind"] not in best or e < best[f["kind"]][0]):
            best[f["kind"]] = (e, f["name"])
    names = {
        "rl": "the best RL front",
        "pid": "the best tuned PID",
        "lqr": "the LQI",
        "mpc": "the causal NMPC",
        "open_loop": "the open-loop limit",
    }
    parts = [f"{names[k]} ({best[k][1]}) {best[k][0]:.2f} deg" for k in KIND_ORDER if k in best]
    return "At 4 W mean power: " + ", ".join(parts) + "."


def replace_block(path: Path, tag: str, body: list[str]) -> None:
    """Replace what lies between ``<!-- tag -->`` (or ``<!-- tag: ... -->``) and
    ``<!-- /tag -->`` in ``path`` (the end marker is added after the first if missing)."""
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    start = next(
        (i for i, ln in enumerate(lines) if ln.startswith(f"<!-- {tag}") and "/" not in ln[4:6]),
        None,
    )
    if start is None:
        raise SystemExit(f"{path}: no <!-- {tag} --> marker")
    end = next((i for i in range(start + 1, len(lines)) if lines[i] == f"<!-- /{tag} -->"), None)
    tail = lines[end + 1 :] if end is not None else lines[start + 1 :]
    marker = f"<!-- {tag}: written by studies/headline.py -->"
    path.write_text("\n".join([*lines[:start], marker, *body, f"<!-- /{tag} -->", *tail]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--studies", nargs="+", required=True, help="study folders")
    ap.add_argument("--baselines", required=True, help="folder of baseline front records")
    ap.add_argument("--out", default="docs/results/headline")
    ap.add_argument("--page", default="docs/results/headline.md")
    a = ap.parse_args(argv)
    out = Path(a.out)
    sources = [copy_study(Path(s), out / "records" / Path(s).name) for s in a.studies]
    bdir = out / "baselines"
    if bdir.exists():
        shutil.rmtree(bdir)
    bdir.mkdir(parents=True)
    for f in sorted(Path(a.baselines).glob("*.json")):
        shutil.copy2(f, bdir / f.name)
        sources.append(bdir / f.name)
    cmd = [sys.executable, "-m", "mobo", "fronts", *map(str, sources), "--out", str(out)]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    summary = json.loads((out / "fronts.json").read_text())
    fronts_md = (out / "fronts.md").read_text().split("\n", 2)[2]
    rel = out.relative_to(Path(a.page).parent)
    fronts_md = fronts_md.replace("](fronts.png)", f"]({rel}/fronts.png)")
    made = summary_date(out)
    page = [
        "# Headline results: every front on the held-out test set, beside classical control "
        "and the limit",
        "",
        f"aero2-mobo-rl {version('aero2-mobo-rl')}, {made}, built-in twin (C FMU), "
        "scored on test-v1 (16 episodes of 80 s that nothing trains or selects on). Made by:",
        "",
        *("    " + ln.strip() for ln in COMMANDS),
        "",
        "The raw fronts are committed: every trial's request and result under "
        f"[{rel}/records/]({rel}/records/), every baseline point under "
        f"[{rel}/baselines/]({rel}/baselines/), the summary in "
        f"[{rel}/fronts.json]({rel}/fronts.json).",
        "",
        *fronts_md.rstrip().split("\n"),
        "",
    ]
    Path(a.page).write_text("\n".join(page))
    short = [
        "",
        *table(summary),
        "",
        verdict(summary),
        "",
        "HV share: each front's hypervolume as a share of the open-loop limit's, under the "
        "normalization of every front of the table; the PID adds: how much adding the tuned "
        "PID front raises the RL front's (0 when it weakly dominates the PID). "
        f"Measured {made}; the page with every normalization and verdict: "
        "[docs/results/headline.md](docs/results/headline.md).",
        "",
    ]
    replace_block(ROOT / "README.md", "results", short)
    idx = [ln.replace("(docs/results/headline.md)", "(headline.md)") for ln in short]
    replace_block(ROOT / "docs" / "results" / "README.md", "headline", idx)
    print(f"page: {a.page}")
    return 0


def summary_date(out: Path) -> str:
    text = (out / "fronts.md").read_text()
    made = text.split("Made ", 1)[1].split(" ", 1)[0] if "Made " in text else ""
    return made[:10]


if __name__ == "__main__":
    raise SystemExit(main())
