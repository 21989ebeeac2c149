"""The fault campaign: hostile messages of every field against every node, in-process.

Each node is built in its own ROS context (strict mode, so a bug is a failing
row, not a logged line) with its publishers captured; every :class:`Case`
feeds it one hostile message through the subscription's own callback, then a
valid one, and checks three things:

* **survived**: no exception left the callback, and the node still answers
  the valid message that follows correctly;
* **counted**: the counter the node documents for that fault went up, and the
  published value says so (``diagnostics`` for flow_sim, gpr and policy,
  ``mission/status`` for thrusters);
* **safe**: the node produced its documented safe output (nothing, the
  unchanged window's grid, zero thrust, the held last value, ...).

:func:`run_campaign` returns one :class:`Outcome` per case;
``tests/test_faults.py`` asserts every row and ``benchmarks/faults.py`` prints
the table.  No ROS graph is spun: callbacks are called directly, so the
campaign is deterministic and takes a few seconds.
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from typing import Callable

S = 1_000_000_000
DT = S // 2


@dataclass
class Outcome:
    node: str
    topic: str
    field: str
    value: str
    safe_output: str
    survived: bool = False
    counted: bool = False
    safe: bool = False
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.survived and self.counted and self.safe


@dataclass
class Case:
    topic: str
    field: str
    value: str
    mutate: Callable            # (harness, msg) -> msg (or a list of messages to feed in order)
    counter: str                # the counter that must go up
    safe_output: str
    check: Callable             # (harness, before: dict of published counts) -> (ok, detail)
    make: Callable | None = None    # (harness) -> the valid message to mutate (default: the harness's)
    then: Callable | None = None    # (harness) -> None: the valid traffic after the hostile message
    alive: Callable | None = None   # (harness) -> (ok, detail): still works afterwards


class Harness:
    """One node in its own context; publishes captured by topic, callbacks called directly."""

    def __init__(self, name: str, factory, params: dict):
        import rclpy
        from rclpy.parameter import Parameter

        self.name = name
        self.context = rclpy.Context()
        self.context.init(args=[])
        params = {"strict": True, **params}
        self.node = factory(context=self.context,
                            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.out: dict[str, list] = defaultdict(list)
        for pub in self.node.publishers:
            pub.publish = (lambda m, t=pub.topic_name: self.out[t].append(m))
        self.subs = defaultdict(list)
        for sub in self.node.subscriptions:
            self.subs[sub.topic_name].append(sub.callback)
        self.k = 0

    def close(self) -> None:
        self.node.destroy_node()
        self.context.try_shutdown()

    def feed(self, topic: str, msg) -> None:
        for cb in self.subs["/" + topic.lstrip("/")]:
            cb(msg)

    def count(self, topic: str) -> int:
        return len(self.out["/" + topic.lstrip("/")])

    def last(self, topic: str):
        return self.out["/" + topic.lstrip("/")][-1]

    def published_faults(self) -> dict:
        """The node's counters as its last ``diagnostics`` / ``mission/status`` message says."""
        from khalasi_msgs_py import contract as c

        if self.name == "thrusters":         # a status goes out when a step is classified
            if not self.node.classified:
                self.feed(c.FLOW_TRUE, c.flow_to_msg(c.time_from_ns(self.node.t_ns), 0.1, 0.0))
            st = c.msg_to_status(self.last(c.MISSION_STATUS))
            return {k: getattr(st, k) for k in (*c.STATUS_FAULT_KEYS, "bad_commands")}
        self.node.diagnostics.publish()
        return c.msg_to_faults(self.last(c.DIAGNOSTICS))[self.name]


# --------------------------------------------------------------------------- valid messages

def _odom(k: int, x: float = 20.0, y: float = 20.0):
    from khalasi_msgs_py import contract as c
    return c.odom_to_msg(c.time_from_ns(k * DT), x + 0.3 * k, y, 0.1)


def _flow(k: int, u: float = 0.2, v: float = 0.1):
    from khalasi_msgs_py import contract as c
    return c.flow_to_msg(c.time_from_ns(k * DT), u, v, allow_nan=True)


def _set(path: str, value):
    """A mutation setting a dotted attribute path of the message."""
    def mutate(h, msg):
        obj = msg
        parts = path.split(".")
        for p in parts[:-1]:
            obj = getattr(obj, p)
        setattr(obj, parts[-1], value)
        return msg
    return mutate


NUMBERS = (("NaN", math.nan), ("inf", math.inf), ("1e308", 1e308))


# --------------------------------------------------------------------------- flow_sim

def _flow_sim() -> tuple[Harness, list[Case]]:
    from khalasi_flow_sim.node import FlowSimNode
    from khalasi_msgs_py import contract as c

    h = Harness("flow_sim", FlowSimNode, {"flow": "double_gyre", "noise_std": 0.01, "seed": 1})

    def nothing(h, before):
        ok = h.count(c.FLOW_TRUE) == before[c.FLOW_TRUE] and h.count(c.FLOW_MEASURED) == before[c.FLOW_MEASURED]
        return ok, "" if ok else "published an answer to a refused pose"

    def answered_again(h, before):
        ok = h.count(c.FLOW_TRUE) == before[c.FLOW_TRUE] + 1 and h.count(c.FLOW_MEASURED) == before[c.FLOW_MEASURED] + 1
        return ok, "" if ok else "did not answer the repeated stamp once on each topic"

    def alive(h):
        h.k += 1
        n = h.count(c.FLOW_TRUE)
        h.feed(c.ODOM, _odom(h.k))
        ok = h.count(c.FLOW_TRUE) == n + 1 and math.isfinite(h.last(c.FLOW_TRUE).vector.x)
        return ok, "" if ok else "no flow/true for the valid pose after it"

    cases = []
    for fld, path in (("pose.x", "pose.pose.position.x"), ("pose.y", "pose.pose.position.y"),
                      ("twist.surge", "twist.twist.linear.x"), ("orientation.z", "pose.pose.orientation.z")):
        for label, val in NUMBERS:
            cases.append(Case(c.ODOM, fld, label, _set(path, val), "rejected_odom", "nothing published", nothing))
    cases += [
        Case(c.ODOM, "stamp", "sec = -1", _set("header.stamp.sec", -1), "rejected_odom", "nothing published", nothing),
        Case(c.ODOM, "stamp", "nanosec = 2e9", _set("header.stamp.nanosec", 2_000_000_000), "rejected_odom",
             "nothing published", nothing),
        Case(c.ODOM, "frame", "'odom'", _set("header.frame_id", "odom"), "rejected_odom", "nothing published", nothing),
        Case(c.ODOM, "child frame", "''", _set("child_frame_id", ""), "rejected_odom", "nothing published", nothing),
        Case(c.ODOM, "pose.x", "2e7 (beyond 1e7 m)", _set("pose.pose.position.x", 2e7), "rejected_odom",
             "nothing published", nothing),
        Case(c.ODOM, "stamp", "duplicate", lambda h, m: _odom(h.k - 1), "replayed_odom",
             "answered again (the sensor is a function of stamp and pose)", answered_again),
        Case(c.ODOM, "stamp", "out of order", lambda h, m: _odom(max(0, h.k - 3)), "replayed_odom",
             "answered again", answered_again),
    ]
    for case in cases:
        case.alive = alive
    return h, cases


# --------------------------------------------------------------------------- gpr

def _gpr() -> tuple[Harness, list[Case]]:
    from khalasi_gpr.node import GPRNode
    from khalasi_msgs_py import contract as c

    h = Harness("gpr", GPRNode, {"grid_size": 8, "extent": 32.0, "t_limit": 10, "measurement_wait": 60.0,
                                 "pairing_timeout": 60.0, "reset_on_episode_end": True})

    def grid_now_unchanged(h, before):
        n = h.count(c.FLOW_RECONSTRUCTION)
        if n != before[c.FLOW_RECONSTRUCTION] + 1:
            return False, f"{n - before[c.FLOW_RECONSTRUCTION]} grids for the pose (expected 1, at once)"
        ok = len(h.node.stream.rec) == before["window"]
        return ok, "" if ok else "the refused sample joined the window"

    def no_grid(h, before):
        ok = h.count(c.FLOW_RECONSTRUCTION) == before[c.FLOW_RECONSTRUCTION]
        return ok, "" if ok else "published a grid for a refused pose"

    def meas_case(fld, value, mutate, counter, kind="grid"):
        def make(h):
            h.k += 1
            h.feed(c.ODOM, _odom(h.k))           # the pose is in: the measurement decides the grid
            return _flow(h.k)
        return Case(c.FLOW_MEASURED, fld, value, mutate, counter,
                    "the pose's grid at once, window unchanged" if kind == "grid" else "dropped, nothing published",
                    grid_now_unchanged if kind == "grid" else no_grid, make=make)

    def alive(h):
        h.k += 1
        n, w = h.count(c.FLOW_RECONSTRUCTION), len(h.node.stream.rec)
        h.feed(c.ODOM, _odom(h.k))
        h.feed(c.FLOW_MEASURED, _flow(h.k))
        ok = h.count(c.FLOW_RECONSTRUCTION) >= n + 1 and len(h.node.stream.rec) == min(w + 1, 10)
        return ok, "" if ok else "a valid pose and sample after it did not give a grid with the sample"

    cases = []
    for label, val in NUMBERS:
        cases.append(meas_case("vector.x", label, _set("vector.x", val),
                               "non_finite" if not math.isfinite(val) else "malformed"))
    cases += [
        meas_case("vector.x, vector.y", "NaN, NaN (no sample)", lambda h, m: _flow(h.k, math.nan, math.nan),
                  "no_sample"),
        meas_case("vector.z", "0.5", _set("vector.z", 0.5), "malformed"),
        meas_case("frame", "'base_link'", _set("header.frame_id", "base_link"), "malformed"),
        meas_case("vector.x", "20 m/s (beyond 15)", _set("vector.x", 20.0), "malformed"),
        meas_case("stamp", "sec = -1", _set("header.stamp.sec", -1), "malformed", kind="none"),
        meas_case("stamp", "duplicate", lambda h, m: [m, _flow(h.k, 0.3, 0.3)], "out_of_order", kind="dup"),
        meas_case("stamp", "out of order", lambda h, m: [m, _flow(h.k - 2)], "out_of_order", kind="dup"),
    ]
    # duplicates: the first sample of the stamp makes the grid, the repeat is dropped
    for case in cases[-2:]:
        case.safe_output = "first sample kept, the repeat dropped (one grid)"
        case.check = lambda h, before: ((h.count(c.FLOW_RECONSTRUCTION) == before[c.FLOW_RECONSTRUCTION] + 1
                                         and len(h.node.stream.rec) == min(before["window"] + 1, 10)),
                                        "")
    for fld, path in (("pose.x", "pose.pose.position.x"), ("orientation.w", "pose.pose.orientation.w")):
        for label, val in NUMBERS:
            cases.append(Case(c.ODOM, fld, label, _set(path, val), "bad_odometry", "no grid for it", no_grid,
                              make=lambda h: _odom(h.k + 1)))
    cases += [
        Case(c.ODOM, "frame", "'odom'", _set("header.frame_id", "odom"), "bad_odometry", "no grid for it", no_grid,
             make=lambda h: _odom(h.k + 1)),
        Case(c.ODOM, "stamp", "sec = -1", _set("header.stamp.sec", -1), "bad_odometry", "no grid for it", no_grid,
             make=lambda h: _odom(h.k + 1)),
        Case(c.ODOM, "stamp", "duplicate", lambda h, m: _odom(h.k), "duplicate_odometry", "no second grid", no_grid,
             make=lambda h: None),
    ]

    def jump_make(h):
        h.k += 1
        return _odom(h.k)

    def jump(h, m):
        m.pose.pose.position.x += 500.0          # 500 m in 0.5 s
        return m

    def jump_then(h):
        h.feed(c.FLOW_MEASURED, _flow(h.k))

    def jump_check(h, before):
        ok = (h.count(c.FLOW_RECONSTRUCTION) == before[c.FLOW_RECONSTRUCTION] + 1
              and len(h.node.stream.rec) == before["window"])
        return ok, "" if ok else "the jumped pose's sample joined the window (or no grid)"

    cases.append(Case(c.ODOM, "pose.x", "+500 m in 0.5 s (jump)", jump, "pose_jumps",
                      "grid around it, its sample kept out of the window", jump_check, make=jump_make, then=jump_then))
    cases += [
        Case(c.MISSION_STATUS, "values", "no keys", lambda h, m: _bad_status(), "bad_status", "ignored",
             lambda h, before: (True, ""), make=lambda h: None),
    ]
    for case in cases:
        case.alive = alive
    return h, cases


def _bad_status():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    msg = DiagnosticArray()
    msg.status = [DiagnosticStatus(name="khalasi/mission", message="running")]
    return msg


# --------------------------------------------------------------------------- policy

def _policy() -> tuple[Harness, list[Case]]:
    from khalasi_msgs_py import contract as c
    from khalasi_policy.node import PolicyNode

    h = Harness("policy", PolicyNode, {"policy": "go_to_goal", "input_timeout": 600.0, "measurement_wait": 60.0})
    cfg = h.node.pilot.cfg.gpr
    h.feed(c.GOAL, c.goal_to_msg(0.0, 290.0, 50.0))

    def grid_msgs(k, x):
        import numpy as np
        n = cfg.grid_size
        mean = np.full((n, n, 2), 0.1, np.float32)
        std = np.full((n, n, 2), 0.05, np.float32)
        return c.grid_to_msg(mean, std, (x, 20.0), cfg.extent / n, c.time_from_ns(k * DT))

    def step(h, k, odom=None, flow=None, image=None, info=None):
        x = 20.0 + 0.3 * k
        img, inf = grid_msgs(k, x)
        h.feed(c.ODOM, odom if odom is not None else _odom(k))
        h.feed(c.FLOW_RECONSTRUCTION_INFO, info if info is not None else inf)
        h.feed(c.FLOW_RECONSTRUCTION, image if image is not None else img)
        h.feed(c.FLOW_MEASURED, flow if flow is not None else _flow(k))

    def zero(h, before):
        n = h.count(c.THRUST_COMMAND)
        if n != before[c.THRUST_COMMAND] + 1:
            return False, f"{n - before[c.THRUST_COMMAND]} commands for the stamp (expected one)"
        v = h.last(c.THRUST_COMMAND).vector
        ok = (v.x, v.y) == (0.0, 0.0) and c.stamp_ns(h.last(c.THRUST_COMMAND)) == h.k * DT
        return ok, "" if ok else f"command ({v.x}, {v.y}) is not zero thrust for the stamp"

    def flown(h, before):
        n = h.count(c.THRUST_COMMAND)
        v = h.last(c.THRUST_COMMAND).vector if n else None
        ok = n == before[c.THRUST_COMMAND] + 1 and (v.x, v.y) != (0.0, 0.0)
        return ok, "" if ok else "the stamp was not flown at once without the sample"

    def none(h, before):
        ok = h.count(c.THRUST_COMMAND) == before[c.THRUST_COMMAND]
        return ok, "" if ok else "answered a stamp it cannot read"

    def case(topic, fld, value, mutate, counter, safe, check, which):
        def make(h):
            h.k += 1
            img, inf = grid_msgs(h.k, 20.0 + 0.3 * h.k)
            return {"odom": _odom(h.k), "flow": _flow(h.k), "image": img, "info": inf}[which]

        def feed_rest(h, msg):
            # the hostile message stands in for its kind; the rest of the stamp is valid
            step(h, h.k, **{which: msg})
            return []
        return Case(topic, fld, value, feed_rest_wrap(mutate, feed_rest), counter, safe, check, make=make)

    cases = []
    for label, val in NUMBERS:
        cases.append(case(c.ODOM, "pose.x", label, _set("pose.pose.position.x", val), "bad_odometry",
                          "zero thrust for the stamp", zero, "odom"))
        cases.append(case(c.FLOW_MEASURED, "vector.x", label, _set("vector.x", val), "bad_measured flow",
                          "zero thrust for the stamp", zero, "flow"))
    cases += [
        case(c.ODOM, "frame", "'odom'", _set("header.frame_id", "odom"), "bad_odometry", "zero thrust for the stamp",
             zero, "odom"),
        case(c.ODOM, "stamp", "sec = -1", _set("header.stamp.sec", -1), "bad_odometry",
             "nothing (the stamp is unreadable)", none, "odom"),
        case(c.FLOW_MEASURED, "vector.x, vector.y", "NaN, NaN (no sample)",
             lambda h, m: _flow(h.k, math.nan, math.nan), "no_sample", "flown at once without the sample", flown,
             "flow"),
        Case(c.ODOM, "stamp", "duplicate", lambda h, m: _odom(h.k), "repeated_odometry",
             "no second command", none, make=lambda h: None),
        Case(c.FLOW_MEASURED, "stamp", "late (an answered stamp)", lambda h, m: _flow(h.k - 1), "late_inputs",
             "dropped, no command", none, make=lambda h: None),
        Case(c.FLOW_RECONSTRUCTION, "stamp", "late (an answered stamp)",
             lambda h, m: _paired_image(h, grid_msgs(h.k - 1, 20.0)), "late_inputs", "dropped, no command", none,
             make=lambda h: None),
        case(c.FLOW_MEASURED, "frame", "'base_link'", _set("header.frame_id", "base_link"), "bad_measured flow",
             "zero thrust for the stamp", zero, "flow"),
        case(c.FLOW_RECONSTRUCTION, "encoding", "'rgb8'", _set("encoding", "rgb8"), "bad_reconstruction",
             "zero thrust for the stamp", zero, "image"),
        case(c.FLOW_RECONSTRUCTION, "size", "data 16 bytes short", lambda h, m: _truncate(m), "bad_reconstruction",
             "zero thrust for the stamp", zero, "image"),
        case(c.FLOW_RECONSTRUCTION, "data", "NaN", lambda h, m: _nan_image(m), "bad_reconstruction",
             "zero thrust for the stamp", zero, "image"),
        case(c.FLOW_RECONSTRUCTION_INFO, "width", "+1", lambda h, m: _inc(m, "width"), "bad_reconstruction",
             "zero thrust for the stamp", zero, "info"),
        case(c.FLOW_RECONSTRUCTION_INFO, "resolution", "NaN", _set("resolution", math.nan), "bad_reconstruction",
             "zero thrust for the stamp", zero, "info"),
    ]

    def goal_case(fld, value, mutate):
        def make(h):
            return c.goal_to_msg(0.0, 290.0, 50.0)

        def then(h):
            h.k += 1
            step(h, h.k)

        def check(h, before):
            return zero(h, before)
        return Case(c.GOAL, fld, value, mutate, "bad_goal", "zero thrust until a valid goal", check, make=make,
                    then=then)

    for label, val in NUMBERS:
        cases.append(goal_case("position.x", label, _set("pose.position.x", val)))
    cases.append(goal_case("frame", "'odom'", _set("header.frame_id", "odom")))

    def alive(h):
        h.feed(c.GOAL, c.goal_to_msg(0.0, 290.0, 50.0))
        h.k += 1
        n = h.count(c.THRUST_COMMAND)
        step(h, h.k)
        v = h.last(c.THRUST_COMMAND).vector
        ok = h.count(c.THRUST_COMMAND) == n + 1 and (v.x, v.y) != (0.0, 0.0)
        return ok, "" if ok else "a complete valid stamp after it was not flown"

    for cs in cases:
        cs.alive = alive
    return h, cases


def _paired_image(h, msgs):
    """Feed the info half of (image, info); the image is the case's message."""
    from khalasi_msgs_py import contract as c
    h.feed(c.FLOW_RECONSTRUCTION_INFO, msgs[1])
    return msgs[0]


def feed_rest_wrap(mutate, feed_rest):
    def m(h, msg):
        return feed_rest(h, mutate(h, msg))
    return m


def _truncate(img):
    img.data = bytes(img.data)[:-16]
    return img


def _nan_image(img):
    import numpy as np
    a = np.frombuffer(bytes(img.data), "<f4").copy()
    a[0] = np.nan
    img.data = a.tobytes()
    return img


def _inc(msg, attr):
    setattr(msg, attr, getattr(msg, attr) + 1)
    return msg


# --------------------------------------------------------------------------- thrusters

def _thrusters() -> tuple[Harness, list[Case]]:
    from khalasi_msgs_py import contract as c
    from khalasi_thrusters.node import ThrustersNode

    h = Harness("thrusters", ThrustersNode, {"mode": "lockstep", "wait_odom_subscribers": 0,
                                             "wait_flow_publishers": 0, "wait_thrust_publishers": 0,
                                             "command_timeout_s": 600.0, "markers_every": 0,
                                             "start_x": 20.0, "start_y": 50.0, "goal_x": 290.0, "goal_y": 50.0,
                                             "max_steps": 100000})
    h.node._startup_check()                  # step 0's odometry goes out
    node = h.node

    def t():
        return node.t_ns

    def good_flow():
        return c.flow_to_msg(c.time_from_ns(t()), 0.1, 0.0)

    def good_thrust(left=1.0, right=1.0):
        return c.thrust_to_msg(c.time_from_ns(t()), left, right)

    def no_step(h, before):
        ok = node.k == before["k"] and h.count(c.MISSION_STATUS) == before[c.MISSION_STATUS]
        return ok, "" if ok else "the refused message classified or integrated a step"

    def waits_for_command(h, before):    # flow refused: not classified, no step, the valid one then works
        return no_step(h, before)

    def clipped(limit):
        def check(h, before):
            if node.k != before["k"] + 1:
                return False, "the step was not integrated"
            lt = node.stepper.last_thrust[0]
            ok = all(math.isfinite(x) and abs(x) <= limit for x in lt)
            return ok, "" if ok else f"integrated thrust {lt} not sanitised"
        return check

    def flow_make(h):               # a step not yet classified: the hostile flow is the first for it
        if node.classified:
            h.feed(c.THRUST_COMMAND, good_thrust())
        return good_flow()

    def flow_case(fld, value, mutate):
        return Case(c.FLOW_TRUE, fld, value, mutate, "rejected_flow",
                    "ignored: the step waits for a valid flow (then the last one after the timeout)",
                    waits_for_command, make=flow_make)

    def cmd_make(h):                # a classified step: the hostile command is the first for it
        if not node.classified:
            h.feed(c.FLOW_TRUE, good_flow())
        return good_thrust()

    def cmd_case(fld, value, mutate, counter, safe, check):
        return Case(c.THRUST_COMMAND, fld, value, mutate, counter, safe, check, make=cmd_make)

    cases = []
    for label, val in (("NaN", math.nan), ("inf", math.inf), ("1e308", 1e308), ("1e6 m/s (beyond 15)", 1e6)):
        cases.append(flow_case("vector.x", label, _set("vector.x", val)))
    cases += [
        flow_case("vector.z", "0.5", _set("vector.z", 0.5)),
        flow_case("frame", "'base_link'", _set("header.frame_id", "base_link")),
        flow_case("stamp", "sec = -1", _set("header.stamp.sec", -1)),
    ]
    cases.append(Case(c.FLOW_TRUE, "stamp", "ahead of the step", lambda h, m: _stamp_at(m, t() + 10 * DT),
                      "ignored_stamps", "ignored", waits_for_command, make=flow_make))
    cases.append(Case(c.FLOW_TRUE, "stamp", "late (a past step)", lambda h, m: _stamp_at(m, t() - DT),
                      "ignored_stamps", "ignored", waits_for_command, make=flow_make))
    max_t = node.cfg.vessel.max_thrust
    for label, val in NUMBERS:
        cases.append(cmd_case("vector.x", label, _set("vector.x", val), "bad_commands",
                              "integrated zeroed / clipped to [-T/2, T]", clipped(max_t)))
    cases += [
        cmd_case("vector.z", "0.5", _set("vector.z", 0.5), "rejected_commands", "ignored: the step waits",
                 no_step),
        cmd_case("frame", "'map'", _set("header.frame_id", "map"), "rejected_commands", "ignored: the step waits",
                 no_step),
        cmd_case("stamp", "sec = -1", _set("header.stamp.sec", -1), "rejected_commands", "ignored: the step waits",
                 no_step),
        cmd_case("stamp", "ahead of the step", lambda h, m: _stamp_at(m, t() + 10 * DT), "ignored_stamps",
                 "ignored: the step waits", no_step),
    ]
    def alive(h):
        k = node.k
        if not node.classified:
            h.feed(c.FLOW_TRUE, good_flow())
        h.feed(c.THRUST_COMMAND, good_thrust())
        ok = node.k == k + 1 and node.active
        return ok, "" if ok else "a valid flow and command after it did not integrate the step"

    for cs in cases:
        cs.alive = alive
    return h, cases


def _stamp_at(msg, ns):
    from khalasi_msgs_py import contract as c
    msg.header.stamp = c.time_from_ns(max(0, ns))
    return msg


# --------------------------------------------------------------------------- the campaign

BUILDERS = {"flow_sim": _flow_sim, "gpr": _gpr, "policy": _policy, "thrusters": _thrusters}


def _published_counts(h: Harness) -> dict:
    from khalasi_msgs_py import contract as c

    out = {t: h.count(t) for t in (c.FLOW_TRUE, c.FLOW_MEASURED, c.FLOW_RECONSTRUCTION, c.THRUST_COMMAND,
                                   c.MISSION_STATUS)}
    if h.name == "gpr":
        out["window"] = len(h.node.stream.rec)
    if h.name == "thrusters":
        out["k"] = h.node.k
    return out


def _counter(h: Harness, key: str) -> int:
    if h.name == "thrusters":
        if key == "bad_commands":
            return int(h.node.stepper.bad_commands[0])
        return int(h.node.faults[key])
    return int(h.node.faults.get(key, 0))


def run_case(h: Harness, case: Case) -> Outcome:
    out = Outcome(h.name, case.topic, case.field, case.value, case.safe_output)
    msg = case.make(h) if case.make is not None else _odom(h.k + 1)
    if case.make is None and case.topic == "odom":
        h.k += 1
    before = _published_counts(h)
    n0 = _counter(h, case.counter)
    try:
        msgs = case.mutate(h, msg)
        for m in (msgs if isinstance(msgs, list) else [msgs]):
            h.feed(case.topic, m)
        if case.then is not None:
            case.then(h)
        out.safe, why = case.check(h, before)
        alive, why_alive = case.alive(h) if case.alive is not None else (True, "")
    except Exception as err:  # noqa: BLE001 - what the campaign looks for
        out.detail = f"raised {type(err).__name__}: {err}"
        return out
    out.survived = alive
    n1 = _counter(h, case.counter)
    try:
        published = h.published_faults().get(case.counter)
    except Exception as err:  # noqa: BLE001 - a node that cannot report its counters is a finding, not a crash
        published, why = None, f"{why} counters not published: {err!r}"
    out.counted = n1 > n0 and published == n1
    out.detail = "; ".join(x for x in (why, why_alive, "" if out.counted else
                                       f"{case.counter} {n0} -> {n1}, published {published}") if x)
    return out


def run_campaign(nodes=tuple(BUILDERS)) -> list[Outcome]:
    """Every case of every node in ``nodes``; see the module docstring."""
    results = []
    for name in nodes:
        h, cases = BUILDERS[name]()
        try:
            for case in cases:
                results.append(run_case(h, case))
        finally:
            h.close()
    return results


def table(results: list[Outcome]) -> str:
    """Per node: inputs tried, survived, counted, safe output; then every failing row."""
    rows = ["| node | inputs tried | survived | counted | safe output |", "|---|---:|---:|---:|---:|"]
    for node in dict.fromkeys(r.node for r in results):
        rs = [r for r in results if r.node == node]
        rows.append(f"| {node} | {len(rs)} | {sum(r.survived for r in rs)} | {sum(r.counted for r in rs)} "
                    f"| {sum(r.safe for r in rs)} |")
    bad = [r for r in results if not r.ok]
    lines = ["\n".join(rows)]
    if bad:
        lines.append("\nfailing rows:\n" + "\n".join(f"- {r.node} {r.topic} {r.field} = {r.value}: {r.detail}"
                                                     for r in bad))
    return "\n".join(lines) + "\n"


def detail_table(results: list[Outcome]) -> str:
    rows = ["| node | topic | field | value | counter went up and is published | safe output | ok |",
            "|---|---|---|---|---|---|---|"]
    for r in results:
        rows.append(f"| {r.node} | `{r.topic}` | {r.field} | {r.value} | {'yes' if r.counted else 'NO'} "
                    f"| {r.safe_output} | {'yes' if r.ok else 'NO: ' + r.detail} |")
    return "\n".join(rows) + "\n"


__all__ = ["BUILDERS", "Case", "Harness", "Outcome", "detail_table", "run_campaign", "run_case", "table"]
