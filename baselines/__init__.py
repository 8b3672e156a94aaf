"""baselines: the fronts every policy front is scored against.

The classical fronts (:mod:`baselines.pid_front`, :mod:`baselines.lqr`) tune a PID or an LQI
on validation; the optimal-control limit fronts (:mod:`baselines.open_loop`,
:mod:`baselines.mpc`) are computed from the twin's own equations (:mod:`baselines.step_map`)
with CasADi and IPOPT. ``import baselines`` does not import casadi (the modules that need it
import it), torch or Ax.
"""

__all__: list[str] = []
