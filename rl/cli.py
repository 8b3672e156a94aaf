"""``python -m rl``: run one trial, or re-evaluate a trained one.

::

    python -m rl train <trial_dir> [--force] [--progress auto|bar|log|none] [--stop-grace S]
    python -m rl evaluate <trial_dir> [--fmu other.fmu] [--map other.toml] [--label NAME]
    python -m rl evaluate-front <trial_dir> [--alphas 0:1:0.01 | simplex:11] [--label NAME] [--policy FILE]
    python -m rl defaults [--authors]        # the TrainConfig defaults as JSON
    python -m rl convert <trial_dir>... [--keep]  # pickled policies -> data only (trusted folders)
    python -m rl export <trial_dir> --format onnx|fmu [--out FILE] [--policy FILE]

Heavy imports (torch, stable-baselines3, fmpy) happen only inside the
commands, so ``--help`` answers at once; ``train`` reacts to SIGTERM / SIGINT
from before its imports on (:mod:`rl.stopping`). Exit status of ``train``: 0
completed (or already completed), 1 failed, 2 bad request, 128 + signal when
interrupted; killed by SIGKILL if still running ``--stop-grace`` seconds after
the signal. ``evaluate`` and ``evaluate-front`` give one line (exit 1) for a
bad FMU or variable map and for a damaged policy file or one saved as pickle
(never unpickled; the line names ``convert``, the only command that unpickles,
:mod:`rl.convert`); two ``evaluate`` runs on one trial at once both keep their
entries. Every command exits 141, quietly, when stdout is closed early (e.g.
``| head -1``).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence
from typing import Any

from twin.cli_exit import quiet_broken_pipe

from .stopping import DEFAULT_GRACE_S

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m rl", description="Train and evaluate one PPO trial."
    )
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser(
        "train", help="train the trial in TRIAL_DIR (reads request.json, writes result.json)"
    )
    t.add_argument("trial_dir")
    t.add_argument(
        "--force", action="store_true", help="re-run even if the trial already completed"
    )
    t.add_argument(
        "--progress",
        choices=("auto", "bar", "log", "none"),
        default=None,
        help="how progress is shown; replaces the request's train.progress "
        "(default: the request's, else a bar on a TTY and log lines otherwise)",
    )
    t.add_argument(
        "--stop-grace",
        type=float,
        default=DEFAULT_GRACE_S,
        metavar="SECONDS",
        help="after SIGTERM/SIGINT the trial records 'interrupted' and exits; if it has not "
        f"exited SECONDS later (e.g. stuck in an FMU call) it is killed (default {DEFAULT_GRACE_S:g})",
    )
    e = sub.add_parser(
        "evaluate", help="re-evaluate the saved policy of TRIAL_DIR, e.g. on a vendor FMU"
    )
    e.add_argument("trial_dir")
    e.add_argument("--fmu", default=None, help="FMU to evaluate on (default: the trial's own)")
    e.add_argument("--map", dest="variable_map", default=None, help="variable-map TOML of that FMU")
    e.add_argument(
        "--label", default=None, help="name of this evaluation (default: the FMU's stem)"
    )
    _add_evaluate_front(sub)
    c = sub.add_parser(
        "convert",
        help="rewrite a trial folder's pickled policies (policy.zip, vecnormalize.pkl, also of "
        "its checkpoints) as data only (policy.json, policy.safetensors); this unpickles them, "
        "which runs any code they hold: only for folders you trust",
    )
    c.add_argument("trial_dir", nargs="+")
    c.add_argument(
        "--keep",
        action="store_true",
        help="keep the pickled files (default: removed once converted)",
    )
    _add_export(sub)
    d = sub.add_parser("defaults", help="print the default TrainConfig as JSON")
    d.add_argument(
        "--authors", action="store_true", help="the authors' setup (SB3 PPO defaults, 150k steps)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only")
    return p


def _add_evaluate_front(sub: Any) -> None:
    f = sub.add_parser(
        "evaluate-front",
        help="evaluate a conditioned trial's saved policy at many alphas (no training); "
        "writes front.<label>.json",
    )
    f.add_argument("trial_dir")
    f.add_argument(
        "--alphas",
        default="0:1:0.01",
        help="start:stop:step (both ends included) or a comma list (default 0:1:0.01); for a "
        "policy conditioned on the weight simplex, simplex:N (the lattice, N points per edge)",
    )
    f.add_argument("--label", default="front", help="names the record (default: front)")
    f.add_argument(
        "--policy",
        default=None,
        help="policy file in the trial folder, e.g. checkpoints/0000491520/policy.safetensors "
        "(default: policy.safetensors)",
    )
    f.add_argument("--fmu", default=None, help="FMU to evaluate on (default: the trial's own)")
    f.add_argument(
        "--no-test",
        dest="test",
        action="store_false",
        help="skip scoring every point on the held-out test set (16 rollouts a point)",
    )
    f.add_argument("--map", dest="variable_map", default=None, help="variable-map TOML of that FMU")


def _add_export(sub: Any) -> None:
    x = sub.add_parser(
        "export",
        help="write the trial's deterministic policy (normalization and action scaling inside: "
        "raw observation -> volts) as ONNX or as a C co-simulation FMU (docs/rl.md, 'Export')",
    )
    x.add_argument("trial_dir")
    x.add_argument("--format", dest="fmt", choices=("onnx", "fmu"), required=True)
    x.add_argument(
        "--out",
        default=None,
        help="file to write (default: policy.onnx or policy_controller.fmu in the trial folder)",
    )
    x.add_argument(
        "--policy",
        default=None,
        help="policy file in the trial folder, e.g. checkpoints/0000491520/policy.safetensors "
        "(default: policy.safetensors)",
    )


def _evaluate_front(args: argparse.Namespace) -> int:
    from .front import evaluate_front

    alphas: Any = args.alphas
    if ":" not in alphas:
        try:
            alphas = [float(a) for a in alphas.split(",") if a.strip()]
        except ValueError:
            from .errors import TrialConfigError

            raise TrialConfigError(
                "alphas", f"expected start:stop:step or a comma list, got {args.alphas!r}"
            ) from None
    record = evaluate_front(
        args.trial_dir,
        alphas,
        label=args.label,
        policy=args.policy,
        fmu=args.fmu,
        variable_map=args.variable_map,
        test=args.test,
    )
    print(
        json.dumps([{"alpha": p.alpha, **p.objectives.model_dump()} for p in record.front.points])
    )
    return 0


@quiet_broken_pipe
def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    args = _parser().parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING if args.quiet else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    if args.command == "defaults":
        from .config import TrainConfig

        cfg = TrainConfig.authors() if args.authors else TrainConfig()
        print(json.dumps(cfg.to_dict(), indent=2))
        return 0
    from records import RecordError
    from twin.errors import TwinError

    from .errors import RLError, TrialInterrupted
    from .stopping import StopFlag

    try:
        if args.command == "train":
            if not args.stop_grace > 0:
                raise ValueError(f"--stop-grace must be positive, got {args.stop_grace:g}")
            with StopFlag(args.stop_grace).installed() as stop:
                from .trial import exit_code, run_trial  # a signal from here on stops the trial

                result = run_trial(
                    args.trial_dir, force=args.force, progress=args.progress, stop=stop
                )
            return exit_code(result)
        if args.command == "evaluate-front":
            return _evaluate_front(args)
        if args.command == "export":
            from .export import export_policy

            print(json.dumps(export_policy(args.trial_dir, args.fmt, args.out, args.policy)))
            return 0
        if args.command == "convert":
            from .convert import convert_trial

            for t in args.trial_dir:
                done = convert_trial(t, keep=args.keep)
                print(json.dumps({"trial_dir": t, "converted": [str(p) for p in done]}))
            return 0
        from .reevaluate import evaluate_trial

        entry = evaluate_trial(
            args.trial_dir, fmu=args.fmu, variable_map=args.variable_map, label=args.label
        )
        print(json.dumps(entry["objectives"]))
        return 0
    except RecordError as exc:
        logging.getLogger("rl").error("%s", exc)
        return 2
    except TrialInterrupted as exc:  # before the request was read: no record to write
        logging.getLogger("rl").warning("%s", exc)
        return 128 + exc.signum
    except BrokenPipeError:  # stdout closed early: not an error of the command
        raise
    except (RLError, TwinError, OSError, ValueError) as exc:
        logging.getLogger("rl").error("%s: %s", type(exc).__name__, exc)
        return 1
