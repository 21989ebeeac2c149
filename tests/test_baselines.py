"""A* graph baseline, the water-velocity tracker and the energy oracle."""
from dataclasses import replace

import numpy as np
import pytest

from flows_for_tests import Headland, UniformFlow, VortexStreet
from khalasi_flow_sim import make_flow
from khalasi_policy import GoToGoalController
from khalasi_policy.oracle import OracleConfig, OracleController, converge_oracle, solve_oracle
from khalasi_policy.oracle.interpolation import bilinear, interpolate
from khalasi_policy.planning import (AStarConfig, AStarController, Clearance, GridGraph, astar, choose_waypoint,
                                     crab_water_velocity, leg_energy, shortest_path_csgraph, track_water_velocity)
from khalasi_policy.evaluation import evaluate_controller
from khalasi_policy.layouts import Box, Region
from khalasi_thrusters import VesselParams, VesselState, action_to_thrust

P = VesselParams()
C_S = P.surge_damping   # N s / m: thrust impulse per metre through still water


def flow_on(graph, flow, t=0.0):
    return flow.velocity(graph.sample_x, graph.sample_y, t)


@pytest.mark.parametrize("search", [astar, shortest_path_csgraph])
def test_straight_path_in_still_water_costs_c_s_per_metre(search):
    g = GridGraph((0.0, 100.0, 0.0, 40.0), cell=5.0)
    cost, level, wet = g.edge_costs(*flow_on(g, UniformFlow(0.0, 0.0, g.bounds)), speeds=(0.3, 0.6, 1.2))
    assert wet.all()
    start, goal = int(g.node_of(2.5, 17.5)), int(g.node_of(52.5, 17.5))
    path, total = search(g, cost, start, goal)
    # the straight row of 11 nodes, 50 m at c_s N s per metre whatever the speed
    assert path == list(range(start, goal + 1))
    assert np.allclose(g.node_y[path], 17.5)
    assert total == pytest.approx(50.0 * C_S, rel=1e-12)
    # a pure diagonal: 4 diagonal edges of 5 sqrt(2) m
    path, total = search(g, cost, int(g.node_of(2.5, 2.5)), int(g.node_of(22.5, 22.5)))
    assert len(path) == 5 and total == pytest.approx(4 * 5 * np.sqrt(2) * C_S, rel=1e-12)


def test_leg_energy_matches_hand_computation():
    L = 10.0
    # tail current 0.3 m/s, water speed 0.6: ground 0.9 m/s, 11.1 s at c_s 0.6 N
    assert leg_energy(0.3, 0.0, 1.0, 0.0, L, 0.6) == pytest.approx(C_S * 0.6 * L / 0.9)
    # cross current 0.3: crab at 0.6 m/s, ground sqrt(0.36 - 0.09)
    assert leg_energy(0.0, 0.3, 1.0, 0.0, L, 0.6) == pytest.approx(C_S * 0.6 * L / np.sqrt(0.27))
    # head current as strong as the water speed: infeasible
    assert leg_energy(-0.3, 0.0, 1.0, 0.0, L, 0.3) == np.inf
    assert leg_energy(0.0, 0.7, 1.0, 0.0, L, 0.6) == np.inf


def test_crab_water_velocity_makes_good_the_direction():
    ux, uy = crab_water_velocity(np.array([1.0]), np.array([0.0]), np.array([0.1]), np.array([0.3]), 0.6, 1.2)
    gx, gy = ux + 0.1, uy + 0.3
    assert abs(gy[0]) < 1e-12 and gx[0] > 0 and np.hypot(ux, uy)[0] == pytest.approx(0.6)
    # too strong for 0.6: falls back to the vessel's max speed
    ux, uy = crab_water_velocity(np.array([1.0]), np.array([0.0]), np.array([0.0]), np.array([0.8]), 0.6, 1.2)
    assert np.hypot(ux, uy)[0] == pytest.approx(1.2) and abs(uy[0] + 0.8) < 1e-12


def test_astar_and_dijkstra_agree_in_a_vortex_street_and_avoid_dry_cells():
    flow = VortexStreet()
    g = GridGraph(flow.bounds, cell=5.0)
    for t in (0.0, 37.0, 120.0):
        cost, _, wet = g.edge_costs(*flow_on(g, flow, t), speeds=AStarConfig().speeds)
        assert (~wet).sum() >= 1                       # the dry disc at (60, 50)
        s, goal = int(g.node_of(10.0, 50.0)), int(g.node_of(290.0, 50.0))
        p1, c1 = astar(g, cost, s, goal)
        p2, c2 = shortest_path_csgraph(g, cost, s, goal)
        assert c1 == pytest.approx(c2, rel=1e-9) and np.isfinite(c1)
        assert wet[p1].all()
        edges = [int(np.flatnonzero(g.dst[g.indptr[a]:g.indptr[a + 1]] == b)[0]) + g.indptr[a]
                 for a, b in zip(p1[:-1], p1[1:])]
        assert sum(cost[e] for e in edges) == pytest.approx(c1)


def test_no_path_when_the_goal_is_walled_off():
    g = GridGraph((0.0, 50.0, 0.0, 50.0), cell=5.0)
    cost = np.full(g.n_edges, np.inf)
    assert astar(g, cost, 0, 5) == ([], float("inf"))
    assert shortest_path_csgraph(g, cost, 0, 5) == ([], float("inf"))


def test_tracker_cruises_straight_turns_in_place_and_drifts():
    st = VesselState.at([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    a = track_water_velocity(st, np.array([0.6, 0.0, 0.0]), np.array([0.0, 0.6, 0.0]), P)
    T = action_to_thrust(a, P)
    assert T[0, 0] == pytest.approx(T[0, 1]) and T[0].sum() == pytest.approx(C_S * 0.6)   # aligned: c_s s
    assert T[1, 1] > T[1, 0] and T[1].sum() < T[0].sum()      # 90 deg left: turn CCW, less surge
    assert np.all(a[2] == 0)                                   # zero water velocity = drift, no thrust
    assert np.all(np.abs(a) <= 1)


@pytest.mark.slow
def test_astar_controller_reaches_the_goal_in_uniform_currents():
    for flow in (UniformFlow(0.3, 0.0), UniformFlow(0.2, 0.25)):
        ctl = AStarController()
        recs = evaluate_controller(ctl, flow, "vertical", episodes=3, seed=1)
        assert all(r["success"] for r in recs), [r["status"] for r in recs]
        assert len(ctl.replan_ms) > 100 and np.all(np.isfinite(ctl.replan_ms))
        for r in recs:
            # in a uniform current the straight crab at the cheapest speed level is optimal: the
            # planned 8-connected path and the tracking may cost a little more, never much
            d = np.subtract(r["goal"], r["start"])
            e = d / np.hypot(*d)
            best = min(leg_energy(flow.u, flow.v, e[0], e[1], np.hypot(*d) - 5.0, s) for s in AStarConfig().speeds)
            assert 0.97 * best <= r["thrust_impulse"] <= 1.15 * best, (r["thrust_impulse"], best)


@pytest.mark.slow
def test_astar_controller_in_a_cylinder_wake():
    flow = make_flow("single_cylinder", progress=False)
    recs = evaluate_controller(AStarController(AStarConfig(method="dijkstra")), flow, "vertical", episodes=2, seed=3)
    assert all(r["success"] for r in recs)


def test_clearance_leaves_out_the_nodes_near_land_where_it_is_and_not_the_domain_border():
    flow = Headland(box=(90.0, 110.0, 0.0, 62.0))
    g = GridGraph(flow.bounds, cell=5.0)
    top = int(g.node_of(97.5, 62.5))      # 0.5 m above the headland
    side = int(g.node_of(87.5, 30.0))     # 2.5 m west of it
    corner = int(g.node_of(2.5, 2.5))     # the domain's corner: the bounds are not land
    u, v = flow_on(g, flow)
    wet = np.isfinite(u[g.n_undirected:])
    cls = {c: Clearance(g, flow, c) for c in (0.0, 2.0, 3.0)}
    masks = {c: cl.usable(0.0, wet) for c, cl in cls.items()}
    assert len(cls[0.0].nodes) == 0 and masks[0.0].all()
    assert masks[2.0][side] and not masks[2.0][top] and not masks[3.0][side]
    assert all(m[corner] for m in masks.values())
    assert top in cls[2.0].nodes and side not in cls[2.0].nodes     # only the coast's nodes are sampled
    assert len(Clearance(g, UniformFlow(0.0, 0.0, flow.bounds), 3.0).nodes) == 0   # no chart: all water
    # a charted obstacle that is elsewhere now (a moving cylinder's sweep) does not keep the path out
    moved = Clearance(g, flow, 2.0)
    moved.flow = Headland(box=(1000.0, 1001.0, 0.0, 1.0), bounds=flow.bounds)
    assert moved.usable(0.0, np.ones(g.n_nodes, dtype=bool)).all()
    _, _, wet = g.edge_costs(u, v, speeds=(0.6,))
    _, _, usable = g.edge_costs(u, v, speeds=(0.6,), usable=masks[2.0])
    assert wet[top] and not usable[top] and usable[side]
    with pytest.raises(ValueError, match="clearance"):
        AStarConfig(clearance=-1.0)


def test_choose_waypoint_backs_off_to_a_leg_in_sight_over_water():
    flow = Headland(box=(90.0, 110.0, 0.0, 62.0))

    def in_water(xs, ys):
        return np.isfinite(flow.velocity(xs, ys, 0.0)[0])

    pos = (80.0, 46.0)
    pts = np.array([[82.5, 52.5], [87.5, 62.5], [92.5, 67.5], [97.5, 67.5], [150.0, 20.0]])
    assert choose_waypoint(pos, pts, 10.0) == 1                       # the first point >= 10 m away
    assert choose_waypoint(pos, pts, 30.0) == 4                       # none that far: the goal
    # the legs to (150, 20) and (97.5, 67.5) cross the headland, the one to (92.5, 67.5) clears its
    # corner (90, 62) by 0.4 m; the leg to (87.5, 62.5) by 2.5 m
    assert choose_waypoint(pos, pts, 30.0, in_water) == 2
    assert choose_waypoint(pos, pts, 30.0, in_water, width=2.0) == 1
    assert choose_waypoint(pos, pts, 10.0, in_water, width=2.0) == 1
    assert choose_waypoint(pos, pts, 10.0, in_water, width=3.0) == 0  # no leg in sight: the next node
    assert choose_waypoint(pos, pts[:1], 10.0, in_water, width=3.0) == 0


@pytest.mark.slow
def test_astar_los_rounds_a_headland_whose_corner_the_paper_astar_cuts():
    from khalasi_policy.evaluate import make_controller
    from khalasi_policy.layouts import Box, Region

    flow = Headland(0.0, -0.2, box=(90.0, 110.0, 0.0, 62.0))   # still water but a current onto the coast
    layout = Region(start=(Box(60.0, 80.0, 5.0, 40.0),), goal=(Box(120.0, 140.0, 5.0, 40.0),), absolute=True)
    paper = evaluate_controller(make_controller("astar")[0], flow, layout, episodes=3, seed=2)
    los = evaluate_controller(make_controller("astar_los")[0], flow, layout, episodes=3, seed=2)
    assert [r["status"] for r in paper] == ["collided"] * 3
    assert [r["status"] for r in los] == ["reached"] * 3
    assert [r["start"] for r in los] == [r["start"] for r in paper]


def test_astar_needs_reset_and_rejects_bad_config():
    with pytest.raises(RuntimeError):
        AStarController().act({"state": np.zeros((1, 10))})
    with pytest.raises(ValueError):
        AStarConfig(method="bfs")
    with pytest.raises(ValueError):
        AStarConfig(speeds=(0.0,))
    with pytest.raises(ValueError, match="los_step"):
        AStarConfig(los_step=0.0)


def test_monotone_lookup_stays_within_its_cells_nodes_and_keeps_linear_functions_exact():
    xs, ys = np.linspace(0.0, 10.0, 11), np.linspace(0.0, 5.0, 6)
    X, Y = np.meshgrid(xs, ys)
    spike = np.where((X == 5.0) & (Y == 2.0), 1.0, 0.0)       # Catmull-Rom rings around it: negative lobes
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.0, 10.0, 2000), rng.uniform(0.0, 5.0, 2000)
    cr, mono = (interpolate(spike, xs, ys, x, y, m) for m in ("bicubic", "monotone"))
    assert cr.min() < -0.01                                  # the undershoot a DP's min would pick up
    assert mono.min() >= 0.0 and mono.max() <= 1.0
    i, j = np.minimum(x.astype(int), 9), np.minimum(y.astype(int), 4)
    lo = np.minimum.reduce([spike[j, i], spike[j, i + 1], spike[j + 1, i], spike[j + 1, i + 1]])
    hi = np.maximum.reduce([spike[j, i], spike[j, i + 1], spike[j + 1, i], spike[j + 1, i + 1]])
    assert np.all((mono >= lo - 1e-12) & (mono <= hi + 1e-12))
    inside = (cr >= lo) & (cr <= hi)
    np.testing.assert_allclose(mono[inside], cr[inside], rtol=1e-12)   # clipped only where it overshoots
    lin = 2.0 * X - 3.0 * Y + 1.0
    np.testing.assert_allclose(interpolate(lin, xs, ys, x, y, "monotone"), 2.0 * x - 3.0 * y + 1.0, atol=1e-9)


ANALYTIC = 35.0 * C_S * 1.2 / 0.9   # 35 m against 0.3 m/s at full speed (0.9 m/s over ground)


def test_bicubic_lookup_is_exact_for_quadratics_inside_and_linear_functions_to_the_border():
    xs, ys = np.linspace(0.0, 10.0, 11), np.linspace(0.0, 5.0, 6)
    X, Y = np.meshgrid(xs, ys)
    x = np.array([3.3, 5.5, 7.25, 0.0, 10.0, 0.4, 9.9])
    y = np.array([2.2, 3.3, 1.5, 0.0, 5.0, 4.7, 0.2])
    inner = slice(0, 3)                     # at least one node from every edge
    quad = lambda x, y: 0.5 * x ** 2 - x * y + 2.0 * y ** 2 + 3.0
    lin = lambda x, y: 2.0 * x - 3.0 * y + 1.0
    got = interpolate(quad(X, Y), xs, ys, x, y, "bicubic")
    np.testing.assert_allclose(got[inner], quad(x, y)[inner], rtol=1e-12)
    # bilinear is not exact for a quadratic: this is what piles up in the DP
    assert np.max(np.abs(bilinear(quad(X, Y), xs, ys, x, y)[inner] - quad(x, y)[inner])) > 0.05
    np.testing.assert_allclose(interpolate(lin(X, Y), xs, ys, x, y, "bicubic"), lin(x, y), rtol=1e-12)
    assert np.isnan(interpolate(lin(X, Y), xs, ys, np.array([10.5]), np.array([1.0]), "bicubic")).all()
    with pytest.raises(ValueError, match="interpolation"):
        OracleConfig(interpolation="nearest")


@pytest.mark.parametrize("interpolation,scheme", [("bicubic", "direct"), ("monotone", "direct"),
                                                  ("bilinear", "direct"),
                                                  pytest.param("monotone", "split", marks=pytest.mark.slow)])
def test_oracle_converges_to_the_analytic_upstream_value(interpolation, scheme):
    flow = UniformFlow(0.3, 0.0, (0.0, 100.0, 0.0, 40.0))
    rows, sol = converge_oracle(flow, (70.0, 20.0), (30.0, 20.0), 0.0, 300.0,
                                OracleConfig(cell=10.0, time_step=5.0, headings=8, interpolation=interpolation,
                                             scheme=scheme),
                                tol=0.02)
    assert all(r["scheme"] == scheme and r["interpolation"] == interpolation for r in rows)
    assert rows[-1].get("converged") and len(rows) >= 2
    assert rows[-1]["change"] < 0.02
    assert rows[-1]["value_Ns"] == pytest.approx(ANALYTIC, rel=0.03)
    roll = sol.relaxed_rollout((70.0, 20.0))
    assert roll["reached"] and roll["cost"] == pytest.approx(rows[-1]["value_Ns"], rel=0.05)


def _split_problem(mode, cell=2.0):
    """A 60 m x 40 m grid, a bumpy V and a swirling flow, for the split-step kernels against plain gathers."""
    from khalasi_policy.oracle.config import actions
    from khalasi_policy.oracle.split import SplitSweep
    xs, ys = np.arange(0.0, 60.0 + 1e-9, cell), np.arange(0.0, 40.0 + 1e-9, cell)
    X, Y = np.meshgrid(xs, ys)
    goal, radius, penalty, tau = np.array([45.0, 22.0]), 5.0, 5 * C_S, 0.5
    V = np.hypot(X - goal[0], Y - goal[1]) * C_S + 20 * np.sin(X / 7.0) * np.cos(Y / 5.0) + 30.0
    wu = (0.6 * np.sin(Y / 6.0)).ravel()
    wv = (0.5 * np.cos(X / 9.0)).ravel()
    ux, uy = actions(16, (0.4, 0.8, 1.2), P)
    cost = C_S * np.hypot(ux, uy) * tau
    sweep = SplitSweep(xs, ys, ux, uy, cost, tau, goal, radius, mode)
    return sweep, xs, ys, X, Y, V, wu, wv, ux, uy, cost, goal, radius, penalty, tau


@pytest.mark.parametrize("mode", ["monotone", "bilinear"])
def test_split_step_kernel_is_the_stencil_min_read_at_the_drifted_node(mode):
    # The fused numba step against its definition, by plain gathers:
    # G(p) = min_a [c_a + V(p + u_a tau)], then V_m(x) = G(x + w(x) tau), away from the band.
    import torch
    sweep, xs, ys, X, Y, V, wu, wv, ux, uy, cost, goal, radius, penalty, tau = _split_problem(mode)
    got = sweep.step(torch.as_tensor(V, dtype=torch.float32), wu, wv, tau).numpy()
    arrivals = [interpolate(V, xs, ys, X + ux[a] * tau, Y + uy[a] * tau, mode) for a in range(len(ux))]
    G = np.nanmin([cost[a] + np.maximum(arrivals[a], 0.0) for a in range(len(ux))], axis=0)
    want = np.maximum(interpolate(G, xs, ys, X + wu.reshape(X.shape) * tau, Y + wv.reshape(X.shape) * tau, mode), 0)
    inside = np.ones(X.size, dtype=bool)
    inside[sweep.band(np.zeros(X.size, dtype=bool), wu, wv, tau).numpy()] = False
    assert 0.1 < inside.mean() < 0.9                                 # both parts of the grid are exercised
    assert np.allclose(got[inside], want.ravel()[inside], rtol=1e-5, atol=1e-4)
    assert not np.allclose(got[inside], V.ravel()[inside], rtol=1e-2)   # it did step


@pytest.mark.parametrize("mode", ["monotone", "bicubic", "bilinear"])
def test_direct_update_kernel_reads_every_arrival_point_with_the_ball_and_the_bounds(mode):
    import torch
    from khalasi_policy.oracle.interpolation import lookup
    from khalasi_policy.oracle.split import direct_update
    sweep, xs, ys, X, Y, V, wu, wv, ux, uy, cost, goal, radius, penalty, tau = _split_problem(mode, cell=1.0)
    nodes = np.flatnonzero((np.hypot(X - goal[0], Y - goal[1]) < radius + 2.0).ravel()
                           | (X.ravel() < 1.5) | (Y.ravel() > 38.5))             # the ball's edge and two bounds
    got = direct_update(torch.as_tensor(V, dtype=torch.float32), nodes, wu[nodes], wv[nodes], tau, xs, ys, ux, uy,
                         cost, goal, radius, penalty, mode).numpy()
    px = X.ravel()[nodes, None] + (ux[None] + wu[nodes, None]) * tau
    py = Y.ravel()[nodes, None] + (uy[None] + wv[nodes, None]) * tau
    want = (cost[None] + np.maximum(lookup(V, xs, ys, px, py, goal, radius, penalty, mode), 0.0)).min(axis=1)
    outside = (px < xs[0]) | (px > xs[-1]) | (py < ys[0]) | (py > ys[-1])
    assert outside.any() and (np.hypot(px - goal[0], py - goal[1]) < radius).any()   # both fixes are exercised
    assert np.allclose(got, want, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("interpolation", ["monotone", "bilinear"])
def test_split_scheme_gives_the_direct_value_with_bounds_outflow_a_dry_disc_and_a_moving_flow(interpolation):
    # Outflow through the top and right edges, a dry disc upstream of the goal, travelling vortices:
    # every place where G jumps and the split scheme must fall back on the direct update.
    # Without that fallback the goal's zero and the stopping cost leak inward and the value collapses
    # towards 0 (measured: single cylinder 3.8 N s at 1.25 m against the direct 250), so agreeing to a
    # few per cent at a coarse 4 m cell is the test; the two schemes differ only in where they interpolate.
    flow = VortexStreet(bounds=(0.0, 100.0, 0.0, 80.0), speed=0.4)
    cfg = OracleConfig(cell=4.0, time_step=0.5, headings=16, interpolation=interpolation)
    direct = solve_oracle(flow, (85.0, 60.0), 0.0, 80.0, cfg, keep_history=False)
    split = solve_oracle(flow, (85.0, 60.0), 0.0, 80.0, replace(cfg, scheme="split"), keep_history=False)
    assert split.V.shape == direct.V.shape == (1, 21, 26)           # only V at t0 kept
    rel = np.abs(split.V[0] - direct.V[0]) / np.maximum(direct.V[0], 1.0)
    assert rel.mean() < 0.01 and rel.max() < 0.1, (rel.mean(), rel.max())     # measured 0.3 % / 4.5 % (monotone)
    start = (np.array([15.0]), np.array([30.0]))
    assert split.value(*start)[0] == pytest.approx(direct.value(*start)[0], rel=0.03)   # measured 1.7 %
    with pytest.raises(ValueError, match="split"):
        OracleConfig(scheme="split", interpolation="bicubic")
    with pytest.raises(ValueError, match="scheme"):
        OracleConfig(scheme="fast")


def test_converge_oracle_resumes_a_capped_refinement_where_it_stopped():
    flow = UniformFlow(0.3, 0.0, (0.0, 100.0, 0.0, 40.0))
    args = (flow, (70.0, 20.0), (30.0, 20.0), 0.0, 300.0, OracleConfig(cell=10.0, time_step=5.0, headings=8))
    full, _ = converge_oracle(*args, tol=0.05)
    saved = []
    capped, _ = converge_oracle(*args, tol=0.05, max_levels=2, on_row=lambda rs: saved.append(len(rs)))
    assert saved == [1, 2] and not capped[-1]["converged"]
    resumed, sol = converge_oracle(*args, tol=0.05, resume=capped)
    assert sol is not None and len(resumed) == len(full)
    for a, b in zip(resumed, full):
        assert (a["refined"], a["cell_m"], a["time_step_s"], a["converged"]) == \
            (b["refined"], b["cell_m"], b["time_step_s"], b["converged"])
        assert a["value_Ns"] == pytest.approx(b["value_Ns"], rel=1e-6)
    again, none = converge_oracle(*args, tol=0.05, resume=resumed)       # done already: nothing solved
    assert none is None and again == resumed


def test_converge_oracle_decides_convergence_at_dt_even_with_the_levels_used_up():
    # A cell refinement under tol at the env's dt is converged with no further solve, so the levels cap
    # (which stops solves) must not leave it "not converged": the 0.039 m oscillating level hit exactly this.
    flow = UniformFlow(0.3, 0.0, (0.0, 100.0, 0.0, 40.0))
    args = (flow, (70.0, 20.0), (30.0, 20.0), 0.0, 300.0, OracleConfig(cell=10.0, time_step=0.5, headings=8))
    full, _ = converge_oracle(*args, tol=0.05)
    assert full[-1]["converged"] and full[-1]["refined"] == "cell" and full[-1]["change"] < 0.05
    capped, _ = converge_oracle(*args, tol=0.05, max_levels=len(full))
    assert capped[-1]["converged"]
    short, _ = converge_oracle(*args, tol=0.05, max_levels=len(full) - 1)     # one level short: not decided
    assert not short[-1]["converged"]
    unmarked = [dict(r) for r in full]
    unmarked[-1]["converged"] = False                   # a table saved by the old rule
    again, none = converge_oracle(*args, tol=0.05, resume=unmarked, max_levels=len(full))
    assert none is None and again[-1]["converged"]


@pytest.mark.parametrize("oracle_cfg", [OracleConfig(cell=5.0, time_step=0.5, headings=16),
                                        OracleConfig(cell=5.0, time_step=2.5, headings=16, interpolation="bilinear")],
                         ids=["bicubic", "bilinear"])
@pytest.mark.slow
def test_oracle_value_is_below_every_feasible_rollout(oracle_cfg):
    flow = make_flow("quad_gyre")
    layout = Region(start=(Box(20.0, 30.0, 20.0, 30.0),), goal=(Box(120.0, 130.0, 110.0, 130.0),), absolute=True)
    horizon_cfg = oracle_cfg
    oracle = OracleController(horizon_cfg)
    rec_o = evaluate_controller(oracle, flow, layout, episodes=2, seed=4)
    rec_g = evaluate_controller(GoToGoalController(), flow, layout, episodes=2, seed=4)
    rec_a = evaluate_controller(AStarController(), flow, layout, episodes=2, seed=4)
    for i in range(2):
        bound = oracle.values[i]
        assert np.isfinite(bound) and bound >= 0
        assert rec_o[i]["success"], rec_o[i]["status"]
        for rec in (rec_o, rec_g, rec_a):
            if rec[i]["success"]:
                assert bound <= rec[i]["thrust_impulse"], (bound, rec[i]["thrust_impulse"])
        assert rec_o[i]["start"] == rec_g[i]["start"] == rec_a[i]["start"]


class _Interrupt(RuntimeError):
    pass


class _DiesAfter:
    """A flow that raises after ``n`` velocity samples: a solve killed mid-sweep."""

    def __init__(self, flow, n):
        self.flow, self.n, self.bounds = flow, n, flow.bounds

    def velocity(self, x, y, t):
        self.n -= 1
        if self.n < 0:
            raise _Interrupt("killed")
        return self.flow.velocity(x, y, t)


def test_a_killed_solve_resumes_from_its_checkpoint_to_the_same_value(tmp_path):
    flow = VortexStreet(bounds=(0.0, 100.0, 0.0, 80.0), speed=0.4)
    cfg = OracleConfig(cell=4.0, time_step=0.5, headings=8, interpolation="monotone", scheme="split")
    ckpt = tmp_path / "solve.pt"
    whole = solve_oracle(flow, (85.0, 60.0), 0.0, 40.0, cfg, keep_history=False)
    dying = _DiesAfter(flow, 50)
    with pytest.raises(_Interrupt):           # checkpoint_every=0: the state is saved after every step
        solve_oracle(dying, (85.0, 60.0), 0.0, 40.0, cfg, keep_history=False, checkpoint=ckpt, checkpoint_every=0.0)
    assert ckpt.exists()
    import torch
    state = torch.load(ckpt, weights_only=True)
    assert 0 < state["m"] < 80                  # part of the way back from the deadline
    # another problem (a different goal) ignores the checkpoint instead of resuming from it
    with pytest.warns(UserWarning, match="another oracle problem"):
        solve_oracle(dying.flow, (80.0, 60.0), 0.0, 40.0, cfg, keep_history=False, checkpoint=tmp_path / "x.pt")
        assert not (tmp_path / "x.pt").exists()
        (tmp_path / "y.pt").write_bytes(ckpt.read_bytes())
        solve_oracle(dying.flow, (80.0, 60.0), 0.0, 40.0, cfg, keep_history=False, checkpoint=tmp_path / "y.pt")
    assert not (tmp_path / "y.pt").exists()
    class Count:
        n = 0

        def update(self, k):
            self.n += k
    count = Count()
    resumed = solve_oracle(_DiesAfter(flow, 10 ** 6), (85.0, 60.0), 0.0, 40.0, cfg, keep_history=False,
                           checkpoint=ckpt, progress=count)
    assert np.array_equal(resumed.V[0], whole.V[0])
    assert count.n == 80                        # a progress bar counts the earlier call's steps too
    assert not ckpt.exists()                    # removed once the solve is done
    with pytest.raises(ValueError, match="keep_history"):
        solve_oracle(flow, (85.0, 60.0), 0.0, 40.0, cfg, checkpoint=ckpt)
