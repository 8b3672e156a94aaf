"""IPOPT through CasADi: the solver options both limit fronts use, and one solve's statistics.

Every solve is recorded as a :class:`SolveStats`: IPOPT's return status, whether it counts
as a success, its iterations and the wall-clock seconds of the call. With a C compiler on
the path the NLP's functions (objective, constraints, their derivatives) are compiled
(CasADi's JIT, ``-O1``) once per problem, which about halves the time of a solve; without
one CasADi's virtual machine evaluates them (the same numbers, slower).
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca

__all__ = ["SolveStats", "jit_available", "nlp_solver", "solve"]

#: IPOPT return statuses counted as a solved problem.
_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def jit_available() -> bool:
    """Whether CasADi can compile the NLP (a ``gcc`` on the path, its shell compiler's)."""
    return shutil.which("gcc") is not None


@dataclass(frozen=True)
class SolveStats:
    """One IPOPT solve."""

    status: str
    """IPOPT's return status, e.g. ``"Solve_Succeeded"``."""
    success: bool
    """``status`` is ``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``."""
    iterations: int
    """IPOPT iterations."""
    seconds: float
    """wall-clock time of the call [s]"""


def nlp_solver(
    name: str,
    nlp: dict[str, Any],
    *,
    tol: float = 1e-6,
    max_iter: int = 3000,
    jit: bool | None = None,
    options: dict[str, Any] | None = None,
) -> ca.Function:
    """An IPOPT :func:`casadi.nlpsol`, silent, exact Hessian.

    Args:
        name: the solver's name.
        nlp: ``{"x", "p", "f", "g"}`` (CasADi expressions).
        tol: IPOPT's ``tol`` (its scaled KKT error).
        max_iter: IPOPT's ``max_iter``.
        jit: compile the NLP's functions; ``None``: where :func:`jit_available`.
        options: further ``ipopt.*`` or CasADi options, applied last.
    """
    if jit is None:
        jit = jit_available()
    opts: dict[str, Any] = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": tol,
        "ipopt.max_iter": max_iter,
    }
    if jit:
        opts.update(
            {
                "jit": True,
                "compiler": "shell",
                "jit_options": {"flags": ["-O1"], "verbose": False},
            }
        )
    opts.update(options or {})
    return ca.nlpsol(name, "ipopt", nlp, opts)


def solve(solver: ca.Function, **args: Any) -> tuple[dict[str, Any], SolveStats]:
    """Call ``solver(**args)``; its solution and :class:`SolveStats`."""
    t0 = time.perf_counter()
    sol = solver(**args)
    seconds = time.perf_counter() - t0
    st = solver.stats()
    status = str(st.get("return_status", "unknown"))
    stats = SolveStats(status, status in _SUCCESS, int(st.get("iter_count", 0)), seconds)
    return sol, stats
