"""SAC, the policy file format and loader, and the training loop."""
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from flows_for_tests import VortexStreet
from khalasi_policy import NavigationEnv, PolicyLoadError, load_policy, save_policy
from khalasi_policy.env import EnvConfig
from khalasi_policy.policy import Policy
from khalasi_policy.sac import SAC, ReplayBuffer, SACConfig

#: stage 6's committed networks file, written before the later action-map options (each loads at its default)
STAGE6_FILE = Path(__file__).resolve().parents[1] / "docs/training/khalasi_general_full/candidate_200k.pt"
# the policy shipped 2026-12-25 before stage 21 (the pace on the steer point's distance)
STAGE20_FILE = Path(__file__).resolve().parents[1] / "docs/training/stage20/khalasi_pace0.9_pcl8.pt"


def small_policy(seed=0, grid=16):
    torch.manual_seed(seed)
    cfg = SACConfig(grid_size=grid, buffer_size=512, batch_size=32, hidden=32)
    return Policy(SAC(cfg), cfg, EnvConfig(), {"name": "test"})


def obs_batch(n=3, grid=16, seed=0, channels=4, state_dim=10):
    rng = np.random.default_rng(seed)
    return {"grid": rng.normal(size=(n, channels, grid, grid)).astype(np.float32),
            "state": rng.normal(size=(n, state_dim)).astype(np.float32)}


def policy_obs_batch(pol, n=3, seed=0):
    """obs_batch in the shape ``pol`` reads (its grid, channels and state, and the chart route's remaining
    length, 20-300 m, for a policy that paces on it)."""
    c = pol.sac_config
    obs = obs_batch(n, c.grid_size, seed, c.grid_channels, c.state_dim)
    if pol.env_config.observation.route_remaining:
        obs["route_remaining"] = np.random.default_rng(seed + 1).uniform(20.0, 300.0, n).astype(np.float32)
    return obs


def test_save_load_roundtrip_acts_identically(tmp_path):
    pol = small_policy()
    save_policy(pol, tmp_path / "p.pt")
    raw = torch.load(tmp_path / "p.pt", weights_only=True)   # loadable without pickle
    assert raw["format"] == "khalasi-policy-1" and not any(k.startswith("critic") for k in raw["state_dict"])
    back = load_policy(tmp_path / "p.pt")
    o = obs_batch()
    np.testing.assert_array_equal(pol.act(o), back.act(o))
    assert back.env_config == pol.env_config
    a = back.act(o)
    assert a.shape == (3, 2) and np.all(np.abs(a) <= 1)


def test_loader_rejects_bad_files(tmp_path):
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(PolicyLoadError, match="junk.pt"):
        load_policy(tmp_path / "junk.pt")
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(PolicyLoadError, match="not a Khalasi policy"):
        load_policy(tmp_path / "other.pt")
    pol = small_policy()
    save_policy(pol, tmp_path / "p.pt")
    blob = torch.load(tmp_path / "p.pt", weights_only=True)
    sac = json.loads(blob["sac"])
    sac["hidden"] = 64                       # weights no longer fit
    blob["sac"] = json.dumps(sac)
    torch.save(blob, tmp_path / "bad.pt")
    with pytest.raises(PolicyLoadError, match="bad.pt"):
        load_policy(tmp_path / "bad.pt")
    with pytest.raises(PolicyLoadError, match="no policy file"):
        load_policy("does-not-exist")


def small_agent_and_buffer():
    """A small SAC and a replay buffer of 64 transitions (reward 1, never done)."""
    cfg = SACConfig(buffer_size=256, batch_size=32, hidden=32)
    buf = ReplayBuffer(cfg)
    o = obs_batch(64)
    buf.add(o, np.zeros((64, 2), np.float32), np.ones(64, np.float32), o, np.zeros(64, np.float32))
    return SAC(cfg), buf


def test_sac_update_changes_networks_and_stays_finite():
    agent, buf = small_agent_and_buffer()
    before = [p.detach().clone() for p in agent.actor.parameters()]
    for _ in range(5):
        stats = agent.update(buf.sample(32))
    assert all(np.isfinite(v) for v in stats.values())
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.actor.parameters()))
    # target networks move towards the online ones, slowly
    d = [float((p - q).detach().abs().max())
         for p, q in zip(agent.critic.parameters(), agent.critic_target.parameters())]
    assert max(d) > 0


def test_policy_drives_the_env():
    pol = small_policy()
    env = NavigationEnv(VortexStreet())
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, r, te, tr, info = env.step(pol.act(obs)[0])
    assert np.isfinite(r)


def test_shipped_policies_load():
    for name in ("khalasi", "khalasi_wakes", "naive"):
        pol = load_policy(name)
        assert pol.env_config.gpr.grid_size == pol.sac_config.grid_size
        assert pol.env_config.observation.grid_channels == pol.sac_config.grid_channels
        a = pol.act(policy_obs_batch(pol, 2))
        assert a.shape == (2, 2)


def test_train_smoke_and_resume(tmp_path, monkeypatch):
    import yaml
    from khalasi_policy import train as train_mod

    cfg = {"name": "smoke", "seed": 0, "flows": ["double_gyre"],
           "env": {"layout": "vertical", "reward": "khalasi", "grid_size": 8, "extent": 32.0, "max_steps": 60},
           "sac": {"buffer_size": 2000, "batch_size": 32, "hidden": 32},
           "train": {"total_env_steps": 240, "num_envs": 4, "warmup_steps": 80, "eval_every": 160,
                     "eval_episodes_per_flow": 2, "checkpoint_every": 80, "log_every": 40}}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "run"
    train_mod.main(["--config", str(path), "--out", str(out)])
    for f in ("checkpoint.pt", "best.pt", "last.pt", "progress.csv", "eval.csv", "config.yaml", "command.txt"):
        assert (out / f).exists(), f
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    assert state["env_steps"] >= 240
    assert not (out / "snapshots").exists()
    assert state["q_opt"]["param_groups"][0]["lr"] == pytest.approx(3e-4)
    cfg["train"]["keep_eval_snapshots"] = True
    cfg["sac"]["lr"] = 1e-4                 # a lower rate late in training: the config wins over the saved Adam state
    path.write_text(yaml.safe_dump(cfg))
    train_mod.main(["--config", str(path), "--out", str(out), "--resume", "--total-env-steps", "320"])
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    assert state["env_steps"] >= 320
    lrs = [g["lr"] for k in ("q_opt", "pi_opt", "a_opt") for g in state[k]["param_groups"]]
    assert lrs == [pytest.approx(1e-4)] * 3
    (snap,) = (out / "snapshots").glob("policy_*.pt")          # the evaluation at 320 steps
    assert load_policy(snap).extra["env_steps"] >= 320
    load_policy(out / "best.pt")


def test_an_update_moves_encoder_critic_actor_and_temperature_and_the_targets_slowly():
    agent, buf = small_agent_and_buffer()
    parts = {"encoder": agent.encoder, "critic": agent.critic, "actor": agent.actor}
    before = {k: [p.detach().clone() for p in m.parameters()] for k, m in parts.items()}
    alpha0 = agent.log_alpha.detach().clone()
    target0 = [p.detach().clone() for p in agent.critic_target.parameters()]
    stats = agent.update(buf.sample(32))
    assert all(np.isfinite(stats[k]) for k in ("q_loss", "pi_loss", "alpha", "entropy"))
    for k, m in parts.items():
        assert any(not torch.equal(a, b) for a, b in zip(before[k], m.parameters())), k
    assert not torch.equal(alpha0, agent.log_alpha)
    # Polyak: the target moved, by far less than the online critic
    moved_t = sum(float((a - b.detach()).abs().sum()) for a, b in zip(target0, agent.critic_target.parameters()))
    moved_q = sum(float((a - b.detach()).abs().sum()) for a, b in zip(before["critic"], agent.critic.parameters()))
    assert 0 < moved_t < moved_q


def test_policy_actions_do_not_depend_on_the_rest_of_the_batch():
    pol = load_policy("khalasi")
    o = policy_obs_batch(pol, 40, seed=3)
    alone = np.concatenate([pol.act({k: v[i] for k, v in o.items()}) for i in range(40)])
    for idx in (np.arange(3), np.arange(17), np.random.default_rng(0).permutation(40)):
        np.testing.assert_array_equal(pol.act({k: v[idx] for k, v in o.items()}), alone[idx])


def test_residual_policy_acts_as_prior_plus_actor_output_everywhere():
    """A residual policy (sac.prior_cruise > 0) executes clip(go-to-goal prior + actor output): the same
    function in Policy.act (evaluation, node) and in training (the env's action)."""
    from khalasi_policy.controllers import GoToGoalController
    from khalasi_policy.policy import Policy, apply_prior
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.sac import SAC, SACConfig

    rng = np.random.default_rng(0)
    state = rng.normal(size=(5, 10)).astype(np.float32)
    cfg = SACConfig(grid_size=8, hidden=32, prior_cruise=0.35, prior_gain=1.0)
    prior = GoToGoalController(cruise=0.35).act({"state": state})
    np.testing.assert_array_equal(apply_prior(np.zeros((5, 2)), state, cfg, flow_scale=0.8), prior)
    np.testing.assert_array_equal(apply_prior(np.ones((5, 2)), state, cfg, flow_scale=0.8), np.clip(prior + 1, -1, 1))
    plain = SACConfig(grid_size=8, hidden=32)
    np.testing.assert_array_equal(apply_prior(np.full((5, 2), 0.5), state, plain, flow_scale=0.8), np.full((5, 2), 0.5))
    torch.manual_seed(0)
    agent = SAC(cfg)
    pol = Policy(agent, cfg, EnvConfig())
    obs = {"grid": rng.normal(size=(5, 4, 8, 8)).astype(np.float32), "state": state}
    with torch.no_grad():
        raw = agent.act(torch.from_numpy(obs["grid"]), torch.from_numpy(state), deterministic=True).numpy()
    np.testing.assert_allclose(pol.act(obs), np.clip(prior + raw, -1, 1), atol=1e-6)
    assert SACConfig.from_dict(cfg.as_dict()).prior_cruise == 0.35


def test_residual_floor_bounds_how_far_below_the_prior_each_thruster_goes():
    """sac.residual_floor f: the executed action is clip(prior + max(residual, f)); the default -1 changes
    nothing, and a policy file keeps its floor."""
    from khalasi_policy.controllers import GoToGoalController
    from khalasi_policy.policy import apply_prior
    from khalasi_policy.sac import SACConfig

    rng = np.random.default_rng(1)
    state = rng.normal(size=(64, 10)).astype(np.float32)
    residual = rng.uniform(-1, 1, (64, 2)).astype(np.float32)
    prior = GoToGoalController(cruise=0.35).act({"state": state})
    floored = SACConfig(grid_size=8, hidden=32, prior_cruise=0.35, residual_floor=-0.15)
    got = apply_prior(residual, state, floored, flow_scale=0.8)
    # never more than 0.15 below the prior (or -1), and above the floor the actor's output acts unchanged
    assert np.all(got >= np.maximum(np.clip(prior - 0.15, -1, 1), -1) - 1e-6)
    above = residual >= -0.15
    np.testing.assert_allclose(got[above], np.clip(prior + residual, -1, 1)[above], atol=1e-6)
    plain = np.clip(prior + residual, -1, 1)[~above]
    assert np.all(got[~above] >= plain) and np.mean(got[~above] > plain) > 0.5   # equal only where both clip at -1
    default = SACConfig(grid_size=8, hidden=32, prior_cruise=0.35)
    unfloored = apply_prior(residual, state, default, flow_scale=0.8)
    np.testing.assert_array_equal(unfloored, np.clip(prior + residual, -1, 1))
    assert SACConfig.from_dict(floored.as_dict()).residual_floor == -0.15
    with pytest.raises(ValueError, match="residual_floor"):
        SACConfig(residual_floor=1.5)


def test_residual_policy_trains_and_saves_its_prior(tmp_path):
    import yaml
    from khalasi_policy import train as train_mod

    cfg = {"name": "residual", "seed": 0, "flows": ["double_gyre"],
           "env": {"layout": "vertical", "reward": {"thrust_on": "electrical", "thrust_weight": 1.0},
                   "grid_size": 8, "extent": 32.0, "max_steps": 60},
           "sac": {"buffer_size": 2000, "batch_size": 32, "hidden": 32, "prior_cruise": 0.35},
           "train": {"total_env_steps": 160, "num_envs": 4, "warmup_steps": 80, "eval_every": 160,
                     "eval_episodes_per_flow": 2, "checkpoint_every": 80, "log_every": 40}}
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(cfg))
    train_mod.main(["--config", str(path), "--out", str(tmp_path / "run")])
    pol = load_policy(tmp_path / "run" / "last.pt")
    assert pol.sac_config.prior_cruise == 0.35 and pol.env_config.reward["thrust_on"] == "electrical"


def test_made_good_is_the_ground_velocity_along_the_goal_bearing():
    from khalasi_policy.observation import made_good

    state = np.zeros((4, 10), np.float32)
    state[:, 0] = [1.0, 1.0, 0.0, -1.0]       # goal ahead, ahead, to the left, behind (body frame)
    state[:, 1] = [0.0, 0.0, 0.5, 0.0]
    state[:, 2] = [0.5, 0.0, 0.5, 0.5]        # surge / flow_scale
    state[:, 4] = [0.0, -0.25, 0.0, 0.0]      # measured flow, body x / flow_scale
    state[:, 5] = [0.0, 0.0, 0.25, 0.0]       # body y
    np.testing.assert_allclose(made_good(state, 0.8), [0.4, -0.2, 0.2, -0.4], atol=1e-7)


class _Idler:
    """A residual policy that cancels its prior everywhere (the failure stage 3 measured)."""

    def __init__(self, cfg):
        self.cfg = cfg

    def act(self, obs, deterministic=True):
        from khalasi_policy.policy import apply_prior
        cancel = np.full((len(obs["state"]), 2), -self.cfg.prior_cruise)    # takes the prior's cruise off
        return apply_prior(cancel, obs["state"], self.cfg, flow_scale=0.8)


def test_progress_shield_makes_an_idling_residual_policy_arrive_and_leaves_a_carried_one_free():
    from flows_for_tests import UniformFlow
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.evaluation import evaluate_controller
    from khalasi_policy.sac import SACConfig

    plain = SACConfig(prior_cruise=0.35)
    shielded = SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.3)
    still = UniformFlow(u=0.0, v=0.0)
    idle = evaluate_controller(_Idler(plain), still, "vertical", 2, seed=3, config=EnvConfig(max_steps=300))
    assert all(r["path_length"] < 1.0 for r in idle)
    # against a policy that brakes whenever it is free to, the shield chatters at its speed: ~0.22 m/s
    # made good over the ~240 m (2153 steps), where the prior alone makes ~0.4 m/s
    crawl = evaluate_controller(_Idler(shielded), still, "vertical", 2, seed=3, config=EnvConfig(max_steps=2400))
    assert all(r["success"] for r in crawl)
    # carried toward the goal faster than the shield speed, the residual stays free: the idler's action
    state = np.zeros((2, 10), np.float32)
    state[:, 0] = 1.0
    state[:, 4] = [0.5, 0.1]                  # 0.4 m/s and 0.08 m/s made good
    act = _Idler(shielded).act({"state": state})
    np.testing.assert_allclose(act[0], [0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(act[1], [0.35, 0.35], atol=1e-6)
    with pytest.raises(ValueError, match="shield_speed"):
        SACConfig(prior_cruise=0.35, shield_speed=0.3)      # a shield needs a floor


def test_with_shield_writes_a_loadable_shielded_policy(tmp_path):
    from khalasi_policy.policy import load_policy, save_policy, with_shield

    shipped = load_policy("khalasi_wakes")                  # the shipped policy of the wakes, without a shield
    save_policy(with_shield(shipped, 0.3, 0.0), tmp_path / "s.pt")
    back = load_policy(tmp_path / "s.pt")
    assert back.sac_config.shield_speed == 0.3 and back.sac_config.residual_floor == 0.0
    assert back.meta["shield"]["of"] == shipped.name
    from dataclasses import replace

    from khalasi_policy.policy import Policy
    plain = Policy(shipped.agent, replace(shipped.sac_config, prior_cruise=0.0), shipped.env_config)
    with pytest.raises(ValueError, match="residual policy"):
        with_shield(plain, 0.3)


def test_shore_within_finds_dry_cells_by_their_distance_from_the_boat():
    from khalasi_policy.observation import shore_within

    chart = np.ones((3, 8, 8), np.float32)       # 8 x 8 cells of 4 m: centres at +-2, +-6, +-10, +-14 m
    chart[1, 4, 6] = 0.0                          # a dry cell centred (10, 2) m from the boat: 10.2 m
    chart[2, 0, 0] = 0.0                          # (-14, -14) m: 19.8 m
    np.testing.assert_array_equal(shore_within(chart, 4.0, 12.0), [False, True, False])
    np.testing.assert_array_equal(shore_within(chart, 4.0, 20.0), [False, True, True])
    np.testing.assert_array_equal(shore_within(chart, 4.0, 10.0), [False, False, False])


def test_chart_aware_shield_lets_go_beside_a_dry_cell_only():
    """sac.shield_clearance: a stalled row near a dry cell of the chart acts as trained (no push), a
    stalled row in open water is floored as before; a policy without a chart cannot have one."""
    from dataclasses import replace

    from khalasi_policy.policy import apply_prior, load_policy, with_shield
    from khalasi_policy.sac import SACConfig

    state = np.zeros((2, 10), np.float32)
    state[:, 0] = 1.0                              # goal ahead, boat stalled in still water
    chart = np.ones((2, 16, 16), np.float32)
    chart[1, 8, 10] = 0.0                          # row 1: a dry cell ~10 m off
    cancel = np.full((2, 2), -0.35, np.float32)
    cfg = SACConfig(grid_channels=5, prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4,
                    shield_clearance=12.0)
    act = apply_prior(cancel, state, cfg, flow_scale=0.8, chart=chart, cell_size=4.0)
    np.testing.assert_allclose(act[0], [0.35, 0.35], atol=1e-6)     # open water: pushed on at the prior
    np.testing.assert_allclose(act[1], [0.0, 0.0], atol=1e-6)       # beside land: the policy's own action
    blind = replace(cfg, shield_clearance=0.0)
    np.testing.assert_allclose(apply_prior(cancel, state, blind, flow_scale=0.8), [[0.35, 0.35]] * 2, atol=1e-6)
    with pytest.raises(ValueError, match="chart channel"):
        apply_prior(cancel, state, cfg, flow_scale=0.8)
    with pytest.raises(ValueError, match="shield_clearance"):
        SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_clearance=12.0)
    with pytest.raises(ValueError, match="observes the chart"):
        with_shield(load_policy("khalasi_wakes"), 0.4, 0.0, clearance=12.0)


def test_policy_act_flies_the_chart_aware_shield_from_its_own_grid():
    """Policy.act hands the grid's chart channel to the shield: the same networks act differently beside
    a dry cell only where the shield would have pushed."""
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.observation import ObservationConfig
    from khalasi_policy.policy import Policy, with_shield
    from khalasi_policy.sac import SAC, SACConfig

    env_cfg = EnvConfig(observation=ObservationConfig(chart=True, time_left=True))
    cfg = SACConfig(grid_size=env_cfg.gpr.grid_size, grid_channels=5, state_dim=11, hidden=32, prior_cruise=0.35)
    torch.manual_seed(0)
    pol = Policy(SAC(cfg), cfg, env_cfg)
    rng = np.random.default_rng(2)
    n = env_cfg.gpr.grid_size
    grid = rng.normal(size=(2, 5, n, n)).astype(np.float32)
    grid[:, 4] = 1.0
    grid[1, 4, n // 2, n // 2] = 0.0               # row 1: the boat's own cell is dry
    state = np.zeros((2, 11), np.float32)
    state[:, 0], state[:, 10] = 1.0, 1.0
    obs = {"grid": grid, "state": state}
    free = pol.act(obs)
    aware = with_shield(pol, 0.4, 1.0, clearance=env_cfg.gpr.resolution).act(obs)
    blind = with_shield(pol, 0.4, 1.0).act(obs)    # floor +1: the shield drives both thrusters flat out
    np.testing.assert_allclose(blind, np.ones((2, 2)), atol=1e-6)
    np.testing.assert_allclose(aware[0], [1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(aware[1], free[1], atol=1e-6)


def test_steer_around_land_turns_the_goal_bearing_away_from_a_dry_cell_only_where_it_is_in_the_way():
    from khalasi_policy.controllers import GoToGoalController, steer_around_land
    from khalasi_policy.observation import nearest_dry

    state = np.zeros((5, 10), np.float32)
    state[:, 0], state[:, 8] = 1.0, 1.0            # goal 100 m dead ahead, heading east
    chart = np.ones((5, 16, 16), np.float32)       # 4 m cells: centres at +-2, +-6, ... m
    chart[1, 8, 9] = 0.0                           # (6, 2) m: ahead, a little to port
    chart[2, 8, 9] = 0.0
    state[2, 0] = 0.05                             # ... but the goal is 5 m off, before the land
    chart[3, 8, 5] = 0.0                           # (-10, 2) m: behind the boat
    chart[4, 8, 13] = 0.0                          # (22, 2) m: beyond the radius
    dist, nx, ny = nearest_dry(chart, 4.0)
    np.testing.assert_allclose(dist[1], np.hypot(6, 2))
    np.testing.assert_allclose([nx[1], ny[1]], np.array([6, 2]) / np.hypot(6, 2))
    assert np.isinf(dist[0]) and nx[0] == 0 and ny[0] == 0
    out = steer_around_land(state, chart, 4.0, 12.0, 100.0)
    bearing = np.degrees(np.arctan2(out[:, 1], out[:, 0]))
    assert -90 < bearing[1] < -30                  # turned to starboard, away from the land
    np.testing.assert_allclose(np.hypot(out[1, 0], out[1, 1]), 1.0, rtol=1e-6)   # the offset keeps its length
    np.testing.assert_array_equal(out[[0, 2, 3, 4]], state[[0, 2, 3, 4]])
    act = GoToGoalController(0.35).act({"state": out})
    assert act[1, 0] > act[1, 1]                   # more port thrust: a turn to starboard
    # a boat heading north with the goal east: the same cell frame, rotated into the body
    north = state[[1]].copy()
    north[0, :2] = [0.0, -1.0]                     # goal to starboard
    north[0, 8:10] = [0.0, 1.0]
    turned = steer_around_land(north, chart[[1]], 4.0, 12.0, 100.0)
    world = np.array([-turned[0, 1], turned[0, 0]])          # body (x fwd, y port) -> world for yaw 90 deg
    assert np.arctan2(world[1], world[0]) < np.radians(-30)


class _PriorOnly:
    """The prior alone (a zero residual) through apply_prior, reading the chart from the observation."""

    def __init__(self, cfg, env_cfg):
        self.cfg, self.env_cfg = cfg, env_cfg

    def act(self, obs, deterministic=True):
        from khalasi_policy.observation import chart_channel
        from khalasi_policy.policy import apply_prior
        zero = np.zeros((len(obs["state"]), 2), np.float32)
        return apply_prior(zero, obs["state"], self.cfg, flow_scale=0.8, chart=chart_channel(obs["grid"]),
                           cell_size=self.env_cfg.gpr.resolution,
                           distance_scale=self.env_cfg.observation.distance_scale)


class _Pond:
    """Still water with a dry disc of 8 m radius at (150, 50): a rock between start and goal."""

    bounds = (0.0, 300.0, 0.0, 100.0)

    def velocity(self, x, y, t):
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        dry = (x - 150.0) ** 2 + (y - 50.0) ** 2 < 64.0
        u = np.where(dry, np.nan, 0.0)
        return u, u.copy()

    def water(self, x, y):
        return (np.asarray(x) - 150.0) ** 2 + (np.asarray(y) - 50.0) ** 2 >= 64.0


def test_chart_aware_prior_steers_around_a_rock_the_plain_prior_hits():
    """sac.prior_avoid: the go-to-goal prior alone runs into a charted rock on the straight line to the goal;
    steering around the chart within 16 m it arrives.  A chart-blind policy or a config without a prior
    cannot have it, and apply_prior refuses it without the chart."""
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.evaluation import evaluate_controller
    from khalasi_policy.layouts import Box, Region
    from khalasi_policy.observation import ObservationConfig
    from khalasi_policy.policy import apply_prior, load_policy, with_prior_avoid
    from khalasi_policy.sac import SACConfig

    env_cfg = EnvConfig(max_steps=1500, observation=ObservationConfig(chart=True))
    line = Region(start=(Box(60 / 300, 61 / 300, 0.49, 0.51),), goal=(Box(240 / 300, 241 / 300, 0.49, 0.51),))
    plain = SACConfig(grid_channels=5, prior_cruise=0.35)
    aware = SACConfig(grid_channels=5, prior_cruise=0.35, prior_avoid=16.0)
    hit = evaluate_controller(_PriorOnly(plain, env_cfg), _Pond(), line, 2, seed=1, config=env_cfg)
    assert [r["status"] for r in hit] == ["collided"] * 2
    around = evaluate_controller(_PriorOnly(aware, env_cfg), _Pond(), line, 2, seed=1, config=env_cfg)
    assert all(r["success"] for r in around)
    assert all(r["path_length"] < 1.2 * 180 for r in around)        # a detour, not a wander
    state = np.zeros((1, 10), np.float32)
    state[:, 0], state[:, 8] = 1.0, 1.0
    with pytest.raises(ValueError, match="chart channel"):
        apply_prior(np.zeros((1, 2), np.float32), state, aware, flow_scale=0.8)
    with pytest.raises(ValueError, match="prior_avoid"):
        SACConfig(grid_channels=5, prior_avoid=16.0)
    with pytest.raises(ValueError, match="observes the chart"):
        with_prior_avoid(load_policy("khalasi_wakes"), 16.0)


def _chart_shield_refused_without_its_prerequisites(name, residual, state, cfg):
    """A chart-aware shield setting needs the chart at act time, a shield, and a policy that observes the chart."""
    from khalasi_policy.policy import apply_prior
    from khalasi_policy.sac import SACConfig

    with pytest.raises(ValueError, match="chart channel"):
        apply_prior(residual, state, cfg, flow_scale=0.8)
    with pytest.raises(ValueError, match=name):
        SACConfig(grid_channels=5, prior_cruise=0.35, **{name: 6.0})
    with pytest.raises(ValueError, match="observes the chart"):
        SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, **{name: 6.0})


def test_near_land_shield_keeps_the_floor_on_beside_land_even_when_the_current_carries_the_boat():
    """sac.shield_near_land: a boat carried toward the goal faster than the shield speed is free in open water
    but floored within the distance of a dry cell (the edge exits of stage 4d idled there at speed)."""
    from khalasi_policy.policy import apply_prior
    from khalasi_policy.sac import SACConfig

    state = np.zeros((2, 10), np.float32)
    state[:, 0], state[:, 8] = 1.0, 1.0
    state[:, 4] = 0.75                              # carried at 0.6 m/s toward the goal: above the shield speed
    chart = np.ones((2, 16, 16), np.float32)
    chart[1, 7, 8] = 0.0                            # row 1: a dry cell (2, -2) m off, to starboard
    cancel = np.full((2, 2), -0.35, np.float32)
    cfg = SACConfig(grid_channels=5, prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, shield_near_land=6.0)
    act = apply_prior(cancel, state, cfg, flow_scale=0.8, chart=chart, cell_size=4.0)
    np.testing.assert_allclose(act[0], [0.0, 0.0], atol=1e-6)          # open water: the policy's own idling
    np.testing.assert_allclose(act[1], [0.35, 0.35], atol=1e-6)        # beside land: held at the prior
    _chart_shield_refused_without_its_prerequisites("shield_near_land", cancel, state, cfg)


def test_onshore_shield_floors_a_boat_set_onto_land_and_frees_one_sliding_along_it():
    """sac.shield_onshore: beside a straight edge (a row of dry cells to the south), a boat carried east
    along it above the shield speed is free, the same boat also drifting south is floored, and one drifting
    north is free (observation.set_onshore: the mean bearing of the dry cells, not the diagonal nearest)."""
    from khalasi_policy.observation import set_onshore
    from khalasi_policy.policy import apply_prior
    from khalasi_policy.sac import SACConfig

    state = np.zeros((3, 10), np.float32)
    state[:, 0], state[:, 8] = 1.0, 1.0             # goal ahead, due east; heading east
    state[:, 4] = 0.75                              # carried east at 0.6 m/s: above the shield speed
    state[1, 5], state[2, 5] = -0.05, 0.05          # row 1 drifts south (onto the edge), row 2 north
    chart = np.ones((3, 16, 16), np.float32)
    chart[:, :7] = 0.0                              # dry below y = -4 m: the edge 4 m to the south
    np.testing.assert_array_equal(set_onshore(state, chart, 4.0, 8.0, 0.8), [False, True, False])
    np.testing.assert_array_equal(set_onshore(state, chart, 4.0, 4.0, 0.8), [False] * 3)   # edge beyond 4 m
    np.testing.assert_array_equal(set_onshore(state, np.ones_like(chart), 4.0, 8.0, 0.8), [False] * 3)
    cancel = np.full((3, 2), -0.35, np.float32)
    cfg = SACConfig(grid_channels=5, prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, shield_onshore=8.0)
    act = apply_prior(cancel, state, cfg, flow_scale=0.8, chart=chart, cell_size=4.0)
    np.testing.assert_allclose(act[[0, 2]], 0.0, atol=1e-6)            # sliding along or off: its own idling
    np.testing.assert_allclose(act[1], [0.35, 0.35], atol=1e-6)        # set onto the edge: held at the prior
    _chart_shield_refused_without_its_prerequisites("shield_onshore", cancel, state, cfg)


def test_onshore_speed_is_the_set_along_the_mean_bearing_of_the_land_in_range():
    """observation.onshore_speed: the velocity over ground's component toward the dry cells within the radius
    (m/s; negative moving off, 0 with no land in range), turned to the world frame by the yaw."""
    from khalasi_policy.observation import onshore_speed

    state = np.zeros((4, 10), np.float32)
    state[:, 8] = 1.0                               # heading east
    state[:, 4] = 0.75                              # carried east at 0.6 m/s
    state[1, 5], state[2, 5] = -0.05, 0.05          # 0.04 m/s south (onto the edge) / north (off it)
    state[3, 8], state[3, 9], state[3, 4] = 0.0, 1.0, 0.0   # heading north, 0.04 m/s to port: west, along it
    state[3, 5] = 0.05
    chart = np.ones((4, 16, 16), np.float32)
    chart[:, :7] = 0.0                              # dry below y = -4 m
    np.testing.assert_allclose(onshore_speed(state, chart, 4.0, 8.0, 0.8), [0.0, 0.04, -0.04, 0.0], atol=1e-6)
    np.testing.assert_allclose(onshore_speed(state, np.ones_like(chart), 4.0, 8.0, 0.8), 0.0)


def test_onshore_full_flies_the_prior_at_full_duty_where_the_boat_is_set_onto_land():
    """sac.shield_onshore_full: on a row set onto land within shield_onshore the residual is set aside and the
    prior is scaled to full duty on its stronger thruster, its heading (the thrusters' ratio) kept; rows
    sliding along or off the land fly the policy as the plain onshore shield does."""
    from khalasi_policy.controllers import GoToGoalController
    from khalasi_policy.policy import apply_prior
    from khalasi_policy.sac import SACConfig

    state = np.zeros((3, 10), np.float32)
    state[:, 0], state[:, 1], state[:, 8] = 1.0, 0.2, 1.0   # goal ahead and a little to port; heading east
    state[:, 4] = 0.75
    state[1, 5], state[2, 5] = -0.05, 0.05          # row 1 set south onto the edge, row 2 drifting off it
    chart = np.ones((3, 16, 16), np.float32)
    chart[:, :7] = 0.0
    residual = np.array([[-0.35, 0.3], [-0.35, 0.3], [-0.35, 0.3]], np.float32)
    prior = GoToGoalController(cruise=0.35, gain=1.0).act({"state": state})
    kw = dict(grid_channels=5, prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, shield_onshore=8.0)
    plain = apply_prior(residual, state, SACConfig(**kw), flow_scale=0.8, chart=chart, cell_size=4.0)
    full = apply_prior(residual, state, SACConfig(**kw, shield_onshore_full=True), flow_scale=0.8, chart=chart,
                       cell_size=4.0)
    np.testing.assert_allclose(full[[0, 2]], plain[[0, 2]])            # not set onshore: unchanged
    np.testing.assert_allclose(plain[1], prior[1] + np.maximum(residual[1], 0.0), atol=1e-6)   # floored
    np.testing.assert_allclose(full[1], prior[1] / np.abs(prior[1]).max(), atol=1e-6)
    assert full[1].max() == pytest.approx(1.0) and full[1, 0] < full[1, 1]   # full duty, still turning to port
    with pytest.raises(ValueError, match="shield_onshore_full"):
        SACConfig(grid_channels=5, prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, shield_onshore_full=True)


def test_shield_policy_writes_the_onshore_full_lever_and_it_round_trips(tmp_path, capsys):
    """scripts/shield_policy.py --onshore R --onshore-full: the policy file keeps the lever (load_policy)."""
    from khalasi_fixtures import load_script

    from khalasi_policy.policy import load_policy

    out = tmp_path / "full.pt"
    assert load_script("shield_policy").main(["khalasi", str(out), "--speed", "0.4", "--floor", "0", "--avoid", "8",
                                              "--onshore", "12", "--onshore-full"]) == 0
    assert "full way on where set onto land" in capsys.readouterr().out
    cfg = load_policy(str(out)).sac_config
    assert cfg.shield_onshore == 12.0 and cfg.shield_onshore_full
    assert not load_policy(STAGE6_FILE).sac_config.shield_onshore_full        # a file written before it: off


def test_pace_paces_a_weak_following_current_and_steers_only_ahead_of_it():
    """sac.shield_pace f: where the measured current is weaker than shield_pace_current and does not oppose the
    goal, the shield speed is at least distance / (f x time left); a boat made good above that pace only steers
    (zero cruise, ahead only); behind it the floor applies; strong or opposing currents fly as before."""
    from khalasi_policy.policy import apply_prior, pace_rows, pace_speed, shield_speeds
    from khalasi_policy.sac import SACConfig

    state = np.zeros((5, 11), np.float32)
    state[:, 0], state[:, 1], state[:, 8] = 1.5, 0.3, 1.0      # goal 153 m ahead, a little to port
    state[:, 10] = 1.0                                          # all of a 750 s deadline left
    state[:, 4] = np.array([0.2, 0.2, 0.5, -0.2, 0.2]) / 0.8     # with (weak, weak, strong), against, with
    state[:, 2] = np.array([0.3, 0.0, 0.0, 0.6, 0.3]) / 0.8     # surge: made good ~0.49, ~0.2, ~0.49, ~0.39, ~0.49
    state[4, 10] = 0.2                                          # row 4: 150 s left, pace 1.02 m/s
    cfg = SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.1, shield_gain=1.0, shield_pace=0.8,
                    state_dim=11)
    pace = pace_speed(state, 0.8, 100.0, 750.0)
    np.testing.assert_allclose(pace[:4], np.hypot(150, 30) / 600.0, rtol=1e-5)
    np.testing.assert_array_equal(pace_rows(state, cfg, 0.8), [True, True, False, False, True])
    speeds = shield_speeds(state, cfg, distance_scale=100.0, deadline_s=750.0, flow_scale=0.8)
    np.testing.assert_allclose(speeds, [pace[0], pace[1], 0.1, 0.1, pace[4]], rtol=1e-5)
    cancel = np.full((5, 2), -0.35, np.float32)
    act = apply_prior(cancel, state, cfg, flow_scale=0.8, distance_scale=100.0, deadline_s=750.0)
    e = np.arctan2(0.3, 1.5)
    np.testing.assert_allclose(act[0], [0.0, e], atol=1e-5)                 # ahead of the pace: steer only
    short = pace[1] - 0.2 * 1.5 / np.hypot(1.5, 0.3)                        # behind the pace by ~0.06 m/s
    np.testing.assert_allclose(act[1], [0.35 - e + short, 0.35 + e + short], atol=1e-5)   # floored: the prior + it
    np.testing.assert_allclose(act[2], [-e, e], atol=1e-5)                  # strong current: free, as before
    np.testing.assert_allclose(act[3], [-e, e], atol=1e-5)                  # against the current: as before
    np.testing.assert_allclose(act[4], np.clip([0.35 - e + pace[4] - 0.49, 0.35 + e + pace[4] - 0.49], 0, 1),
                               atol=0.02)                                   # time running out: pushed harder
    off = replace(cfg, shield_pace=0.0)
    np.testing.assert_allclose(apply_prior(cancel, state, off, flow_scale=0.8, distance_scale=100.0,
                                           deadline_s=750.0)[0], [-e, e], atol=1e-5)
    chart = np.ones((5, 8, 8), np.float32)
    chart[0, 4, 5] = 0.0                                                    # row 0: a dry cell 6.3 m off
    near = SACConfig(**{**cfg.as_dict(), "channels": (16, 32), "grid_channels": 5, "shield_pace_clearance": 8.0})
    kept = apply_prior(cancel, state, near, flow_scale=0.8, chart=chart, cell_size=4.0, distance_scale=100.0,
                       deadline_s=750.0)
    np.testing.assert_allclose(kept[0], [-e, e], atol=1e-5)                 # beside land: not steer-only
    with pytest.raises(ValueError, match="chart"):
        apply_prior(cancel, state, near, flow_scale=0.8, distance_scale=100.0, deadline_s=750.0)
    with pytest.raises(ValueError, match="deadline"):
        apply_prior(cancel, state, cfg, flow_scale=0.8)
    with pytest.raises(ValueError, match="shield_pace"):
        replace(cfg, shield_pace=1.5)
    with pytest.raises(ValueError, match="shield_speed"):
        SACConfig(prior_cruise=0.35, shield_pace=0.8, state_dim=11)
    with pytest.raises(ValueError, match="time left"):
        SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.1, shield_pace=0.8)
    with pytest.raises(ValueError, match="shield_pace_current"):
        replace(cfg, shield_pace_current=0.0)


def test_pace_on_the_route_length_keeps_the_pace_where_the_waypoint_is_near():
    """sac.shield_pace_route: the pace's distance is the observation's route_remaining (the chart route's length)
    where it exceeds the steer point's distance: a boat 30 m from a waypoint with 400 m of route left is behind
    the pace and shielded, not steering only; without the key it is a one-line error, and the option needs a
    pace and, in a Policy, an observation that carries the length."""
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.observation import ObservationConfig
    from khalasi_policy.policy import Policy, apply_prior, pace_distance, shield_speeds, with_pace, with_route
    from khalasi_policy.sac import SAC, SACConfig

    state = np.zeros((2, 11), np.float32)
    state[:, 0], state[:, 8], state[:, 10] = 0.3, 1.0, 0.5       # waypoint 30 m dead ahead, 375 s of 750 left
    state[:, 4], state[:, 2] = 0.2 / 0.8, 0.0                     # a weak current behind: made good 0.2 m/s
    remaining = np.array([400.0, 10.0])                           # row 1: shorter than the offset (clipped)
    cfg = SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.1, shield_pace=0.8, state_dim=11,
                    shield_pace_route=True)
    np.testing.assert_allclose(pace_distance(state, cfg, 100.0, remaining), [400.0, 30.0], rtol=1e-6)
    assert pace_distance(state, replace(cfg, shield_pace_route=False), 100.0, remaining) is None
    speeds = shield_speeds(state, cfg, distance_scale=100.0, deadline_s=750.0, flow_scale=0.8,
                           route_remaining=remaining)
    np.testing.assert_allclose(speeds, [400.0 / 300.0, 30.0 / 300.0], rtol=1e-5)
    cancel = np.full((2, 2), -0.35, np.float32)
    act = apply_prior(cancel, state, cfg, flow_scale=0.8, distance_scale=100.0, deadline_s=750.0,
                      route_remaining=remaining)
    np.testing.assert_allclose(act[0], [0.35, 0.35], atol=1e-5)                    # behind the route's pace: floored
    np.testing.assert_allclose(act[1], [0.0, 0.0], atol=1e-5)                      # ahead of it: steer only
    steer_only = apply_prior(cancel, state, replace(cfg, shield_pace_route=False), flow_scale=0.8,
                             distance_scale=100.0, deadline_s=750.0, route_remaining=remaining)
    np.testing.assert_allclose(steer_only, 0.0, atol=1e-5)        # the steer point's pace: both rows drift
    with pytest.raises(ValueError, match="route_remaining"):
        apply_prior(cancel, state, cfg, flow_scale=0.8, distance_scale=100.0, deadline_s=750.0)
    with pytest.raises(ValueError, match="shield_pace_route"):
        SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.1, state_dim=11, shield_pace_route=True)
    obs_cfg = ObservationConfig(time_left=True, route_clearance=8.0)
    env_cfg = replace(EnvConfig(), observation=obs_cfg)
    net = SACConfig(grid_size=env_cfg.gpr.grid_size, state_dim=11, prior_cruise=0.35, residual_floor=0.0,
                    shield_speed=0.1)
    with pytest.raises(ValueError, match="route_remaining: true"):
        Policy(SAC(net), replace(net, shield_pace=0.8, shield_pace_route=True), env_cfg)
    plain = Policy(SAC(net), net, replace(env_cfg, observation=replace(obs_cfg, route_clearance=0.0)))
    with pytest.raises(ValueError, match="routed policy"):
        with_pace(plain, 0.8, route=True)
    paced = with_pace(with_route(plain, 8.0), 0.8, route=True)
    assert paced.sac_config.shield_pace_route and paced.env_config.observation.route_remaining
    assert paced.meta["pace"]["route"] is True


def test_shield_policy_writes_the_pace_and_it_round_trips(tmp_path, capsys):
    """scripts/shield_policy.py --no-shield --pace f --pace-clearance M [--pace-route]: the shipped map plus the
    pace, kept in the file; files written before the option load with it off.  The shipped policy (stage 21) is
    the stage 20 file with the pace measured on the route's remaining length."""
    from khalasi_fixtures import load_script

    from khalasi_policy.policy import load_policy

    out = tmp_path / "pace.pt"
    assert load_script("shield_policy").main(["khalasi", str(out), "--no-shield", "--pace", "0.8",
                                              "--pace-current", "0.25", "--pace-clearance", "8"]) == 0
    said = capsys.readouterr().out
    assert "pacing a weak current behind at 0.8 of the time left beyond 8.0 m of land" in said
    assert "(in currents below 0.25 m/s)" in said
    shipped_policy = load_policy("khalasi")
    cfg, shipped = load_policy(str(out)).sac_config, shipped_policy.sac_config
    assert (cfg.shield_pace, cfg.shield_pace_current, cfg.shield_pace_clearance) == (0.8, 0.25, 8.0)
    assert not cfg.shield_pace_route                 # no --pace-route: the steer point's distance
    # everything else is the source file's; the shipped policy paces since stage 20 (0.9 of the time left, 8 m),
    # on the route's remaining length since stage 21
    assert replace(cfg, shield_pace=shipped.shield_pace, shield_pace_current=shipped.shield_pace_current,
                   shield_pace_clearance=shipped.shield_pace_clearance, shield_pace_route=True) == shipped
    assert (shipped.shield_pace, shipped.shield_pace_current, shipped.shield_pace_clearance) == (0.9, 0.3, 8.0)
    assert shipped.shield_pace_route and shipped_policy.env_config.observation.route_remaining
    assert load_policy(STAGE6_FILE).sac_config.shield_pace == 0.0
    stage20 = load_policy(str(STAGE20_FILE))
    assert not stage20.sac_config.shield_pace_route and not stage20.env_config.observation.route_remaining
    routed = tmp_path / "pace_route.pt"
    assert load_script("shield_policy").main([str(STAGE20_FILE), str(routed), "--no-shield", "--pace", "0.9",
                                              "--pace-clearance", "8", "--pace-route"]) == 0
    assert "(on the route's remaining length)" in capsys.readouterr().out
    back = load_policy(str(routed))
    assert back.sac_config == shipped                 # the shipped file, rebuilt from the one it replaced
    assert back.env_config.observation == shipped_policy.env_config.observation
    assert back.env_config.observation == replace(stage20.env_config.observation, route_remaining=True)
    assert load_script("shield_policy").main([str(STAGE6_FILE), str(tmp_path / "x.pt"), "--pace", "0.9",
                                              "--pace-route"]) == 2        # no route, no time left: one line


def test_governor_caps_the_thrust_at_the_prior_above_its_speed_made_good():
    """sac.governor_speed: a boat carried toward the goal above the governor speed cannot add thrust over
    the prior (a residual of +0.5 is cut to 0) but may still take it off; below that speed it may sprint."""
    from dataclasses import replace

    from khalasi_policy.policy import Policy, apply_prior, load_policy, with_governor
    from khalasi_policy.sac import SACConfig

    state = np.zeros((3, 10), np.float32)
    state[:, 0], state[:, 8] = 1.0, 1.0             # goal dead ahead, heading east
    state[:, 4] = [0.5, 1.5, 1.5]                    # made good 0.4, 1.2, 1.2 m/s (flow scale 0.8)
    residual = np.array([[0.5, 0.5], [0.5, 0.5], [-0.2, -0.2]], np.float32)
    cfg = SACConfig(prior_cruise=0.35, governor_speed=1.0)
    act = apply_prior(residual, state, cfg, flow_scale=0.8)
    np.testing.assert_allclose(act, [[0.85, 0.85], [0.35, 0.35], [0.15, 0.15]], atol=1e-6)
    with pytest.raises(ValueError, match="governor_speed"):
        SACConfig(governor_speed=1.0)
    # governor_clearance: only in open water; beside land (a dry cell 2.8 m off) the sprint stays allowed
    chart = np.ones((4, 16, 16), np.float32)
    chart[1, 7, 8] = 0.0
    state4 = np.concatenate([state, state[1:2]])                   # row 3: row 1 in open water
    residual4 = np.concatenate([residual, residual[1:2]])
    open_only = SACConfig(grid_channels=5, prior_cruise=0.35, governor_speed=1.0, governor_clearance=8.0)
    act = apply_prior(residual4, state4, open_only, flow_scale=0.8, chart=chart, cell_size=4.0)
    np.testing.assert_allclose(act, [[0.85, 0.85], [0.85, 0.85], [0.15, 0.15], [0.35, 0.35]], atol=1e-6)
    with pytest.raises(ValueError, match="chart channel"):
        apply_prior(residual4, state4, open_only, flow_scale=0.8)
    with pytest.raises(ValueError, match="governor_clearance"):
        SACConfig(grid_channels=5, prior_cruise=0.35, governor_clearance=8.0)
    shipped = load_policy("khalasi_wakes")
    assert with_governor(shipped, 1.0).sac_config.governor_speed == 1.0
    plain = Policy(shipped.agent, replace(shipped.sac_config, prior_cruise=0.0), shipped.env_config)
    with pytest.raises(ValueError, match="residual policy"):
        with_governor(plain, 1.0)


def test_deadline_aware_shield_raises_the_shield_speed_to_the_schedule_left():
    """sac.shield_deadline f: the shield speed is max(shield_speed, distance / (f x time left)), so a boat
    making the fixed shield speed but behind the schedule to its goal is floored, and harder as time runs out."""
    from khalasi_policy.policy import apply_prior, shield_speeds
    from khalasi_policy.sac import SACConfig

    state = np.zeros((4, 11), np.float32)
    state[:, 0], state[:, 8] = 1.5, 1.0                 # goal 150 m dead ahead
    state[:, 4] = 0.5 / 0.8                             # made good 0.5 m/s: above the 0.4 shield speed
    state[:, 10] = [1.0, 0.2, 0.1, 0.0]                 # 750, 150, 75 and 0 s left of a 750 s deadline
    cfg = SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, shield_gain=1.0, shield_deadline=1.0,
                    state_dim=11)
    speeds = shield_speeds(state, cfg, distance_scale=100.0, deadline_s=750.0)
    np.testing.assert_allclose(speeds[:3], [0.4, 1.0, 2.0], rtol=1e-5)    # 150 m / 750 s is below 0.4
    assert speeds[3] == np.inf
    spare = shield_speeds(state, replace(cfg, shield_deadline=0.5), distance_scale=100.0, deadline_s=750.0)
    np.testing.assert_allclose(spare[:3], [0.4, 2.0, 4.0], rtol=1e-5)     # half the time left to spare
    cancel = np.full((4, 2), -0.35, np.float32)
    act = apply_prior(cancel, state, cfg, flow_scale=0.8, distance_scale=100.0, deadline_s=750.0)
    np.testing.assert_allclose(act[0], [0.0, 0.0], atol=1e-6)             # on schedule: free
    np.testing.assert_allclose(act[1], [0.35 + 0.5] * 2, atol=1e-5)       # 0.5 m/s behind: +0.5 duty
    np.testing.assert_allclose(act[2:], np.ones((2, 2)), atol=1e-6)       # far behind / at the deadline: full
    fixed = replace(cfg, shield_deadline=0.0)
    np.testing.assert_allclose(apply_prior(cancel, state, fixed, flow_scale=0.8), np.zeros((4, 2)), atol=1e-6)
    with pytest.raises(ValueError, match="deadline"):
        apply_prior(cancel, state, cfg, flow_scale=0.8)                   # no deadline given
    with pytest.raises(ValueError, match="time left in the state"):
        SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, shield_deadline=1.0)
    with pytest.raises(ValueError, match=r"\(0, 1\]"):
        replace(cfg, shield_deadline=1.5)
    with pytest.raises(ValueError, match="shield_speed"):
        SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_deadline=1.0, state_dim=11)
    # against the current only: rows 0-1 have the current against the goal, rows 2-3 with it
    upstream = replace(cfg, shield_deadline_upstream=True)
    state[:, 4] = [-0.3, -0.3, 0.3, 0.3]
    against = shield_speeds(state, upstream, distance_scale=100.0, deadline_s=750.0)
    np.testing.assert_allclose(against, [0.4, 1.0, 0.4, 0.4], rtol=1e-5)   # row 2 behind schedule, but not upstream
    with pytest.raises(ValueError, match="shield_deadline above 0"):
        replace(cfg, shield_deadline=0.0, shield_deadline_upstream=True)


def test_upstream_shield_speed_holds_only_against_the_current():
    """sac.shield_upstream_speed: where the measured current opposes the goal direction the shield speed is
    at least that speed (with or without the deadline); with a following current it is the shield speed."""
    from khalasi_policy.policy import apply_prior, shield_speeds
    from khalasi_policy.sac import SACConfig

    state = np.zeros((3, 11), np.float32)
    state[:, 0], state[:, 8], state[:, 10] = 1.5, 1.0, 1.0          # goal 150 m ahead, all the time left
    state[:, 4] = [-0.5 / 0.8, 0.5 / 0.8, 0.0]                       # against, with, no current
    state[:, 2] = [1.0, 0.0, 0.5]                                    # surge 0.8, 0, 0.4 m/s: made good 0.3, 0.5, 0.4
    cfg = SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, shield_gain=1.0,
                    shield_upstream_speed=0.7, state_dim=11)
    np.testing.assert_allclose(shield_speeds(state, cfg), [0.7, 0.4, 0.4])
    timed = replace(cfg, shield_deadline=1.0, shield_deadline_upstream=True)
    np.testing.assert_allclose(shield_speeds(state, timed, distance_scale=100.0, deadline_s=750.0),
                               [0.7, 0.4, 0.4])                      # 150 m / 750 s = 0.2: below both
    cancel = np.full((3, 2), -0.35, np.float32)
    act = apply_prior(cancel, state, cfg, flow_scale=0.8)
    np.testing.assert_allclose(act[0], [0.35 + 0.4] * 2, atol=1e-5)   # 0.4 m/s short of 0.7 against the current
    np.testing.assert_allclose(act[1:], np.zeros((2, 2)), atol=1e-6)  # at or above 0.4 elsewhere: free
    with pytest.raises(ValueError, match="shield_speed"):
        SACConfig(prior_cruise=0.35, shield_upstream_speed=0.7)


def test_upstream_clearance_keeps_the_upstream_shield_speed_off_near_land():
    """sac.shield_upstream_clearance: against the current the shield speed rises to the upstream speed only
    with no dry chart cell within the clearance; beside land it stays the plain shield speed."""
    from khalasi_policy.policy import apply_prior, load_policy, shield_speeds, with_shield
    from khalasi_policy.sac import SACConfig

    state = np.zeros((2, 11), np.float32)
    state[:, 0], state[:, 8], state[:, 10] = 1.5, 1.0, 1.0
    state[:, 4] = -0.5 / 0.8                                           # both against the current
    state[:, 2] = 1.0                                                  # surge 0.8 m/s: made good 0.3
    chart = np.ones((2, 8, 8), np.float32)
    chart[1, 4, 5] = 0.0                                               # row 1: a dry cell 6.3 m off
    cfg = SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, shield_gain=1.0,
                    shield_upstream_speed=1.0, shield_upstream_clearance=8.0, grid_channels=5, state_dim=11)
    np.testing.assert_allclose(shield_speeds(state, cfg, chart=chart, cell_size=4.0), [1.0, 0.4])
    everywhere = replace(cfg, shield_upstream_clearance=0.0)
    np.testing.assert_allclose(shield_speeds(state, everywhere), [1.0, 1.0])
    cancel = np.full((2, 2), -0.35, np.float32)
    act = apply_prior(cancel, state, cfg, flow_scale=0.8, chart=chart, cell_size=4.0, distance_scale=100.0)
    np.testing.assert_allclose(act[0], [1.0, 1.0], atol=1e-6)          # 0.7 m/s short in open water: flat out
    np.testing.assert_allclose(act[1], [0.35 + 0.1] * 2, atol=1e-5)    # beside land: 0.1 m/s short only
    with pytest.raises(ValueError, match="shield_upstream_speed"):
        SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, shield_upstream_clearance=8.0,
                  grid_channels=5)
    with pytest.raises(ValueError, match="chart"):
        shield_speeds(state, cfg)
    old = load_policy(STAGE6_FILE)
    assert old.sac_config.shield_upstream_clearance == 0.0            # a file written before the option loads
    shipped = load_policy("khalasi")
    sc = shipped.sac_config
    near = with_shield(shipped, sc.shield_speed, sc.residual_floor, gain=sc.shield_gain, upstream_speed=1.0,
                       upstream_clearance=8.0)
    assert near.sac_config.shield_upstream_clearance == 8.0


def test_ahead_only_clips_astern_thrust_in_open_water_and_keeps_the_brake_near_land():
    """sac.ahead_only_clearance: beyond that distance of every dry chart cell no thruster runs astern;
    within it the action is the policy's, astern included."""
    from khalasi_policy.policy import apply_prior, load_policy, with_ahead_only
    from khalasi_policy.sac import SACConfig

    cfg = SACConfig(prior_cruise=0.35, ahead_only_clearance=8.0, grid_channels=5, state_dim=11)
    state = np.zeros((2, 11), np.float32)
    state[:, 0], state[:, 8] = 1.0, 1.0                                # goal dead ahead: prior (0.35, 0.35)
    chart = np.ones((2, 8, 8), np.float32)                             # 8 x 8 cells of 4 m
    chart[1, 4, 5] = 0.0                                               # row 1: a dry cell 6.3 m off
    astern = np.array([[-1.0, 0.2], [-1.0, 0.2]], np.float32)
    act = apply_prior(astern, state, cfg, flow_scale=0.8, chart=chart, cell_size=4.0, distance_scale=100.0)
    np.testing.assert_allclose(act[0], [0.0, 0.55], atol=1e-6)         # open water: astern clipped to 0
    np.testing.assert_allclose(act[1], [-0.65, 0.55], atol=1e-6)       # near land: the brake stays
    off = replace(cfg, ahead_only_clearance=0.0)
    np.testing.assert_allclose(apply_prior(astern, state, off, flow_scale=0.8)[0], [-0.65, 0.55], atol=1e-6)
    with pytest.raises(ValueError, match="chart channel"):
        SACConfig(prior_cruise=0.35, ahead_only_clearance=8.0)
    with pytest.raises(ValueError, match="chart"):
        apply_prior(astern, state, cfg, flow_scale=0.8)
    shipped = load_policy("khalasi")
    assert with_ahead_only(shipped, 8.0).sac_config.ahead_only_clearance == 8.0


def test_the_crabbing_prior_holds_the_goal_bearing_over_ground_in_a_cross_current(tmp_path):
    """sac.prior_crab: the prior steers the water heading whose velocity plus the measured current points at
    the goal (the vessel has no sway), not the bow at the goal; with no current it is the plain prior."""
    from khalasi_policy.controllers import crab_toward_goal
    from khalasi_policy.policy import apply_prior, load_policy, save_policy, with_prior_crab
    from khalasi_policy.sac import SACConfig

    cfg = SACConfig(prior_cruise=0.35, prior_crab=0.4)
    state = np.zeros((3, 10), np.float32)
    state[:, 0], state[:, 8] = 2.0, 1.0                                # goal dead ahead, yaw 0
    state[:, 2] = 0.4 / 0.8                                            # surge 0.4 m/s (flow_scale 0.8)
    state[0, 5] = 0.2 / 0.8                                            # row 0: 0.2 m/s across, to port
    state[2, 5] = 2.0 / 0.8                                            # row 2: 2 m/s across, past max speed
    turned = crab_toward_goal(state, 0.4, 0.8, 1.2)
    np.testing.assert_allclose(np.hypot(turned[:, 0], turned[:, 1]), 2.0, rtol=1e-6)   # only the direction turns
    ux, uy = 0.4 * turned[0, 0] / 2.0, 0.4 * turned[0, 1] / 2.0          # the water velocity at 0.4 m/s
    assert abs(uy + 0.2) < 1e-6 and ux > 0                             # ground velocity (ux, uy + 0.2) on the goal
    e = np.arctan2(-0.2, np.sqrt(0.4 ** 2 - 0.2 ** 2))                 # 30 degrees to starboard
    act = apply_prior(np.zeros((3, 2), np.float32), state, cfg, flow_scale=0.8)
    np.testing.assert_allclose(act[0], [0.35 - e, 0.35 + e], atol=1e-5)
    np.testing.assert_allclose(act[1], [0.35, 0.35], atol=1e-6)        # no current: the plain prior
    assert turned[2, 1] < 0 and abs(turned[2, 0]) < 1e-6 + abs(turned[2, 1])   # stemming what it cannot cross
    plain = apply_prior(np.zeros((3, 2), np.float32), state, replace(cfg, prior_crab=0.0), flow_scale=0.8)
    np.testing.assert_allclose(plain[0], [0.35, 0.35], atol=1e-6)      # off: bow on the goal
    with pytest.raises(ValueError, match="prior_cruise"):
        SACConfig(prior_crab=0.4)
    against = state.copy()
    against[:, 4] = -0.3 / 0.8                                         # and 0.3 m/s against the goal
    off_up = replace(cfg, prior_crab_upstream=False)
    got = apply_prior(np.zeros((3, 2), np.float32), against, off_up, flow_scale=0.8)
    np.testing.assert_allclose(got[0], [0.35, 0.35], atol=1e-6)        # not upstream: bow on the goal
    assert not np.allclose(apply_prior(np.zeros((3, 2), np.float32), against, cfg, flow_scale=0.8)[0], 0.35)
    np.testing.assert_allclose(apply_prior(np.zeros((3, 2), np.float32), state, off_up, flow_scale=0.8), act,
                               atol=1e-6)                              # across: crabbed as before
    with pytest.raises(ValueError, match="prior_crab"):
        SACConfig(prior_cruise=0.35, prior_crab_upstream=False)
    crabbed = with_prior_crab(load_policy("khalasi"), 0.4)
    save_policy(crabbed, tmp_path / "crab.pt")
    assert load_policy(tmp_path / "crab.pt").sac_config.prior_crab == 0.4
    assert load_policy(STAGE6_FILE).sac_config.prior_crab == 0.0       # a file written before the option loads


def test_a_policy_flies_its_deadline_aware_shield_to_the_pilots_deadline(tmp_path):
    """The shipped generalist behind the deadline-aware shield: the file keeps f, Policy.act reads the
    policy's deadline (its step budget) and a pilot with its own deadline_s hands it that one."""
    from khalasi_policy.pilot import Pilot
    from khalasi_policy.policy import load_policy, save_policy, with_shield

    shipped = load_policy("khalasi")
    sc = shipped.sac_config
    timed = with_shield(shipped, sc.shield_speed, sc.residual_floor, gain=sc.shield_gain,
                        onshore=sc.shield_onshore, deadline=0.8)
    save_policy(timed, tmp_path / "timed.pt")
    back = load_policy(tmp_path / "timed.pt")
    assert back.sac_config.shield_deadline == 0.8 and back.meta["shield"]["deadline"] == 0.8
    assert not back.sac_config.shield_deadline_upstream
    up = with_shield(shipped, sc.shield_speed, sc.residual_floor, gain=sc.shield_gain, deadline=0.6,
                     deadline_upstream=True)
    save_policy(up, tmp_path / "up.pt")
    assert load_policy(tmp_path / "up.pt").sac_config.shield_deadline_upstream
    budget = shipped.env_config.max_steps * shipped.env_config.dt
    assert back.deadline_s == budget
    # one Policy shared by two pilots with different deadlines: each flies to its own, none is written
    # into the policy.  A state far from the goal with a tenth of the time left: the schedule binds.
    from khalasi_policy.env import NavigationCore
    from flows_for_tests import UniformFlow
    core = NavigationCore([UniformFlow()], 1, back.env_config)
    core.reset(np.arange(1), seeds=[0])
    obs = core.observe()
    obs["state"] = np.array(obs["state"], dtype=np.float32)
    obs["state"][0, 10] = 0.1
    long_, short = Pilot(back, back.env_config, deadline_s=4 * budget), Pilot(back, back.env_config, deadline_s=60.0)
    assert back.deadline_s == budget
    one = {k: np.asarray(v)[0] for k, v in obs.items()}
    np.testing.assert_array_equal(short.act(one), back.act(obs, deadline_s=60.0)[0])
    np.testing.assert_array_equal(long_.act(one), back.act(obs, deadline_s=4 * budget)[0])
    assert not np.array_equal(short.act(one), long_.act(one))
    from khalasi_policy.evaluation import evaluate_controller
    evaluate_controller(back, UniformFlow(), "vertical", 1, config=replace(back.env_config, max_steps=4))
    assert back.deadline_s == budget                           # an evaluation passes its step budget per call
    with pytest.raises(ValueError, match="time left"):
        with_shield(load_policy("khalasi_wakes"), 0.4, 0.0, gain=1.0, deadline=1.0)


def test_proportional_shield_raises_the_floor_with_the_shortfall_of_the_speed_made_good():
    """sac.shield_gain: a boat held back by a current (made good below the shield speed) gets a floor
    gain x shortfall above the prior; one that makes the shield speed is as before."""
    from khalasi_policy.policy import apply_prior
    from khalasi_policy.sac import SACConfig

    state = np.zeros((3, 10), np.float32)
    state[:, 0], state[:, 8] = 1.0, 1.0
    state[:, 4] = np.array([-0.2, 0.3, 0.6]) / 0.8      # made good -0.2, 0.3 and 0.6 m/s
    cancel = np.full((3, 2), -0.35, np.float32)
    cfg = SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4, shield_gain=1.0)
    act = apply_prior(cancel, state, cfg, flow_scale=0.8)
    np.testing.assert_allclose(act[0], [0.35 + 0.6] * 2, atol=1e-5)     # 0.6 m/s short: +0.6 duty
    np.testing.assert_allclose(act[1], [0.35 + 0.1] * 2, atol=1e-5)     # 0.1 m/s short: +0.1
    np.testing.assert_allclose(act[2], [0.0, 0.0], atol=1e-6)           # above the shield speed: free
    flat = SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_speed=0.4)
    np.testing.assert_allclose(apply_prior(cancel, state, flat, flow_scale=0.8)[0], [0.35, 0.35], atol=1e-6)
    with pytest.raises(ValueError, match="shield_gain"):
        SACConfig(prior_cruise=0.35, residual_floor=0.0, shield_gain=1.0)
