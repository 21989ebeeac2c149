"""Training wakes behind random islands (``wake:SEED``) and the lattice's ``islands`` layout under them."""
import numpy as np
import pytest

from khalasi_flow_sim import FlowError, make_flow
from khalasi_flow_sim import wake_family
from khalasi_flow_sim.lbm import CylinderFlow, CylinderFlowConfig, LatticeBoltzmann
from khalasi_flow_sim.wake_family import DIAMETER, GAP, INFLOW, VALIDATION_SEED0, draw_config


def test_the_named_wakes_keep_their_cache_keys():
    # the keys of the shipped wakes before the islands layout existed: their caches stay valid
    assert CylinderFlowConfig(layout="single").key() == "0603170ccccf3982"
    assert CylinderFlowConfig(layout="double").key() == "d98ad25fcc558015"
    assert CylinderFlowConfig(layout="oscillating").key() == "8f6bc93423228f57"


def test_a_wake_is_decided_by_its_seed_and_stays_away_from_the_named_wakes():
    seeds = list(range(40)) + [VALIDATION_SEED0 + i for i in range(10)]
    cfgs = [draw_config(s) for s in seeds]
    assert draw_config(7) == draw_config(7) and len({c.key() for c in cfgs}) == len(cfgs)
    speeds, counts = [], set()
    for c in cfgs:
        assert c.layout == "islands" and c.tau >= 0.5 + 1 / 60 - 1e-12        # the lattice holds it
        assert INFLOW[0] - 1e-3 <= c.inflow_speed <= INFLOW[1] + 1e-3
        assert c.diameter == max(d for _, _, d in c.islands)
        for i, (x, y, d) in enumerate(c.islands):
            assert DIAMETER[0] - 0.01 <= d <= DIAMETER[1] + 0.01 and 0 < x < c.width / 2 + 1 and 0 < y < c.height
            assert not (abs(d - 10) < 1 and min(np.hypot(x - 60, y - c.height * f) for f in (0.5, 1 / 3, 2 / 3)) < 3)
            for x2, y2, d2 in c.islands[i + 1:]:
                assert np.hypot(x - x2, y - y2) >= 0.5 * (d + d2) + GAP - 0.02
        speeds.append(c.inflow_speed)
        counts.add(len(c.islands))
    assert min(speeds) < 0.15 and max(speeds) > 0.4 and counts == {1, 2, 3}   # weak and strong, few and many


@pytest.mark.parametrize("kwargs,match", [({"layout": "islands"}, "needs islands"),
                                          ({"layout": "single", "islands": ((50.0, 50.0, 10.0),)}, "needs islands"),
                                          ({"layout": "islands", "islands": ((350.0, 50.0, 10.0),)}, "inside"),
                                          ({"layout": "islands", "islands": ((50.0, 50.0),)}, "inside")])
def test_an_islands_config_refuses_what_it_cannot_build(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CylinderFlowConfig(**kwargs)


def test_islands_of_different_sizes_are_solid_and_charted_each_with_its_own_radius():
    cfg = CylinderFlowConfig(layout="islands", width=60.0, height=20.0, nx=60, ny=20, diameter=6.0,
                             islands=((15.0, 6.0, 6.0), (30.0, 14.0, 3.0)), reynolds=40.0,
                             record_control_steps=20, spinup_flowthroughs=1.0)
    lbm = LatticeBoltzmann(cfg)
    for (cx, cy, d) in cfg.islands:
        inside = np.hypot(lbm.xc - cx, lbm.yc - cy) <= d / 2
        assert lbm.solid[inside].all()
        ring = (np.hypot(lbm.xc - cx, lbm.yc - cy) > d / 2 + 1) & (np.hypot(lbm.xc - cx, lbm.yc - cy) < d / 2 + 2)
        assert not lbm.solid[ring].any()
    flow = CylinderFlow(cfg, progress=False, use_cache=False)
    assert not flow.water(15.0, 8.5) and flow.water(30.0, 18.5) and not flow.water(30.0, 15.0)
    xs, ys = np.meshgrid(np.linspace(1, 59, 40), np.linspace(1, 19, 15))
    u, v = flow.velocity(xs, ys, 5.0)
    wet = flow.water(xs, ys)
    assert np.isfinite(u[wet]).all() and np.isfinite(v[wet]).all()       # charted water always has a flow
    assert np.nanmean(u) > 0.2                                           # the inflow runs east past them


@pytest.mark.parametrize("spec", ["wake:", "wake:x", "wake:-1", "wake:1:2"])
def test_bad_wake_specs_get_one_line_errors(spec):
    with pytest.raises(FlowError, match="wake:SEED"):
        make_flow(spec)


def test_make_flow_builds_the_drawn_wake(monkeypatch):
    built = []

    class Fake:
        def __init__(self, cfg, progress=True):
            built.append(cfg)
            self.params = {}

    monkeypatch.setattr(wake_family, "CylinderFlow", Fake)
    flow = make_flow("wake:11", progress=False)
    assert built == [draw_config(11)] and flow.wake_seed == 11 and flow.params["wake_seed"] == 11
    with pytest.raises(FlowError, match="no parameters"):
        make_flow("wake:11", reynolds=50)


def test_wake_slots_draw_training_wakes_and_held_out_wakes_are_not_training_wakes(monkeypatch):
    from khalasi_policy import train

    real = train.make_flow

    class Wake:
        def __init__(self, name):
            self.name = name

    monkeypatch.setattr(train, "make_flow", lambda n: Wake(n) if n.startswith("wake:") else real(n))
    cfg = {"flows": ["double_gyre"], "family": {"train_seeds": [0, 3], "slots": 4, "calm_slots": 1,
                                                "wake_slots": 2, "wake_seeds": [5, 8], "eval_wakes": 2}}
    names, flows, layouts, pools, evals = train.training_worlds(cfg, 6)
    assert len(flows) == 1 + 3 + 3 + 3 and layouts[1:] == ["random"] * 9
    assert pools[:2] == [[0], [0]] and pools[2] == [1, 2, 3] and pools[3] == [4, 5, 6]
    assert pools[4] == pools[5] == [7, 8, 9] and [flows[i].name for i in pools[4]] == ["wake:5", "wake:6", "wake:7"]
    assert [w.name for w in evals["wake"]] == [f"wake:{VALIDATION_SEED0}", f"wake:{VALIDATION_SEED0 + 1}"]
    with pytest.raises(ValueError, match="wake_slots"):
        train.training_worlds({**cfg, "family": {**cfg["family"], "wake_slots": 4}}, 6)
    with pytest.raises(ValueError, match="wake_seeds"):
        train.training_worlds({**cfg, "family": {**cfg["family"], "wake_seeds": [0, VALIDATION_SEED0 + 1]}}, 6)


def test_the_build_command_refuses_an_empty_range_in_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        wake_family.main(["5", "3"])
    assert e.value.code == 2 and "need 0 <= FIRST < END" in capsys.readouterr().err


def test_the_build_command_reports_each_wake(monkeypatch):
    class Fake:
        def __init__(self, cfg):
            self.cfg, self.peak_speed, self.from_cache = cfg, 0.42, True

    monkeypatch.setattr(wake_family, "make_wake_flow", lambda spec, progress: Fake(draw_config(int(spec[5:]))))
    line = wake_family._build(3)
    c = draw_config(3)
    assert line == (f"wake:3: {len(c.islands)} island(s), inflow {c.inflow_speed:.3f} m/s, Re {c.reynolds:.0f}, "
                    "peak 0.42 m/s (cached)")
