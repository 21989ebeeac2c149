"""The generalist's parts: the procedural flow family, the chart, the time left, worlds drawn per episode,
and starting a wider policy from a narrower one exactly."""
from dataclasses import replace

import numpy as np
import pytest
import torch

from flows_for_tests import UniformFlow
from khalasi_flow_sim import FlowError, chart_raster, is_water, make_flow
from khalasi_flow_sim.family import VALIDATION_SEED0, FamilyFlow, draw_cells, draw_params
from khalasi_policy.env import EnvConfig, NavigationCore, NavigationEnv, VectorNavigationEnv
from khalasi_policy.observation import ObservationConfig
from khalasi_policy.reward import make_reward
from khalasi_policy.sac import SAC, SACConfig, widen_state_dict
from khalasi_thrusters import TIMED_OUT


class Coast(UniformFlow):
    """A uniform current with land south of y = 30 m (NaN there, and charted)."""

    def velocity(self, x, y, t):
        u, v = super().velocity(x, y, t)
        dry = np.asarray(y) < 30.0
        return np.where(dry, np.nan, u), np.where(dry, np.nan, v)

    def water(self, x, y):
        return np.asarray(y) >= 30.0


def test_family_world_is_decided_by_its_seed():
    a, b = make_flow("family:17"), make_flow("family:17")
    assert draw_params(17) == draw_params(17) and draw_params(17) != draw_params(18)
    xs, ys = np.meshgrid(np.linspace(1, a.bounds[1] - 1, 30), np.linspace(1, a.bounds[3] - 1, 20))
    ua, va = a.velocity(xs, ys, 123.0)
    ub, vb = b.velocity(xs, ys, 123.0)
    np.testing.assert_array_equal(ua, ub)
    np.testing.assert_array_equal(va, vb)
    assert make_flow("family:18").bounds != a.bounds


@pytest.mark.parametrize("spec", ["family:", "family:x", "family:-3", "family:3:windy", "family:3:calm:1",
                                  "family:3:cells:calm"])
def test_family_spec_errors_are_one_line(spec):
    with pytest.raises(FlowError, match="family:SEED"):
        make_flow(spec)


def test_calm_worlds_are_the_same_worlds_at_a_calm_peak():
    peaks = []
    for s in range(40):
        plain, calm = FamilyFlow(s), make_flow(f"family:{s}:calm")
        assert calm.calm and not plain.calm and calm.bounds == plain.bounds
        X, Y = np.meshgrid(np.linspace(*plain.bounds[:2], 40), np.linspace(*plain.bounds[2:], 30))
        np.testing.assert_array_equal(calm.water(X, Y), plain.water(X, Y))   # same land, same chart
        u, v = calm.velocity(X, Y, 300.0)
        np.testing.assert_array_equal(np.isfinite(u), calm.water(X, Y))
        if calm.peak_speed == 0.0:
            assert np.nanmax(np.abs(np.concatenate([u, v]))) == 0.0          # exactly still water
        else:
            pu, pv = plain.velocity(X, Y, 300.0)                              # the plain world's flow, scaled
            k = calm.peak_speed / plain.peak_speed
            np.testing.assert_allclose(u, k * pu, rtol=1e-6, atol=1e-9)
        peaks.append(calm.peak_speed)
    peaks = np.array(peaks)
    assert 4 <= (peaks == 0).sum() <= 20 and peaks.max() <= 0.3 and (peaks > 0.1).any()


def test_cells_worlds_are_the_seeds_land_with_a_divergence_free_lattice_at_their_peak():
    cells_peaks, angles = [], []
    for s in range(12):
        plain, cells = FamilyFlow(s), make_flow(f"family:{s}:cells")
        assert cells.cells == draw_cells(s) and plain.cells is None and cells.bounds == plain.bounds
        X, Y = np.meshgrid(np.linspace(*plain.bounds[:2], 60), np.linspace(*plain.bounds[2:], 40))
        np.testing.assert_array_equal(cells.water(X, Y), plain.water(X, Y))          # the seed's land and chart
        sp = []
        for t in np.linspace(0.0, 1250.0, 6):
            u, v = cells.velocity(X, Y, t)
            np.testing.assert_array_equal(np.isfinite(u), cells.water(X, Y))
            sp.append(np.nanmax(np.hypot(u, v)))
        assert 0.85 * cells.peak_speed <= max(sp) <= 1.15 * cells.peak_speed
        assert 0.3 <= cells.peak_speed <= 0.9 and 40.0 <= min(cells.cells.lx, cells.cells.ly)
        cells_peaks.append(cells.peak_speed)
        angles.append(cells.cells.angle)
        assert cells.params["cells"]["lx"] == cells.cells.lx
    assert np.ptp(angles) > 1.0 and np.ptp(cells_peaks) > 0.2                     # the lattices differ
    f = make_flow("family:3:cells")
    h = 0.01
    x, y = np.array([40.0, 80.0, 120.0]), np.array([50.0, 60.0, 70.0])
    far = f._shore_distance(x, y) > 4 * f.p.taper
    du = (f.velocity(x + h, y, 5.0)[0] - f.velocity(x - h, y, 5.0)[0]) / (2 * h)
    dv = (f.velocity(x, y + h, 5.0)[1] - f.velocity(x, y - h, 5.0)[1]) / (2 * h)
    assert far.any() and np.all(np.abs((du + dv)[far]) < 1e-6)
    with pytest.raises(ValueError, match="calm or cells"):
        FamilyFlow(3, calm=True, cells=True)


def test_a_cells_world_carries_a_drifter_round_a_closed_cell():
    # with the lattice still (no wobble) and no mean current a drifter stays on its streamline: it comes back
    f = make_flow("family:2:cells")
    f.cells = replace(f.cells, wobble=0.0, mean_fraction=0.0)
    c = f.cells
    ca, sa = np.cos(c.angle), np.sin(c.angle)
    # a point a quarter of the way into a cell, in the world frame
    xr, yr = 0.25 * c.lx, 0.5 * c.ly
    p = np.array([c.ox + ca * xr - sa * yr, c.oy + sa * xr + ca * yr])
    start, dist = p.copy(), []
    for _ in range(4000):
        u, v = f.velocity(p[:1], p[1:], 0.0)
        p = p + 0.25 * np.array([u[0], v[0]])
        dist.append(np.hypot(*(p - start)))
    assert max(dist) > 0.3 * min(c.lx, c.ly) and min(dist[len(dist) // 4:]) < 2.0


def test_family_peak_speed_chart_and_land_agree():
    peaks, land_worlds, still = [], 0, 0
    for s in range(40):
        f = FamilyFlow(s)
        x0, x1, y0, y1 = f.bounds
        X, Y = np.meshgrid(np.linspace(x0, x1, 90), np.linspace(y0, y1, 60))
        sp = []
        for t in np.linspace(0.0, 1250.0, 6):
            u, v = f.velocity(X, Y, t)
            wet = f.water(X, Y)
            # the chart is exactly where the flow is defined
            np.testing.assert_array_equal(np.isfinite(u), wet)
            sp.append(np.nanmax(np.hypot(u, v)))
        peaks.append(max(sp))
        assert 0.85 * f.peak_speed <= max(sp) <= 1.15 * f.peak_speed   # rescaled to the drawn peak (other samples)
        land_worlds += (~f.water(X, Y)).any()
        still += f.p.mean_speed == 0.0
    assert min(peaks) < 0.25 and max(peaks) > 0.7          # from weak currents to most of the vessel's speed
    assert 5 <= land_worlds <= 35 and still >= 1


def test_family_is_divergence_free_away_from_land():
    f = FamilyFlow(3)
    h = 0.01
    x, y = np.array([40.0, 80.0, 120.0]), np.array([50.0, 60.0, 70.0])
    wet = f.water(x, y) & f.water(x + 5, y) & f.water(x - 5, y) & f.water(x, y + 5) & f.water(x, y - 5)
    far = f._shore_distance(x, y) > 4 * f.p.taper
    du = (f.velocity(x + h, y, 5.0)[0] - f.velocity(x - h, y, 5.0)[0]) / (2 * h)
    dv = (f.velocity(x, y + h, 5.0)[1] - f.velocity(x, y - h, 5.0)[1]) / (2 * h)
    assert np.all(np.abs((du + dv)[wet & far]) < 1e-6)


def test_cylinder_chart_covers_every_dry_point():
    f = make_flow("oscillating_cylinder", progress=False)
    X, Y = np.meshgrid(np.arange(0.1, 300, 0.5), np.arange(0.1, 100, 0.5))
    wet = is_water(f, X, Y)
    for t in (0.0, 61.0, 130.0, 250.0):
        u, _ = f.velocity(X, Y, t)
        assert not np.any(np.isnan(u) & wet)          # charted water always has a flow
    assert (~wet).sum() < 0.05 * wet.size


def test_chart_raster_and_is_water_without_a_chart():
    flow = UniformFlow()
    assert is_water(flow, np.array([1.0, 400.0]), np.array([1.0, 1.0])).tolist() == [True, False]
    w, origin = chart_raster(Coast(), 10.0)
    assert w.shape == (10, 30) and origin == (0.0, 0.0)
    assert not w[:3].any() and w[3:].all()          # rows y ascending: the first three rows are land
    with pytest.raises(FlowError):
        chart_raster(flow, 0.0)


def test_observation_chart_channel_and_time_left():
    cfg = EnvConfig(observation=ObservationConfig(chart=True, time_left=True), max_steps=100)
    core = NavigationCore([Coast()], 1, cfg)
    core.reset([0], seeds=[0], start=[(100.0, 40.0)], goal=[(250.0, 60.0)], t0=[0.0], yaw=[0.0])
    obs = core.observe()
    assert obs["grid"].shape == (1, 5, 16, 16) and obs["state"].shape == (1, 11)
    ys = 40.0 + cfg.gpr.offsets()
    np.testing.assert_array_equal(obs["grid"][0, 4], np.repeat((ys >= 30.0)[:, None], 16, 1).astype(np.float32))
    assert obs["state"][0, 10] == 1.0
    for _ in range(25):
        core.step(np.zeros((1, 2)))
    assert obs["state"][0, :10].tolist() != core.observe()["state"][0, :10].tolist()
    assert core.observe()["state"][0, 10] == pytest.approx(0.75)
    # the base observation is unchanged by the options
    base = NavigationCore([Coast()], 1, EnvConfig(max_steps=100))
    base.reset([0], seeds=[0], start=[(100.0, 40.0)], goal=[(250.0, 60.0)], t0=[0.0], yaw=[0.0])
    core.reset([0], seeds=[0], start=[(100.0, 40.0)], goal=[(250.0, 60.0)], t0=[0.0], yaw=[0.0])
    np.testing.assert_array_equal(base.observe()["grid"], core.observe()["grid"][:, :4])
    np.testing.assert_array_equal(base.observe()["state"], core.observe()["state"][:, :10])


def test_timeout_is_a_penalised_terminal_with_the_time_left():
    def last_step(time_left):
        cfg = EnvConfig(observation=ObservationConfig(time_left=time_left), max_steps=5,
                        reward=make_reward("khalasi_general" if time_left else "khalasi"))
        env = NavigationEnv(UniformFlow(0.0, 0.0), cfg)
        env.reset(seed=0)
        for _ in range(5):
            out = env.step(np.zeros(2))
        assert out[4]["status"] == "timed_out"
        return out
    _, r_on, term_on, trunc_on, _ = last_step(True)
    _, r_off, term_off, trunc_off, _ = last_step(False)
    assert (term_on, trunc_on) == (True, False) and (term_off, trunc_off) == (False, True)
    assert r_on == pytest.approx(r_off - 200.0)
    venv = VectorNavigationEnv([UniformFlow(0.0, 0.0)], 2, EnvConfig(observation=ObservationConfig(time_left=True),
                                                                     max_steps=3), seed=0)
    venv.reset()
    for _ in range(3):
        _, _, term, trunc, info = venv.step(np.zeros((2, 2)))
    assert term.all() and not trunc.any() and (info["status"] == TIMED_OUT).all()


def test_pools_draw_worlds_per_episode_by_seed():
    flows = [UniformFlow(0.1, 0.0), UniformFlow(0.2, 0.0), UniformFlow(0.3, 0.0)]
    layouts = ["vertical", "random", "random"]

    def draws(seed):
        venv = VectorNavigationEnv(flows, 3, EnvConfig(max_steps=2), seed=seed, layouts=layouts,
                                   pools=[[0], [1, 2], [1, 2]])
        venv.reset()
        seen = [tuple(venv.core.flow_index)]
        for _ in range(12):
            venv.step(np.zeros((3, 2)))
            seen.append(tuple(venv.core.flow_index))
        return seen
    a = draws(5)
    assert a == draws(5)
    assert all(s[0] == 0 for s in a) and {s[1] for s in a} | {s[2] for s in a} == {1, 2}
    with pytest.raises(ValueError, match="pools"):
        NavigationCore(flows, 2, EnvConfig(), pools=[[0]])


def test_widened_agent_computes_what_the_narrow_one_did():
    torch.manual_seed(0)
    narrow = SAC(SACConfig())
    wide = SAC(SACConfig(grid_channels=5, state_dim=11))
    weights, widened = widen_state_dict(narrow.state_dict(), wide)
    assert widened
    wide.load_state_dict(weights)
    grid = torch.randn(7, 4, 16, 16)
    state = torch.randn(7, 10)
    wgrid = torch.cat([grid, torch.randn(7, 1, 16, 16)], 1)
    wstate = torch.cat([state, torch.rand(7, 1)], 1)
    a = narrow.act(grid, state, deterministic=True)
    b = wide.act(wgrid, wstate, deterministic=True)
    torch.testing.assert_close(a, b)
    act = torch.rand(7, 2)
    q = narrow.critic(narrow.encoder(grid), state, act)
    qw = wide.critic(wide.encoder(wgrid), wstate, act)
    torch.testing.assert_close(q[0], qw[0])
    same, widened = widen_state_dict(narrow.state_dict(), SAC(SACConfig()))
    assert not widened
    with pytest.raises(ValueError, match="cannot fit"):
        widen_state_dict(wide.state_dict(), narrow)


def test_validation_worlds_are_not_training_worlds():
    from khalasi_policy.train import training_worlds
    cfg = {"flows": [], "family": {"train_seeds": [0, 3], "slots": 2, "eval_worlds": 2}}
    with pytest.raises(ValueError, match="train_seeds"):
        training_worlds({**cfg, "family": {**cfg["family"], "train_seeds": [0, VALIDATION_SEED0 + 1]}}, 4)
    with pytest.raises(ValueError, match="unknown keys"):
        training_worlds({**cfg, "family": {**cfg["family"], "slot": 2}}, 4)
    with pytest.raises(ValueError, match="calm_slots"):
        training_worlds({**cfg, "family": {**cfg["family"], "calm_slots": 3}}, 4)


def test_calm_slots_draw_calm_worlds_and_calm_evaluation_worlds_are_held_out():
    from khalasi_policy.train import CALM_EVAL_SEED0, training_worlds
    cfg = {"flows": ["double_gyre"], "family": {"train_seeds": [0, 4], "slots": 3, "calm_slots": 1,
                                                "eval_worlds": 2, "eval_calm": 3}}
    names, flows, layouts, pools, evals = training_worlds(cfg, 5)
    assert names == ["double_gyre"] and len(flows) == 1 + 4 + 4 and layouts[1:] == ["random"] * 8
    assert pools[:2] == [[0], [0]] and pools[2] == pools[3] == [1, 2, 3, 4] and pools[4] == [5, 6, 7, 8]
    assert [flows[i].calm for i in pools[2]] == [False] * 4 and [flows[i].calm for i in pools[4]] == [True] * 4
    assert [w.p.seed for w in evals["family"]] == [VALIDATION_SEED0, VALIDATION_SEED0 + 1]
    assert [w.p.seed for w in evals["calm"]] == [CALM_EVAL_SEED0 + i for i in range(3)]
    assert all(w.calm for w in evals["calm"]) and CALM_EVAL_SEED0 >= VALIDATION_SEED0


def test_cells_slots_draw_cells_worlds_and_their_evaluation_worlds_are_held_out():
    from khalasi_policy.train import CALM_EVAL_SEED0, CELLS_EVAL_SEED0, training_worlds
    cfg = {"flows": ["double_gyre"], "family": {"train_seeds": [0, 3], "slots": 4, "calm_slots": 1,
                                                "cells_slots": 2, "eval_cells": 2}}
    names, flows, layouts, pools, evals = training_worlds(cfg, 5)
    assert len(flows) == 1 + 3 + 3 + 3 and layouts[1:] == ["random"] * 9
    assert pools[0] == [0] and pools[1] == [1, 2, 3] and pools[2] == [4, 5, 6] and pools[3] == pools[4] == [7, 8, 9]
    assert [flows[i].cells is not None for i in pools[3]] == [True] * 3 and flows[4].calm
    assert [w.p.seed for w in evals["cells"]] == [CELLS_EVAL_SEED0, CELLS_EVAL_SEED0 + 1]
    assert all(w.cells is not None for w in evals["cells"]) and CELLS_EVAL_SEED0 >= CALM_EVAL_SEED0 + 100_000
    with pytest.raises(ValueError, match="cells_slots"):
        training_worlds({**cfg, "family": {**cfg["family"], "cells_slots": 4}}, 5)
    # a config without cells_slots keeps its pools as before
    plain = training_worlds({"flows": ["double_gyre"], "family": {"train_seeds": [0, 3], "slots": 2}}, 4)
    assert plain[3] == [[0], [0], [1, 2, 3], [1, 2, 3]] and len(plain[1]) == 4


def test_the_brisk_reward_pays_best_for_a_cruise_that_beats_the_deadline_in_still_water():
    """Reward per step (progress + thrust charge) of go-to-goal at fixed cruises in still water: its best
    cruise under khalasi_general is too slow for 250 m in an episode, under khalasi_brisk it is not."""
    from dataclasses import replace

    from khalasi_policy.controllers import GoToGoalController
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.evaluation import evaluate_controller
    from khalasi_policy.reward import PRESETS

    still = make_flow("family:3:calm")
    assert still.peak_speed == 0.0
    cruises = np.round(np.arange(0.1, 0.81, 0.1), 2)      # measured: 0.2 and 0.4 (0.24, 0.47 m/s)
    cfg = replace(EnvConfig(reward="khalasi_general"), max_steps=160)
    rate, speed = {}, {}
    for c in cruises:
        (r,) = evaluate_controller(GoToGoalController(cruise=float(c)), still, "random", 1, 5, cfg)
        n = r["steps"]
        k = {name: PRESETS[name].thrust_weight / PRESETS["khalasi_general"].thrust_weight
             for name in ("khalasi_general", "khalasi_brisk")}
        for name, scale in k.items():   # the charge scales with the weight; the motion is the same
            rate[name, c] = (r["reward_terms"]["progress"] + scale * r["reward_terms"]["thrust"]) / n
        speed[c] = r["reward_terms"]["progress"] / (n * cfg.dt)       # m/s towards the goal
    best = {name: max(cruises, key=lambda c: rate[name, c]) for name in ("khalasi_general", "khalasi_brisk")}
    need = 250.0 / (EnvConfig().max_steps * EnvConfig().dt)           # m/s to cross 250 m in one episode
    assert speed[best["khalasi_general"]] < need < speed[best["khalasi_brisk"]]
