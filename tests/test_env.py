"""The navigation env: composition of the cores, layouts, rewards, seeding, vector form."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from flows_for_tests import UniformFlow, VortexStreet
from khalasi_policy import ENV_IDS, GoToGoalController, NavigationEnv, VectorNavigationEnv, make_layout
from khalasi_policy.env import EnvConfig
from khalasi_policy.evaluation import evaluate_controller, summarize
from khalasi_policy.reward import PRESETS, reward_terms
from khalasi_thrusters import VesselParams, action_to_thrust, step as vessel_step


def test_check_env_passes_with_a_user_flow():
    check_env(NavigationEnv(VortexStreet()), skip_render_check=True)


def test_registered_ids():
    for env_id in ENV_IDS:
        assert gym.spec(env_id).entry_point == "khalasi_policy:make_env"


def rollout(env, seed, n=80):
    obs, info = env.reset(seed=seed)
    xs = [(info["x"], info["y"])]
    rng = np.random.default_rng(0)
    for _ in range(n):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, 2))
        xs.append((info["x"], info["y"], r))
        if te or tr:
            break
    return xs, obs


def test_same_seed_same_episode_and_different_seed_differs():
    env = NavigationEnv(VortexStreet())
    a, oa = rollout(env, 7)
    b, ob = rollout(env, 7)
    c, _ = rollout(env, 8)
    assert a == b
    np.testing.assert_array_equal(oa["grid"], ob["grid"])
    assert a[0] != c[0]


def test_env_step_is_the_vessel_core_step():
    flow = VortexStreet()
    env = NavigationEnv(flow)
    env.reset(seed=3)
    core = env.core
    s0 = core.state.copy()
    t0 = core.time(0)
    u, v = flow.velocity(s0.x, s0.y, t0)
    a = np.array([0.4, -0.2])
    _, _, _, _, info = env.step(a)
    thrust = action_to_thrust(a, VesselParams())
    expect = vessel_step(s0, thrust[0], thrust[1], u, v, 0.5)
    assert info["x"] == expect.x[0] and info["y"] == expect.y[0] and info["yaw"] == expect.yaw[0]
    assert info["thrust_impulse"] == pytest.approx(0.5 * (4.0 + 1.0))


def test_observation_shapes_and_normalisation():
    env = NavigationEnv(VortexStreet())
    obs, _ = env.reset(seed=1)
    assert obs["grid"].shape == (4, 16, 16) and obs["state"].shape == (10,)
    # one sample: std is ~0 at the sample and ~1 (prior) far away
    assert obs["grid"][2:].max() == pytest.approx(1.0, abs=1e-3)
    assert np.hypot(obs["state"][8], obs["state"][9]) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("name", ["vertical", "l_shaped", "random", "upstream"])
def test_layout_regions(name):
    flow = UniformFlow()
    lay = make_layout(name)
    rng = np.random.default_rng(0)
    for _ in range(200):
        s, g, ok = lay.sample(flow, rng)
        assert ok
        if name == "vertical":
            assert 10 <= s[0] <= 40 and 260 <= g[0] <= 290 and 10 <= s[1] <= 90 and 10 <= g[1] <= 90
        else:
            assert np.hypot(*(g - s)) >= 50.0
        if name == "l_shaped":
            assert s[0] <= 40 or s[1] <= 25
            assert g[1] >= 75 or g[0] >= 260
        if name == "upstream":     # a leg west, against the wakes' inflow from the west
            assert 190 <= s[0] <= 280 and 40 <= g[0] <= 130 and g[0] < s[0] - 50 and 10 <= g[1] <= 90


def test_grid_layout_points_and_fixed_target():
    lay = make_layout("grid")
    pts = lay.points((0, 300, 0, 100))
    assert len(pts) == 100 and pts[0] == (15.0, 5.0) and pts[-1] == (285.0, 95.0)
    s, g, ok = lay.sample(VortexStreet(), np.random.default_rng(0), index=101)
    np.testing.assert_allclose(g, [290.0, 50.0])
    np.testing.assert_allclose(s, pts[1])


def test_reward_presets():
    kw = dict(d_prev=np.array([10.0, 10.0]), d_now=np.array([9.0, 11.0]), reached=np.array([False, False]),
              failed=np.array([False, True]), action=np.zeros((2, 2)), prev_action=np.ones((2, 2)),
              thrust_left=np.array([2.5, 2.5]), thrust_right=np.array([2.5, 2.5]), max_thrust=10.0,
              ground_speed=np.array([0.5, 0.5]), flow_speed=np.array([0.4, 0.4]))
    paper = reward_terms(PRESETS["paper"], **kw)
    np.testing.assert_allclose(paper["progress"], [1.0, -1.0])
    np.testing.assert_allclose(paper["thrust"], [0.0, 0.0])      # the paper's L1-on-action misses T/4 at a = 0
    np.testing.assert_allclose(paper["failure"], [0.0, 0.0])     # leaving the domain was free
    ours = reward_terms(PRESETS["khalasi"], **kw)
    np.testing.assert_allclose(ours["progress"], [1.0, -1.0])
    w = PRESETS["khalasi"].thrust_weight
    # charged on the electrical energy: duty 0.25 on both motors, (0.25^2 + 0.25^2) / 2
    np.testing.assert_allclose(ours["thrust"], [-0.0625 * w, -0.0625 * w])
    linear = reward_terms(PRESETS["khalasi_linear"], **kw)
    np.testing.assert_allclose(linear["thrust"], [-0.25 * 0.5, -0.25 * 0.5])  # thrust spent: 5 of 20 N
    assert ours["failure"][1] == -200.0 and ours["surf"][1] == 0.0 and ours["surf"][0] > 0
    naive = reward_terms(PRESETS["naive"], **kw)
    np.testing.assert_allclose(naive["thrust"], 0.0)
    np.testing.assert_allclose(naive["surf"], 0.0)


def test_electrical_thrust_charge_is_quadratic_in_duty_and_reverse_counts_double():
    from khalasi_policy.reward import RewardConfig
    cfg = RewardConfig(thrust_on="electrical", thrust_weight=1.0)
    kw = dict(d_prev=np.full(3, 10.0), d_now=np.full(3, 9.0), reached=np.zeros(3, bool), failed=np.zeros(3, bool),
              action=np.zeros((3, 2)), prev_action=np.zeros((3, 2)), max_thrust=10.0,
              ground_speed=np.full(3, 0.5), flow_speed=np.full(3, 0.4))
    t = reward_terms(cfg, thrust_left=np.array([10.0, 5.0, -2.5]), thrust_right=np.array([10.0, 0.0, 0.0]), **kw)
    # full duty on both = 1; duty 0.5 on one = 0.125; reverse 2.5 N is duty 0.5 (reverse is T/2 strong)
    np.testing.assert_allclose(t["thrust"], [-1.0, -0.125, -0.125])
    with pytest.raises(ValueError, match="thrust_on"):
        RewardConfig(thrust_on="watts")


def test_impulse_charge_ranks_legs_by_thrust_impulse_not_by_duty():
    """khalasi_impulse (stage 16): a leg flown at 8 N for 10 steps and at 4 N for 20 steps spend the same
    impulse and are charged the same; the electrical charge makes the slow leg half as dear."""
    def charge(preset, thrust, steps):
        n = np.ones(1)
        t = reward_terms(PRESETS[preset], d_prev=10 * n, d_now=9 * n, reached=n < 0, failed=n < 0,
                         action=np.zeros((1, 2)), prev_action=np.zeros((1, 2)), thrust_left=thrust * n,
                         thrust_right=thrust * n, max_thrust=10.0, ground_speed=0.5 * n, flow_speed=0.4 * n)
        return steps * t["thrust"][0]

    w = PRESETS["khalasi_impulse"].thrust_weight
    assert PRESETS["khalasi_impulse"].timeout_penalty == PRESETS["khalasi_general"].timeout_penalty > 0
    np.testing.assert_allclose(charge("khalasi_impulse", 8.0, 10), charge("khalasi_impulse", 4.0, 20))
    np.testing.assert_allclose(charge("khalasi_impulse", 8.0, 10), -w * 0.8 * 10)
    np.testing.assert_allclose(charge("khalasi_general", 4.0, 20) / charge("khalasi_general", 8.0, 10), 0.5)


def test_arriving_is_worth_more_than_lingering_under_khalasi_reward():
    """The probe's finding: under the paper's reward, creeping closer forever (discounted at
    0.99, zero thrust, riding the current) is worth more than arriving now. Ours must not be."""
    def creep_vs_arrive(preset):
        one = dict(reached=np.array([False]), failed=np.array([False]), action=np.zeros((1, 2)),
                   prev_action=np.zeros((1, 2)), thrust_left=np.zeros(1), thrust_right=np.zeros(1),
                   max_thrust=10.0, ground_speed=np.array([0.6]), flow_speed=np.array([0.5]))
        creep = reward_terms(PRESETS[preset], d_prev=np.array([6.0]), d_now=np.array([5.999]), **one)
        r_creep = sum(v[0] for v in creep.values())
        one["reached"] = np.array([True])
        arrive = reward_terms(PRESETS[preset], d_prev=np.array([6.0]), d_now=np.array([4.9]), **one)
        r_arrive = sum(v[0] for v in arrive.values())
        creep_value = r_creep * (1 - 0.99 ** 1500) / (1 - 0.99)
        return creep_value, r_arrive

    creep, arrive = creep_vs_arrive("paper")
    assert creep > arrive          # ~150 against ~101: lingering pays
    creep, arrive = creep_vs_arrive("khalasi")
    assert arrive > 10 * creep     # arriving dominates


def test_vector_env_autoresets_and_reports_final_obs():
    venv = VectorNavigationEnv([UniformFlow(u=0.0)], 4, EnvConfig(max_steps=20), seed=0)
    obs = venv.reset()
    for _ in range(20):
        obs, r, te, tr, info = venv.step(np.zeros((4, 2)))
    assert tr.all() and not te.any()
    assert info["final_obs"]["state"].shape == (4, 10) and len(info["episodes"]) == 4
    assert (venv.core.steps == 0).all()
    assert not np.allclose(info["final_obs"]["state"], obs["state"])


@pytest.mark.slow
def test_go_to_goal_reaches_target_in_uniform_flow_and_evaluate_is_deterministic():
    flow = UniformFlow(u=0.2)
    a = evaluate_controller(GoToGoalController(0.4), flow, "vertical", 6, seed=5)
    b = evaluate_controller(GoToGoalController(0.4), flow, "vertical", 6, seed=5)
    assert summarize(a)["success"] == 1.0
    assert [r["thrust_impulse"] for r in a] == [r["thrust_impulse"] for r in b]


def test_collision_with_dry_cell_ends_episode():
    env = NavigationEnv(VortexStreet())
    env.reset(seed=0, options={"start": (40.0, 50.0), "goal": (280.0, 50.0), "yaw": 0.0, "t0": 0.0})
    for _ in range(200):
        _, r, te, tr, info = env.step([1.0, 1.0])
        if te or tr:
            break
    assert info["status"] == "collided" and te


def test_time_charge_costs_every_step_and_makes_lingering_cost_more_than_arriving():
    """khalasi_timed charges time_weight per step; the other presets charge nothing (unchanged rewards).
    Under brisk, lingering 1000 steps at zero thrust costs only the discounted time-out; under timed it
    costs more than that on its own."""
    from khalasi_policy.reward import RewardConfig

    kw = dict(d_prev=np.array([10.0, 10.0]), d_now=np.array([10.0, 9.0]), reached=np.array([False, True]),
              failed=np.array([False, False]), action=np.zeros((2, 2)), prev_action=np.zeros((2, 2)),
              thrust_left=np.zeros(2), thrust_right=np.zeros(2), max_thrust=10.0,
              ground_speed=np.zeros(2), flow_speed=np.zeros(2))
    timed = reward_terms(PRESETS["khalasi_timed"], **kw)
    np.testing.assert_allclose(timed["time"], [-0.1, -0.1])
    for name in ("khalasi", "khalasi_brisk", "paper"):
        np.testing.assert_array_equal(reward_terms(PRESETS[name], **kw)["time"], 0.0)
    gamma, steps = 0.995, 1000
    linger_brisk = -PRESETS["khalasi_brisk"].timeout_penalty * gamma ** steps
    linger_timed = linger_brisk - 0.1 * (1 - gamma ** steps) / (1 - gamma)
    assert linger_brisk > -2 and linger_timed < -19
    assert RewardConfig(**PRESETS["khalasi_timed"].as_dict()).time_weight == 0.1
