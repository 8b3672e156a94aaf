"""The causal limit: nonlinear MPC with a perfect model and no preview of the reference.

At every step ``k`` the controller knows what a policy knows, the current state and the
current reference ``r_k`` only, and assumes ``r_k`` held over its horizon of ``N`` steps.
It solves

    minimize    sum_j=0..N-1  (1 - alpha) e_j + alpha p_j
    subject to  |u_j| <= u_max,  |i| <= i_max at every step's start,
                x_j+1 = F(x_j, u_j)  (the twin's step map), x_0 = the current state,

with the reward's own terms: ``e_j = |theta_j+1 - r_k| / 90 deg`` (by slacks) and
``p_j = P_j / 96 W``, ``P_j`` the step-mean power of step ``j`` (its ``|u i|`` smoothed to
``sqrt((u i)^2 + eps^2)``, see :mod:`baselines.step_map`), applies ``u_0`` to the env and
repeats. The reward's caps are left out: ``min(., 1)`` of ``p`` never binds (with the
currents within ``i_max``, ``P <= 2 u_max i_max = 96 W``); that of ``e`` binds only beyond
90 deg of error, and every episode's :attr:`MPCEpisode.error_saturated_steps` counts the
steps where it did.

Each solve starts from the previous solution shifted by one step (``coast_start`` adds a
second start, coasting); the first of an episode,
a failed solve, and a solve whose cost exceeds that of the twin's PID
(:class:`twin.control.PitchPID`) over the horizon by more than 1e-5 per step, are (re)started from the PID's
trajectory and the better solution kept (:attr:`MPCEpisode.restarts` counts the
re-solves).

The env (the FMU) advances; the rotor speeds, which the env does not report, come from a
:class:`twin.plant.Aero2Plant` run alongside on the same inputs, whose pitch and rate are
checked against the env's at every step (the C FMU and the Python plant are the same
operations, so they agree to rounding). The objectives come from the env's trace.

Run ``python -m baselines.mpc --help`` for a sweep from the command line.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from twin.env_config import P_MAX_W, THETA_SCALE_RAD, U_MAX_V
from twin.plant import Aero2Params, Aero2Plant

from .episodes import Episode, episode_set, scoring_episodes
from .errors import BaselineError, BaselineInputError
from .ipopt import SolveStats, nlp_solver, solve
from .scoring import Objectives, TraceRecorder, check_env_reference
from .shooting import DEFAULT_POWER_SMOOTHING_W, Shooting

__all__ = [
    "DEFAULT_ALPHAS",
    "DEFAULT_HORIZONS_S",
    "CausalMPC",
    "MPCEpisode",
    "MPCPoint",
    "MPCSolve",
    "mpc_front",
    "run_mpc_episode",
]

#: The reward weights of the default sweep.
DEFAULT_ALPHAS: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9)
#: The horizons [s] of the default sweep.
DEFAULT_HORIZONS_S: tuple[float, ...] = (1.0, 2.0, 4.0)

#: How far [rad] the env's pitch may differ from the model's before the run stops.
_STATE_TOLERANCE = 1e-9
_DEG = 180.0 / math.pi
#: How much [reward units per step of the horizon] a solution may cost more than the PID's
#: trajectory before it is re-solved from it: 1e-5, about 1e-3 deg of error or 1e-3 W, far
#: above the barrier's offset of the slacks at IPOPT's tolerance.
_RESTART_TOLERANCE = 1e-5


@dataclass(frozen=True)
class MPCSolve:
    """One control step: the input applied and how it was found."""

    u: float
    """the input applied [V]"""
    cost: float
    """the optimal cost over the horizon"""
    stats: SolveStats
    """the solve whose solution was applied"""
    iterations: int
    """IPOPT iterations of this step, re-solves included"""
    seconds: float
    """wall-clock time of this step's solves [s]"""
    planned_u: list[float]
    """the optimal inputs over the horizon [V] (``planned_u[0]`` is ``u``)"""
    restarted: bool
    """the solve from the shifted previous solution failed or cost more than the PID, and
    was re-solved from the PID's trajectory"""


class CausalMPC:
    """The NMPC of one horizon; the state, the reference and alpha are parameters.

    Args:
        horizon_steps: ``N``, steps of the horizon.
        params: the plant, the model's and the PID guess's (nominal by default).
        dt: step [s].
        inner_step: the twin's RK4 step [s].
        power_smoothing_w: ``eps`` [W] of the smoothed power.
        tol: IPOPT's tolerance.
        max_iter: IPOPT's iteration limit per solve.
        jit: compile the NLP (``None``: where a C compiler is found).
        coast_start: also solve every step from the coasting trajectory (``u = 0`` over the
            horizon) and keep the cheaper solution. The stage cost is not convex in ``u``
            (the power ``|u| |i|`` has its minimum at ``u = 0`` while the rotors spin), so a
            single start may stop in the local minimum next to the global one; the second
            start finds it (``tests/baselines/``) at about 4x the time per step.
    """

    def __init__(
        self,
        horizon_steps: int,
        params: Aero2Params | None = None,
        dt: float = 0.1,
        inner_step: float = 0.01,
        power_smoothing_w: float = DEFAULT_POWER_SMOOTHING_W,
        tol: float = 1e-6,
        max_iter: int = 500,
        jit: bool | None = None,
        coast_start: bool = False,
    ):
        if (
            isinstance(horizon_steps, bool)
            or not isinstance(horizon_steps, int)
            or horizon_steps < 1
        ):
            raise BaselineInputError(
                "horizon_steps", f"must be a positive integer, got {horizon_steps!r}"
            )
        self.params = params or Aero2Params()
        self.n = n = horizon_steps
        self.dt = dt
        par = ca.MX.sym("par", 6)  # x0 (4), r, alpha
        self.shooting = sh = Shooting(
            n, par[:4], par[4], self.params, dt, inner_step, power_smoothing_w
        )
        alpha = par[5]
        cost = ca.sum2(
            (1.0 - alpha) * sh.slack / THETA_SCALE_RAD + alpha * sh.energy / (dt * P_MAX_W)
        )
        self._solver = nlp_solver(
            "mpc", {"x": sh.w, "p": par, "f": cost, "g": sh.g}, tol=tol, max_iter=max_iter, jit=jit
        )
        self._cost = ca.Function("cost", [sh.w, par], [cost])
        self._warm: np.ndarray | None = None
        self.coast_start = coast_start

    def reset(self) -> None:
        """Forget the previous solution (the next solve starts from the PID)."""
        self._warm = None

    def _solve(self, w0: np.ndarray, par: np.ndarray) -> tuple[np.ndarray, SolveStats, float]:
        sh = self.shooting
        sol, stats = solve(
            self._solver, x0=w0, p=par, lbg=sh.lbg, ubg=sh.ubg, lbx=sh.lbx, ubx=sh.ubx
        )
        return np.array(sol["x"]).ravel(), stats, float(sol["f"])

    def step(self, state: Sequence[float], ref: float, alpha: float) -> MPCSolve:
        """The input for this step.

        Args:
            state: ``(theta, omega, w0, w1)`` now [rad, rad/s, rad/s, rad/s].
            ref: the current reference [rad], held over the horizon.
            alpha: the reward weight in [0, 1].
        """
        if not 0.0 <= alpha <= 1.0:
            raise BaselineInputError("alpha", f"must lie in [0, 1], got {alpha!r}")
        sh = self.shooting
        par = np.r_[np.asarray(state, dtype=float), float(ref), float(alpha)]
        t0 = time.perf_counter()
        pid = sh.pid_guess(state, ref, self.params)
        first = self._warm is None
        results = [self._solve(pid if first else self._warm, par)]
        if self.coast_start:
            results.append(self._solve(sh.rollout(np.zeros(self.n), state, ref), par))
        w, stats, cost = _best(results)
        restarted = False
        if not first and (
            not stats.success or cost > float(self._cost(pid, par)) + _RESTART_TOLERANCE * self.n
        ):
            restarted = True
            results.append(self._solve(pid, par))
            w, stats, cost = _best(results)
        iterations = sum(r[1].iterations for r in results)
        seconds = time.perf_counter() - t0
        u, x, s = sh.unpack(w)
        # The previous solution shifted by one step: the next solve's start.
        self._warm = sh.pack(np.r_[u[1:], u[-1]], np.c_[x[:, 1:], x[:, -1:]], np.r_[s[1:], s[-1]])
        u = np.clip(u, -self.params.u_max, self.params.u_max)
        return MPCSolve(float(u[0]), cost, stats, iterations, seconds, u.tolist(), restarted)


def _best(
    results: list[tuple[np.ndarray, SolveStats, float]],
) -> tuple[np.ndarray, SolveStats, float]:
    """The cheapest successful solve, else the cheapest."""
    ok = [r for r in results if r[1].success]
    return min(ok or results, key=lambda r: r[2])


@dataclass(frozen=True)
class MPCEpisode:
    """One episode under the NMPC."""

    episode: str
    alpha: float
    horizon_steps: int
    env: Objectives
    """the objectives from the env's trace (of record)"""
    plant: Objectives
    """the same inputs' objectives on the :class:`twin.plant.Aero2Plant` run alongside"""
    env_steps: int
    mean_reward: float
    """the env's mean reward (with this alpha)"""
    error_saturated_steps: int
    """steps where the reward's ``min(e, 1)`` capped the tracking term"""
    solves: int
    """control steps solved"""
    failed_solves: int
    """control steps whose applied solution is not a success of IPOPT"""
    restarts: int
    """control steps re-solved from the PID's trajectory (the first step excluded)"""
    iterations: int
    """IPOPT iterations, all solves"""
    seconds: float
    """wall-clock time of all solves [s]"""
    max_step_seconds: float
    """the slowest control step [s]"""
    statuses: dict[str, int]
    """IPOPT return status -> number of control steps"""
    max_start_current_a: float
    """the largest armature current at the start of a step [A] (unclipped)"""
    u_v: list[float]
    """the inputs applied [V]"""


@dataclass(frozen=True)
class MPCPoint:
    """One (alpha, horizon) over a set of episodes: a point of a causal front."""

    alpha: float
    horizon_s: float
    tracking_error_deg: float
    """mean over the episodes of the env's tracking error [deg]"""
    power_w: float
    """mean over the episodes of the env's mean power [W]"""
    solves: int
    failed_solves: int
    iterations: int
    seconds: float
    episodes: list[MPCEpisode]


def run_mpc_episode(episode: Episode, alpha: float, controller: CausalMPC) -> MPCEpisode:
    """Run one episode on its env under ``controller`` with weight ``alpha``.

    Raises:
        BaselineError: the env's pitch or rate left the model's (another plant than
            ``controller.params``).
    """
    p = controller.params
    if p != episode.params:
        raise BaselineInputError(
            "controller", f"{episode.name}: the controller's plant is not the episode's"
        )
    controller.reset()
    shadow = Aero2Plant(p, inner_step=controller.shooting.inner_step)
    env = episode.make_env(alpha)
    rec = TraceRecorder()
    ref = episode.reference
    err = np.empty(len(ref))
    power = np.empty(len(ref))
    u_applied: list[float] = []
    statuses: dict[str, int] = {}
    failed = restarts = iterations = 0
    seconds = slowest = i_start = 0.0
    try:
        env.reset(options=dict(episode.reset_options))
        check_env_reference(env, episode)
        for k in range(len(ref)):
            state = shadow.state
            s = controller.step(state, float(ref[k]), alpha)
            statuses[s.stats.status] = statuses.get(s.stats.status, 0) + 1
            failed += not s.stats.success
            restarts += s.restarted
            iterations += s.iterations
            seconds += s.seconds
            slowest = max(slowest, s.seconds)
            a = s.u / U_MAX_V
            u = a * U_MAX_V  # the voltage the env applies
            i_start = max(
                i_start, abs(u - p.k_m * state[2]) / p.R_m, abs(-u - p.k_m * state[3]) / p.R_m
            )
            _, reward, _, _, info = env.step(np.array([a]))
            e0 = shadow.energy
            shadow.step(u, episode.dt)
            dev = max(
                abs(info["theta_deg"] / _DEG - shadow.theta),
                abs(info["omega_rad_s"] - shadow.omega),
            )
            if not dev <= _STATE_TOLERANCE:
                raise BaselineError(
                    f"{episode.name}, step {k}: the env's state left the model's by {dev:.3g} "
                    "(rad or rad/s); the env does not simulate the controller's plant"
                )
            rec.add(info, reward)
            u_applied.append(u)
            err[k] = abs(shadow.theta * _DEG - ref[k] * _DEG)
            power[k] = (shadow.energy - e0) / episode.dt
    finally:
        env.close()
    score = rec.score()
    return MPCEpisode(
        episode=episode.name,
        alpha=float(alpha),
        horizon_steps=controller.n,
        env=score.objectives,
        plant=Objectives(float(np.mean(err)), float(np.mean(power))),
        env_steps=score.env_steps,
        mean_reward=score.mean_reward,
        error_saturated_steps=score.error_saturated_steps,
        solves=len(ref),
        failed_solves=failed,
        restarts=restarts,
        iterations=iterations,
        seconds=seconds,
        max_step_seconds=slowest,
        statuses=statuses,
        max_start_current_a=i_start,
        u_v=u_applied,
    )


def horizon_steps(horizon_s: float, dt: float) -> int:
    """The horizon [s] in steps; it must be a whole number of steps."""
    n = round(horizon_s / dt)
    if not (math.isfinite(horizon_s) and n >= 1 and abs(n * dt - horizon_s) <= 1e-9 * max(1, n)):
        raise BaselineInputError(
            "horizon_s", f"must be a positive whole number of steps of {dt:g} s, got {horizon_s!r}"
        )
    return int(n)


def mpc_front(
    episodes: str | Sequence[Episode],
    *,
    params: Aero2Params | None = None,
    alphas: Sequence[float] = DEFAULT_ALPHAS,
    horizon_s: float = 2.0,
    dt: float = 0.1,
    power_smoothing_w: float = DEFAULT_POWER_SMOOTHING_W,
    tol: float = 1e-6,
    max_iter: int = 500,
    jit: bool | None = None,
    progress=None,
) -> list[MPCPoint]:
    """The causal front of one horizon over a set of episodes: one point per alpha.

    Args:
        episodes: a scoring set's name (``"test-v1"``, ``"validation-v1"``) or its
            :class:`~baselines.episodes.Episode` s (all of one length and plant).
        params: the plant when ``episodes`` is a name (nominal by default).
        alphas: the reward weights, each in [0, 1].
        horizon_s: the horizon [s], a whole number of steps.
        dt: step [s] when ``episodes`` is a name.
        power_smoothing_w: ``eps`` [W] of the smoothed power.
        tol: IPOPT's tolerance.
        max_iter: IPOPT's iteration limit per solve.
        jit: compile the NLP (``None``: where a C compiler is found).
        progress: called with each :class:`MPCEpisode` as it is done, if given.

    Returns:
        One :class:`MPCPoint` per alpha, in the order of ``alphas``.
    """
    eps = episode_set(episodes, params, dt)
    for a in alphas:
        if not (isinstance(a, int | float) and 0.0 <= a <= 1.0):
            raise BaselineInputError("alphas", f"each must lie in [0, 1], got {a!r}")
    if not alphas:
        raise BaselineInputError("alphas", "needs at least one alpha")
    n = horizon_steps(horizon_s, eps[0].dt)
    mpc = CausalMPC(n, eps[0].params, eps[0].dt, 0.01, power_smoothing_w, tol, max_iter, jit)
    points = []
    for a in alphas:
        runs = []
        for ep in eps:
            run = run_mpc_episode(ep, float(a), mpc)
            runs.append(run)
            if progress is not None:
                progress(run)
        points.append(
            MPCPoint(
                alpha=float(a),
                horizon_s=float(horizon_s),
                tracking_error_deg=float(np.mean([r.env.tracking_error_deg for r in runs])),
                power_w=float(np.mean([r.env.power_w for r in runs])),
                solves=sum(r.solves for r in runs),
                failed_solves=sum(r.failed_solves for r in runs),
                iterations=sum(r.iterations for r in runs),
                seconds=float(sum(r.seconds for r in runs)),
                episodes=runs,
            )
        )
    return points


def _main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m baselines.mpc",
        description="The causal NMPC fronts of a scoring set (JSON lines, one per episode).",
    )
    ap.add_argument("set", help="scoring set: test-v1 or validation-v1")
    ap.add_argument("--alphas", default=",".join(map(str, DEFAULT_ALPHAS)))
    ap.add_argument("--horizons", default=",".join(map(str, DEFAULT_HORIZONS_S)), help="[s]")
    ap.add_argument("--episodes", default=None, help="comma-separated episode indices")
    ap.add_argument("--out", default="-", help="output file (JSON lines); - for stdout")
    a = ap.parse_args(argv)
    alphas = [float(x) for x in a.alphas.split(",")]
    eps = scoring_episodes(a.set)
    if a.episodes:
        eps = tuple(eps[int(i)] for i in a.episodes.split(","))
    out = sys.stdout if a.out == "-" else open(a.out, "a", buffering=1)  # noqa: SIM115
    t0 = time.perf_counter()

    def progress(run: MPCEpisode) -> None:
        out.write(json.dumps({"kind": "mpc", **asdict(run)}) + "\n")
        out.flush()

    for h in (float(x) for x in a.horizons.split(",")):
        for pt in mpc_front(eps, alphas=alphas, horizon_s=h, progress=progress):
            row = {k: v for k, v in asdict(pt).items() if k != "episodes"}
            out.write(json.dumps({"kind": "mpc_point", "set": a.set, **row}) + "\n")
            out.flush()
    out.write(json.dumps({"kind": "done", "seconds": time.perf_counter() - t0}) + "\n")
    if out is not sys.stdout:
        out.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
