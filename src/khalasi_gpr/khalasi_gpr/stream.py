"""Pairing measurements with odometry, robustly: what the GPR node does, without ROS.

The env reconstructs once per control step k: the flow measured at the
vessel's pose p_k (if the sensor gave one) joins the window, then the map is
predicted around p_k.  Over ROS the pose arrives on ``odom`` and the
measurement on ``flow/measured``, both stamped t_k, in either order.
:class:`ReconstructionStream` turns those two streams back into the env's
sequence of updates, one per odometry stamp, in stamp order:

* odometry t_k and a finite measurement t_k -> add ``(p_k, t_k, u, v)``,
  predict around p_k;
* odometry t_k and no usable measurement (the sensor dropped it, it was
  NaN/inf or malformed, or it has not come ``measurement_wait`` wall seconds
  after the odometry, or a newer odometry came first) -> predict around p_k
  without adding (an empty window gives the prior-only grid);
* a measurement older than the last update (late, duplicated, out of order)
  is dropped; one whose odometry never comes (a newer odometry arrived first,
  or ``pairing_timeout`` wall seconds passed) is dropped;
* a pose more than ``max_pose_speed`` m/s (over the stamp difference) from the
  previous one is a jump (a broken or hostile pose): its sample is kept out
  of the window, its grid still goes out around it; the first pose after an
  episode end or a time reset is exempt (a simulator puts the vessel back);
* odometry going back in time (a replay restarting; one publisher's messages
  arrive in order, so this is never reordering) empties the window;
* the end of an episode (a final ``mission/status`` at t_k) empties the
  window before the first update after t_k, as the env resets its window
  with the episode (``mark_episode_end``).

Every drop is counted in :attr:`ReconstructionStream.counts` (keys in
:data:`COUNT_KEYS`).  Stamps are integer nanoseconds; ``now`` arguments are
wall-clock seconds (any monotonic clock), passed in so tests control time.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from .reconstructor import FlowReconstructor

NS_PER_S = 1_000_000_000

#: What :attr:`ReconstructionStream.counts` counts.
COUNT_KEYS = (
    "grids",              # updates produced (one per odometry stamp)
    "samples",            # measurements added to the window
    "no_measurement",     # updates without a sample (dropout, late, rejected)
    "no_sample",          # the sensor said it has no sample for a stamp (dropout, no water)
    "pose_jumps",         # poses implying more than max_pose_speed from the previous one: sample kept out
    "non_finite",         # measurements with NaN/inf dropped
    "malformed",          # measurements that broke the contract otherwise
    "bad_odometry",       # odometry messages rejected
    "out_of_order",       # measurements older than the last update (late / repeated)
    "no_odometry",        # measurements whose odometry never came
    "duplicate_odometry",  # a second odometry with the newest stamp
    "time_resets",        # odometry went back in time: window emptied
    "episode_resets",     # an episode ended: window emptied
)


@dataclass(frozen=True)
class GridUpdate:
    """One reconstruction to publish: stamp, centre (m) and (2, N, N) mean/std (m/s)."""

    stamp_ns: int
    cx: float
    cy: float
    mean: np.ndarray
    std: np.ndarray
    added: bool           # whether this stamp's measurement joined the window
    window: int           # samples in the window after the update


class ReconstructionStream:
    """See the module docstring."""

    def __init__(self, reconstructor: FlowReconstructor, measurement_wait: float = 0.25,
                 pairing_timeout: float = 2.0, pending_limit: int = 200, max_pose_speed: float = math.inf):
        if not measurement_wait >= 0 or not pairing_timeout >= 0 or pending_limit < 1:
            raise ValueError(f"invalid stream settings: measurement_wait={measurement_wait}, "
                             f"pairing_timeout={pairing_timeout}, pending_limit={pending_limit}")
        self.rec = reconstructor
        self.measurement_wait = float(measurement_wait)
        self.pairing_timeout = float(pairing_timeout)
        self.pending_limit = int(pending_limit)
        self.max_pose_speed = float(max_pose_speed)
        self._prev_pose: tuple[int, float, float] | None = None   # (stamp, x, y) of the previous odometry
        self._jumped: set[int] = set()                            # stamps whose pose jumped
        self.counts: Counter = Counter({k: 0 for k in COUNT_KEYS})
        self._odoms: dict[int, tuple[float, float, float]] = {}     # stamp -> (x, y, arrival)
        self._meas: dict[int, tuple[float, float, float]] = {}      # stamp -> (u, v, arrival)
        self.newest_odom: int | None = None
        self.last_update: int | None = None
        self._episode_end: int | None = None

    # ---- inputs ---------------------------------------------------------------------
    def on_odometry(self, stamp_ns: int, x: float, y: float, now: float) -> list[GridUpdate]:
        """A (validated, finite) vessel pose at ``stamp_ns``."""
        out: list[GridUpdate] = []
        if self.newest_odom is not None and stamp_ns < self.newest_odom:
            self._restart(stamp_ns)
        elif self.newest_odom is not None and stamp_ns == self.newest_odom:
            self.counts["duplicate_odometry"] += 1
            return out
        self.newest_odom = stamp_ns
        prev, self._prev_pose = self._prev_pose, (stamp_ns, float(x), float(y))
        if prev is not None and not self._exempt(prev[0]):
            dt = (stamp_ns - prev[0]) / NS_PER_S
            if math.hypot(x - prev[1], y - prev[2]) > self.max_pose_speed * dt:
                self.counts["pose_jumps"] += 1
                self._jumped.add(stamp_ns)
        # older odometry still waiting for its measurement: a newer pose came first
        for s in sorted(k for k in self._odoms if k < stamp_ns):
            out += self._update(s, None)
        # measurements older than this pose whose own pose never came
        for s in [k for k in self._meas if k < stamp_ns]:
            del self._meas[s]
            self.counts["no_odometry"] += 1
        self._odoms[stamp_ns] = (float(x), float(y), now)
        if stamp_ns in self._meas:
            u, v, _ = self._meas.pop(stamp_ns)
            out += self._update(stamp_ns, None if u is None else (u, v))   # None: known to have no sample
        return out

    def on_measurement(self, stamp_ns: int, u: float, v: float, now: float) -> list[GridUpdate]:
        """A measured flow (u, v) m/s at ``stamp_ns``; non-finite values are dropped and counted."""
        if not (np.isfinite(u) and np.isfinite(v)):
            return self.on_bad_measurement(stamp_ns, "non_finite")
        if self.last_update is not None and stamp_ns <= self.last_update:
            self.counts["out_of_order"] += 1
            return []
        if stamp_ns in self._odoms:
            out = [g for s in sorted(k for k in self._odoms if k < stamp_ns) for g in self._update(s, None)]
            return out + self._update(stamp_ns, (float(u), float(v)))
        if self.newest_odom is not None and stamp_ns < self.newest_odom:
            self.counts["no_odometry"] += 1          # its pose was skipped: odometry arrives in order
            return []
        if stamp_ns in self._meas and self._meas[stamp_ns][0] is not None:
            self.counts["out_of_order"] += 1         # a second sample for one stamp: keep the first
            return []
        self._meas[stamp_ns] = (float(u), float(v), now)
        while len(self._meas) > self.pending_limit:
            del self._meas[min(self._meas)]
            self.counts["no_odometry"] += 1
        return []

    def on_bad_measurement(self, stamp_ns: int | None, kind: str = "malformed",
                           now: float | None = None) -> list[GridUpdate]:
        """A measurement that cannot be used (``kind`` in COUNT_KEYS); its pose's update goes out now.

        Before its pose has come, the stamp is remembered as having no sample (a valid sample for it
        that comes later still wins), so the update goes out as soon as the pose does, not after
        ``measurement_wait``.
        """
        self.counts[kind] += 1
        if stamp_ns is None:
            return []
        if stamp_ns in self._odoms:
            out = [g for s in sorted(k for k in self._odoms if k < stamp_ns) for g in self._update(s, None)]
            return out + self._update(stamp_ns, None)
        newer = (self.last_update is None or stamp_ns > self.last_update) and (
            self.newest_odom is None or stamp_ns > self.newest_odom)
        if newer and stamp_ns not in self._meas:
            self._meas[stamp_ns] = (None, None, now if now is not None else self._latest_arrival())
            while len(self._meas) > self.pending_limit:
                del self._meas[min(self._meas)]
                self.counts["no_odometry"] += 1
        return []

    def _latest_arrival(self) -> float:
        return max((t for _, _, t in self._odoms.values()), default=0.0)

    def on_no_sample(self, stamp_ns: int, now: float | None = None) -> list[GridUpdate]:
        """The sensor has no sample for ``stamp_ns`` (dropout, no water): its pose's update goes out now."""
        return self.on_bad_measurement(stamp_ns, "no_sample", now)

    def _exempt(self, prev_stamp: int) -> bool:
        return self._episode_end is not None and prev_stamp <= self._episode_end

    def on_bad_odometry(self) -> None:
        self.counts["bad_odometry"] += 1

    def mark_episode_end(self, stamp_ns: int) -> None:
        """The episode ended at ``stamp_ns``: the next update after it starts from an empty window."""
        self._episode_end = int(stamp_ns)

    def poll(self, now: float) -> list[GridUpdate]:
        """Updates whose measurement did not come in time; expire unpaired measurements."""
        out: list[GridUpdate] = []
        for s in sorted(self._odoms):
            if s in self._odoms and now - self._odoms[s][2] >= self.measurement_wait:
                out += [g for k in sorted(k for k in self._odoms if k < s) for g in self._update(k, None)]
                out += self._update(s, None)
        for s in [k for k, (_, _, t) in self._meas.items() if now - t >= self.pairing_timeout]:
            del self._meas[s]
            self.counts["no_odometry"] += 1
        return out

    # ---- internals --------------------------------------------------------------------
    def _restart(self, stamp_ns: int) -> None:
        self.rec.reset()
        self._prev_pose = None
        self._jumped.clear()
        self.counts["time_resets"] += 1
        self._odoms.clear()
        for s in [k for k in self._meas if k > stamp_ns]:
            del self._meas[s]
        self.last_update = None
        self._episode_end = None

    def _update(self, stamp_ns: int, sample) -> list[GridUpdate]:
        x, y, _ = self._odoms.pop(stamp_ns)
        if self._episode_end is not None and stamp_ns > self._episode_end:
            self.rec.reset()
            self._episode_end = None
            self.counts["episode_resets"] += 1
        if stamp_ns in self._jumped:
            self._jumped.discard(stamp_ns)
            sample = None
        if sample is not None:
            self.rec.add(x, y, stamp_ns / NS_PER_S, sample[0], sample[1])
            self.counts["samples"] += 1
        else:
            self.counts["no_measurement"] += 1
        mean, std = self.rec.predict(x, y)
        self.last_update = stamp_ns
        self.counts["grids"] += 1
        return [GridUpdate(stamp_ns, x, y, mean, std, sample is not None, len(self.rec))]

    @property
    def pending(self) -> tuple[int, int]:
        """(odometry waiting for a measurement, measurements waiting for odometry)."""
        return len(self._odoms), len(self._meas)
