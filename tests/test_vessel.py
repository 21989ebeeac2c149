"""Vessel dynamics, action map, energy and episode rule (khalasi_thrusters core)."""
import numpy as np
import pytest

from khalasi_thrusters import (COLLIDED, LEFT_DOMAIN, REACHED, RUNNING, TIMED_OUT, EnergyMeter, VesselParams,
                               VesselState, action_to_thrust, classify, sanitize_thrust, step, step_energy,
                               thrust_for_peak_speed, thrust_to_duty)

P = VesselParams()


def run(state, tl, tr, flow=(0.0, 0.0), n=1, dt=0.5, params=P):
    for _ in range(n):
        state = step(state, tl, tr, flow[0], flow[1], dt, params)
    return state


def test_zero_thrust_drifts_exactly_with_the_flow():
    s = VesselState.at(10.0, 20.0, 0.7)
    out = run(s, 0.0, 0.0, flow=(0.3, -0.2), n=10)
    assert out.x[0] == pytest.approx(10.0 + 10 * 0.5 * 0.3, abs=1e-12)
    assert out.y[0] == pytest.approx(20.0 - 10 * 0.5 * 0.2, abs=1e-12)
    assert out.yaw[0] == pytest.approx(0.7) and out.surge[0] == 0.0


def test_full_thrust_reaches_documented_steady_speed_and_goes_straight():
    s = run(VesselState.at(0.0, 0.0, 0.0), P.max_thrust, P.max_thrust, n=60)
    assert P.max_speed == pytest.approx(1.2)
    assert s.surge[0] == pytest.approx(P.max_speed, rel=1e-6)
    assert s.y[0] == pytest.approx(0.0, abs=1e-12) and s.yaw[0] == pytest.approx(0.0, abs=1e-12)
    # distance = exact integral of the first-order surge response
    tau = P.mass / P.surge_damping
    T = 60 * 0.5
    assert s.x[0] == pytest.approx(P.max_speed * (T - tau * (1 - np.exp(-T / tau))), rel=1e-9)


def test_equal_and_opposite_thrust_turns_in_place_at_documented_rate():
    s = run(VesselState.at(5.0, 5.0, 0.0), -P.max_thrust / 2, P.max_thrust / 2, n=40)
    assert P.turn_rate_in_place == pytest.approx(0.5)
    assert s.yaw_rate[0] == pytest.approx(P.turn_rate_in_place, rel=1e-6)
    assert s.x[0] == pytest.approx(5.0) and s.y[0] == pytest.approx(5.0)
    s1 = step(s, -P.max_thrust / 2, P.max_thrust / 2, 0.0, 0.0, 0.5)
    dyaw = (s1.yaw[0] - s.yaw[0] + np.pi) % (2 * np.pi) - np.pi
    assert dyaw == pytest.approx(0.25, rel=1e-5)   # counter-clockwise: more right thrust turns left


def test_kinematic_limit_responds_immediately():
    k = VesselParams(kinematic=True)
    s = step(VesselState.at(0.0, 0.0, 0.0), 5.0, 5.0, 0.0, 0.0, 0.5, k)
    assert s.surge[0] == pytest.approx(10.0 / k.surge_damping)
    assert s.x[0] == pytest.approx(0.5 * 10.0 / k.surge_damping)


def test_action_maps():
    a = np.array([[0.0, 1.0], [-1.0, 0.5], [np.nan, 2.0]])
    t = action_to_thrust(a, P)
    np.testing.assert_allclose(t, [[0.0, 10.0], [-5.0, 5.0], [0.0, 10.0]])
    paper = VesselParams(action_map="paper_affine")
    np.testing.assert_allclose(action_to_thrust([[0.0, -1.0]], paper), [[2.5, -5.0]])
    np.testing.assert_allclose(thrust_to_duty(np.array([10.0, -5.0, 2.5])), [1.0, -1.0, 0.25])
    with pytest.raises(ValueError):
        VesselParams(action_map="bogus")


def test_sanitize_thrust_zeroes_nan_and_clips_and_counts():
    f, n = sanitize_thrust(np.array([np.nan, 20.0, -20.0, 3.0]))
    np.testing.assert_allclose(f, [0.0, 10.0, -5.0, 3.0])
    assert n == 3


def test_energy_hand_computed():
    imp, el = step_energy(10.0, -5.0, 0.5)
    assert imp == pytest.approx(0.5 * 15.0)
    assert el == pytest.approx(12.0 ** 2 / 2.4 * 0.5 * (1.0 + 1.0))
    m = EnergyMeter(2)
    m.add(np.array([10.0, 0.0]), np.array([10.0, 2.5]), 0.5)
    m.add(np.array([10.0, 0.0]), np.array([10.0, 2.5]), 0.5)
    np.testing.assert_allclose(m.thrust_impulse, [20.0, 2.5])
    np.testing.assert_allclose(m.electrical, [4 * 30.0, 2 * 60.0 * 0.5 * 0.0625])


def test_thrust_for_peak_speed():
    assert thrust_for_peak_speed(0.8) == pytest.approx(P.max_thrust)


def test_classify_precedence():
    b = (0.0, 100.0, 0.0, 100.0)
    st = classify(np.array([50.0, 150.0, 20.0, 30.0, 99.0]), np.array([50.0, 50, 20, 30, 99]), 52.0, 50.0, 5.0, b,
                  np.array([0.1, 0.1, np.nan, 0.1, 0.1]), np.zeros(5), np.array([10, 10, 10, 1500, 3]), 1500)
    assert list(st) == [REACHED, LEFT_DOMAIN, COLLIDED, TIMED_OUT, RUNNING]
