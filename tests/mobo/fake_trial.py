"""A fake trial command for the sweep tests: ``python fake_trial.py <trial_dir>``.

It reads ``request.json`` through :mod:`records` like ``rl`` does, and
writes ``result.json`` with objectives and actuator metrics from a known
function of the reward weights ``(w_t, w_e, w_w)`` (tracking, energy, wear;
``(1 - alpha, alpha, 0)`` for a request without weights), a smooth front over
the whole simplex (each objective falls as its own weight grows)::

    tracking_error_deg = 2 + 16 * (w_e + w_w)**2        # = 2 + 16 alpha^2 on the paper's edge
    power_w            = 3 + 60 * (w_t + w_w)**2        # = 3 + 60 (1 - alpha)^2
    voltage_tv_v_per_s = 5 + 100 * (w_t + w_e)**2       # actuator metrics:
    current_peak_a     = 0.5 + 1.5 * w_t                #   tracking-heavy policies drive hard
    current_rms_a      = 0.2 + 0.8 * w_t
    saturation_share   = 0.6 * w_t**2
    current_limit_s    = 8 * max(0, w_t - 0.9)
    max_abs_pitch_deg  = 30 + 10 * w_t

Behaviour is set by ``request.train["fake"]`` (a dict, default ``{}``):

* ``sleep_s``: seconds to sleep before writing the result (default 0),
* ``sleep_ids``: ``{trial_id: seconds}`` overriding ``sleep_s`` for those trials
  (a slow trial that others finish beside),
* ``fail_ids``: trial ids that write a ``failed`` result,
* ``crash_ids``: trial ids that exit with code 3 and no result,
* ``invalid_ids``: trial ids that write a result that is not a valid record,
* ``selfkill_ids``: trial ids that SIGKILL themselves (a lost worker),
* ``abort_after_ids``: trial ids that write a completed result, then SIGABRT
  themselves (a crash at interpreter exit),
* ``deaf_ids``: trial ids that ignore SIGTERM (a trial stuck where no handler runs),
* ``no_actuator_ids``: trial ids whose completed result has no actuator metrics,
* ``spin_ids``: conditioned trial ids whose every rollout is 30 deg worse in tracking error
  (a conditioned training that never tracks),
* ``calls_log``: file to which ``start <id>`` and ``done <id>`` lines are appended.

Every completed trial saves a stand-in ``policy.zip`` (bytes naming the trial)
and records its ``policy_sha256``; ``training_steps`` is the request's
``train.total_timesteps`` (0 when not given; a conditioned request without it:
``records.CONDITIONED_TOTAL_TIMESTEPS``).

A **conditioned** request (``conditioning`` set) writes a v2 result with a toy
front at the conditioning's ``eval_alphas`` (``a``), a known function a little
worse than the one-alpha trial's::

    final policy:  tracking_error_deg = 2.5 + 16 a^2,  power_w = 3.5 + 60 (1 - a)^2
    checkpoint:    the final policy's point + (1, 1), except at the largest eval alpha,
                   where it is the final policy's point - (0.5, 0.5)

Conditioned on the weight simplex (``distribution = "simplex"``) the points are
at the lattice ``(a, w)`` of ``eval_grid_points`` instead, each with every
metric of the one-weight trial there (:func:`point`), the three objectives of
the final policy 0.5 above it and the checkpoint's 1.0 above it (0.5 below at
``a = 1``); its union front is ``records.union_front(..., wear=True)``.

The checkpoint (only with ``checkpoint_every > 0``) is at half the training
steps, ``checkpoints/<steps, 10 digits>/policy.zip``. ``front``,
``checkpoint_fronts`` and ``union_front`` (``records.union_front``) are
filled as rl fills them, each policy with its sha256; the top-level
objectives are the final policy's at the request's alpha.

A **warm-started** request (``parent`` set) checks as rl does that the
parent's policy file exists with the sha256 named, that the parent's record
is completed, and that a conditioned parent's child sets
``env.observe_alpha = true``; otherwise it writes a failed result
(``ParentPolicyError``). It records the lineage (``parent``) and
``total_training_steps`` (its own plus the parent policy's lineage).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from records import (  # noqa: E402
    CONDITIONED_TOTAL_TIMESTEPS,
    ActuatorMetrics,
    ConditioningConfig,
    FrontPoint,
    Lineage,
    Objectives,
    PolicyFront,
    TrialError,
    TrialResult,
    read_request,
    read_result,
    sha256_file,
    union_front,
    write_result,
)


def _save_policy(d: Path, rel: str, text: str) -> str:
    """A stand-in policy file; its sha256."""
    f = d / rel
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_text(text)
    return sha256_file(f)


def toy_front(a: float, checkpoint: bool, top: float) -> tuple[float, float]:
    """The conditioned toy front at ``a`` (see the module docstring)."""
    e, p = 2.5 + 16.0 * a**2, 3.5 + 60.0 * (1.0 - a) ** 2
    if not checkpoint:
        return e, p
    return (e - 0.5, p - 0.5) if abs(a - top) < 1e-12 else (e + 1.0, p + 1.0)


def conditioned_fields(d: Path, req, steps: int, spin: float = 0.0) -> dict:
    """The v2 fields of a conditioned fake result (front, checkpoint fronts, union, sha256);
    every tracking error ``spin`` deg worse."""
    cond = ConditioningConfig.from_dict(req.conditioning or {})
    alphas, top = cond.eval_alphas, max(cond.eval_alphas)
    fronts = []
    specs = [("final", "policy.zip", steps, False)]
    if cond.checkpoint_every > 0:
        half = steps // 2
        specs.append((f"{half:010d}", f"checkpoints/{half:010d}/policy.zip", half, True))
    for label, policy, ts, ckpt in specs:
        sha = _save_policy(d, policy, f"fake conditioned policy {req.trial_id} {label}\n")
        points = []
        if cond.observes_wear:
            points = [_simplex_point(d, label, a, w, ckpt, spin) for a, w in cond.eval_points()]
        for a in [] if cond.observes_wear else alphas:
            e, p = toy_front(a, ckpt, top)
            e += spin
            trace = f"fronts/{label}/a{a:.6f}.csv"
            (d / trace).parent.mkdir(parents=True, exist_ok=True)
            (d / trace).write_text(
                f"time_s,theta_deg,theta_ref_deg,u_v,power_w\n0.0,0.0,10.0,0.0,{p:.3f}\n"
            )
            points.append(
                FrontPoint(
                    alpha=a, objectives=Objectives(tracking_error_deg=e, power_w=p), trace=trace
                )
            )
        fronts.append(
            PolicyFront(label=label, policy=policy, policy_sha256=sha, timesteps=ts, points=points)
        )
    e, p = toy_front(req.alpha, False, top)
    e += spin
    actuator = None
    if cond.observes_wear:
        w = req.reward_weights
        own = _simplex_point(d, "final", w["energy"], w["wear"], False, spin)
        (e, p), actuator = own.objectives.as_tuple(), own.actuator
    return dict(
        objectives=Objectives(tracking_error_deg=e, power_w=p),
        actuator=actuator,
        conditioning=cond.to_dict(),
        env_config={"observe_alpha": True, "observe_wear": cond.observes_wear},
        front=fronts[0],
        checkpoint_fronts=fronts[1:],
        union_front=union_front(fronts, wear=cond.observes_wear),
        policy_sha256=fronts[0].policy_sha256,
    )


def _simplex_point(
    d: Path, label: str, a: float, w: float, checkpoint: bool, spin: float = 0.0
) -> FrontPoint:
    """A simplex-conditioned policy's point at ``(a, w)`` (see the module docstring)."""
    m = point(1.0 - a - w, a, w)
    shift = (-0.5 if abs(a - 1.0) < 1e-12 else 1.0) if checkpoint else 0.5
    for k in ("tracking_error_deg", "power_w", "voltage_tv_v_per_s"):
        m[k] += shift
    m["tracking_error_deg"] += spin
    trace = f"fronts/{label}/a{a:g}_w{w:g}.csv"
    (d / trace).parent.mkdir(parents=True, exist_ok=True)
    (d / trace).write_text("time_s,theta_deg,theta_ref_deg,u_v,power_w\n0.0,0.0,10.0,0.0,1.0\n")
    return FrontPoint(
        alpha=a,
        wear_weight=w,
        objectives=Objectives(tracking_error_deg=m["tracking_error_deg"], power_w=m["power_w"]),
        actuator=ActuatorMetrics(
            **{k: v for k, v in m.items() if k in ActuatorMetrics.model_fields}
        ),
        trace=trace,
    )


def check_parent(d: Path, req) -> tuple[Lineage | None, str | None]:
    """The lineage of a warm-started request, or why rl would refuse its parent."""
    ref = req.parent
    trial = Path(ref.trial)
    trial = (trial if trial.is_absolute() else d / trial).resolve()
    policy = trial / ref.policy
    if not policy.is_file():
        return None, f"{policy}: missing: no such file"
    if sha256_file(policy) != ref.policy_sha256:
        return None, f"{policy}: sha256: differs from the request's"
    try:
        parent = read_result(trial)
    except Exception as exc:  # noqa: BLE001 - any unusable record
        return None, f"{policy}: record: {exc}"
    if parent.status != "completed":
        return None, f"{policy}: record: parent is {parent.status}"
    conditioned = parent.conditioning is not None
    if conditioned and not req.env.get("observe_alpha", False):
        return None, f"{policy}: observation: the parent observes alpha, the child does not"
    if parent.env_config.get("observe_wear") and not req.env.get("observe_wear", False):
        return None, f"{policy}: observation: the parent observes the wear weight, the child not"
    steps = parent.training_steps
    for f in parent.checkpoint_fronts:
        if f.policy == ref.policy:
            steps = f.timesteps
    ancestors = parent.parent.total_training_steps if parent.parent is not None else 0
    lineage = Lineage(
        trial=str(trial),
        trial_id=parent.trial_id,
        policy=ref.policy,
        policy_sha256=ref.policy_sha256,
        alpha=parent.alpha,
        seed=parent.seed,
        conditioned=conditioned,
        training_steps=steps,
        total_training_steps=steps + ancestors,
        parent=parent.parent,
    )
    return lineage, None


def objectives(alpha: float) -> tuple[float, float]:
    return 2.0 + 16.0 * alpha**2, 3.0 + 60.0 * (1.0 - alpha) ** 2


def point(w_t: float, w_e: float, w_w: float) -> dict[str, float]:
    """Every metric at reward weights ``(w_t, w_e, w_w)`` (see the module docstring)."""
    return {
        "tracking_error_deg": 2.0 + 16.0 * (w_e + w_w) ** 2,
        "power_w": 3.0 + 60.0 * (w_t + w_w) ** 2,
        "voltage_tv_v_per_s": 5.0 + 100.0 * (w_t + w_e) ** 2,
        "current_peak_a": 0.5 + 1.5 * w_t,
        "current_rms_a": 0.2 + 0.8 * w_t,
        "saturation_share": 0.6 * w_t**2,
        "current_limit_s": 8.0 * max(0.0, w_t - 0.9),
        "max_abs_pitch_deg": 30.0 + 10.0 * w_t,
    }


def _log(path: str | None, text: str) -> None:
    if path:
        with open(path, "a") as f:
            f.write(text + "\n")
            f.flush()
            os.fsync(f.fileno())


def main(trial_dir: str) -> int:
    t0 = time.time()
    d = Path(trial_dir)
    req = read_request(d)
    fake = dict(req.train.get("fake", {}))
    if req.trial_id in fake.get("deaf_ids", []):
        import signal

        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _log(fake.get("calls_log"), f"start {req.trial_id} {os.getpid()}")
    tid = req.trial_id
    time.sleep(float(fake.get("sleep_ids", {}).get(tid, fake.get("sleep_s", 0.0))))
    if tid in fake.get("crash_ids", []):
        print("fake trial: crashing on purpose", file=sys.stderr)
        return 3
    if tid in fake.get("selfkill_ids", []):
        os.kill(os.getpid(), 9)
    if tid in fake.get("invalid_ids", []):
        (d / "result.json").write_text(
            '{"schema": "aero2-trial-result/1", "status": "completed"}\n'
        )
        return 0
    common = dict(
        trial_id=tid,
        alpha=req.alpha,
        seed=req.seed,
        wall_seconds=time.time() - t0,
        train_seconds=time.time() - t0,
    )
    default_steps = CONDITIONED_TOTAL_TIMESTEPS if req.conditioning is not None else 0
    steps = int(req.train.get("total_timesteps", default_steps))
    lineage, refused = check_parent(d, req) if req.parent is not None else (None, None)
    if tid in fake.get("fail_ids", []) or refused:
        error = (
            TrialError(type="ParentPolicyError", message=refused)
            if refused
            else TrialError(type="FakeError", message="failed on purpose")
        )
        res = TrialResult(status="failed", error=error, **common)
    elif req.conditioning is not None:
        res = TrialResult(
            status="completed",
            training_steps=steps,
            total_training_steps=steps,
            **common,
            **conditioned_fields(d, req, steps, 30.0 if tid in fake.get("spin_ids", []) else 0.0),
        )
    else:
        w = req.reward_weights
        m = point(w["tracking"], w["energy"], w["wear"])
        e, p = m["tracking_error_deg"], m["power_w"]
        trace = d / "validation_trace.csv"
        with open(trace, "w") as f:
            f.write("time_s,theta_deg,theta_ref_deg,u_v,power_w\n")
            for k in range(50):
                f.write(
                    f"{k * 0.1:.1f},{10 * (1 - req.alpha) * k / 50:.4f},10.0,{12 * (1 - req.alpha):.3f},{p:.3f}\n"
                )
        actuator = None
        if tid not in fake.get("no_actuator_ids", []):
            actuator = ActuatorMetrics(
                **{k: v for k, v in m.items() if k in ActuatorMetrics.model_fields}
            )
        sha = _save_policy(d, "policy.zip", f"fake policy {tid}\n")
        res = TrialResult(
            status="completed",
            objectives=Objectives(tracking_error_deg=e, power_w=p),
            actuator=actuator,
            artifacts={"validation_trace": "validation_trace.csv", "policy": "policy.zip"},
            training_steps=steps,
            total_training_steps=steps + (lineage.total_training_steps if lineage else 0),
            policy_sha256=sha,
            parent=lineage,
            **common,
        )
    write_result(d, res)
    _log(fake.get("calls_log"), f"done {tid}")
    if tid in fake.get("abort_after_ids", []):
        os.kill(os.getpid(), 6)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
