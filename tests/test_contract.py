"""The interface contract: exact round trips, rejection of malformed messages, and
every contract message sent between two separate processes."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from khalasi_msgs_py import contract as c
from khalasi_msgs_py.testing import spawn_script, wait_for_publishers

HERE = Path(__file__).parent
_spec = importlib.util.spec_from_file_location("contract_samples", HERE / "contract_samples.py")
samples = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(samples)


# --------------------------------------------------------------------------- time

def test_half_second_steps_round_trip_exactly():
    for k in list(range(0, 4000)) + [2**31 - 1, 2**32 - 1]:
        t = k * 0.5
        msg = c.time_from_seconds(t)
        assert c.seconds_from_time(msg) == t
        assert c.ns_from_time(msg) == k * 500_000_000
        assert c.step_time(k, 0.5) == msg


def test_time_nanosecond_rounding_carries_into_seconds():
    msg = c.time_from_seconds(np.nextafter(3.0, 0.0))
    assert (msg.sec, msg.nanosec) == (3, 0)
    assert c.time_from_ns(c.ns_from_time(c.time_from_seconds(12.345678901))) == c.time_from_seconds(12.345678901)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -0.5, 2.0**33])
def test_time_rejects_bad_seconds(bad):
    with pytest.raises(c.ContractError):
        c.time_from_seconds(bad)


# --------------------------------------------------------------------------- odometry

def test_odometry_round_trips_exactly_for_many_yaws():
    rng = np.random.default_rng(0)
    yaws = list(rng.uniform(-math.pi, math.pi, 5000)) + [0.0, math.pi, -math.pi, 1e-300, -1e-17]
    for i, yaw in enumerate(yaws):
        vals = (float(rng.uniform(0, 300)), float(rng.uniform(0, 100)), float(yaw),
                float(rng.normal()), float(rng.normal()))
        msg = c.odom_to_msg(0.5 * i, *vals)
        back = c.msg_to_odom(msg)
        assert (back.x, back.y, back.yaw, back.surge, back.yaw_rate) == vals
        assert back.stamp_ns == i * 500_000_000
        q = msg.pose.pose.orientation
        assert abs(q.z * q.z + q.w * q.w - 1.0) < 1e-15
        assert c.odom_to_msg(back.t, back.x, back.y, back.yaw, back.surge, back.yaw_rate) == msg


def test_odometry_layout_follows_the_documented_mapping():
    msg = c.odom_to_msg(1.0, 3.0, 4.0, math.pi / 2, 0.7, 0.2)
    assert (msg.header.frame_id, msg.child_frame_id) == (c.MAP_FRAME, c.BASE_FRAME)
    assert msg.twist.twist.linear.x == 0.7 and msg.twist.twist.angular.z == 0.2
    q = msg.pose.pose.orientation
    assert q.x == 0 and q.y == 0 and abs(q.z - math.sin(math.pi / 4)) < 1e-15


def test_odometry_wraps_out_of_range_yaw():
    back = c.msg_to_odom(c.odom_to_msg(0.0, 0.0, 0.0, 3 * math.pi / 2))
    assert abs(back.yaw - (-math.pi / 2)) < 1e-12


def _odom_mutations():
    def frame(m): m.header.frame_id = "odom"
    def child(m): m.child_frame_id = "boat"
    def nan_x(m): m.pose.pose.position.x = math.nan
    def inf_twist(m): m.twist.twist.linear.x = math.inf
    def tilted(m): m.pose.pose.orientation.x = 0.3
    def not_unit(m): m.pose.pose.orientation.w = 0.5
    def bad_nsec(m): m.header.stamp.nanosec = 1_500_000_000
    return [frame, child, nan_x, inf_twist, tilted, not_unit, bad_nsec]


@pytest.mark.parametrize("mutate", _odom_mutations(), ids=lambda f: f.__name__)
def test_odometry_rejects_malformed(mutate):
    msg = c.odom_to_msg(1.0, 3.0, 4.0, 0.2)
    mutate(msg)
    with pytest.raises(c.ContractError):
        c.msg_to_odom(msg)


def test_odometry_rejects_nan_state():
    with pytest.raises(c.ContractError):
        c.odom_to_msg(1.0, math.nan, 4.0, 0.2)


# --------------------------------------------------------------------------- flow, goal, thrust, clock

def test_flow_round_trip_and_nan_rules():
    assert c.msg_to_flow(c.flow_to_msg(2.5, 0.41, -0.07)) == (0.41, -0.07)
    with pytest.raises(c.ContractError):
        c.flow_to_msg(2.5, math.nan, math.nan)            # measured flow is never NaN
    msg = c.flow_to_msg(2.5, math.nan, math.nan, allow_nan=True)
    u, v = c.msg_to_flow(msg, allow_nan=True)
    assert math.isnan(u) and math.isnan(v)
    with pytest.raises(c.ContractError):
        c.msg_to_flow(msg)                                # ... and rejected where NaN is not allowed
    with pytest.raises(c.ContractError):
        c.flow_to_msg(2.5, math.nan, 0.1, allow_nan=True)  # half a NaN is not "no water"
    with pytest.raises(c.ContractError):
        c.flow_to_msg(2.5, math.inf, 0.1, allow_nan=True)
    bad = c.flow_to_msg(2.5, 0.1, 0.2)
    bad.vector.z = 0.3
    with pytest.raises(c.ContractError):
        c.msg_to_flow(bad)
    bad = c.flow_to_msg(2.5, 0.1, 0.2)
    bad.header.frame_id = "base_link"
    with pytest.raises(c.ContractError):
        c.msg_to_flow(bad)


def test_goal_round_trip_and_rejection():
    assert c.msg_to_goal(c.goal_to_msg(0.0, 290.0, 50.0)) == (290.0, 50.0)
    msg = c.goal_to_msg(0.0, 290.0, 50.0)
    msg.pose.orientation.z = 1.0
    msg.pose.orientation.w = 0.0
    with pytest.raises(c.ContractError):
        c.msg_to_goal(msg)
    with pytest.raises(c.ContractError):
        c.goal_to_msg(0.0, math.nan, 50.0)


def test_thrust_mapping_passes_nan_for_the_node_to_count():
    msg = c.thrust_to_msg(1.5, 10.0, -5.0)
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (10.0, -5.0, 0.0)
    assert msg.header.frame_id == c.BASE_FRAME
    assert c.msg_to_thrust(msg) == (10.0, -5.0)
    left, right = c.msg_to_thrust(c.thrust_to_msg(1.5, math.nan, 2.0))
    assert math.isnan(left) and right == 2.0
    msg.vector.z = 1.0
    with pytest.raises(c.ContractError):
        c.msg_to_thrust(msg)


def test_clock_round_trip():
    assert c.msg_to_clock(c.clock_to_msg(c.step_time(1499, 0.5))) == 749.5


# --------------------------------------------------------------------------- energy and status

def test_energy_round_trip_and_rejection():
    rep = c.EnergyReport(123.25, 4567.125, 0.5, 1.0 / 3.0)
    msg = c.energy_to_msg(3.0, rep)
    assert list(msg.name) == list(c.ENERGY_NAMES)
    assert c.msg_to_energy(msg) == rep
    for mutate in (lambda m: setattr(m, "name", ["a", "b"]),
                   lambda m: setattr(m, "position", [1.0]),
                   lambda m: setattr(m, "velocity", [1.0, math.nan]),
                   lambda m: setattr(m, "position", [-1.0, 2.0])):
        m = c.energy_to_msg(3.0, rep)
        mutate(m)
        with pytest.raises(c.ContractError):
            c.msg_to_energy(m)


@pytest.mark.parametrize("state", c.MISSION_STATES)
def test_status_round_trip(state):
    st = c.MissionStatus(state, 1499, 3, 0.1 + 0.2, 2, 1, 7)
    msg = c.status_to_msg(749.5, st)
    assert c.msg_to_status(msg) == st
    assert msg.status[0].message == state
    assert c.msg_to_status(c.status_to_msg(0.0, c.MissionStatus(state, 0, 0))).distance_to_goal != 0.0


def test_status_rejection():
    good = c.status_to_msg(1.0, c.MissionStatus("running", 3, 0, 2.0))
    with pytest.raises(c.ContractError):
        c.status_to_msg(1.0, c.MissionStatus("sinking", 3, 0))
    with pytest.raises(c.ContractError):
        c.status_to_msg(1.0, c.MissionStatus("running", -1, 0))
    for mutate in (lambda m: setattr(m.status[0], "name", "other"),
                   lambda m: m.status[0].values.pop(1),
                   lambda m: setattr(m.status[0].values[1], "value", "three"),
                   lambda m: setattr(m.status[0].values[0], "value", "sinking"),
                   lambda m: setattr(m.status[0].values[3], "value", "far")):
        m = c.status_to_msg(1.0, c.MissionStatus("running", 3, 0, 2.0))
        mutate(m)
        with pytest.raises(c.ContractError):
            c.msg_to_status(m)
    assert c.msg_to_status(good).step == 3


# --------------------------------------------------------------------------- grid

def test_grid_round_trips_exactly_and_follows_the_layout():
    mean, std = samples.sample_grid((5, 7))
    img, info = c.grid_to_msg(mean, std, (61.25, 48.5), 2.0, 2.5)
    g = c.msg_to_grid(img, info)
    assert np.array_equal(g.mean, mean) and np.array_equal(g.std, std)
    assert g.stamp_ns == 2_500_000_000 and g.resolution == 2.0
    assert g.origin == (61.25 - 7.0, 48.5 - 5.0) and g.centre == (61.25, 48.5)
    xs, ys = g.cell_centres()
    assert np.array_equal(xs, 54.25 + 2.0 * (np.arange(7) + 0.5))
    assert np.array_equal(ys, 43.5 + 2.0 * (np.arange(5) + 0.5))
    raw = np.frombuffer(bytes(img.data), dtype="<f4")
    j, i = 3, 5   # row j = y index, column i = x index, 4 channels each
    assert list(raw[(j * 7 + i) * 4:(j * 7 + i) * 4 + 4]) == [mean[j, i, 0], mean[j, i, 1], std[j, i, 0], std[j, i, 1]]
    assert (img.encoding, img.step, img.height, img.width) == ("32FC4", 7 * 16, 5, 7)
    img2, info2 = c.flow_grid_to_msg(g)
    assert img2 == img and info2 == info


def test_grid_resolution_is_float32_on_both_sides():
    mean, std = samples.sample_grid((2, 3))
    img, info = c.grid_to_msg(mean, std, (1.0, 1.0), 0.1, 0.0)
    assert info.resolution == float(np.float32(0.1))
    assert c.msg_to_grid(img, info).resolution == float(np.float32(0.1))


def test_grid_decodes_big_endian_and_row_padding():
    mean, std = samples.sample_grid((3, 4))
    img, info = c.grid_to_msg(mean, std, (0.0, 0.0), 1.0, 1.0)
    arr = np.concatenate([mean, std], axis=2)
    img.is_bigendian = 1
    img.data = arr.astype(">f4").tobytes()
    assert np.array_equal(c.msg_to_grid(img, info).mean, mean)
    img.is_bigendian = 0
    img.step = 4 * 16 + 8
    img.data = np.concatenate([arr.astype("<f4").reshape(3, 16), np.zeros((3, 2), "<f4")], axis=1).tobytes()
    assert np.array_equal(c.msg_to_grid(img, info).std, std)


def _grid_mutations():
    mean, std = samples.sample_grid((3, 4))
    bad_nan = mean.copy()
    bad_nan[1, 2, 0] = np.nan

    def encoding(img, info): img.encoding = "32FC1"
    def short_data(img, info): img.data = bytes(img.data)[:-4]
    def small_step(img, info): img.step = 4 * 8
    def nan_value(img, info): img.data = np.concatenate([bad_nan, std], axis=2).astype("<f4").tobytes()
    def negative_std(img, info): img.data = np.concatenate([mean, -std - 0.1], axis=2).astype("<f4").tobytes()
    def frame(img, info): img.header.frame_id = "base_link"
    def info_size(img, info): info.width = 5
    def info_stamp(img, info): info.map_load_time.sec += 1
    def info_resolution(img, info): info.resolution = 0.0
    def info_nan_origin(img, info): info.origin.position.x = math.nan
    def info_rotated(img, info):
        info.origin.orientation.z = 1.0
        info.origin.orientation.w = 0.0
    return [encoding, short_data, small_step, nan_value, negative_std, frame, info_size, info_stamp,
            info_resolution, info_nan_origin, info_rotated]


@pytest.mark.parametrize("mutate", _grid_mutations(), ids=lambda f: f.__name__)
def test_grid_rejects_malformed(mutate):
    mean, std = samples.sample_grid((3, 4))
    img, info = c.grid_to_msg(mean, std, (0.0, 0.0), 1.0, 1.0)
    mutate(img, info)
    with pytest.raises(c.ContractError):
        c.msg_to_grid(img, info)


def test_grid_to_msg_rejects_bad_arrays():
    mean, std = samples.sample_grid((3, 4))
    with pytest.raises(c.ContractError):
        c.grid_to_msg(mean[..., 0], std[..., 0], (0.0, 0.0), 1.0, 0.0)
    with pytest.raises(c.ContractError):
        c.grid_to_msg(mean, std[:2], (0.0, 0.0), 1.0, 0.0)
    with pytest.raises(c.ContractError):
        c.grid_to_msg(np.full_like(mean, np.nan), std, (0.0, 0.0), 1.0, 0.0)
    with pytest.raises(c.ContractError):
        c.grid_to_msg(mean, std, (0.0, 0.0), -1.0, 0.0)


def test_grid_without_info_has_no_geometry():
    mean, std = samples.sample_grid((3, 4))
    img, _ = c.grid_to_msg(mean, std, (0.0, 0.0), 1.0, 1.0)
    g = c.msg_to_grid(img)
    assert np.array_equal(g.mean, mean) and not g.has_geometry
    with pytest.raises(c.ContractError):
        _ = g.centre


def test_grid_pairer_pairs_by_stamp_in_any_order():
    pairer = c.GridPairer(max_pending=3)
    mean, std = samples.sample_grid((3, 4))
    msgs = [c.grid_to_msg(mean + k, std, (k, 0.0), 1.0, 0.5 * k) for k in range(6)]
    assert pairer.add_image(msgs[0][0]) is None
    g0 = pairer.add_info(msgs[0][1])
    assert g0.stamp_ns == 0 and g0.centre == (0.0, 0.0)
    assert pairer.add_info(msgs[1][1]) is None
    assert pairer.add_image(msgs[1][0]).centre == (1.0, 0.0)
    for k in range(2, 6):               # five pending images, room for three
        assert pairer.add_image(msgs[k][0]) is None
    assert pairer.add_info(msgs[2][1]) is None            # image 2 was dropped as oldest
    assert np.array_equal(pairer.add_info(msgs[5][1]).mean, mean + 5)


# --------------------------------------------------------------------------- topic table

def test_every_topic_has_type_qos_and_unique_name():
    names = [t.name for t in c.TOPICS]
    assert len(names) == len(set(names))
    for t in c.TOPICS:
        assert t.qos in c.QOS_NAMES
        assert t.name == "/clock" or not t.name.startswith("/"), "topics must be relative"
        assert f"`{t.name}`" in c.topic_table_markdown()
        assert t.type_name.count("/msg/") == 1
    assert c.topic_spec(c.GOAL).qos_profile.durability == c.QOS_LATCHED.durability
    with pytest.raises(c.ContractError):
        c.topic_spec("cmd_vel")


# --------------------------------------------------------------------------- two processes

def _check_received(got: dict[str, list]) -> None:
    expected = samples.sample_messages()
    values = samples.sample_values()
    for name, msgs in expected.items():
        if name != c.CLOCK:
            assert len(got[name]) == len(msgs), name
    # /clock is depth 1 by design (latest wins): a burst may arrive thinned, never reordered or altered
    clock = [c.msg_to_clock(m) for m in got[c.CLOCK]]
    assert clock and clock[-1] == values[c.CLOCK][-1] and clock == sorted(set(clock))
    assert set(clock) <= set(values[c.CLOCK])
    for m, v in zip(got[c.ODOM], values[c.ODOM]):
        o = c.msg_to_odom(m)
        assert (o.t, o.x, o.y, o.yaw, o.surge, o.yaw_rate) == v
    for m, (t, u, v) in zip(got[c.FLOW_MEASURED], values[c.FLOW_MEASURED]):
        assert (c.seconds_from_time(m.header.stamp), *c.msg_to_flow(m)) == (t, u, v)
    t_ok, t_nan = got[c.FLOW_TRUE]
    assert c.msg_to_flow(t_ok, allow_nan=True) == values[c.FLOW_TRUE][0][1:]
    assert all(math.isnan(x) for x in c.msg_to_flow(t_nan, allow_nan=True))
    (t, mean, std, centre, res), = values[c.FLOW_RECONSTRUCTION]
    g = c.msg_to_grid(got[c.FLOW_RECONSTRUCTION][0], got[c.FLOW_RECONSTRUCTION_INFO][0])
    local = c.msg_to_grid(*c.grid_to_msg(mean, std, centre, res, t))
    assert np.array_equal(g.mean, mean) and np.array_equal(g.std, std)
    assert (g.origin, g.resolution, g.stamp_ns) == (local.origin, local.resolution, local.stamp_ns)
    assert [c.msg_to_goal(m) for m in got[c.GOAL]] == [v[1:] for v in values[c.GOAL]]
    th = [c.msg_to_thrust(m) for m in got[c.THRUST_COMMAND]]
    assert th[0] == (10.0, -5.0) and math.isnan(th[1][0]) and th[1][1] == 3.25 and th[2] == (12.0, -7.5)
    assert [c.msg_to_energy(m) for m in got[c.ENERGY]] == [e for _, e in values[c.ENERGY]]
    assert [c.msg_to_status(m) for m in got[c.MISSION_STATUS]] == [s for _, s in values[c.MISSION_STATUS]]
    assert [c.seconds_from_time(m.header.stamp) for m in got[c.MISSION_STATUS]] == [
        t for t, _ in values[c.MISSION_STATUS]]
    # messages without NaN compare field by field with what this process builds
    assert got[c.CLOCK][-1] == expected[c.CLOCK][-1]
    for name in (c.ODOM, c.FLOW_MEASURED, c.FLOW_RECONSTRUCTION, c.FLOW_RECONSTRUCTION_INFO,
                 c.GOAL, c.ENERGY, c.MISSION_STATUS, c.MARKERS):
        assert got[name] == expected[name], name
    arrows = got[c.MARKERS][0].markers[2]
    assert len(arrows.points) == 6 and len(arrows.colors) == 6   # the NaN arrow was skipped


@pytest.mark.ros
def test_every_contract_message_crosses_between_processes(ros_session):
    node = ros_session.node
    got: dict[str, list] = {name: [] for name in samples.sample_messages()}
    subs = {name: c.make_subscription(node, name, lambda m, n=name: got[n].append(m))
            for name in got if name != c.GOAL}
    with spawn_script(str(HERE / "contract_samples.py")) as proc:
        for name, sub in subs.items():
            assert wait_for_publishers(sub, 1, timeout=20.0), (name, proc.log_text())
        expected_counts = {n: len(m) for n, m in samples.sample_messages().items()}
        expected_counts[c.CLOCK] = 1
        streams_done = lambda: all(len(got[n]) >= expected_counts[n] for n in subs)
        assert ros_session.spin_until(streams_done, timeout=20.0), ({n: len(v) for n, v in got.items()},
                                                                     proc.log_text())
        # the latched goal reaches a subscriber created long after it was published
        goal_sub = c.make_subscription(node, c.GOAL, lambda m: got[c.GOAL].append(m))
        assert wait_for_publishers(goal_sub, 1, timeout=20.0)
        assert ros_session.spin_until(lambda: len(got[c.GOAL]) >= 1, timeout=20.0), proc.log_text()
        ros_session.spin_for(0.3)       # let a late clock tick or a duplicate show up if there were one
    _check_received(got)
