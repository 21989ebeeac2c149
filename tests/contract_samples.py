"""Sample messages of every contract topic, built only through the contract.

Imported by tests/test_contract.py (expected values) and run as a script by
the same test as the *publishing* process:

    python tests/contract_samples.py   # publishes every sample, then waits for SIGINT

The publisher waits until every stream topic has a subscriber before sending
(reliable QoS then delivers everything); the latched goal is published at
start-up, before anyone listens, to exercise transient-local delivery.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from khalasi_msgs_py import contract as c

GRID_SEED = 7


def sample_grid(shape=(5, 7)):
    rng = np.random.default_rng(GRID_SEED)
    mean = rng.normal(0.0, 0.5, size=(*shape, 2)).astype(np.float32)
    std = np.abs(rng.normal(0.0, 0.1, size=(*shape, 2))).astype(np.float32)
    return mean, std


def sample_values() -> dict[str, list]:
    """Plain values per topic (what the subscriber must decode)."""
    mean, std = sample_grid()
    return {
        c.CLOCK: [0.0, 0.5, 1234.5],
        c.ODOM: [(0.5, 12.25, 47.125, 0.3, 0.75, -0.05), (1.0, 299.9, 0.01, -3.1, -0.2, 0.5),
                 (1.5, 0.0, 100.0, math.pi, 0.0, 0.0)],
        c.FLOW_MEASURED: [(0.5, 0.41, -0.07), (1.0, -0.8, 0.33)],
        c.FLOW_TRUE: [(0.5, 0.4, -0.06), (1.0, math.nan, math.nan)],
        c.FLOW_RECONSTRUCTION: [(2.5, mean, std, (61.3, 48.7), 2.0)],
        c.GOAL: [(0.0, 290.0, 50.0)],
        c.THRUST_COMMAND: [(0.5, 10.0, -5.0), (1.0, math.nan, 3.25), (1.5, 12.0, -7.5)],
        c.ENERGY: [(1.0, c.EnergyReport(4.5, 37.5, 2.5, 12.5))],
        c.MISSION_STATUS: [(0.5 * (i + 1), c.MissionStatus(s, i * 10, i, 1.5 * i, i, 2 * i, 3 * i))
                           for i, s in enumerate(c.MISSION_STATES)],
        c.MARKERS: [(3.0, (290.0, 50.0, 5.0), ([10.0, 11.0, 12.5], [50.0, 50.5, 51.0]),
                     ([0.0, 10.0], [0.0, 0.0], [0.5, math.nan], [0.1, 0.0]))],
    }


def sample_messages() -> dict[str, list]:
    """The messages per topic, built from :func:`sample_values` via the contract."""
    v = sample_values()
    msgs: dict[str, list] = {}
    msgs[c.CLOCK] = [c.clock_to_msg(t) for t in v[c.CLOCK]]
    msgs[c.ODOM] = [c.odom_to_msg(*o) for o in v[c.ODOM]]
    msgs[c.FLOW_MEASURED] = [c.flow_to_msg(t, u, w) for t, u, w in v[c.FLOW_MEASURED]]
    msgs[c.FLOW_TRUE] = [c.flow_to_msg(t, u, w, allow_nan=True) for t, u, w in v[c.FLOW_TRUE]]
    imgs, infos = [], []
    for t, mean, std, centre, res in v[c.FLOW_RECONSTRUCTION]:
        img, info = c.grid_to_msg(mean, std, centre, res, t)
        imgs.append(img)
        infos.append(info)
    msgs[c.FLOW_RECONSTRUCTION] = imgs
    msgs[c.FLOW_RECONSTRUCTION_INFO] = infos
    msgs[c.GOAL] = [c.goal_to_msg(t, x, y) for t, x, y in v[c.GOAL]]
    msgs[c.THRUST_COMMAND] = [c.thrust_to_msg(*th) for th in v[c.THRUST_COMMAND]]
    msgs[c.ENERGY] = [c.energy_to_msg(t, e) for t, e in v[c.ENERGY]]
    msgs[c.MISSION_STATUS] = [c.status_to_msg(t, s) for t, s in v[c.MISSION_STATUS]]
    msgs[c.MARKERS] = [c.markers_msg([c.goal_marker(t, *g), c.trajectory_marker(t, *traj),
                                      c.flow_arrows_marker(t, *arrows)])
                       for t, g, traj, arrows in v[c.MARKERS]]
    return msgs


def main() -> int:
    import rclpy

    from khalasi_msgs_py.testing import wait_for_subscribers

    rclpy.init(args=sys.argv)
    node = rclpy.create_node("contract_sample_publisher")
    msgs = sample_messages()
    pubs = {name: c.make_publisher(node, name) for name in msgs}
    for m in msgs[c.GOAL]:          # latched: before any subscriber exists
        pubs[c.GOAL].publish(m)
    streams = [n for n in msgs if n != c.GOAL]
    try:
        for name in streams:
            if not wait_for_subscribers(pubs[name], 1, timeout=30.0):
                print(f"no subscriber on {name}", flush=True)
                return 2
        for name in streams:
            for m in msgs[name]:
                pubs[name].publish(m)
        print("published", flush=True)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:  # keep the writers alive for (re)delivery
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
