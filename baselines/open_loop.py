"""The open-loop limit: the best input sequence with full preview, per power bound.

For one reference ``r`` of ``n`` steps from rest at 0, the epsilon-constraint problem

    minimize    (1/n) sum_k |theta_k+1 - r_k|                 [deg]
    subject to  (1/n) sum_k E_k / dt <= P_bound                [W]
                |u_k| <= u_max,  |i_j| <= i_max at every step's start,
                x_k+1 = F(x_k, u_k)  (the twin's step map),

over the inputs ``u_0 .. u_n-1`` (:class:`baselines.shooting.Shooting`; ``|.|`` of the
error by slacks, the power ``|u i_j|`` smoothed to ``sqrt((u i_j)^2 + eps^2)``, an upper
bound, so the simulated power is at most the bound). It knows the whole reference in
advance, so no controller, causal or not, does better on both objectives at once with
inputs that keep the amplifier out of its current clip: the front it traces over
``P_bound`` is the physical limit of the two objectives on that episode (up to the
optimizer's local optimality: IPOPT finds a local optimum of a nonconvex problem).

:func:`open_loop_front` sweeps the bound from the loosest down, each solve warm-started
from the previous one (the first from the twin's PID, :class:`twin.control.PitchPID`), and
scores every solution by simulating its inputs on the twin: on
:class:`twin.plant.Aero2Plant` and, the scorer of record, through the FMU in
:class:`twin.env.Aero2PitchEnv` (:mod:`baselines.scoring`).

Run ``python -m baselines.open_loop --help`` for a sweep from the command line.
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

from twin.plant import Aero2Params

from .episodes import Episode, episode_set, scoring_episodes
from .errors import BaselineInputError
from .ipopt import SolveStats, nlp_solver, solve
from .scoring import Objectives, score_on_env, score_on_plant
from .shooting import DEFAULT_POWER_SMOOTHING_W, Shooting

__all__ = [
    "DEFAULT_POWER_BOUNDS_W",
    "OpenLoopPoint",
    "OpenLoopProblem",
    "OpenLoopSolution",
    "open_loop_front",
]

#: The power bounds [W] of the default sweep.
DEFAULT_POWER_BOUNDS_W: tuple[float, ...] = (10.0, 8.0, 6.0, 5.0, 4.0, 3.0, 2.5, 2.0, 1.5, 1.0)

_DEG = 180.0 / math.pi


@dataclass(frozen=True)
class OpenLoopSolution:
    """The open-loop optimum of one episode under one power bound."""

    episode: str
    power_bound_w: float
    u_v: list[float]
    """the optimal inputs [V], one per step"""
    status: str
    """IPOPT's return status"""
    success: bool
    iterations: int
    seconds: float
    """wall-clock time of the solve [s]"""
    predicted: Objectives
    """the objectives the optimizer predicts (its smoothed power)"""
    plant: Objectives
    """the inputs simulated on :class:`twin.plant.Aero2Plant`"""
    env: Objectives
    """the inputs played through the FMU in :class:`twin.env.Aero2PitchEnv` (of record)"""
    env_steps: int
    max_start_current_a: float
    """the largest armature current at the start of a step on the plant [A] (``i_max`` up to
    the solver's tolerance: the twin's current clip stays inactive)"""


@dataclass(frozen=True)
class OpenLoopPoint:
    """One power bound over a set of episodes: a point of the open-loop front."""

    power_bound_w: float
    tracking_error_deg: float
    """mean over the episodes of the env's tracking error [deg]"""
    power_w: float
    """mean over the episodes of the env's mean power [W]"""
    failed_solves: int
    seconds: float
    """all solves of this bound [s]"""
    solutions: list[OpenLoopSolution]


class OpenLoopProblem:
    """The epsilon-constraint NLP for references of ``n_steps`` steps, from rest at 0.

    The reference and the bound are parameters of one NLP, so one (compiled) solver serves
    every episode of that length and every bound.

    Args:
        n_steps: steps of the reference.
        params: the plant (nominal by default).
        dt: step [s].
        inner_step: the twin's RK4 step [s].
        power_smoothing_w: ``eps`` [W] of the smoothed power.
        tol: IPOPT's tolerance.
        max_iter: IPOPT's iteration limit per solve.
        jit: compile the NLP (``None``: where a C compiler is found).
    """

    def __init__(
        self,
        n_steps: int,
        params: Aero2Params | None = None,
        dt: float = 0.1,
        inner_step: float = 0.01,
        power_smoothing_w: float = DEFAULT_POWER_SMOOTHING_W,
        tol: float = 1e-6,
        max_iter: int = 3000,
        jit: bool | None = None,
    ):
        if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
            raise BaselineInputError("n_steps", f"must be a positive integer, got {n_steps!r}")
        self.params = params or Aero2Params()
        self.n = n_steps
        self.dt = dt
        self.power_smoothing_w = power_smoothing_w
        ref = ca.MX.sym("r", 1, n_steps)
        bound = ca.MX.sym("bound")
        self.shooting = sh = Shooting(
            n_steps, ca.MX.zeros(4), ref, self.params, dt, inner_step, power_smoothing_w
        )
        self._power = ca.sum2(sh.energy) / (n_steps * dt)
        self._error = ca.sum2(sh.slack) * _DEG / n_steps
        nlp = {
            "x": sh.w,
            "p": ca.vertcat(ca.vec(ref), bound),
            "f": self._error,
            "g": ca.vertcat(sh.g, self._power - bound),
        }
        self._lbg = np.r_[sh.lbg, -np.inf]
        self._ubg = np.r_[sh.ubg, 0.0]
        self._solver = nlp_solver(
            "open_loop",
            nlp,
            tol=tol,
            max_iter=max_iter,
            jit=jit,
            options={
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_init": 1e-3,
                "ipopt.warm_start_bound_push": 1e-6,
                "ipopt.warm_start_mult_bound_push": 1e-6,
            },
        )
        self._predict = ca.Function("predict", [sh.w, nlp["p"]], [self._error, self._power])

    def solve(
        self, reference: Sequence[float], power_bound_w: float, warm: dict | None = None
    ) -> tuple[np.ndarray, SolveStats, Objectives, dict]:
        """One solve.

        Args:
            reference: ``n_steps`` references [rad].
            power_bound_w: the bound on the mean power [W], above ``2 eps``.
            warm: the ``warm`` of a previous solve (primal and dual start); ``None``: the
                PID's trajectory.

        Returns:
            ``(u, stats, predicted, warm)``: the inputs [V], the solve's statistics, the
            objectives the optimizer predicts, and the start for the next solve.
        """
        ref = np.asarray(reference, dtype=float).ravel()
        if ref.shape != (self.n,) or not np.all(np.isfinite(ref)):
            raise BaselineInputError(
                "reference",
                f"must be {self.n} finite angles [rad], got shape {np.shape(reference)}",
            )
        bound = float(power_bound_w)
        if not (math.isfinite(bound) and bound > 2.0 * self.power_smoothing_w):
            raise BaselineInputError(
                "power_bound_w",
                f"must exceed twice the power smoothing, {2 * self.power_smoothing_w:g} W "
                f"(the smoothed power of u = 0), got {power_bound_w!r}",
            )
        p = np.r_[ref, bound]
        sh = self.shooting
        args = dict(p=p, lbg=self._lbg, ubg=self._ubg, lbx=sh.lbx, ubx=sh.ubx)
        if warm is None:
            args["x0"] = sh.pid_guess(np.zeros(4), ref, self.params)
        else:
            args.update(x0=warm["x"], lam_x0=warm["lam_x"], lam_g0=warm["lam_g"])
        sol, stats = solve(self._solver, **args)
        w = np.array(sol["x"]).ravel()
        err, power = self._predict(w, p)
        new_warm = {k: np.array(sol[k]).ravel() for k in ("x", "lam_x", "lam_g")}
        u = np.clip(sh.unpack(w)[0], -self.params.u_max, self.params.u_max)
        return u, stats, Objectives(float(err), float(power)), new_warm

    def sweep(
        self, episode: Episode, bounds: Sequence[float], score_env: bool = True
    ) -> list[OpenLoopSolution]:
        """Every bound on one episode, loosest first, each solve warm-started from the last
        successful one; the solutions in the order of ``bounds``."""
        out: dict[int, OpenLoopSolution] = {}
        warm = None
        for i in sorted(range(len(bounds)), key=lambda j: -float(bounds[j])):
            u, stats, predicted, new_warm = self.solve(episode.reference, bounds[i], warm)
            if stats.success:
                warm = new_warm
            plant, i_start = score_on_plant(
                u, episode.reference, self.params, self.dt, self.shooting.inner_step
            )
            env = score_on_env(u, episode) if score_env else None
            out[i] = OpenLoopSolution(
                episode=episode.name,
                power_bound_w=float(bounds[i]),
                u_v=u.tolist(),
                status=stats.status,
                success=stats.success,
                iterations=stats.iterations,
                seconds=stats.seconds,
                predicted=predicted,
                plant=plant,
                env=env.objectives if env else plant,
                env_steps=env.env_steps if env else 0,
                max_start_current_a=i_start,
            )
        return [out[i] for i in range(len(bounds))]


def open_loop_front(
    episodes: str | Sequence[Episode],
    *,
    params: Aero2Params | None = None,
    bounds: Sequence[float] = DEFAULT_POWER_BOUNDS_W,
    dt: float = 0.1,
    power_smoothing_w: float = DEFAULT_POWER_SMOOTHING_W,
    tol: float = 1e-6,
    max_iter: int = 3000,
    jit: bool | None = None,
    score_env: bool = True,
    progress=None,
) -> list[OpenLoopPoint]:
    """The open-loop front over a set of episodes: one point per power bound.

    Args:
        episodes: a scoring set's name (``"test-v1"``, ``"validation-v1"``) or its
            :class:`~baselines.episodes.Episode` s (all of one length and plant).
        params: the plant when ``episodes`` is a name (nominal by default).
        bounds: the power bounds [W].
        dt: step [s] when ``episodes`` is a name.
        power_smoothing_w: ``eps`` [W] of the smoothed power.
        tol: IPOPT's tolerance.
        max_iter: IPOPT's iteration limit per solve.
        jit: compile the NLP (``None``: where a C compiler is found).
        score_env: also play every solution through the env (the scorer of record);
            ``False`` scores on :class:`twin.plant.Aero2Plant` only (``env`` = ``plant``).
        progress: called with each episode's solutions as they are done, if given.

    Returns:
        One :class:`OpenLoopPoint` per bound, in the order of ``bounds``; its objectives
        are the means over the episodes of the env's.
    """
    eps = episode_set(episodes, params, dt)
    if not bounds:
        raise BaselineInputError("bounds", "needs at least one power bound")
    problem = OpenLoopProblem(
        eps[0].n_steps, eps[0].params, eps[0].dt, 0.01, power_smoothing_w, tol, max_iter, jit
    )
    per_episode = []
    for ep in eps:
        sols = problem.sweep(ep, bounds, score_env)
        per_episode.append(sols)
        if progress is not None:
            progress(sols)
    points = []
    for i, b in enumerate(bounds):
        sols = [s[i] for s in per_episode]
        points.append(
            OpenLoopPoint(
                power_bound_w=float(b),
                tracking_error_deg=float(np.mean([s.env.tracking_error_deg for s in sols])),
                power_w=float(np.mean([s.env.power_w for s in sols])),
                failed_solves=sum(not s.success for s in sols),
                seconds=float(sum(s.seconds for s in sols)),
                solutions=sols,
            )
        )
    return points


def _main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m baselines.open_loop",
        description="The open-loop limit front of a scoring set (JSON lines, one per episode).",
    )
    ap.add_argument("set", help="scoring set: test-v1 or validation-v1")
    ap.add_argument("--bounds", default=",".join(map(str, DEFAULT_POWER_BOUNDS_W)))
    ap.add_argument("--episodes", default=None, help="comma-separated episode indices")
    ap.add_argument("--out", default="-", help="output file (JSON lines); - for stdout")
    a = ap.parse_args(argv)
    bounds = [float(b) for b in a.bounds.split(",")]
    eps = scoring_episodes(a.set)
    if a.episodes:
        eps = tuple(eps[int(i)] for i in a.episodes.split(","))
    out = sys.stdout if a.out == "-" else open(a.out, "a", buffering=1)  # noqa: SIM115
    t0 = time.perf_counter()

    def progress(sols: list[OpenLoopSolution]) -> None:
        for s in sols:
            out.write(json.dumps({"kind": "open_loop", **asdict(s)}) + "\n")
        out.flush()

    points = open_loop_front(eps, bounds=bounds, progress=progress)
    for pt in points:
        row = {k: v for k, v in asdict(pt).items() if k != "solutions"}
        out.write(json.dumps({"kind": "open_loop_point", "set": a.set, **row}) + "\n")
    out.write(json.dumps({"kind": "done", "seconds": time.perf_counter() - t0}) + "\n")
    if out is not sys.stdout:
        out.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
