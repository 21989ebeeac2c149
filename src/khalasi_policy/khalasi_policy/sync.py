"""Which odometry stamp to answer, when, and with what: the policy node's decisions, without ROS.

The policy node gets, per control step t_k, an odometry message, a
reconstruction grid and (unless the sensor dropped it) a measured flow, all
stamped t_k and arriving in any order, plus a latched goal.
:class:`CommandSync` buffers them by stamp and answers every odometry stamp
exactly once:

* with the controller's thrust (``decide``) as soon as the odometry, grid and
  goal of that stamp are in and the measured flow of that stamp too; a
  measured flow that has not come ``measurement_wait`` s after the grid counts
  as dropped and the controller runs without it, and so does one the sensor
  said it has no sample for (:meth:`CommandSync.no_sample`: a dropout, no
  water), at once;
* with zero thrust when an input of that stamp was malformed, the goal is
  malformed, ``decide`` rejects the inputs (:class:`~khalasi_policy.pilot.InputError`)
  or fails, or the inputs are still incomplete ``input_timeout`` s after the
  odometry came;
* not at all when the stamp is more than ``max_age_ns`` behind the newest
  odometry or not newer than one already answered (superseded); a repeat of
  the newest odometry (``repeated_odometry``) and an input for an answered
  stamp (``late_inputs``) are counted and dropped.

Odometry that goes back in time clears every buffer but the goal.  When
odometry stops for ``input_timeout`` s after a non-zero command, one zero
command is sent (stamped with the last answered stamp).

Stamps are integer nanoseconds; ``now`` arguments are wall-clock seconds from
any monotonic clock, passed in so tests control time.  Effects go through the
``publish(stamp_ns, left, right)`` and ``warn(kind, text)`` callables; what
happened is counted in :attr:`CommandSync.counts`.
"""
from __future__ import annotations

from collections import Counter, OrderedDict
from typing import Callable

from .pilot import InputError

NS_PER_S = 1_000_000_000
PENDING_LIMIT = 200   # stamps of buffered inputs kept per stream


def _bounded_put(d: OrderedDict, key, value, limit: int = PENDING_LIMIT) -> None:
    d[key] = value
    d.move_to_end(key)
    while len(d) > limit:
        d.popitem(last=False)


def _t(stamp: int) -> str:
    return f"t = {stamp / NS_PER_S:.3f} s"


class CommandSync:
    """See the module docstring.

    ``decide(stamp, odom, grid, goal, flow) -> (left, right)`` runs the
    controller; ``odom`` has ``stamp_ns`` (a :class:`~khalasi_msgs_py.contract.VesselOdometry`),
    ``grid`` has ``stamp_ns`` (a :class:`~khalasi_msgs_py.contract.FlowGrid`), ``goal`` is
    ``(x, y)`` and ``flow`` ``(u, v)`` or None when dropped.
    """

    def __init__(self, decide: Callable, publish: Callable[[int, float, float], None],
                 warn: Callable[[str, str], None], max_age_ns: int, input_timeout: float,
                 measurement_wait: float, on_restart: Callable[[int], None] | None = None,
                 strict: bool = False):
        self.decide = decide
        self.strict = bool(strict)   # a controller that fails (not InputError) raises instead of flying zero
        self.publish = publish
        self.warn = warn
        self.on_restart = on_restart
        self.max_age_ns = int(max_age_ns)
        self.input_timeout = float(input_timeout)
        self.measurement_wait = float(measurement_wait)
        self.odoms: OrderedDict[int, object] = OrderedDict()
        self.odom_arrival: OrderedDict[int, float] = OrderedDict()
        self.flows: OrderedDict[int, tuple] = OrderedDict()
        self.grids: OrderedDict[int, object] = OrderedDict()
        self.grid_arrival: OrderedDict[int, float] = OrderedDict()
        self.bad: OrderedDict[int, str] = OrderedDict()
        self.goal: tuple | None = None
        self.goal_bad: str | None = None
        self.newest_odom = -1
        self.last_answered = -1
        self.last_odom_wall: float | None = None
        self.stopped_zero_sent = False
        self.last_command = (0.0, 0.0)
        self.counts: Counter = Counter()

    def _buffers(self) -> tuple[OrderedDict, ...]:
        return (self.odoms, self.odom_arrival, self.flows, self.grids, self.grid_arrival, self.bad)

    # ---- inputs -----------------------------------------------------------------------
    def odometry(self, odom, now: float) -> None:
        """A valid odometry message (``odom.stamp_ns``) arrived at wall time ``now``."""
        self.last_odom_wall = now
        self.stopped_zero_sent = False
        stamp = odom.stamp_ns
        if stamp == self.newest_odom:        # a repeat of the newest pose: it has (or will get) its one answer
            self.counts["repeated_odometry"] += 1
            return
        if stamp < self.newest_odom:
            self._restart(stamp)
        _bounded_put(self.odoms, stamp, odom)
        _bounded_put(self.odom_arrival, stamp, now)
        self.newest_odom = max(self.newest_odom, stamp)
        self._try(stamp)
        self._drop_superseded()

    def bad_odometry(self, stamp: int | None, err: Exception, now: float) -> None:
        """A malformed odometry message (``stamp`` None when even its header was unreadable)."""
        self.last_odom_wall = now
        self.stopped_zero_sent = False
        if stamp is not None:
            _bounded_put(self.odom_arrival, stamp, now)
            self.newest_odom = max(self.newest_odom, stamp)
        self.bad_input(stamp, "odometry", err)

    def _late(self, stamp: int) -> bool:
        """An input for a stamp already answered (late or repeated): counted, dropped."""
        if self.answered(stamp):
            self.counts["late_inputs"] += 1
            return True
        return False

    def measured_flow(self, stamp: int, uv: tuple) -> None:
        if self._late(stamp):
            return
        _bounded_put(self.flows, stamp, uv)
        self._try(stamp)

    def no_sample(self, stamp: int) -> None:
        """The sensor has no sample for ``stamp`` (dropout, no water): answer without waiting for one."""
        if self._late(stamp):
            return
        if stamp not in self.flows:          # a sample that did come wins over a contradicting "none"
            _bounded_put(self.flows, stamp, None)
            self.counts["no_sample"] += 1
            self._try(stamp)

    def grid(self, grid, now: float) -> None:
        """A complete (paired) reconstruction grid (``grid.stamp_ns``)."""
        if self._late(grid.stamp_ns):
            return
        _bounded_put(self.grids, grid.stamp_ns, grid)
        _bounded_put(self.grid_arrival, grid.stamp_ns, now)
        self._try(grid.stamp_ns)

    def bad_input(self, stamp: int | None, kind: str, err: Exception) -> None:
        """An input of ``stamp`` was malformed: that stamp is answered with zero thrust."""
        self.counts[f"bad_{kind}"] += 1
        self.warn(f"bad_{kind}", f"malformed {kind}: {err}")
        if stamp is not None:
            _bounded_put(self.bad, stamp, f"malformed {kind}: {err}")
            self._try(stamp)

    def set_goal(self, goal: tuple) -> None:
        self.goal = goal
        self.goal_bad = None
        for stamp in list(self.odoms):
            self._try(stamp)

    def bad_goal(self, err: Exception) -> None:
        """A malformed goal: zero thrust until a valid one comes."""
        self.goal = None
        self.goal_bad = str(err)
        self.counts["bad_goal"] += 1
        self.warn("bad_goal", f"malformed goal, flying zero thrust until a valid one comes: {err}")

    def _restart(self, stamp: int) -> None:
        self.counts["restarts"] += 1
        for d in self._buffers():
            d.clear()
        self.newest_odom = -1
        self.last_answered = -1
        if self.on_restart is not None:
            self.on_restart(stamp)

    # ---- decisions ---------------------------------------------------------------------
    def answered(self, stamp: int) -> bool:
        return stamp <= self.last_answered

    def _answer(self, stamp: int, left: float, right: float, kind: str) -> None:
        self.publish(stamp, left, right)
        self.last_command = (left, right)
        self.last_answered = max(self.last_answered, stamp)
        self.counts[kind] += 1
        for d in self._buffers():
            for k in [k for k in d if k <= stamp]:
                del d[k]

    def _zero(self, stamp: int, reason: str, kind: str) -> None:
        self.warn(kind, f"zero thrust for {_t(stamp)}: {reason}")
        self._answer(stamp, 0.0, 0.0, "zero_" + kind)

    def _try(self, stamp: int | None, timed_out: bool = False) -> None:
        """Answer ``stamp`` if its inputs are complete (or it must be zeroed); else wait."""
        if stamp is None or self.answered(stamp):
            return
        if stamp not in self.odom_arrival:
            return                                   # no odometry yet: nothing to answer
        if self.newest_odom - stamp > self.max_age_ns:
            self.counts["dropped_old"] += 1
            self.warn("old", f"inputs for {_t(stamp)} are more than "
                             f"{self.max_age_ns / NS_PER_S} s behind the newest odometry: dropped")
            return
        if stamp in self.bad:
            self._zero(stamp, self.bad[stamp], "bad_input")
            return
        if self.goal_bad is not None:
            self._zero(stamp, f"malformed goal: {self.goal_bad}", "bad_input")
            return
        od, grid, flow = self.odoms.get(stamp), self.grids.get(stamp), self.flows.get(stamp)
        known = stamp in self.flows            # a sample, or the sensor's "no sample" (None)
        if od is None or grid is None or self.goal is None or (not known and not timed_out):
            return
        try:
            left, right = self.decide(stamp, od, grid, self.goal, flow)
        except InputError as e:
            self._zero(stamp, str(e), "mismatch")
            return
        except Exception as e:  # the controller itself failed: never crash, never hold thrust
            if self.strict:
                raise
            self._zero(stamp, f"policy error {type(e).__name__}: {e}", "policy_error")
            return
        if flow is None and not known:
            self.counts["flow_dropped"] += 1
            self.warn("flow_dropped", f"no measured flow for {_t(stamp)} after {self.measurement_wait} s: "
                                      "using the reconstruction at the vessel")
        self._answer(stamp, left, right, "policy")

    def _drop_superseded(self) -> None:
        for d in self._buffers():
            for k in [k for k in d if self.newest_odom - k > self.max_age_ns]:
                if d is self.odom_arrival and not self.answered(k):
                    self.counts["dropped_old"] += 1
                del d[k]

    def _missing(self, stamp: int) -> str:
        miss = [name for name, ok in (("odometry", stamp in self.odoms), ("reconstruction", stamp in self.grids),
                                      ("goal", self.goal is not None), ("measured flow", stamp in self.flows))
                if not ok]
        return "no " + ", no ".join(miss) if miss else "incomplete inputs"

    def tick(self, now: float) -> None:
        """The watchdog: apply the measurement wait and the input / odometry timeouts at wall time ``now``."""
        for stamp in list(self.grid_arrival):
            if (not self.answered(stamp) and stamp not in self.flows
                    and now - self.grid_arrival.get(stamp, now) >= self.measurement_wait):
                self._try(stamp, timed_out=True)
        for stamp, t_arr in list(self.odom_arrival.items()):
            if self.answered(stamp) or stamp not in self.odom_arrival:
                continue
            if now - t_arr >= self.input_timeout:
                self._zero(stamp, f"{self._missing(stamp)} after {self.input_timeout} s", "missing_input")
        if (self.last_odom_wall is not None and not self.stopped_zero_sent and self.last_answered >= 0
                and self.last_command != (0.0, 0.0) and now - self.last_odom_wall >= self.input_timeout):
            self.stopped_zero_sent = True
            self.warn("odom_stopped", f"no odometry for {self.input_timeout} s: zero thrust")
            self.publish(self.last_answered, 0.0, 0.0)
            self.last_command = (0.0, 0.0)
            self.counts["zero_stopped"] += 1

    def summary(self) -> str:
        return ", ".join(f"{k} {v}" for k, v in sorted(self.counts.items())) or "no commands"
