"""The recorder: serialized subscriptions straight into a rosbag2 MCAP bag (no rosbag2 needed).

    python -m khalasi_bringup record --out runs/bag1 [TOPIC ...] [--ros-args ...]

All contract topics by default.  Every subscription is ``raw=True`` (the
callback gets the CDR bytes, nothing is deserialised) and is written with its
receive time as the log time, as ``ros2 bag record`` does.  Subscription QoS:
the contract's reliability and durability (so latched topics such as ``goal``
are caught from a late start) with a deeper history (``--depth``, default
1000) so a slow disk cannot drop samples.  The channel's
``offered_qos_profiles`` are the publishers' own profiles as discovered.

Topics that are not in the contract are recorded too once a publisher appears
(the type comes from the ROS graph).  The recorder reports when every topic
has a publisher ("matched"), and ``--status-file`` writes a small JSON
(publisher counts per topic, messages written) every 0.2 s so a supervisor
(the mission runner) can wait for matching before it starts the data flow.
SIGINT / SIGTERM finalise the bag (summary, ``metadata.yaml``); a SIGKILL
leaves the chunks written so far (see :mod:`khalasi_bringup.bag`; repair with
``python -m khalasi_bringup reindex DIR``).
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from pathlib import Path

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from khalasi_msgs_py import contract
from khalasi_msgs_py.node_utils import spin_to_shutdown

from .bag import DEFAULT_CHUNK_BYTES, DEFAULT_FLUSH_INTERVAL, BagWriter

DEFAULT_TOPICS = tuple(t.name for t in contract.TOPICS)


def _qos_time(d) -> QosTime:
    ns = int(d.nanoseconds)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def rclpy_qos_to_bag(q: QoSProfile) -> Qos:
    """rclpy QoSProfile -> the rosbags Qos stored as ``offered_qos_profiles``."""
    return Qos(history=QosHistory(int(q.history)), depth=int(q.depth),
               reliability=QosReliability(int(q.reliability)), durability=QosDurability(int(q.durability)),
               deadline=_qos_time(q.deadline), lifespan=_qos_time(q.lifespan),
               liveliness=QosLiveliness(int(q.liveliness)),
               liveliness_lease_duration=_qos_time(q.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions))


def msg_class(type_name: str):
    """``pkg/msg/Type`` -> the rclpy message class."""
    parts = type_name.split("/")
    if len(parts) != 3:
        raise ValueError(f"not a ROS type name: {type_name!r}")
    return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])


def contract_spec(topic: str, namespace: str):
    """The contract row for a topic as typed or as resolved in ``namespace`` (None if not a contract topic)."""
    if topic in contract.TOPIC_SPECS:
        return contract.TOPIC_SPECS[topic]
    ns = namespace.rstrip("/") + "/"
    if topic.startswith(ns) and topic[len(ns):] in contract.TOPIC_SPECS:
        return contract.TOPIC_SPECS[topic[len(ns):]]
    # a vessel's topic in its own namespace (a fleet's /boat1/odom): the longest contract name it ends with
    found = [name for name in contract.TOPIC_SPECS if not name.startswith("/") and topic.endswith("/" + name)]
    return contract.TOPIC_SPECS[max(found, key=len)] if found else None


class Recorder(Node):
    """Subscribes (raw) to the requested topics and writes a bag (see module docstring)."""

    def __init__(self, out, topics=DEFAULT_TOPICS, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 flush_interval: float = DEFAULT_FLUSH_INTERVAL, custom_data: dict | None = None,
                 status_file=None, depth: int = 1000, **kwargs):
        super().__init__("khalasi_recorder", **kwargs)
        self.bag = BagWriter(out, chunk_bytes=chunk_bytes, flush_interval=flush_interval,
                             custom_data=custom_data)
        self.depth = int(depth)
        self.status_file = Path(status_file) if status_file else None
        self._subs: dict[str, object] = {}          # resolved name -> subscription
        self._types: dict[str, str] = {}            # resolved name -> pkg/msg/Type
        self._default_qos: dict[str, QoSProfile] = {}
        self._waiting: dict[str, str] = {}           # resolved name -> as typed (type not known yet)
        self._matched_logged = False
        self._t0 = time.monotonic()
        for t in dict.fromkeys(topics):              # keep order, drop duplicates
            self._want(t)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(0.2, self._tick, clock=steady)
        self.get_logger().info(f"recording {len(self._subs) + len(self._waiting)} topics into {self.bag.path}")

    # ---- subscriptions ------------------------------------------------------------
    def _want(self, topic: str) -> None:
        resolved = self.resolve_topic_name(topic)
        spec = contract_spec(topic, self.get_namespace()) or contract_spec(resolved, self.get_namespace())
        if spec is None:
            self._waiting[resolved] = topic
            return
        base = spec.qos_profile
        self._subscribe(resolved, spec.msg_type, spec.type_name, base)

    def _subscribe(self, resolved: str, cls, type_name: str, base: QoSProfile) -> None:
        q = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(self.depth, base.depth),
                       reliability=base.reliability, durability=base.durability)
        self._types[resolved] = type_name
        self._default_qos[resolved] = base

        def callback(data, info, topic=resolved):
            self._on_message(topic, data, info)

        self._subs[resolved] = self.create_subscription(cls, resolved, callback, q, raw=True)

    def _discover(self) -> None:
        if not self._waiting:
            return
        known = dict(self.get_topic_names_and_types())
        for resolved in list(self._waiting):
            types = known.get(resolved)
            if not types:
                continue
            pubs = self.get_publishers_info_by_topic(resolved)
            if not pubs:
                continue
            base = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                              reliability=(ReliabilityPolicy.RELIABLE
                                           if all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                                                  for p in pubs) else ReliabilityPolicy.BEST_EFFORT),
                              durability=(DurabilityPolicy.TRANSIENT_LOCAL
                                          if all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                                 for p in pubs) else DurabilityPolicy.VOLATILE))
            try:
                cls = msg_class(types[0])
            except (ImportError, AttributeError, ValueError) as e:
                self.get_logger().error(f"cannot record {resolved}: type {types[0]} not importable ({e})")
                del self._waiting[resolved]
                continue
            del self._waiting[resolved]
            self._subscribe(resolved, cls, types[0], base)
            self.get_logger().info(f"found {resolved} [{types[0]}]")

    def _offered(self, topic: str) -> list[Qos]:
        try:
            pubs = self.get_publishers_info_by_topic(topic)
        except Exception:  # noqa: BLE001 - graph queries fail during shutdown
            pubs = []
        if pubs:
            return [rclpy_qos_to_bag(p.qos_profile) for p in pubs]
        return [rclpy_qos_to_bag(self._default_qos[topic])]

    def _on_message(self, topic: str, data: bytes, info) -> None:
        if not self.bag.has_topic(topic):
            self.bag.add_topic(topic, self._types[topic], self._offered(topic))
        t = info.get("received_timestamp") if isinstance(info, dict) else None
        self.bag.write(topic, int(t) if t else time.time_ns(), data)

    # ---- housekeeping -------------------------------------------------------------
    def publisher_counts(self) -> dict[str, int]:
        out = {t: s.get_publisher_count() for t, s in self._subs.items()}
        out.update({t: 0 for t in self._waiting})
        return out

    def _tick(self) -> None:
        self._discover()
        self.bag.maybe_flush()
        counts = self.publisher_counts()
        if not self._matched_logged and counts and all(n > 0 for n in counts.values()):
            self._matched_logged = True
            self.get_logger().info(f"matched: every topic has a publisher after "
                                   f"{time.monotonic() - self._t0:.2f} s")
        self.write_status(counts)

    def write_status(self, pub_counts=None, final: bool = False) -> None:
        if self.status_file is None:
            return
        status = {"publishers": pub_counts if pub_counts is not None else self.publisher_counts(),
                  "messages": self.bag.counts(), "message_count": self.bag.message_count,
                  "chunks_flushed": self.bag.chunks_flushed, "final": final, "bag": str(self.bag.path)}
        tmp = self.status_file.with_suffix(self.status_file.suffix + ".tmp")
        tmp.write_text(json.dumps(status))
        os.replace(tmp, self.status_file)

    def finish(self) -> dict[str, int]:
        """Finalise the bag: topics that got nothing are listed with count 0, as rosbag2 does."""
        for topic in self._subs:
            if not self.bag.has_topic(topic):
                self.bag.add_topic(topic, self._types[topic], self._offered(topic))
        self.bag.close()
        counts = self.bag.counts()
        self.write_status({t: 0 for t in counts}, final=True)
        return counts


def build_parser() -> argparse.ArgumentParser:
    from khalasi_msgs_py.cli import CliParser, float_in, int_in

    ap = CliParser(prog="python -m khalasi_bringup record", description=__doc__,
                   formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("topics", nargs="*", help="topics to record (default: every contract topic)")
    ap.add_argument("--out", "-o", required=True, help="bag directory to create (must not exist)")
    ap.add_argument("--chunk-bytes", type=int_in(1), default=DEFAULT_CHUNK_BYTES,
                    help="close an MCAP chunk at this size (default %(default)s)")
    ap.add_argument("--flush-interval", type=float_in(0.0, open_lo=True), default=DEFAULT_FLUSH_INTERVAL,
                    help="close the open chunk and flush at least this often, s (default %(default)s)")
    ap.add_argument("--depth", type=int_in(1), default=1000, help="subscription history depth (default %(default)s)")
    ap.add_argument("--meta", action="append", default=[], metavar="KEY=VALUE",
                    help="custom_data entry for metadata.yaml (repeatable)")
    ap.add_argument("--status-file", default=None, help="JSON status file rewritten every 0.2 s")
    return ap


def main(argv=None) -> int:
    from rclpy.utilities import remove_ros_args

    args_ros = list(sys.argv if argv is None else argv)
    ap = build_parser()
    args = ap.parse_args(remove_ros_args(args_ros)[1:])
    if Path(args.out).exists():
        ap.error(f"argument --out: {args.out} exists already; allowed: a new folder (bags are never overwritten)")
    custom = {}
    for kv in args.meta:
        if "=" not in kv:
            ap.error(f"argument --meta: needs KEY=VALUE, got {kv!r}")
        k, v = kv.split("=", 1)
        custom[k] = v
    rclpy.init(args=args_ros)
    node = None
    code = 0
    try:
        node = Recorder(args.out, args.topics or DEFAULT_TOPICS, chunk_bytes=args.chunk_bytes,
                        flush_interval=args.flush_interval, custom_data=custom, status_file=args.status_file,
                        depth=args.depth)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spin_to_shutdown(executor.spin)
    except KeyboardInterrupt:       # during start-up, before the spin
        pass
    except Exception as e:  # noqa: BLE001 - report, still finalise what was written
        print(f"recorder: {type(e).__name__}: {e}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            counts = node.finish()
            total = sum(counts.values())
            lines = "\n".join(f"  {t}: {n}" for t, n in counts.items())
            print(f"recorder: wrote {total} messages to {node.bag.path}\n{lines}", flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
