"""EnvConfig.sensor_dropout: lost samples drawn from each episode's generator, skipped by the GPR and read
as the node reads them (the reconstruction at the vessel)."""
from dataclasses import replace

import numpy as np

from flows_for_tests import VortexStreet
from khalasi_policy import GoToGoalController
from khalasi_policy.env import EnvConfig, NavigationCore
from khalasi_policy.observation import build_observation, centre_flow, grid_gradients
from khalasi_policy.pilot import Pilot, StepInputs


def run(cfg, seeds=(1, 2, 3, 4), steps=60):
    core = NavigationCore([VortexStreet()], len(seeds), cfg)
    core.reset(np.arange(len(seeds)), seeds=list(seeds))
    ctl = GoToGoalController()
    lost, arrived = [], [np.isfinite(core.flow_measured).all(1)]     # the reset's sample can be lost too
    for _ in range(steps):
        core.step(ctl.act(core.observe()))
        ok = np.isfinite(core.flow_measured).all(1)
        lost.append(~ok & np.isfinite(core.flow_true).all(1))     # a dropout, not a dry pose
        arrived.append(ok)
    core.arrived = np.array(arrived)
    return core, np.array(lost)


def test_no_dropout_draws_nothing_so_episodes_stay_as_before():
    a, lost_a = run(EnvConfig())
    b, lost_b = run(replace(EnvConfig(), sensor_dropout=0.0))
    assert not lost_a.any() and not lost_b.any()
    # the episodes' generators are where an extra draw would show
    assert [r.bit_generator.state == q.bit_generator.state for r, q in zip(a.rngs, b.rngs)] == [True] * 4
    np.testing.assert_array_equal(a.state.x, b.state.x)


def test_dropout_rate_and_seed_decide_the_lost_samples():
    cfg = replace(EnvConfig(), sensor_dropout=0.3)
    a, lost_a = run(cfg)
    b, lost_b = run(cfg)
    c, lost_c = run(cfg, seeds=(5, 6, 7, 8))
    np.testing.assert_array_equal(lost_a, lost_b)
    assert not np.array_equal(lost_a, lost_c)
    assert 0.2 < lost_a.mean() < 0.4 and 0.2 < lost_c.mean() < 0.4
    # the GPR got only the samples that arrived, up to its window
    assert a.gpr.count.tolist() == np.minimum(a.arrived.sum(0), cfg.gpr.t_limit).tolist()
    assert (a.arrived.sum(0) < cfg.gpr.t_limit).any()


def test_a_lost_sample_reads_the_reconstruction_at_the_vessel_in_the_observation():
    cfg = replace(EnvConfig(), sensor_dropout=0.5)
    core, lost = run(cfg, steps=30)
    assert lost[-1].any() and (~lost[-1]).any()
    obs = core.observe()
    mean, std = core.gpr.predict(core.state.x, core.state.y)
    flow = np.where(lost[-1][:, None], centre_flow(mean), core.flow_measured)
    want = build_observation(cfg.observation, mean=mean, std=std, prior_std=core.gpr.signal_std,
                             gradients=grid_gradients(mean, cfg.gpr.resolution), x=core.state.x, y=core.state.y,
                             yaw=core.state.yaw, surge=core.state.surge, yaw_rate=core.state.yaw_rate,
                             goal_x=core.goal[:, 0], goal_y=core.goal[:, 1], flow_u=flow[:, 0], flow_v=flow[:, 1])
    np.testing.assert_array_equal(obs["state"], want["state"])
    np.testing.assert_array_equal(obs["grid"], want["grid"])


def test_the_node_reads_a_dropped_sample_as_the_env_does():
    """Env with dropout vs the node's pilot given flow=None on the same step: the same observation."""
    cfg = replace(EnvConfig(), sensor_dropout=0.5)
    core = NavigationCore([VortexStreet()], 1, cfg)
    core.reset([0], seeds=[9])
    pilot = Pilot(GoToGoalController(), cfg)
    dropped_steps = 0
    for k in range(40):
        ref = core.observe()
        mean, std = core.gpr.predict(core.state.x, core.state.y)
        x, y, st = float(core.state.x[0]), float(core.state.y[0]), core.state
        lost = not np.isfinite(core.flow_measured[0]).all()
        dropped_steps += lost
        inp = StepInputs(k, mean[0].transpose(1, 2, 0), std[0].transpose(1, 2, 0),
                         (x - 0.5 * cfg.gpr.extent, y - 0.5 * cfg.gpr.extent), cfg.gpr.resolution, x, y,
                         float(st.yaw[0]), float(st.surge[0]), float(st.yaw_rate[0]), tuple(core.goal[0]),
                         None if lost else tuple(core.flow_measured[0]))
        mine = pilot.observation(inp)
        np.testing.assert_array_equal(mine["state"], ref["state"])
        np.testing.assert_array_equal(mine["grid"], ref["grid"])
        core.step(GoToGoalController().act(ref))
    assert 10 < dropped_steps < 30
