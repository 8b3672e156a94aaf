"""The limit fronts' optimizers against brute force and an analytic case.

Expected values come from an exhaustive grid over the inputs, simulated with a numpy step
written from plant.md's equations (``limit_grid``, itself checked against
:class:`twin.plant.Aero2Plant` here), never from the optimizers.

Tolerances (open loop, 3 steps):

* *no worse than the grid*: every grid point whose exact power is at most the bound
  minus ``2 eps`` (the smoothed power overestimates the exact one by at most ``2 eps``) is
  feasible for IPOPT, so its simulated error may exceed the grid's best only by the
  solver's tolerance: 1e-4 deg (the slacks' barrier offset at ``tol = 1e-6`` is about 1e-6).
* *no better than the grid allows*: the optimum ``u*`` has a grid point within half a
  spacing ``d`` per input; the error and the power change by at most ``L d`` there, ``L``
  the sum over the inputs of the largest change per volt between grid neighbours (doubled
  for safety). So ``J* >= min{J(u_g) : P(u_g) <= bound + L_P d} - L_J d``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from limit_grid import input_tree, plant_steps, start_currents

from twin.plant import Aero2Params, Aero2Plant

DT = 0.1


def _lipschitz(values: np.ndarray, u: np.ndarray, points: int, steps: int) -> float:
    """Sum over the inputs of the largest |change of ``values``| per volt between neighbours
    of the input tree (neighbours along the last axis of each level)."""
    total = 0.0
    for k in range(steps):
        # tree level k: consecutive blocks of points^(steps-k-1) leaves share u_0..u_k-1,
        # and neighbours along input k are points^(steps-k-1) leaves apart
        stride = points ** (steps - k - 1)
        v = values.reshape(-1, points, stride)
        uk = u[k].reshape(-1, points, stride)
        dv = np.abs(np.diff(v, axis=1))
        du = np.abs(np.diff(uk, axis=1))
        ok = du > 1e-12
        total += float(np.max(dv[ok] / du[ok]))
    return total


def test_numpy_step_is_the_plant():
    rng = np.random.default_rng(7)
    for p in (Aero2Params(), Aero2Params(k_f=3.8e-6, K_sp=0.013, D_p=0.00172, i_max=1.5)):
        x = np.array(
            [
                rng.uniform(-2, 2, 40),
                rng.uniform(-4, 4, 40),
                rng.uniform(-500, 500, 40),
                rng.uniform(-500, 500, 40),
            ]
        )
        u = rng.uniform(-30, 30, 40)
        xn, e = plant_steps(p, x, u, DT)
        for j in range(40):
            plant = Aero2Plant(p)
            plant.reset(*x[:, j])
            plant.step(float(u[j]), DT)
            np.testing.assert_allclose(plant.state, xn[:, j], rtol=1e-12, atol=1e-12)
            assert plant.energy == pytest.approx(e[j], rel=1e-12, abs=1e-12)


def test_open_loop_three_steps_against_the_grid():
    from baselines.open_loop import OpenLoopProblem
    from baselines.scoring import score_on_plant
    from baselines.shooting import DEFAULT_POWER_SMOOTHING_W as EPS

    p, steps, points, bound = Aero2Params(), 3, 61, 8.0
    ref = np.full(steps, math.radians(1.0))
    u, theta, power, spacing = input_tree(p, np.zeros(4), steps, points, DT)
    err = np.degrees(np.mean(np.abs(theta - ref[:, None]), axis=0))
    # the bound binds: the best error at any power needs more than the bound
    assert power[np.argmin(err)] > 2 * bound

    problem = OpenLoopProblem(steps, p, DT, jit=False)
    u_opt, stats, predicted, _ = problem.solve(ref, bound)
    assert stats.success, stats.status
    got, i_start = score_on_plant(u_opt, ref, p, DT)
    assert got.power_w <= bound + 1e-6
    assert i_start <= p.i_max + 1e-6

    feasible = power <= bound - 2 * EPS
    assert got.tracking_error_deg <= err[feasible].min() + 1e-4

    d = spacing / 2
    l_err = 2 * _lipschitz(err, u, points, steps)
    l_pow = 2 * _lipschitz(power, u, points, steps)
    relaxed = power <= bound + l_pow * d
    lower = err[relaxed].min() - l_err * d
    assert got.tracking_error_deg >= lower
    # the bracket is informative: well under the error's spread over the feasible set
    assert l_err * d < 0.2 * (err[feasible].max() - err[feasible].min())


def test_open_loop_from_rest_at_the_reference_is_u_zero():
    """Analytic: at rest at 0 with reference 0, u = 0 keeps the beam there at zero power, and
    nothing has a lower error or power, so the optimum is zero error at zero power."""
    from baselines.episodes import scoring_episodes
    from baselines.open_loop import OpenLoopProblem
    from baselines.scoring import score_on_env, score_on_plant

    p = Aero2Params()
    problem = OpenLoopProblem(20, p, DT, jit=False)
    u, stats, predicted, _ = problem.solve(np.zeros(20), 1.0)
    assert stats.success, stats.status
    assert np.max(np.abs(u)) < 1e-6
    plant, _ = score_on_plant(u, np.zeros(20), p, DT)
    assert plant.tracking_error_deg < 1e-9 and plant.power_w < 1e-9
    # the env of a 2 s episode plays these inputs with the same result (its reference differs;
    # only the plant is compared here)
    ep = scoring_episodes("validation-v1", duration_s=2.0)[0]
    env = score_on_env(u, ep)
    assert env.objectives.power_w == pytest.approx(plant.power_w, abs=1e-12)


def test_mpc_one_step_against_a_search_of_its_input():
    """N = 1: the MPC's input minimizes one stage cost; a 0.001 V grid over the admissible
    interval brackets it (the cost changes by at most its largest slope times 0.0005 V).

    The MPC may exceed the grid's best by the smoothing (``alpha 2 eps / 96 W`` per step) and
    by the interior point's duality gap, about the number of inequalities (6) times IPOPT's
    tolerance 1e-6: 1e-5 allowed."""
    from baselines.mpc import CausalMPC
    from baselines.shooting import DEFAULT_POWER_SMOOTHING_W as EPS

    p = Aero2Params()
    mpc = CausalMPC(1, p, DT, jit=False, coast_start=True)
    rng = np.random.default_rng(3)
    for alpha in (0.0, 0.3, 0.8):
        for _ in range(3):
            x0 = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-1, 1), rng.uniform(-200, 200), 0.0])
            x0[3] = -x0[2] + rng.uniform(-20, 20)
            ref = rng.uniform(-0.6, 0.6)
            mpc.reset()
            s = mpc.step(x0, ref, alpha)
            assert s.stats.success, s.stats.status
            cost = _stage_costs(p, x0, np.array([[s.u]]), ref, alpha)[0]
            grid = _interval_grid(p, x0, 48001)
            costs = _stage_costs(p, x0, grid[None, :], ref, alpha)
            slope = np.max(np.abs(np.diff(costs)) / np.diff(grid))
            smoothing = alpha * 2 * EPS / 96.0
            assert cost <= costs.min() + smoothing + 1e-5
            assert cost >= costs.min() - slope * np.max(np.diff(grid)) / 2


def test_mpc_two_steps_against_a_search_of_its_first_input():
    """N = 2: for each first input of a grid, the best second input of a grid; the MPC's
    horizon cost lies within the grid's resolution of the best (slopes bound it as above;
    the duality gap of 12 inequalities at tolerance 1e-6 is allowed as 2e-5)."""
    from baselines.mpc import CausalMPC
    from baselines.shooting import DEFAULT_POWER_SMOOTHING_W as EPS

    p = Aero2Params()
    mpc = CausalMPC(2, p, DT, jit=False, coast_start=True)
    x0 = np.array([0.1, -0.3, 150.0, -140.0])
    points = 201
    for ref, alpha in ((0.3, 0.0), (0.3, 0.4), (-0.2, 0.7)):
        mpc.reset()
        s = mpc.step(x0, ref, alpha)
        assert s.stats.success, s.stats.status
        u, theta, mean_power, spacing = input_tree(p, x0, 2, points, DT)
        e = np.abs(theta - ref) / (math.pi / 2)
        # the horizon cost: sum of the stage costs; the mean power * 2 steps = sum of powers
        costs = (1 - alpha) * e.sum(axis=0) + alpha * 2 * mean_power / 96.0
        best = costs.min()
        plan = np.array(s.planned_u)
        got = _horizon_cost(p, x0, plan, ref, alpha)
        slope = _lipschitz(costs, u, points, 2)
        smoothing = alpha * 2 * 2 * EPS / 96.0
        assert got <= best + smoothing + 2e-5
        assert got >= best - 2 * slope * spacing / 2
        # the MPC's first input, followed by the best second input of a fine grid, is as good
        # as the best pair (the minima may be several: at u = 0 and elsewhere, of equal cost)
        x1, _ = plant_steps(p, x0.reshape(4, 1), np.array([plan[0]]), DT)
        second = _interval_grid(p, x1[:, 0], 20001)
        first_cost = _stage_costs(p, x0, np.array([plan[0]]), ref, alpha)[0]
        then = _stage_costs(p, x1[:, 0], second, ref, alpha).min()
        assert first_cost + then <= best + smoothing + 2e-5


def _interval_grid(p: Aero2Params, x0: np.ndarray, n: int) -> np.ndarray:
    from limit_grid import admissible

    lo, hi = admissible(p, x0.reshape(4, 1))
    return np.linspace(lo[0], hi[0], n)


def _stage_costs(p, x0, u, ref, alpha) -> np.ndarray:
    """The reward's stage cost (1 - alpha) e + alpha p of one step, every input of ``u``."""
    u = np.asarray(u, dtype=float).ravel()
    x = np.repeat(np.asarray(x0, dtype=float).reshape(4, 1), len(u), axis=1)
    assert np.all(np.abs(start_currents(p, x, u)) <= p.i_max + 1e-6)
    xn, e = plant_steps(p, x, u, DT)
    err = np.minimum(np.abs(xn[0] - ref) / (math.pi / 2), 1.0)
    return (1 - alpha) * err + alpha * np.minimum(e / DT / 96.0, 1.0)


def _horizon_cost(p, x0, plan, ref, alpha) -> float:
    x = np.asarray(x0, dtype=float).reshape(4, 1)
    total = 0.0
    for v in plan:
        total += float(_stage_costs(p, x[:, 0], np.array([v]), ref, alpha)[0])
        x, _ = plant_steps(p, x, np.array([v]), DT)
    return total
