"""scripts/ride_bound.py: the drift a predictor foresees, when it is worth riding, and the comparison."""
import numpy as np
import pytest
from khalasi_fixtures import load_script


@pytest.fixture(scope="module")
def script():
    return load_script("ride_bound")


def test_a_predicted_drift_follows_the_field_and_stops_where_the_water_ends(script):
    p0 = np.array([[10.0, 50.0], [100.0, 50.0]])
    path, ok = script.predicted_paths(lambda q: np.tile([0.5, 0.0], (len(q), 1)), p0, 20.0, 0.5)
    assert path.shape == (41, 2, 2) and ok.all()
    assert path[-1] == pytest.approx(p0 + [10.0, 0.0])
    # land east of x = 105: the second row stops at its last wet point and is marked
    path, ok = script.predicted_paths(lambda q: np.tile([0.5, 0.0], (len(q), 1)), p0, 20.0, 0.5,
                                      water=lambda x, y, rows: x < 105.0)
    assert ok.tolist() == [True, False] and path[-1, 1, 0] < 105.0 and path[-1, 0, 0] == pytest.approx(20.0)


def test_a_boat_rides_only_a_drift_that_pays_on_water_with_time_to_spare(script):
    goal = np.array([[60.0, 50.0]] * 4)
    p0 = np.array([[10.0, 50.0]] * 4)
    toward = np.linspace(p0[0], [40.0, 50.0], 11)                      # 30 m nearer the goal
    away = np.linspace(p0[0], [0.0, 50.0], 11)
    path = np.stack([toward, away, toward, toward], axis=1)
    ok = np.array([True, True, False, True])
    time_left = np.array([600.0, 600.0, 600.0, 250.0])                # the last: 10 s after a 240 s horizon
    rows = script.ride_rows(path, ok, goal, time_left, horizon=240.0, margin=10.0, cruise=0.8)
    assert rows.tolist() == [True, False, False, False]
    assert not script.ride_rows(path, ok, goal, time_left, 240.0, margin=35.0, cruise=0.8).any()


def test_the_comparison_pairs_episodes_both_reached(script):
    base = [{"success": True, "thrust_impulse": 100.0, "steps": 100}, {"success": True, "thrust_impulse": 50.0,
                                                                       "steps": 50},
            {"success": False, "thrust_impulse": 10.0, "steps": 1500}]
    var = [{"success": True, "thrust_impulse": 60.0, "steps": 150}, {"success": False, "thrust_impulse": 1.0,
                                                                     "steps": 1500},
           {"success": True, "thrust_impulse": 5.0, "steps": 200}]
    c = script.compare(base, var)
    assert c == {"episodes": 3, "base_reached": 2, "reached": 2, "both": 1, "mean_ratio": pytest.approx(0.6),
                 "median_ratio": pytest.approx(0.6), "steps_ratio": pytest.approx(1.5)}
    assert "| s | frozen | 2 of 3 (2) | 1 | 0.600 | 0.600 | 1.50 | 0.25 |" in \
        script.markdown({"s": {"records": {"shipped": base}, "frozen": {**c, "riding": 0.25}}})


def test_an_unknown_predictor_is_refused(script):
    class P:
        deadline_s, name = 750.0, "p"
    with pytest.raises(ValueError, match="predictor must be one of"):
        script.RideController(P(), "psychic")
    assert script.RideController(P(), "local").name == "p+ride_local"


def test_bad_arguments_are_one_line_errors(script, capsys):
    assert script.main(["--cells-count", "0", "--case", "no_such/case"]) == 2
    assert capsys.readouterr().err.startswith("ride_bound: unknown case")
    assert script.main(["--cells-count", "0"]) == 2
    assert capsys.readouterr().err.strip() == "ride_bound: nothing to fly (--cells-count 0 and no --case)"
    with pytest.raises(SystemExit):
        script.main(["--horizon", "0"])
    assert "--horizon and --cruise must be > 0" in capsys.readouterr().err


def test_a_render_pairs_each_controller_with_the_reference_episodes(script, tmp_path, capsys):
    recs = {"shipped": [{"seed": 1, "success": True, "thrust_impulse": 90.0},
                        {"seed": 2, "success": True, "thrust_impulse": 100.0}],
            "local": [{"seed": 1, "success": True, "thrust_impulse": 60.0},
                      {"seed": 2, "success": False, "thrust_impulse": 10.0}]}
    row = {"episodes": 2, "base_reached": 2, "reached": 1, "both": 1, "mean_ratio": 0.667, "median_ratio": 0.667,
           "steps_ratio": 1.2, "riding": 0.3}
    (tmp_path / "r.json").write_text(__import__("json").dumps({"c/random": {"records": recs, "local": row}}))
    ref = {"records": [{"case": "c/random", "controller": "astar_los", "seed": s, "success": True,
                        "thrust_impulse": 100.0} for s in (1, 2)]}
    (tmp_path / "ref.json").write_text(__import__("json").dumps(ref))
    assert script.main(["--render", str(tmp_path / "r.json"), "--reference-records", str(tmp_path / "ref.json")]) == 0
    out = capsys.readouterr().out
    assert "| c/random | local | 1 of 2 (2) | 1 | 0.667 | 0.667 | 1.20 | 0.30 | 0.600 (0.950), 1 (0) of 1 |" in out
    assert script.main(["--render", str(tmp_path / "missing.json")]) == 2
    assert capsys.readouterr().err.startswith("ride_bound: cannot render")


def test_the_weave_swings_a_differential_thrust_and_a_ride_cuts_everything(script):
    class P:
        deadline_s, name = 750.0, "p"

        def act(self, obs, deterministic=True, deadline_s=None):
            return np.full((2, 2), 0.5, dtype=np.float32)

    class Core:
        n = 2

        def time(self):
            return np.array([6.0, 18.0])                    # a quarter and three quarters of a 24 s swing

    ctrl = script.RideController(P(), "persist", weave=(0.15, 24.0))
    ctrl.reset(Core(), np.arange(2))
    ctrl._decide = lambda deadline: np.array([False, False])
    assert ctrl.act({}) == pytest.approx(np.array([[0.65, 0.35], [0.35, 0.65]]))
    ctrl._decide = lambda deadline: np.array([False, True])
    ctrl.calls = 0
    assert ctrl.act({}) == pytest.approx(np.array([[0.65, 0.35], [0.0, 0.0]]))
    assert ctrl.ride_steps.tolist() == [0, 1] and ctrl.name == "p+ride_persist+weave0.15"


def test_the_heading_weave_turns_the_goal_offset_the_policy_sees(script):
    seen = []

    class P:
        deadline_s, name = 750.0, "p"

        def act(self, obs, deterministic=True, deadline_s=None):
            seen.append(np.array(obs["state"]))
            return np.zeros((2, 2), dtype=np.float32)

    class Core:
        n = 2

        def time(self):
            return np.array([0.0, 15.0])                    # cos = 1 and 0 over a 60 s period

    ctrl = script.RideController(P(), "persist", heading_weave=(30.0, 60.0))
    ctrl.reset(Core(), np.arange(2))
    ctrl._decide = lambda deadline: np.array([False, False])
    state = np.zeros((2, 11), dtype=np.float32)
    state[:, 0] = 1.0                                       # the goal dead ahead
    ctrl.act({"state": state})
    turned = seen[-1]
    assert turned[0, :2] == pytest.approx([np.cos(np.radians(30)), np.sin(np.radians(30))], abs=1e-6)
    assert turned[1, :2] == pytest.approx([1.0, 0.0], abs=1e-6) and state[0, 1] == 0.0    # the caller's is kept


def test_the_memory_predictor_keeps_its_own_track_for_as_long_as_asked(script):
    from types import SimpleNamespace

    class P:
        deadline_s, name = 750.0, "p"

        def act(self, obs, deterministic=True, deadline_s=None):
            return np.zeros((1, 2), dtype=np.float32)

    core = SimpleNamespace(n=1, cfg=SimpleNamespace(dt=0.5), state=SimpleNamespace(x=np.zeros(1), y=np.zeros(1)),
                           flow_measured=np.zeros((1, 2)), steps=np.zeros(1, dtype=int), time=lambda: np.zeros(1))
    ctrl = script.RideController(P(), "memory", memory=2.0)           # 4 steps of 0.5 s
    ctrl.reset(core, np.arange(1))
    ctrl._decide = lambda deadline: np.array([False])
    for k in range(7):
        core.state.x = np.array([float(k)])
        ctrl.act({})
    assert len(ctrl.track) == 5 and [t[0][0, 0] for t in ctrl.track] == [2.0, 3.0, 4.0, 5.0, 6.0]
    # a linear current along x: the fit over the remembered track recovers it
    core.steps = np.array([6])
    core.state.x = np.array([6.0])
    ctrl.track = [(np.array([[x, 0.5 * (x % 2)]]), np.array([[0.1 + 0.01 * x, 0.0]])) for x in range(2, 7)]
    field = ctrl._velocity(np.zeros(1))
    assert field(np.array([[8.0, 0.0]])) == pytest.approx(np.array([[0.18, 0.0]]), abs=1e-9)


def test_the_turn_gradient_completes_a_solid_body_rotation_from_a_straight_window(script):
    w = 0.01
    X = np.stack([np.linspace(10.0, 40.0, 55), np.full(55, 5.0)], axis=1)
    for angle in (0.0, 0.7):                                   # the same field and track, rotated
        c_, s_ = np.cos(angle), np.sin(angle)
        R = np.array([[c_, -s_], [s_, c_]])
        P = X @ R.T
        C = np.stack([-w * P[:, 1], w * P[:, 0]], axis=1) + [0.2, -0.1]
        c_last, G = script.turn_gradient(P, C)
        assert G == pytest.approx(np.array([[0.0, -w], [w, 0.0]]), abs=1e-12)
        assert c_last == pytest.approx(C[-1], abs=1e-12)
    # a pure shear along the track is what the assumption gets wrong: it reads as a turn
    C = np.stack([np.zeros(55), 0.01 * X[:, 0]], axis=1)     # dv/dx = 0.01, du/dy = 0
    _, G = script.turn_gradient(X, C)
    assert G[0, 1] == pytest.approx(-0.01)                    # assumed, not measured
