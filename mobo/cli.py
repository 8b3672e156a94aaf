"""``python -m mobo``: run sweeps and build reports.

    python -m mobo sweep --strategy grid|mobo --study runs/grid [--config study.toml] [--workers N] [--fresh]
    python -m mobo compare runs/grid runs/mobo --out runs/report
    python -m mobo status runs/mobo

Exit codes: 0 done, 1 error (message on stderr; also a sweep whose trials all failed), 2 usage,
128 + signal when interrupted.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .launch import COMMANDS, add_commands, add_executor_args, executor_from_args

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m mobo", description="Grid and MOBO sweeps over the reward weight alpha."
    )
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("sweep", help="run or resume a sweep (a study folder)")
    s.add_argument("--study", required=True, help="study folder, e.g. runs/mobo")
    s.add_argument("--strategy", choices=("grid", "mobo"), help="overrides the config's strategy")
    s.add_argument("--config", help="study config TOML (default: the paper's settings)")
    s.add_argument("--workers", type=int, help="trials at once (overrides the config)")
    s.add_argument("--budget", type=int, help="number of trials (overrides the config)")
    s.add_argument("--seed", type=int, help="seed (overrides the config)")
    s.add_argument(
        "--fresh", action="store_true", help="move an existing study aside and start over"
    )
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    add_executor_args(s)
    c = sub.add_parser("compare", help="report comparing a grid study and a MOBO study")
    c.add_argument("grid", help="grid study folder")
    c.add_argument("mobo", help="MOBO study folder")
    c.add_argument("--out", default="runs/report", help="report folder (default runs/report)")
    st = sub.add_parser("status", help="print a study's trials and metrics")
    st.add_argument("study")
    add_commands(sub)
    return p


def _sweep(args: argparse.Namespace) -> int:
    from .config import StudyConfig
    from .sweep import run_sweep

    overrides = {
        "strategy": args.strategy,
        "workers": args.workers,
        "budget": args.budget,
        "seed": args.seed,
    }
    if args.config:
        config = StudyConfig.from_toml(args.config, **overrides)
    else:
        config = StudyConfig.from_dict(
            {k: v for k, v in overrides.items() if v is not None}, source="command line"
        )
    executor = executor_from_args(args, config)
    summary = run_sweep(
        args.study,
        config,
        fresh=args.fresh,
        executor=executor,
        out=None if args.quiet else sys.stderr,
    )
    if summary.all_failed:
        print(
            f"mobo: error: all {summary.failed} trials of {summary.study} failed "
            f"(first: {summary.first_failure})",
            file=sys.stderr,
        )
        return 1
    return 0


def _compare(args: argparse.Namespace) -> int:
    from .report import compare

    md = compare(args.grid, args.mobo, args.out)
    print(md)
    return 0


def _status(args: argparse.Namespace) -> int:
    from .report import status_text

    print(status_text(args.study))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from .errors import MoboError, SweepInterrupted

    try:
        return {"sweep": _sweep, "compare": _compare, "status": _status, **COMMANDS}[args.command](
            args
        )
    except SweepInterrupted as exc:
        print(f"mobo: {exc}", file=sys.stderr)
        return 128 + exc.signum
    except (MoboError, ValueError, OSError) as exc:
        print(f"mobo: error: {exc}", file=sys.stderr)
        return 1
