"""Full-knowledge baselines: the paper's A* graph planner (here) and the energy oracle (:mod:`khalasi_policy.oracle`).

Both plan on the *true* flow (``core.flows``), both act through the same two
thrusters, the same action map and the same energy bookkeeping as the policy
(they return actions in [-1, 1] that :class:`~khalasi_policy.env.NavigationCore`
maps to thrust), so their energies are directly comparable.

Energy of moving through water
------------------------------
At steady surge ``s`` the two thrusts sum to ``c_s s`` (``vessel.py``), so the
thrust impulse spent per second is ``c_s s`` and the vessel's velocity through
the water is ``u = s (cos yaw, sin yaw)``.  To make good a ground track along a
unit direction ``e`` in a current ``w`` at water speed ``s``, the vessel crabs:
the ground speed along ``e`` is

    g = w . e + sqrt(s^2 - |w_perp|^2),        w_perp = w - (w . e) e,

(feasible when ``|w_perp| <= s`` and ``g > 0``), and covering a length ``L``
costs the thrust impulse ``c_s s L / g`` (N s).  In still water that is
``c_s L`` whatever the speed: 16.7 N s per metre for the default vessel.

Modules: :mod:`.legs` (the energy and crab solution of a leg),
:mod:`.tracker` (the water-velocity tracker both baselines act through) and
:mod:`.astar` (the graph, A* and the controller).  :mod:`.chart_route` is not a
baseline: it plans on the chart alone (no flow), what a boat knows, and gives a
policy's observation the waypoint around charted land (``observation.route_clearance``).
"""
from .astar import AStarConfig, AStarController, Clearance, GridGraph, astar, choose_waypoint, shortest_path_csgraph
from .chart_route import ChartRoute, route_plans
from .legs import crab_water_velocity, ground_speed_along, leg_energy
from .tracker import active_slots, track_water_velocity

__all__ = ["AStarConfig", "AStarController", "ChartRoute", "Clearance", "GridGraph", "active_slots", "astar",
           "choose_waypoint", "crab_water_velocity", "ground_speed_along", "leg_energy", "route_plans",
           "shortest_path_csgraph", "track_water_velocity"]

