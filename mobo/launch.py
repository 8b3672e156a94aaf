"""Command-line glue for executors and the repeated study (used by :mod:`mobo.cli`).

* :func:`add_executor_args` / :func:`executor_from_args`: ``--executor local|ray``,
  ``--address``, ``--num-cpus`` for any command that runs sweeps.
* :func:`add_commands` and :data:`COMMANDS`: the ``repeat`` and ``dense`` subcommands::

    python -m mobo repeat --root runs/repeat --repeats 5 [--executor ray --address auto]
    python -m mobo repeat --replay runs/dense/replay_table.json --repeats 20 --root runs/repeat-replay
    python -m mobo repeat --strategies grid,mobo,extremes,ols,mobo-extremes --repeats 30 --replay TABLE
    python -m mobo dense --alphas 21 --seeds 3 --study runs/dense [--executor ray --address auto]

Only argparse is imported here; everything else when a command runs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["COMMANDS", "add_commands", "add_executor_args", "executor_from_args", "executor_label"]


def add_executor_args(p: argparse.ArgumentParser) -> None:
    """``--executor``, ``--address``, ``--num-cpus``, ``--max-retries``."""
    g = p.add_argument_group("where trials run")
    g.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="local process pool (default) or a Ray cluster (pip install '.[ray]')",
    )
    g.add_argument(
        "--address",
        default="auto",
        help="Ray cluster address: 'auto' (started with 'ray start'), 'host:6379', 'ray://host:10001', "
        "or 'local' to start a private Ray instance on this machine",
    )
    g.add_argument(
        "--num-cpus",
        type=float,
        default=1.0,
        help="CPUs one trial reserves on the cluster (default 1)",
    )
    g.add_argument(
        "--max-retries",
        type=int,
        default=3,
        help="Ray's re-runs of a trial whose worker died (default 3), before the sweep's own",
    )


def executor_from_args(args: argparse.Namespace, config: Any) -> Any:
    """The executor the options ask for, or ``None`` for the sweep's default local pool."""
    if getattr(args, "executor", "local") != "ray":
        return None
    from .ray_executor import RayExecutor

    address = None if args.address == "local" else args.address
    ex = RayExecutor(
        address=address,
        workers=config.workers,
        num_cpus=args.num_cpus,
        max_retries=args.max_retries,
    )
    ex.connect()  # fail before any study folder is written
    return ex


def executor_label(args: argparse.Namespace) -> str:
    """Where trials run, in words (for reports)."""
    if getattr(args, "executor", "local") != "ray":
        return "the local process pool"
    return f"a Ray cluster (address {args.address}, {args.num_cpus:g} CPU per trial)"


def _config(args: argparse.Namespace, **overrides: Any) -> Any:
    from .config import StudyConfig

    overrides = {
        "workers": args.workers,
        "budget": getattr(args, "budget", None),
        "seed": args.seed,
        **overrides,
    }
    if args.config:
        return StudyConfig.from_toml(args.config, **overrides)
    return StudyConfig.from_dict(
        {k: v for k, v in overrides.items() if v is not None}, source="command line"
    )


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="study config TOML (default: the paper's settings)")
    p.add_argument("--workers", type=int, help="trials at once per sweep (overrides the config)")
    p.add_argument("--seed", type=int, help="first seed (overrides the config)")
    p.add_argument(
        "--fresh", action="store_true", help="start every sweep over (old folders are moved aside)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def add_commands(sub: Any) -> None:
    """Register ``repeat`` and ``dense`` on the CLI's subparsers."""
    r = sub.add_parser(
        "repeat",
        help="R paired sweeps of each strategy (seeds seed..seed+R-1): metrics with intervals, "
        "paired comparison with the grid",
    )
    r.add_argument(
        "--strategies",
        default="grid,mobo",
        help="comma-separated strategy names (default grid,mobo; the grid is the paired baseline)",
    )
    r.add_argument(
        "--early",
        type=int,
        default=6,
        help="the earlier checkpoint [trials] reported beside the full budget (default 6)",
    )
    r.add_argument("--repeats", "-R", type=int, default=5, help="sweeps per strategy (default 5)")
    r.add_argument(
        "--root",
        help="folder of the sweeps and the report (default runs/repeat or runs/repeat-replay)",
    )
    r.add_argument(
        "--replay",
        metavar="TABLE",
        help="replay trials from a dense table (see 'dense') instead of training",
    )
    r.add_argument("--budget", type=int, help="trials per sweep (overrides the config)")
    _common(r)
    add_executor_args(r)
    d = sub.add_parser(
        "dense", help="train the dense replay table: ALPHAS grid values x SEEDS seeds (real trials)"
    )
    d.add_argument("--alphas", type=int, default=21, help="grid values in [0, 1] (default 21)")
    d.add_argument("--seeds", type=int, default=3, help="training seeds 0..SEEDS-1 (default 3)")
    d.add_argument(
        "--study",
        default="runs/dense",
        help="root folder (default runs/dense); table: <study>/replay_table.json",
    )
    _common(d)
    add_executor_args(d)


@contextmanager
def _connected(args: argparse.Namespace | None, config: Any) -> Iterator[None]:
    """Hold one Ray connection over several sweeps (each sweep's executor then reuses it)."""
    keeper = executor_from_args(args, config) if args is not None else None
    try:
        yield
    finally:
        if keeper is not None:
            keeper.shutdown()


def _repeat(args: argparse.Namespace) -> int:
    from .repeat import run_repeat

    table = None
    if args.replay:
        from .replay import ReplayTable

        table = ReplayTable.load(args.replay)
    root = args.root or ("runs/repeat-replay" if table is not None else "runs/repeat")
    config = _config(args)
    with _connected(args if table is None else None, config):
        res = run_repeat(
            root,
            config,
            args.repeats,
            strategies=[s.strip() for s in args.strategies.split(",") if s.strip()],
            early=args.early,
            replay=table,
            executor_factory=lambda c: executor_from_args(args, c),
            executor_label=executor_label(args),
            fresh=args.fresh,
            out=None if args.quiet else sys.stderr,
        )
    print(res.report.read_text())
    print(f"report: {res.report}\nCSV: {res.runs_csv}, {res.summary_csv}, {res.paired_csv}")
    return 0


def _dense(args: argparse.Namespace) -> int:
    from .replay import TABLE_FILE, build_dense

    config = _config(args)
    with _connected(args, config):
        table = build_dense(
            args.study,
            config,
            args.alphas,
            args.seeds,
            executor_factory=lambda c: executor_from_args(args, c),
            fresh=args.fresh,
            out=None if args.quiet else sys.stderr,
        )
    print(
        f"{args.study}/{TABLE_FILE}: {len(table.rows)} records at {len(table.alphas)} alpha values"
    )
    return 0


#: Subcommand name -> handler, merged into :func:`mobo.cli.main`'s dispatch.
COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {"repeat": _repeat, "dense": _dense}
