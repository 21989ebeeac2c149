"""Replay a bag into the ROS graph: ``python -m khalasi_bringup replay DIR [--rate R] [--topics ...]``.

Every recorded message is republished as its serialized bytes (nothing is
decoded) at its recorded log time, scaled by ``--rate`` (2 = twice as fast),
on a publisher with the QoS the bag says was offered (so latched topics such
as ``goal`` stay latched), falling back to the contract's QoS.  That is the
sensor-driver use case: a bag of ``odom`` and ``flow/measured`` from a real
boat drives the GPR and policy nodes unchanged, e.g.::

    python -m khalasi_bringup replay runs/demo/bag --topics odom flow/measured goal

``/clock``: a steady wall timer (``--clock-hz``, default 50) publishes the
replay's current time so that sim-time timers do not stall across gaps in
the data.  With ``--clock auto`` (default) that is the recorded simulation
time if the bag has ``/clock`` (the latest recorded value whose log time has
been reached; the recorded ``/clock`` messages themselves are published as
they come due, and never backwards), else the bag's log time (as
``ros2 bag play --clock``).  ``--clock none`` publishes no clock.

``--trigger odom`` turns the bag into a lockstep sensor driver: the recorded
messages stamped t (e.g. ``flow/true`` and ``flow/measured``) go out when an
``odom`` stamped t arrives, so a bag stands in for the flow sim node in a
live lockstep graph.  ``--delay S --delay-every N [--delay-topics T ...]``
holds every N-th answered stamp's messages (of those topics; default all) S
wall seconds before they go out: a slow sensor, or a loaded machine, made
reproducible (the tests use it to show the graph's waits absorb a late sample).

``--wait-for TOPIC ...`` waits (up to ``--wait-timeout`` s) until each of those
topics has ``--wait-count`` subscribers (default 1) before the first message goes out, so a freshly
started graph loses nothing to discovery.  ``--loop`` repeats.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from khalasi_msgs_py import contract as c
from khalasi_msgs_py.node_utils import spin_to_shutdown

from .bag import BagError, bag_info
from .recorder import contract_spec, msg_class


def _topic(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def _qos_from_bag(offered: list, fallback: QoSProfile | None) -> QoSProfile:
    """A publisher QoS from the recorded offered profiles (the first), else the contract's."""
    if offered:
        q = offered[0]
        rel = (ReliabilityPolicy.BEST_EFFORT if str(q.get("reliability", "")).lower() == "best_effort"
               else ReliabilityPolicy.RELIABLE)
        dur = (DurabilityPolicy.TRANSIENT_LOCAL if str(q.get("durability", "")).lower() == "transient_local"
               else DurabilityPolicy.VOLATILE)
        depth = int(q.get("depth") or 0) or (fallback.depth if fallback is not None else 10)
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=rel, durability=dur)
    if fallback is not None:
        return fallback
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def load_raw(path, topics=None) -> list[tuple[int, str, bytes]]:
    """(log time ns, topic, cdr bytes) of the bag in log-time order (read with rosbags)."""
    from rosbags.highlevel import AnyReader

    from .bag import _need_finalised, typestore

    _need_finalised(path)
    want = {_topic(t) for t in topics} if topics else None
    out = []
    with AnyReader([Path(path)], default_typestore=typestore()) as reader:
        conns = [x for x in reader.connections if want is None or x.topic in want]
        if want is not None:
            missing = want - {x.topic for x in reader.connections}
            if missing:
                raise BagError(f"{path} has no topic(s) {sorted(missing)}; it has "
                               f"{sorted({x.topic for x in reader.connections})}")
        for conn, t, raw in reader.messages(connections=conns):
            out.append((int(t), conn.topic, bytes(raw)))
    return out


class Replayer(Node):
    """Publishes a bag's messages at their recorded pace (see module docstring)."""

    def __init__(self, path, topics=None, rate: float = 1.0, clock: str = "auto", clock_hz: float = 50.0,
                 loop: bool = False, wait_for=(), wait_timeout: float = 30.0, wait_count: int = 1,
                 trigger: str | None = None, delay: float = 0.0, delay_every: int = 1,
                 delay_topics=None, **kwargs):
        super().__init__("khalasi_replay", **kwargs)
        if not rate > 0:
            raise ValueError(f"--rate must be > 0, got {rate}")
        self.info = bag_info(path)
        self.messages = load_raw(path, topics)
        self.trigger = _topic(trigger) if trigger else None
        if self.trigger is not None:
            if any(t == self.trigger for _, t, _ in self.messages):
                raise ValueError(f"--trigger {trigger} cannot also be replayed; pass --topics without it")
            clock = "none"                    # the graph being driven owns its clock
        if not (delay >= 0 and delay_every >= 1):
            raise ValueError(f"--delay must be >= 0 and --delay-every >= 1, got {delay}, {delay_every}")
        if delay > 0 and self.trigger is None:
            raise ValueError("--delay needs --trigger (it holds a triggered stamp's messages)")
        self.delay_s = float(delay)
        self.delay_every = int(delay_every)
        self.delay_topics = {_topic(t) for t in delay_topics} if delay_topics else None
        self._held: list[tuple[float, str, bytes]] = []     # (wall due time, topic, data)
        self.rate = float(rate)
        self.loop = bool(loop)
        self.pubs = {}
        for name in sorted({t for _, t, _ in self.messages}):
            meta = self.info.topics[name]
            spec = contract_spec(name, "/")
            self.pubs[name] = self.create_publisher(msg_class(meta["type"]), name,
                                                    _qos_from_bag(meta["offered_qos"],
                                                                  spec.qos_profile if spec else None))
        has_clock = any(t == c.CLOCK for _, t, _ in self.messages)
        if clock == "auto":
            clock = "bag" if has_clock else "playback"
        self.clock_mode = clock
        self.clock_pub = None
        if clock != "none":
            if c.CLOCK in self.pubs:
                self.clock_pub = self.pubs[c.CLOCK]
            else:
                self.clock_pub = c.make_publisher(self, c.CLOCK)
        self._clock_ns = -1               # last published simulation time
        self.wait_for = [_topic(t) for t in wait_for]
        self.wait_timeout = float(wait_timeout)
        self.wait_count = int(wait_count)
        self.published = {t: 0 for t in self.pubs}
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._i = 0
        self._t_wall0 = None
        self._t_bag0 = self.messages[0][0] if self.messages else 0
        self._started = False
        self._deadline = time.monotonic() + self.wait_timeout
        self.done = not self.messages
        self._clock_timer = (self.create_timer(1.0 / clock_hz, self._on_clock, clock=self.steady)
                             if self.clock_pub is not None and clock_hz > 0 else None)
        if self.trigger is not None:
            self._by_stamp = self._index_by_stamp()
            spec = contract_spec(self.trigger, "/")
            if spec is None:
                raise ValueError(f"--trigger {trigger}: only contract topics (with a header) can trigger")
            self.create_subscription(spec.msg_type, self.trigger, self._on_trigger, spec.qos_profile)
            self._answered: set[int] = set()
            self.get_logger().info(f"answering {self.trigger}: {len(self._by_stamp)} stamps")
        self.get_logger().info(f"replaying {len(self.messages)} messages on {len(self.pubs)} topics from "
                               f"{path} at rate {self.rate}, clock {self.clock_mode}")

    # ---- trigger mode ----------------------------------------------------------------
    def _index_by_stamp(self) -> dict[int, list[tuple[str, bytes]]]:
        from .bag import deserialize_cdr, typestore

        ts = typestore()
        out: dict[int, list] = {}
        for _, topic, data in self.messages:
            msg = deserialize_cdr(ts, data, self.info.topics[topic]["type"])
            header = getattr(msg, "header", None)
            if header is None:
                continue
            out.setdefault(c.ns_from_time(header.stamp), []).append((topic, data))
        return out

    def _on_trigger(self, msg) -> None:
        try:
            stamp = c.stamp_ns(msg)
        except c.ContractError as e:
            self.get_logger().warning(f"unreadable {self.trigger} stamp: {e}")
            return
        if stamp in self._answered:
            return
        batch = self._by_stamp.get(stamp)
        if batch is None:
            self.get_logger().warning(f"the bag has nothing stamped t = {stamp / c.NS_PER_S} s",
                                      throttle_duration_sec=5.0)
            return
        self._answered.add(stamp)
        hold = self.delay_s > 0 and len(self._answered) % self.delay_every == 0
        due = time.monotonic() + self.delay_s
        for topic, data in batch:
            if hold and (self.delay_topics is None or topic in self.delay_topics):
                self._held.append((due, topic, data))
                continue
            self.pubs[topic].publish(data)
            self.published[topic] += 1
        self._check_done()

    def _check_done(self) -> None:
        if len(self._answered) == len(self._by_stamp) and not self._held:
            self.done = True

    def _release_held(self) -> float:
        """Publish the held messages that are due; returns the wall seconds until the next one."""
        now = time.monotonic()
        for item in [h for h in self._held if h[0] <= now]:
            self._held.remove(item)
            self.pubs[item[1]].publish(item[2])
            self.published[item[1]] += 1
        self._check_done()
        return min((h[0] - now for h in self._held), default=0.05)

    # ---- clock --------------------------------------------------------------------
    def _publish_clock(self, ns: int) -> None:
        if self.clock_pub is None or ns < self._clock_ns:
            return
        self._clock_ns = ns
        self.clock_pub.publish(c.clock_to_msg(c.time_from_ns(ns)))

    def _bag_now(self) -> int:
        if self._t_wall0 is None:
            return self._t_bag0
        return self._t_bag0 + int((time.monotonic() - self._t_wall0) * 1e9 * self.rate)

    def _on_clock(self) -> None:
        if not self._started:
            return
        if self.clock_mode == "playback":
            self._publish_clock(self._bag_now())
        elif self._clock_ns >= 0:
            self.clock_pub.publish(c.clock_to_msg(c.time_from_ns(self._clock_ns)))

    # ---- messages -------------------------------------------------------------------
    def _ready(self) -> bool:
        missing = [t for t in self.wait_for
                   if t in self.pubs and self.pubs[t].get_subscription_count() < self.wait_count]
        if not missing:
            return True
        if time.monotonic() >= self._deadline:
            self.get_logger().warning(f"starting although {missing} have no subscriber after {self.wait_timeout} s")
            return True
        return False

    def pump(self) -> float:
        """Publish every message that is due; returns the wall seconds until the next one."""
        if self.trigger is not None:
            return max(0.0, self._release_held())
        if self.done:
            return 0.05
        if not self._started:
            if not self._ready():
                return 0.02
            self._started = True
            self._t_wall0 = time.monotonic()
        now = self._bag_now()
        n = len(self.messages)
        while self._i < n and self.messages[self._i][0] <= now:
            t, topic, data = self.messages[self._i]
            if topic == c.CLOCK:
                if self.clock_mode == "bag":
                    from rclpy.serialization import deserialize_message
                    from rosgraph_msgs.msg import Clock as ClockMsg
                    self._publish_clock(c.ns_from_time(deserialize_message(data, ClockMsg).clock))
            else:
                self.pubs[topic].publish(data)
                self.published[topic] += 1
            self._i += 1
        if self._i >= n:
            if self.loop:
                self._i = 0
                self._t_wall0 = time.monotonic()
                self._clock_ns = -1
            else:
                self.done = True
                self.get_logger().info("replay finished: " + ", ".join(f"{t} {k}" for t, k in self.published.items()))
                return 0.05
        return max(0.0, (self.messages[self._i][0] - self._bag_now()) / 1e9 / self.rate)


def main(argv=None) -> int:
    from rclpy.utilities import remove_ros_args

    full = list(sys.argv if argv is None else argv)
    from khalasi_msgs_py.cli import CliParser, float_in, int_in

    ap = CliParser(prog="python -m khalasi_bringup replay", description=__doc__,
                   formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="bag directory")
    ap.add_argument("--rate", type=float_in(0.0, open_lo=True), default=1.0, help="playback speed factor (default 1)")
    ap.add_argument("--topics", nargs="+", default=None, help="only these topics (default: all)")
    ap.add_argument("--clock", choices=("auto", "bag", "playback", "none"), default="auto")
    ap.add_argument("--clock-hz", type=float_in(0.0, open_lo=True), default=50.0,
                    help="/clock timer rate, Hz (default 50)")
    ap.add_argument("--loop", action="store_true", help="start again at the end")
    ap.add_argument("--trigger", default=None, metavar="TOPIC",
                    help="lockstep driver mode: publish the bag's messages stamped t when TOPIC (e.g. odom) "
                         "brings stamp t, instead of at their recorded time")
    ap.add_argument("--delay", type=float_in(0.0), default=0.0, metavar="S",
                    help="with --trigger: hold every --delay-every-th stamp's messages S wall seconds")
    ap.add_argument("--delay-every", type=int_in(1), default=1, metavar="N",
                    help="which stamps --delay holds (default 1: all)")
    ap.add_argument("--delay-topics", nargs="+", default=None, metavar="TOPIC",
                    help="only these topics' messages are held (default: all)")
    ap.add_argument("--wait-for", nargs="+", default=[], metavar="TOPIC",
                    help="wait until these topics have a subscriber before starting")
    ap.add_argument("--wait-count", type=int_in(1), default=1,
                    help="subscribers each --wait-for topic needs (default 1)")
    ap.add_argument("--wait-timeout", type=float_in(0.0), default=30.0)
    ap.add_argument("--exit", action="store_true", help="exit when the bag is done (default: keep latched "
                                                        "topics alive until Ctrl-C)")
    args = ap.parse_args(remove_ros_args(full)[1:])
    if not (Path(args.bag).is_dir() and any(Path(args.bag).glob("*.mcap*"))):
        ap.error(f"argument bag: {args.bag} is not a bag folder (no .mcap file in it)")
    rclpy.init(args=full)
    node = None
    code = 0
    try:
        node = Replayer(args.bag, args.topics, args.rate, args.clock, args.clock_hz, args.loop, args.wait_for,
                        args.wait_timeout, args.wait_count, args.trigger, args.delay, args.delay_every,
                        args.delay_topics)
        ex = SingleThreadedExecutor()
        ex.add_node(node)

        def play():
            while rclpy.ok():
                ex.spin_once(timeout_sec=min(0.05, node.pump()))
                if args.exit and node.done:
                    break

        spin_to_shutdown(play)
    except KeyboardInterrupt:       # during start-up, before the spin
        pass
    except (BagError, ValueError) as e:
        print(f"replay: {e}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
