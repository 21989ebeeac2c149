"""khalasi_policy.sync.CommandSync: the policy node's stamp decisions, without ROS (time is passed in)."""
from __future__ import annotations

from types import SimpleNamespace

import pytest

from khalasi_policy.pilot import InputError
from khalasi_policy.sync import PENDING_LIMIT, CommandSync

S = 1_000_000_000
DT = S // 2


def _odom(k):
    return SimpleNamespace(stamp_ns=k * DT, x=float(k), y=0.0, yaw=0.0, surge=0.0, yaw_rate=0.0)


def _grid(k):
    return SimpleNamespace(stamp_ns=k * DT)


class Harness:
    def __init__(self, decide=None, max_age=1.0, input_timeout=1.0, measurement_wait=0.2):
        self.sent, self.warnings, self.calls, self.restarts = [], [], [], []

        def default_decide(stamp, od, grid, goal, flow):
            self.calls.append((stamp, goal, flow))
            return (od.x, -od.x)

        self.sync = CommandSync(decide or default_decide, lambda s, l, r: self.sent.append((s, l, r)),
                                lambda kind, text: self.warnings.append((kind, text)), int(max_age * S),
                                input_timeout, measurement_wait, on_restart=self.restarts.append)

    def step(self, k, now=0.0, flow=(0.1, 0.2), order=("odom", "grid", "flow")):
        for what in order:
            if what == "odom":
                self.sync.odometry(_odom(k), now)
            elif what == "grid":
                self.sync.grid(_grid(k), now)
            elif flow is not None:
                self.sync.measured_flow(k * DT, flow)


@pytest.mark.parametrize("order", [("odom", "grid", "flow"), ("flow", "grid", "odom"), ("grid", "flow", "odom")])
def test_complete_inputs_in_any_order_are_answered_once_with_the_controllers_thrust(order):
    h = Harness()
    h.sync.set_goal((10.0, 0.0))
    h.step(1, order=order)
    assert h.sent == [(DT, 1.0, -1.0)]
    assert h.calls == [(DT, (10.0, 0.0), (0.1, 0.2))]
    h.step(1)                                   # a repeat of an answered stamp is ignored
    h.sync.tick(0.5)
    assert h.sent == [(DT, 1.0, -1.0)]
    assert h.sync.counts["policy"] == 1


def test_inputs_wait_for_the_goal_and_are_answered_when_it_comes():
    h = Harness()
    h.step(1)
    h.step(2)
    assert h.sent == []
    h.sync.set_goal((5.0, 5.0))
    assert [s for s, _, _ in h.sent] == [DT, 2 * DT]


def test_a_missing_measurement_counts_as_dropped_after_measurement_wait():
    h = Harness(measurement_wait=0.2)
    h.sync.set_goal((1.0, 1.0))
    h.step(1, now=10.0, flow=None)
    h.sync.tick(10.1)
    assert h.sent == []
    h.sync.tick(10.25)
    assert h.sent == [(DT, 1.0, -1.0)] and h.calls[0][2] is None
    assert h.sync.counts["flow_dropped"] == 1
    assert [k for k, _ in h.warnings] == ["flow_dropped"]


def test_the_sensors_no_sample_is_acted_on_at_once_without_waiting_or_warning():
    h = Harness(measurement_wait=0.2)
    h.sync.set_goal((1.0, 1.0))
    h.step(1, now=10.0, flow=None, order=("odom", "grid"))
    h.sync.no_sample(1 * DT)                  # no tick needed: the sensor said so
    assert h.sent == [(DT, 1.0, -1.0)] and h.calls[0][2] is None
    assert h.sync.counts["no_sample"] == 1 and h.sync.counts["flow_dropped"] == 0 and h.warnings == []
    h.sync.measured_flow(2 * DT, (0.3, 0.4))  # a sample that came wins over a later contradicting "none"
    h.sync.no_sample(2 * DT)
    h.step(2, now=10.5, flow=None, order=("odom", "grid"))
    assert h.calls[-1] == (2 * DT, (1.0, 1.0), (0.3, 0.4))


def test_a_failing_controller_flies_zero_but_raises_under_strict():
    def broken(stamp, od, grid, goal, flow):
        raise RuntimeError("bug")

    h = Harness(decide=broken)
    h.sync.set_goal((1.0, 1.0))
    h.step(1)
    assert h.sent == [(DT, 0.0, 0.0)] and h.sync.counts["zero_policy_error"] == 1
    h.sync.strict = True
    with pytest.raises(RuntimeError, match="bug"):
        h.step(2)


def test_incomplete_inputs_get_zero_thrust_after_input_timeout_naming_what_is_missing():
    h = Harness(input_timeout=1.0)
    h.sync.set_goal((1.0, 1.0))
    h.sync.odometry(_odom(3), 5.0)
    h.sync.tick(5.9)
    assert h.sent == []
    h.sync.tick(6.0)
    assert h.sent == [(3 * DT, 0.0, 0.0)]
    assert h.sync.counts["zero_missing_input"] == 1
    kind, text = h.warnings[-1]
    assert kind == "missing_input" and "no reconstruction, no measured flow after 1.0 s" in text


def test_malformed_inputs_goal_mismatch_and_controller_failure_give_zero_thrust():
    def decide(stamp, od, grid, goal, flow):
        if stamp == 2 * DT:
            raise InputError("grid is 8 x 8, policy needs 16 x 16")
        if stamp == 3 * DT:
            raise RuntimeError("boom")
        return (1.0, 1.0)

    h = Harness(decide=decide, max_age=100.0)
    h.sync.set_goal((1.0, 1.0))
    h.sync.odometry(_odom(1), 0.0)
    h.sync.bad_input(DT, "measured flow", ValueError("flow: NaN not allowed"))
    h.step(2)
    h.step(3)
    assert h.sent == [(DT, 0.0, 0.0), (2 * DT, 0.0, 0.0), (3 * DT, 0.0, 0.0)]
    assert {k: h.sync.counts[k] for k in ("bad_measured flow", "zero_bad_input", "zero_mismatch",
                                          "zero_policy_error")} == {"bad_measured flow": 1, "zero_bad_input": 1,
                                                                    "zero_mismatch": 1, "zero_policy_error": 1}
    h.sync.bad_goal(ValueError("goal: non-finite value nan"))
    h.step(4)
    assert h.sent[-1] == (4 * DT, 0.0, 0.0) and "malformed goal" in h.warnings[-1][1]
    h.sync.set_goal((2.0, 2.0))
    h.step(5)
    assert h.sent[-1] == (5 * DT, 1.0, 1.0)


def test_a_malformed_odometry_stamp_is_answered_with_zero_and_an_unreadable_one_is_only_counted():
    h = Harness()
    h.sync.set_goal((1.0, 1.0))
    h.sync.bad_odometry(None, ValueError("broken header"), 0.0)
    assert h.sent == [] and h.sync.counts["bad_odometry"] == 1
    h.sync.bad_odometry(DT, ValueError("orientation must be unit"), 0.0)
    assert h.sent == [(DT, 0.0, 0.0)]


def test_stamps_older_than_max_age_or_than_an_answered_one_are_superseded():
    h = Harness(max_age=1.0)
    h.sync.set_goal((1.0, 1.0))
    h.sync.odometry(_odom(1), 0.0)               # incomplete ...
    h.step(4)                                    # ... and now 1.5 s behind the newest: dropped unanswered
    assert h.sent == [(4 * DT, 4.0, -4.0)]
    assert h.sync.counts["dropped_old"] == 1 and DT not in h.sync.odom_arrival
    h.sync.odometry(_odom(5), 0.0)
    h.step(6)                                    # 6 is answered before 5 ...
    h.step(5, order=("grid", "flow"))            # ... so 5's late inputs are superseded
    h.sync.tick(0.5)
    assert h.sent == [(4 * DT, 4.0, -4.0), (6 * DT, 6.0, -6.0)]


def test_odometry_going_back_in_time_starts_over_but_keeps_the_goal():
    h = Harness()
    h.sync.set_goal((1.0, 1.0))
    h.step(5)
    h.sync.grid(_grid(6), 0.0)                   # buffered for a stamp that will never come
    h.step(0)
    assert h.restarts == [0] and h.sync.counts["restarts"] == 1
    assert h.sent == [(5 * DT, 5.0, -5.0), (0, 0.0, -0.0)]
    assert 6 * DT not in h.sync.grids


def test_one_zero_command_when_odometry_stops_after_a_nonzero_command():
    h = Harness(input_timeout=1.0)
    h.sync.set_goal((1.0, 1.0))
    h.step(2, now=0.0)
    h.sync.tick(0.9)
    assert len(h.sent) == 1
    h.sync.tick(1.0)
    h.sync.tick(5.0)
    assert h.sent == [(2 * DT, 2.0, -2.0), (2 * DT, 0.0, 0.0)]
    assert h.sync.counts["zero_stopped"] == 1
    h.step(3, now=6.0)                           # odometry resumes: the stop guard re-arms
    h.sync.tick(7.0)
    assert h.sent[-1] == (3 * DT, 0.0, 0.0) and h.sync.counts["zero_stopped"] == 2


def test_buffers_are_bounded():
    h = Harness(max_age=1e9)
    for k in range(PENDING_LIMIT + 50):
        h.sync.grid(_grid(k), 0.0)
    assert len(h.sync.grids) == PENDING_LIMIT and min(h.sync.grids) == 50 * DT
