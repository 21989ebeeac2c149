"""MissionStepper: the per-step protocol of the thrusters node (pure, batched)."""
from __future__ import annotations

import numpy as np
import pytest

from khalasi_thrusters import (COLLIDED, LEFT_DOMAIN, REACHED, RUNNING, TIMED_OUT, VesselParams, VesselState,
                               sanitize_thrust, step, step_energy)
from khalasi_thrusters.mission import MissionConfig, MissionStepper

P = VesselParams()


def run(stepper, thrusts, flows):
    """observe -> step until done; returns statuses after each observe."""
    out = []
    for (tl, tr), (u, v) in zip(thrusts, flows):
        out.append(int(stepper.observe(u, v)[0]))
        if out[-1] != RUNNING:
            break
        stepper.step(tl, tr)
    return out


def test_stepper_composes_the_cores_exactly():
    rng = np.random.default_rng(3)
    cfg = MissionConfig(max_steps=50)
    m = MissionStepper(cfg)
    m.reset((50.0, 40.0), (290.0, 50.0), yaw=0.4)
    ref = VesselState.at(50.0, 40.0, 0.4)
    imp_sum = el_sum = 0.0
    for _ in range(30):
        u, v = rng.normal(0, 0.3, 2)
        tl, tr = rng.uniform(-5, 10, 2)
        assert m.observe(u, v)[0] == RUNNING
        m.step(tl, tr)
        (tl_s, tr_s), _ = sanitize_thrust(np.array([tl, tr]), P)
        ref = step(ref, tl_s, tr_s, u, v, cfg.dt, P)
        imp, el = step_energy(tl_s, tr_s, cfg.dt, P)
        imp_sum += float(imp)
        el_sum += float(el)
        for name in ("x", "y", "yaw", "surge", "yaw_rate"):
            assert getattr(m.state, name)[0] == getattr(ref, name)[0]
        assert m.step_thrust_impulse[0] == imp and m.step_electrical[0] == el
    assert m.thrust_impulse[0] == pytest.approx(imp_sum, rel=1e-15)
    assert m.electrical[0] == pytest.approx(el_sum, rel=1e-15)
    assert m.steps[0] == 30 and m.bad_commands[0] == 0


def test_zero_thrust_drifts_with_the_observed_flow():
    m = MissionStepper(MissionConfig())
    m.reset((100.0, 50.0), (290.0, 50.0))
    for _ in range(4):
        m.observe(0.5, -0.25)
        m.step(0.0, 0.0)
    assert m.state.x[0] == 100.0 + 4 * 0.25 and m.state.y[0] == 50.0 - 4 * 0.125
    assert m.thrust_impulse[0] == 0.0 and m.electrical[0] == 0.0


def test_nan_and_out_of_range_commands_are_sanitised_and_counted():
    a = MissionStepper()
    b = MissionStepper()
    for s in (a, b):
        s.reset((100.0, 50.0), (290.0, 50.0))
        s.observe(0.1, 0.0)
    a.step(np.nan, 5.0)
    b.step(0.0, 5.0)
    assert a.state.x[0] == b.state.x[0] and a.state.yaw[0] == b.state.yaw[0]
    assert a.bad_commands[0] == 1 and b.bad_commands[0] == 0
    a.observe(0.1, 0.0)
    a.step(100.0, -100.0)                       # both out of range: one bad command
    assert a.bad_commands[0] == 2
    assert tuple(a.last_thrust[0]) == (P.max_thrust, -0.5 * P.max_thrust)
    a.observe(0.1, 0.0)
    a.step(np.inf, 1.0)
    assert a.bad_commands[0] == 3 and a.last_thrust[0, 0] == 0.0


def test_reached_when_within_radius_after_a_step():
    m = MissionStepper(MissionConfig(goal_radius=5.0))
    m.reset((270.0, 50.0), (290.0, 50.0), yaw=0.0)
    dists = []
    status = RUNNING
    while status == RUNNING:
        dists.append(float(m.distance_to_goal[0]))
        status = m.observe(0.0, 0.0)[0]
        if status == RUNNING:
            m.step(P.max_thrust, P.max_thrust)
    assert status == REACHED
    assert dists[-1] < 5.0 and all(d >= 5.0 for d in dists[:-1])
    steps = int(m.steps[0])
    m.step(P.max_thrust, P.max_thrust)         # finished slots are frozen
    assert m.steps[0] == steps and m.distance_to_goal[0] == dists[-1]


def test_start_inside_the_goal_radius_is_reached_at_step_zero():
    m = MissionStepper()
    m.reset((288.0, 50.0), (290.0, 50.0))
    assert m.observe(0.0, 0.0)[0] == REACHED and m.steps[0] == 0


def test_left_domain_takes_precedence_over_no_water():
    m = MissionStepper(MissionConfig(bounds=(0.0, 300.0, 0.0, 100.0)))
    m.reset((299.0, 50.0), (10.0, 50.0), yaw=0.0)
    status = RUNNING
    while status == RUNNING:
        outside = m.state.x[0] > 300.0            # the flow node reports no water out there
        status = m.observe(np.nan if outside else 0.5, np.nan if outside else 0.0)[0]
        if status == RUNNING:
            m.step(P.max_thrust, P.max_thrust)
    assert status == LEFT_DOMAIN and m.state.x[0] > 300.0


def test_collided_when_the_true_flow_is_nan():
    m = MissionStepper()
    m.reset((100.0, 50.0), (290.0, 50.0))
    assert run(m, [(1.0, 1.0)] * 5, [(0.1, 0.0), (0.1, 0.0), (np.nan, np.nan), (0.1, 0.0), (0.1, 0.0)]) == [
        RUNNING, RUNNING, COLLIDED]
    assert m.steps[0] == 2


def test_timed_out_after_max_steps():
    m = MissionStepper(MissionConfig(max_steps=3))
    m.reset((100.0, 50.0), (290.0, 50.0))
    assert run(m, [(0.0, 0.0)] * 10, [(0.0, 0.0)] * 10) == [RUNNING, RUNNING, RUNNING, TIMED_OUT]
    assert m.steps[0] == 3 and m.status_name() == "timed_out"


def test_step_needs_an_observation_first():
    m = MissionStepper()
    m.reset((100.0, 50.0), (290.0, 50.0))
    with pytest.raises(RuntimeError):
        m.step(1.0, 1.0)
    m.observe(0.0, 0.0)
    m.step(1.0, 1.0)
    with pytest.raises(RuntimeError):
        m.step(1.0, 1.0)


def test_batched_slots_are_independent_and_match_single_runs():
    cfg = MissionConfig(max_steps=40)
    starts = np.array([[270.0, 50.0], [100.0, 50.0], [299.0, 50.0]])
    rng = np.random.default_rng(1)
    thr = rng.uniform(-5, 10, (40, 3, 2))
    flw = rng.normal(0, 0.2, (40, 3, 2))
    flw[10, 1] = np.nan                        # slot 1 collides at step 10
    batch = MissionStepper(cfg, n=3)
    batch.reset(starts, (290.0, 50.0))
    singles = [MissionStepper(cfg) for _ in range(3)]
    for i, s in enumerate(singles):
        s.reset(starts[i], (290.0, 50.0))
    for k in range(40):
        batch.observe(flw[k, :, 0], flw[k, :, 1])
        batch.step(thr[k, :, 0], thr[k, :, 1])
        for i, s in enumerate(singles):
            s.observe(flw[k, i, 0], flw[k, i, 1])
            s.step(thr[k, i, 0], thr[k, i, 1])
    for i, s in enumerate(singles):
        assert batch.summary(i) == s.summary(0)
    assert batch.status_name(1) == "collided" and batch.steps[1] == 10


def test_reset_of_one_slot_leaves_the_others():
    m = MissionStepper(n=2)
    m.reset([[100.0, 50.0], [150.0, 50.0]], (290.0, 50.0))
    m.observe([0.1, 0.2], [0.0, 0.0])
    m.step([5.0, 5.0], [5.0, 5.0])
    before = m.summary(1)
    m.reset((10.0, 10.0), (20.0, 20.0), idx=[0])
    assert m.summary(1) == before and m.steps[0] == 0 and m.thrust_impulse[0] == 0.0


@pytest.mark.parametrize("bad", [dict(dt=0.0), dict(max_steps=0), dict(goal_radius=-1.0),
                                 dict(bounds=(0.0, -1.0, 0.0, 1.0))])
def test_config_rejects_nonsense(bad):
    with pytest.raises(ValueError):
        MissionConfig(**bad)
