"""A tuned-PID front: NSGA-II over a PID's gains on validation, scored on the test set.

:func:`tune_pid_front` searches the gains of one PID kind for the two objectives (mean
tracking error [deg], mean power [W], both minimized) on the validation profile
(``validation-v1``) with pymoo's NSGA-II, every candidate scored through the env by
:func:`twin.scoring.score_controller` (so the search's cost is counted in env steps, 800 a
candidate), then scores the final population's non-dominated set on the held-out test set
(``test-v1``, 16 episodes) and returns a :class:`baselines.classical.ClassicalFront`. The
trivial ``u = 0`` is a candidate too (``include_zero``): the zero-power end of the front.

The kinds and their search ranges, every parameter log-scaled (the search runs over
``log10``), from the plant of ``docs/plant.md``: the gravity's natural frequency is
``sqrt(K_sp / J_p) = 0.94 rad/s``; the rotors follow the voltage with a time constant
``J_r / (k_d + k_t k_m / R_m) = 0.15 s`` (a pole at 6.6 rad/s) and the controller samples at
10 Hz, so a closed loop faster than about 6 rad/s is beyond what the rotors can follow, and one
slower than about 0.3 rad/s takes longer than a 10 s hold to settle.

``"pid_ff"`` (:class:`twin.control.PitchPID`, gains as angular accelerations per unit error):

* ``kp`` 0.01 to 36 [1/s^2]: up to ``kp = wn^2`` with ``wn = 6 rad/s``; the closed loop's
  stiffness is ``kp + K_sp cos(theta_ref) / J_p`` (gravity adds 0.68 to 0.88 1/s^2 within
  +-40 deg), so down to 0.01, where the feedback adds nothing to gravity's stiffness (the
  feed-forward and the damping alone move the beam: the front's low-power end);
* ``kd`` 0.12 to 24 [1/s]: ``kd = 2 zeta wn`` with ``zeta`` from 0.2 to 2 over that range;
* ``ki`` 0.001 to 100 [1/s^3]: the loop ``s^3 + kd s^2 + kp s + ki`` is stable only for
  ``ki < kd kp`` (at most 864 here); 0.001 integrates a 1-degree error to 0.005 degrees of
  correction in 80 s, nothing;
* ``integral_band`` 0.01 to 1.5 [rad]: integrate only within 0.6 deg of the setpoint, up to
  always (the largest step of the validation profile is 75 deg, 1.31 rad).

``"pid_v"`` (:class:`twin.control.VoltagePID`): the pitch torque per volt is
``dtau/du = 2 c |u|`` with ``c = 2 D_t k_f g^2 = 2.1e-4 N m/V^2``, 4.2e-4 to 4.2e-3 N m/V
at the 1 to 10 V that hold the beam within +-45 deg; a loop of ``wn`` 0.3 to 6 rad/s needs
``kp = J_p wn^2 / (dtau/du)`` from 0.5 to 2000 V/rad, and ``kd = 2 zeta wn J_p / (dtau/du)``
from about 0.03 to 300 V s/rad:

* ``kp`` 0.1 to 2000 [V/rad] (down to 0.1 so that the search reaches near-zero power),
* ``ki`` 0.01 to 2000 [V/(rad s)], ``kd`` 0.01 to 300 [V s/rad].

``prefilter=True`` adds ``tau_prefilter`` 0.02 to 10 [s], a first-order setpoint prefilter
(:class:`twin.control.Prefiltered`): 0.02 s (``exp(-dt/tau) = 0.007``) is no filter, 10 s is
a hold's length.

Same seed, same front: NSGA-II is seeded, every rollout is deterministic. pymoo is imported
by :func:`tune_pid_front` only. ``python -m baselines.pid_front`` runs one search and prints
its front.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence

import numpy as np

from records import SetObjectives
from twin.env_config import EnvConfig
from twin.references import TEST_SET_NAME, VALIDATION_NAME
from twin.scoring import score_controller

from .classical import ClassicalFront, finish_front, make_controller, zero_controller
from .errors import BaselineInputError

__all__ = [
    "PID_KINDS",
    "PREFILTER_BOUNDS",
    "SEARCH_BOUNDS",
    "front_table",
    "search_bounds",
    "tune_pid_front",
]

#: The PID kinds :func:`tune_pid_front` tunes.
PID_KINDS: tuple[str, ...] = ("pid_ff", "pid_v")

#: Each kind's parameters and their search ranges ``(low, high)``, in their units (see the
#: module docstring); the search is uniform in ``log10`` of each.
SEARCH_BOUNDS: dict[str, dict[str, tuple[float, float]]] = {
    "pid_ff": {
        "kp": (0.01, 36.0),
        "ki": (1e-3, 100.0),
        "kd": (0.12, 24.0),
        "integral_band": (0.01, 1.5),
    },
    "pid_v": {
        "kp": (0.1, 2000.0),
        "ki": (0.01, 2000.0),
        "kd": (0.01, 300.0),
    },
}
#: The range of the setpoint prefilter's time constant [s].
PREFILTER_BOUNDS: tuple[float, float] = (0.02, 10.0)


def search_bounds(kind: str, prefilter: bool) -> dict[str, tuple[float, float]]:
    """The parameters searched for ``kind`` and their ranges (with ``tau_prefilter``).

    Raises:
        baselines.errors.BaselineInputError: an unknown kind.
    """
    if kind not in SEARCH_BOUNDS:
        raise BaselineInputError(
            "kind", f"unknown PID kind {kind!r}; known: {', '.join(PID_KINDS)}"
        )
    bounds = dict(SEARCH_BOUNDS[kind])
    if prefilter:
        bounds["tau_prefilter"] = PREFILTER_BOUNDS
    return bounds


def _positive_int(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise BaselineInputError(name, f"must be a positive integer, got {value!r}")
    return value


def tune_pid_front(
    env_config: EnvConfig,
    *,
    kind: str = "pid_ff",
    prefilter: bool = False,
    pop_size: int = 80,
    n_gen: int = 80,
    seed: int = 0,
    include_zero: bool = True,
) -> ClassicalFront:
    """Tune a PID's gains for (error, power) on validation; score the front on the test set.

    Args:
        env_config: any config of the plant (its FMU, map, fixed parameters, power model and
            safety layer); the scoring envs are its validation and test twins.
        kind: ``"pid_ff"`` (torque-space PID with gravity feed-forward) or ``"pid_v"`` (plain
            voltage PID).
        prefilter: also tune a first-order setpoint prefilter's time constant.
        pop_size: NSGA-II's population.
        n_gen: NSGA-II's generations (``pop_size * n_gen`` validation rollouts).
        seed: the search's seed.
        include_zero: ``u = 0`` is a candidate too (one more validation rollout).

    Returns:
        The front: the final population's validation non-dominated set (with ``u = 0``),
        ascending validation power, each point scored on ``test-v1``; the env steps and wall
        time of the search and of the test scoring, the budget and the seed.

    Raises:
        baselines.errors.BaselineInputError: an unknown kind or a bad budget.
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    bounds = search_bounds(kind, prefilter)
    pop_size, n_gen = _positive_int("pop_size", pop_size), _positive_int("n_gen", n_gen)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise BaselineInputError("seed", f"must be a non-negative integer, got {seed!r}")
    names = list(bounds)
    lo = np.log10([bounds[n][0] for n in names])
    hi = np.log10([bounds[n][1] for n in names])
    scored: dict[bytes, tuple[dict[str, float], SetObjectives]] = {}
    steps = 0

    def evaluate(x: np.ndarray) -> tuple[float, float]:
        nonlocal steps
        key = np.asarray(x, dtype=np.float64).tobytes()
        if key not in scored:
            params = {n: float(10.0**v) for n, v in zip(names, x, strict=True)}
            s = score_controller(
                make_controller(kind, params, env_config), env_config, VALIDATION_NAME
            )
            steps += s.env_steps
            scored[key] = (params, s)
        return scored[key][1].as_tuple()

    class _Gains(Problem):
        def __init__(self) -> None:
            super().__init__(n_var=len(names), n_obj=2, xl=lo, xu=hi)

        def _evaluate(self, X, out, *args, **kwargs):  # noqa: N803 - pymoo's signature
            out["F"] = np.array([evaluate(x) for x in X], dtype=np.float64)

    t0 = time.perf_counter()
    res = minimize(_Gains(), NSGA2(pop_size=pop_size), ("n_gen", n_gen), seed=seed, verbose=False)
    candidates = [
        (kind, *scored[np.asarray(x, dtype=np.float64).tobytes()])
        for x in np.atleast_2d(res.opt.get("X"))
    ]
    if include_zero:
        s = score_controller(zero_controller, env_config, VALIDATION_NAME)
        steps += s.env_steps
        candidates.append(("zero", {}, s))
    search_seconds = time.perf_counter() - t0
    return finish_front(
        kind,
        candidates,
        env_config,
        prefilter=prefilter,
        bounds=bounds,
        budget={"pop_size": pop_size, "n_gen": n_gen, "evaluations": len(scored)},
        seed=seed,
        search_env_steps=steps,
        search_seconds=search_seconds,
        extra={"algorithm": "pymoo NSGA2 (default operators), search in log10 of each parameter"},
    )


def front_table(front: ClassicalFront, powers_w: Sequence[float] = (1.0, 2.0, 4.0, 6.0)) -> str:
    """A text summary: every point on both sets, the error at ``powers_w``, the costs."""
    lines = [
        f"{front.kind}{' + prefilter' if front.prefilter else ''}: {len(front.points)} points, "
        f"budget {front.budget}, seed {front.seed}",
        f"search {front.search_env_steps} env steps in {front.search_seconds:.1f} s; "
        f"test {front.test_env_steps} env steps in {front.test_seconds:.1f} s",
        "controller  validation err/power   test err/power   params",
    ]
    for p in front.points:
        params = " ".join(f"{k}={v:.4g}" for k, v in p.params.items())
        lines.append(
            f"{p.controller:10s} {p.validation.tracking_error_deg:7.3f} {p.validation.power_w:6.3f}"
            f"      {p.test.tracking_error_deg:7.3f} {p.test.power_w:6.3f}   {params}"
        )
    for on in (VALIDATION_NAME, TEST_SET_NAME):
        at = ", ".join(f"{w:g} W: {_fmt(front.error_at_power(w, on))}" for w in powers_w)
        lines.append(f"error [deg] at {at} ({on})")
    return "\n".join(lines)


def _fmt(x: float) -> str:
    return "-" if math.isnan(x) else f"{x:.2f}"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m baselines.pid_front``: one search on the built-in twin, its front printed."""
    ap = argparse.ArgumentParser(
        prog="python -m baselines.pid_front", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--kind", choices=PID_KINDS, default="pid_ff")
    ap.add_argument("--prefilter", action="store_true", help="tune a setpoint prefilter too")
    ap.add_argument("--pop-size", type=int, default=80)
    ap.add_argument("--n-gen", type=int, default=80)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fmu", default=None, help="the FMU (default: the built-in twin)")
    ap.add_argument("--out", default=None, help="write the front as JSON here")
    args = ap.parse_args(argv)
    try:
        front = tune_pid_front(
            EnvConfig(alpha=0.0, fmu=args.fmu),
            kind=args.kind,
            prefilter=args.prefilter,
            pop_size=args.pop_size,
            n_gen=args.n_gen,
            seed=args.seed,
        )
    except BaselineInputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(front_table(front))
    if args.out:
        from records.io import write_json_atomic

        write_json_atomic(args.out, front.to_dict())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
