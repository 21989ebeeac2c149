"""scripts/drift_predictability.py: drift prediction from a measurement window, its predictors and its scores."""
import numpy as np
import pytest
from flows_for_tests import UniformFlow, VortexStreet
from khalasi_fixtures import load_script


@pytest.fixture(scope="module")
def script():
    return load_script("drift_predictability")


def test_a_drift_in_a_uniform_current_moves_with_it_and_stops_at_the_domain_edge(script):
    flow = UniformFlow(u=0.4, v=-0.1)
    field = lambda p, t: np.array([0.4, -0.1])
    ends = script.drift(field, (10.0, 50.0), 3.0, horizons=(30.0, 60.0), bounds=flow.bounds)
    assert ends == pytest.approx(np.array([[22.0, 47.0], [34.0, 44.0]]))
    # eastward at 1 m/s from x = 290 of a 300 m box: it stops at the last step inside, not beyond
    edge = script.drift(lambda p, t: np.array([1.0, 0.0]), (290.0, 50.0), 0.0, horizons=(30.0,), bounds=flow.bounds)
    assert 299.5 <= edge[0, 0] <= 300.0


def test_the_window_field_is_the_reconstruction_the_policy_sees(script):
    from khalasi_gpr.reconstructor import FlowReconstructor, GPRConfig

    flow = VortexStreet()
    track = script.sail(flow, (20.0, 40.0), (250.0, 60.0), 7.0, 27.5)
    assert track is not None
    ps, cs, t_end = track
    assert len(ps) == script.WINDOW and t_end == pytest.approx(7.0 + 27.0)
    cfg = GPRConfig(grid_size=8, extent=32.0)
    rec = FlowReconstructor(cfg)
    for (x, y), (u, v) in zip(ps, cs):
        rec.add(x, y, 0.0, u, v)
    mean, _ = rec.predict(*ps[-1])
    xs, ys = rec.grid_coordinates(*ps[-1])
    field = script.window_field(ps, cs, cfg.length_scale, cfg.signal_std, cfg.noise_std)
    for j in (0, 3, 7):
        for i in (0, 4, 7):
            assert field((xs[i], ys[j]), 0.0) == pytest.approx(mean[:, j, i], abs=1e-9)


def test_a_track_that_reaches_the_goal_or_the_coast_gives_no_window(script):
    flow = VortexStreet()
    assert script.sail(flow, (20.0, 50.0), (40.0, 50.0), 0.0, 27.5) is None     # arrives within 27.5 s
    assert script.sail(flow, (40.0, 50.0), (90.0, 50.0), 0.0, 27.5) is None     # meets the dry disc at x 55-65


def test_the_scores_reward_a_predictor_that_knows_the_drift(script):
    # two windows: a drift that makes good 30 m and one that loses 30 m; "persist" is the truth, "window" is wrong
    rows = []
    for sign in (1.0, -1.0):
        p0, goal = np.array([100.0, 50.0]), np.array([200.0, 50.0])
        truth = [(p0 + [sign * 0.125 * h, 0.0]).tolist() for h in script.HORIZONS]
        wrong = [(p0 - [sign * 0.125 * h, 0.0]).tolist() for h in script.HORIZONS]
        rows.append({"p0": p0.tolist(), "goal": goal.tolist(), "truth": truth, "persist": truth, "window": wrong,
                     "fit": truth, "local": truth, "frozen": truth})
    s = script.summarise(rows)["240"]
    assert s["n"] == 2 and s["decisive"] == 2 and s["true_gain"] == 0.5 and s["drift_m"] == pytest.approx(30.0)
    assert s["persist"] == {"error": 0.0, "decision": 1.0, "says": 1, "precision": 1.0}
    assert s["window"]["error"] == pytest.approx(2.0) and s["window"]["decision"] == 0.0
    assert s["window"]["says"] == 1 and s["window"]["precision"] == 0.0
    assert "| c | 240 | 2 | 30 | 0.50 | 0.00 / 1.00 / 1 (1.00) | 2.00 / 0.00 / 1 (0.00) | 0.00 / 1.00 / 1 (1.00) |" \
        in script.markdown({"c": {"240": s}})


class SolidRotation:
    """A uniform current plus a solid-body rotation: c = c0 + G p with G = [[0, -w], [w, 0]] (divergence-free)."""

    bounds = (0.0, 300.0, 0.0, 200.0)

    def __init__(self, c0=(0.2, 0.05), w=0.004):
        self.c0, self.w = np.asarray(c0), w

    def velocity(self, x, y, t):
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return self.c0[0] - self.w * (y - 100.0), self.c0[1] + self.w * (x - 150.0)


def test_a_weave_resolves_the_rotation_a_straight_track_cannot(script):
    flow = SolidRotation()
    for weave, resolved in (((0.0, 60.0), False), ((5.0, 60.0), True)):
        ps, cs, t_end = script.sail(flow, (40.0, 60.0), (260.0, 140.0), 0.0, 27.5, weave=weave)
        field = script.fit_field(ps, cs)
        p0 = ps[-1]
        probe = p0 + np.array([-8.0, 14.0])            # off the track
        want = np.asarray(flow.velocity(probe[0], probe[1], 0.0), dtype=float)
        assert field(p0, 0.0) == pytest.approx(cs[-1], abs=1e-6 if resolved else 2e-3)
        assert (np.allclose(field(probe, 0.0), want, atol=1e-6)) == resolved
    assert script.weave_path_factor(0.0, 60.0) == 1.0
    # a 5 m / 60 m sinusoid is about 6.5 % longer than its axis
    assert script.weave_path_factor(5.0, 60.0) == pytest.approx(1.065, abs=0.002)


def test_the_point_change_of_a_steady_flow_is_zero_and_of_a_moving_one_is_not(script):
    steady = script.point_change(UniformFlow(u=0.3), np.random.default_rng(0), points=20)
    assert steady["speed"] == pytest.approx(0.3) and all(steady[f"{h:g}"] == 0.0 for h in script.HORIZONS)
    moving = script.point_change(VortexStreet(), np.random.default_rng(0), points=20)
    assert moving["30"] > 0.0


def test_bad_arguments_are_one_line_errors(script, capsys):
    with pytest.raises(SystemExit):
        script.main(["--lead", "10"])
    err = capsys.readouterr().err
    assert "every --lead at least 27.5 s" in err and "Traceback" not in err
    with pytest.raises(SystemExit):
        script.main(["--weave", "5", "0"])
    assert "--weave needs an amplitude >= 0 and a wavelength > 0" in capsys.readouterr().err
    assert script.main(["--store", "/nonexistent/chunks.jsonl", "--case", "double_gyre/random"]) == 2
    assert capsys.readouterr().err.strip() == "drift_predictability: no chunk store at /nonexistent/chunks.jsonl"
    assert script.main(["--case", "no_such/case"]) == 2
    assert capsys.readouterr().err.startswith("drift_predictability: unknown case")
