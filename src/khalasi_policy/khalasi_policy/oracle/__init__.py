"""The energy oracle (beyond the paper): a lower bound on the thrust impulse of any controller.

A lower bound on the thrust impulse of *any* controller in the env, and a
feasible reference.  Relaxation (proved in :func:`solve_oracle`'s docstring):
for the real vessel started at rest, ``dt sum(|T_l| + |T_r|) >= c_s int |s| dt``
and ``|s| <= 2 T / c_s`` (1.2 m/s), so the impulse of any trajectory is at least
the cost of the kinematic problem

    minimise  c_s int |u| dt   s.t.  dp/dt = u + w(p, t),  |u| <= u_max,
              |p(t_f) - goal| < r for some t_f <= t_0 + max_steps dt,

with full knowledge of the future flow, free turning and no inertia.  Its value
function ``V(p, t)`` is computed backwards in time by semi-Lagrangian dynamic
programming on a time-expanded grid (:func:`solve_oracle`: nodes every
``cell`` metres, ``time_step`` seconds, drift plus ``headings`` x ``speeds``
water velocities; arrival points inside the goal ball cost nothing more; the
hard constraints become a stopping cost per metre still to go, which keeps the
value a lower bound and continuous).  :func:`converge_oracle` refines the cell
and then the time step until the value changes by less than 2 % and returns
the refinement table.  The bilinear interpolation's numerical diffusion makes
coarse values too *high* (the value falls as the grid is refined, and a
greedy rollout of a coarse solution can beat its own value), so only a
converged value is a lower bound; report it with its table.
:class:`OracleController` rolls the greedy policy of ``V`` out in the real env
(with inertia and turn-rate limits) through the same tracker, planning for a
deadline ``rollout_margin`` earlier than the real one: a feasible reference
whose energy is an upper bound.

Modules, one concern each: :mod:`.config` (the discretisation and the action
set), :mod:`.interpolation` (reading V between nodes), :mod:`.split` (the DP
step: the direct update and the split scheme), :mod:`.kernels` (their fused
numba kernels), :mod:`.checkpoint` (resumable solves), :mod:`.solve` (the
backward sweep and the value), :mod:`.converge` (the refinement table) and
:mod:`.controller` (the rollout in the env).
"""
# kernels first: importing it sets numba's threading layer, which must happen before any numba use
from . import kernels  # noqa: F401 - imported for its side effect (see above)
from .config import OracleConfig
from .controller import OracleController
from .converge import converge_oracle
from .solve import OracleSolution, oracle_value, solve_oracle

__all__ = ["OracleConfig", "OracleController", "OracleSolution", "converge_oracle", "oracle_value", "solve_oracle"]

