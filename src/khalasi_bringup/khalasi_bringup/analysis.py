"""Analyse a recorded mission bag without ROS: ``python -m khalasi_bringup analyze DIR``.

Reads the bag with rosbags (or ``--reader mcap``: mcap + mcap_ros2) and
decodes every message with the contract's own conversions.  Per episode
(``mission/status`` carries the episode index; the thrusters node's stamps
keep increasing across episodes) it reports:

* the final state (``reached`` or why not: left_domain, collided, timed_out;
  ``incomplete`` when the bag ends mid-episode), steps, the final distance to
  the goal and the thrusters node's counters (bad / missed commands, missing
  flow);
* both energy measures from ``energy`` (thrust impulse N s, electrical J, the
  thrusters node's own bookkeeping), path length from ``odom``, and the
  per-step thrust commands (``thrust/command``: mean |T| per side, peak).

It writes ``analysis.json`` and ``analysis.png`` (into the bag directory
unless ``--out``): the trajectory over the flow (speed at the episode's start
time, streamlines) coloured by the energy spent per step (the paper's Fig. 5
style), and thrust and cumulative energy against time.  The flow comes from
the bag's ``custom_data`` (``flow``, ``time_offset``; the mission runner
writes them) or ``--flow``; without one the trajectory is drawn alone.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from khalasi_msgs_py import contract as c

from .bag import BagError, bag_info, read_messages, read_messages_mcap

TOPICS = (c.ODOM, c.ENERGY, c.MISSION_STATUS, c.THRUST_COMMAND, c.GOAL, c.MARKERS, c.FLOW_MEASURED, c.FLOW_TRUE)


def _abs(name: str) -> str:
    return name if name.startswith("/") else "/" + name


@dataclass
class EpisodeReport:
    episode: int
    state: str
    reached: bool
    steps: int
    thrust_impulse: float          # N s
    electrical: float              # J
    path_length: float             # m
    duration: float                # s of message time
    start: list
    final: list
    goal: list | None
    distance_to_goal: float
    bad_commands: int
    missed_commands: int
    missing_flow: int
    commands: int
    thrust_left_mean_abs: float    # N
    thrust_right_mean_abs: float   # N
    thrust_peak: float             # N
    t_start: float                 # s (message time of the first pose)

    def line(self) -> str:
        why = "reached the goal" if self.reached else f"did not reach the goal: {self.state}"
        return (f"episode {self.episode}: {why} after {self.steps} steps ({self.duration:.1f} s), "
                f"thrust impulse {self.thrust_impulse:.2f} N s, electrical {self.electrical:.1f} J, "
                f"path {self.path_length:.1f} m, final distance {self.distance_to_goal:.2f} m")


@dataclass
class Series:
    """The decoded streams of one bag, by topic, as numpy arrays (stamps in ns)."""

    odom: np.ndarray = None         # (n, 6): t_ns, x, y, yaw, surge, yaw_rate
    energy: np.ndarray = None       # (n, 5): t_ns, cum impulse, cum electrical, step impulse, step electrical
    status: list = field(default_factory=list)   # (t_ns, MissionStatus)
    thrust: np.ndarray = None       # (n, 3): t_ns, left, right
    goal: tuple | None = None
    goal_radius: float | None = None
    wet_poses: int = 0              # flow/true messages with water (the poses a sensor can measure)
    counts: dict = field(default_factory=dict)
    rejected: dict = field(default_factory=dict)


def boat_namespaces(path, reader: str = "rosbags") -> list[str]:
    """The vessel namespaces in a bag: ``[""]`` for a solo mission, ``["boat1", "boat2", ...]`` for a fleet."""
    from .bag import bag_info

    topics = bag_info(path).topics
    spaces = sorted({t[1:-len("/odom")] for t in topics if t.endswith("/odom") and t != "/odom"},
                    key=lambda s: (len(s), s))
    return spaces if spaces and "/odom" not in topics else [""]


def load_series(path, reader: str = "rosbags", namespace: str | None = None) -> Series:
    """Decode the mission topics of a bag (malformed messages are counted, not fatal).

    ``namespace`` (a fleet's ``boat1``) keeps that vessel's topics only; ``""`` the root's; None: any.
    """
    it = read_messages(path) if reader == "rosbags" else read_messages_mcap(path)
    want = {_abs(t): t for t in TOPICS}
    if namespace:
        want = {f"/{namespace}/{t.lstrip('/')}": t for t in TOPICS}
    odom, energy, thrust, status = [], [], [], []
    s = Series()
    for m in it:
        s.counts[m.topic] = s.counts.get(m.topic, 0) + 1
        base = want.get(m.topic)
        if base is None and namespace is None:
            # a namespaced bag (/boat1/odom): match on the suffix
            base = next((t for t in TOPICS if m.topic.endswith("/" + t)), None)
            if base is None:
                continue
        try:
            if base == c.ODOM:
                o = c.msg_to_odom(m.msg)
                odom.append((o.stamp_ns, o.x, o.y, o.yaw, o.surge, o.yaw_rate))
            elif base == c.ENERGY:
                e = c.msg_to_energy(m.msg)
                energy.append((c.stamp_ns(m.msg), e.thrust_impulse, e.electrical, e.step_thrust_impulse,
                               e.step_electrical))
            elif base == c.MISSION_STATUS:
                status.append((c.stamp_ns(m.msg), c.msg_to_status(m.msg)))
            elif base == c.THRUST_COMMAND:
                left, right = c.msg_to_thrust(m.msg)
                thrust.append((c.stamp_ns(m.msg), left, right))
            elif base == c.GOAL:
                s.goal = c.msg_to_goal(m.msg)
            elif base == c.FLOW_TRUE:
                u, v = c.msg_to_flow(m.msg, allow_nan=True)
                s.wet_poses += int(math.isfinite(u) and math.isfinite(v))
            elif base == c.MARKERS:
                for mk in m.msg.markers:
                    if mk.ns == c.MARKER_NS_GOAL:
                        s.goal_radius = float(mk.scale.x) / 2.0
        except (c.ContractError, AttributeError, TypeError, ValueError) as e:
            s.rejected[m.topic] = s.rejected.get(m.topic, 0) + 1
            del e
    s.odom = np.array(odom, dtype=np.float64).reshape(-1, 6)
    s.energy = np.array(energy, dtype=np.float64).reshape(-1, 5)
    s.thrust = np.array(thrust, dtype=np.float64).reshape(-1, 3)
    s.status = status
    return s


def _episode_stamps(series: Series) -> dict[int, tuple[int, int, list]]:
    """episode -> (first stamp, last stamp, its statuses in stamp order)."""
    eps: dict[int, list] = {}
    for t, st in series.status:
        eps.setdefault(st.episode, []).append((t, st))
    out = {}
    for e, lst in sorted(eps.items()):
        lst.sort(key=lambda x: x[0])
        out[e] = (lst[0][0], lst[-1][0], lst)
    return out


def _select(arr: np.ndarray, t0: int, t1: int) -> np.ndarray:
    """Rows stamped in [t0, t1], in stamp order, one per stamp (the first received wins)."""
    sel = arr[(arr[:, 0] >= t0) & (arr[:, 0] <= t1)]
    sel = sel[np.argsort(sel[:, 0], kind="stable")]
    keep = np.ones(len(sel), dtype=bool)
    keep[1:] = sel[1:, 0] != sel[:-1, 0]
    return sel[keep]


def episode_reports(series: Series) -> list[EpisodeReport]:
    reports = []
    for e, (t0, t1, statuses) in _episode_stamps(series).items():
        last = statuses[-1][1]
        state = last.state if last.done else "incomplete"
        od = _select(series.odom, t0, t1)
        en = _select(series.energy, t0, t1)
        # commands that drove a step: stamped at a pose of the episode before its final pose
        th = _select(series.thrust, t0, t1 - 1 if last.done else t1)
        path = float(np.hypot(np.diff(od[:, 1]), np.diff(od[:, 2])).sum()) if len(od) > 1 else 0.0
        reports.append(EpisodeReport(
            episode=int(e), state=state, reached=state == "reached", steps=int(last.step),
            thrust_impulse=float(en[-1, 1]) if len(en) else math.nan,
            electrical=float(en[-1, 2]) if len(en) else math.nan,
            path_length=path, duration=(t1 - t0) / c.NS_PER_S,
            start=[float(od[0, 1]), float(od[0, 2])] if len(od) else [],
            final=[float(od[-1, 1]), float(od[-1, 2])] if len(od) else [],
            goal=list(series.goal) if series.goal else None, distance_to_goal=float(last.distance_to_goal),
            bad_commands=int(last.bad_commands), missed_commands=int(last.missed_commands),
            missing_flow=int(last.missing_flow), commands=int(len(th)),
            thrust_left_mean_abs=float(np.abs(th[:, 1]).mean()) if len(th) else 0.0,
            thrust_right_mean_abs=float(np.abs(th[:, 2]).mean()) if len(th) else 0.0,
            thrust_peak=float(np.abs(th[:, 1:]).max()) if len(th) else 0.0,
            t_start=t0 / c.NS_PER_S))
    return reports


def analyze(path, reader: str = "rosbags", series: Series | None = None) -> dict:
    """The JSON-able analysis of a bag (see module docstring)."""
    info = bag_info(path)
    series = load_series(path, reader) if series is None else series
    eps = episode_reports(series)
    return {"bag": str(Path(path)), "reader": reader, "custom_data": info.custom_data,
            "message_counts": {t: d["count"] for t, d in info.topics.items()},
            "rejected_messages": series.rejected, "goal_radius": series.goal_radius,
            "episodes": [asdict(e) for e in eps],
            "success": (sum(e.reached for e in eps) / len(eps)) if eps else None}


# --------------------------------------------------------------------------- plots

def _flow_background(ax, flow, t: float, bounds, n: int = 160):
    x0, x1, y0, y1 = bounds
    ny = max(8, int(n * (y1 - y0) / (x1 - x0)))
    xs, ys = np.linspace(x0, x1, n), np.linspace(y0, y1, ny)
    X, Y = np.meshgrid(xs, ys)
    U, V = flow.velocity(X, Y, t)
    U, V = np.asarray(U, dtype=float), np.asarray(V, dtype=float)
    speed = np.hypot(U, V)
    im = ax.pcolormesh(X, Y, np.ma.masked_invalid(speed), cmap="Blues", shading="auto")
    try:
        ax.streamplot(xs, ys, np.nan_to_num(U), np.nan_to_num(V), color="0.35", linewidth=0.5,
                      density=1.2, arrowsize=0.6)
    except ValueError:
        pass
    return im


def plot(analysis: dict, series: Series, out_png, flow=None, time_offset: float = 0.0) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    out_png = Path(out_png)
    eps = analysis["episodes"]
    fig = plt.figure(figsize=(11, 7.5), constrained_layout=True)
    gs = fig.add_gridspec(2, 2, height_ratios=[1.5, 1])
    ax = fig.add_subplot(gs[0, :])
    t_first = eps[0]["t_start"] if eps else 0.0
    if flow is not None:
        b = tuple(float(v) for v in flow.bounds)
        im = _flow_background(ax, flow, time_offset + t_first, b)
        fig.colorbar(im, ax=ax, label="flow speed (m/s)", pad=0.01)
        ax.set_xlim(b[0], b[1])
        ax.set_ylim(b[2], b[3])
    od, en = series.odom, series.energy
    vmax = float(np.nanmax(en[:, 3])) if len(en) else 1.0
    norm = plt.Normalize(0.0, vmax if vmax > 0 else 1.0)
    lc_last = None
    for e in eps:
        t0 = int(round(e["t_start"] * c.NS_PER_S))
        t1 = t0 + int(round(e["duration"] * c.NS_PER_S))
        o = _select(od, t0, t1)
        if len(o) < 2:
            continue
        pts = o[:, 1:3]
        seg = np.stack([pts[:-1], pts[1:]], axis=1)
        ee = _select(en, t0, t1)
        step_e = dict(zip(ee[:, 0].astype(np.int64), ee[:, 3])) if len(ee) else {}
        colours = np.array([step_e.get(int(t), 0.0) for t in o[1:, 0]])
        lc = LineCollection(seg, cmap="autumn_r", norm=norm, linewidths=2.2)
        lc.set_array(colours)
        ax.add_collection(lc)
        lc_last = lc
        ax.plot(*pts[0], "o", color="limegreen", mec="k", ms=7, zorder=5)
        ax.plot(*pts[-1], "x" if not e["reached"] else "*", color="k", ms=8, zorder=5)
    if lc_last is not None:
        fig.colorbar(lc_last, ax=ax, label="thrust impulse per step (N s)", pad=0.01)
    if series.goal:
        r = analysis.get("goal_radius") or 5.0
        ax.add_patch(Circle(series.goal, r, fc=(1, 0.55, 0, 0.6), ec="darkorange", zorder=4))
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    cd = analysis.get("custom_data") or {}
    shown = {k: (Path(cd[k]).name if k == "policy" else cd[k]) for k in ("flow", "seed", "policy") if k in cd}
    title = ", ".join(f"{k} {v}" for k, v in shown.items())
    summary = "; ".join(f"ep {e['episode']}: {e['state']}, {e['steps']} steps, {e['thrust_impulse']:.1f} N s"
                        for e in eps[:3])
    ax.set_title((title + " - " if title else "") + summary + (f" (flow at t = {time_offset + t_first:.1f} s)"
                                                               if flow is not None else ""), fontsize=9)
    if od is not None and len(od) > 1 and flow is None:
        ax.autoscale_view()

    ax_t = fig.add_subplot(gs[1, 0])
    th = series.thrust
    if len(th):
        ax_t.step(th[:, 0] / c.NS_PER_S, th[:, 1], where="post", label="left", lw=0.9)
        ax_t.step(th[:, 0] / c.NS_PER_S, th[:, 2], where="post", label="right", lw=0.9)
        ax_t.legend(fontsize=8)
    ax_t.set_xlabel("time (s)")
    ax_t.set_ylabel("thrust command (N)")
    ax_t.grid(alpha=0.3)

    ax_e = fig.add_subplot(gs[1, 1])
    if len(en):
        ax_e.plot(en[:, 0] / c.NS_PER_S, en[:, 1], color="tab:red", label="thrust impulse")
        ax_e.set_ylabel("thrust impulse (N s)", color="tab:red")
        ax2 = ax_e.twinx()
        ax2.plot(en[:, 0] / c.NS_PER_S, en[:, 2], color="tab:purple", ls="--", label="electrical")
        ax2.set_ylabel("electrical (J)", color="tab:purple")
    ax_e.set_xlabel("time (s)")
    ax_e.grid(alpha=0.3)
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png


def plot_fleet(boats: dict, out_png, flow=None, time_offset: float = 0.0) -> Path:
    """Every boat of a fleet bag on one map (its own colour, start, end, goal) and its energy over time.

    ``boats``: namespace -> (analysis, series) as :func:`analyze` / :func:`load_series` give them.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    out_png = Path(out_png)
    fig = plt.figure(figsize=(11, 7.5), constrained_layout=True)
    gs = fig.add_gridspec(2, 1, height_ratios=[1.5, 1])
    ax, ax_e = fig.add_subplot(gs[0]), fig.add_subplot(gs[1])
    if flow is not None:
        b = tuple(float(v) for v in flow.bounds)
        im = _flow_background(ax, flow, time_offset, b)
        fig.colorbar(im, ax=ax, label="flow speed (m/s)", pad=0.01)
        ax.set_xlim(b[0], b[1])
        ax.set_ylim(b[2], b[3])
    colours = plt.get_cmap("tab10")
    lines = []
    for i, (ns, (res, series)) in enumerate(boats.items()):
        col = colours(i % 10)
        od, en = series.odom, series.energy
        eps = res["episodes"]
        state = ", ".join(f"{e['state']} {e['steps']} steps {e['thrust_impulse']:.0f} N s" for e in eps[:2])
        if len(od):
            ax.plot(od[:, 1], od[:, 2], color=col, lw=2.0, label=f"{ns}: {state}")
            ax.plot(od[0, 1], od[0, 2], "o", color=col, mec="k", ms=7, zorder=5)
            ax.plot(od[-1, 1], od[-1, 2], "*" if eps and eps[-1]["reached"] else "x", color="k", ms=8, zorder=5)
        if series.goal:
            r = res.get("goal_radius") or 5.0
            ax.add_patch(Circle(series.goal, r, fc=(*col[:3], 0.5), ec=col, zorder=4))
        if len(en):
            lines.append(ax_e.plot(en[:, 0] / c.NS_PER_S, en[:, 1], color=col, label=ns)[0])
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"{len(boats)} boats" + (f" (flow at t = {time_offset:.1f} s)" if flow is not None else ""),
                 fontsize=9)
    ax_e.set_xlabel("time (s)")
    ax_e.set_ylabel("thrust impulse (N s)")
    ax_e.grid(alpha=0.3)
    if lines:
        ax_e.legend(fontsize=8)
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png


def load_flow_for(analysis: dict, flow_arg: str | None):
    """(flow or None, time_offset) from --flow or the bag's custom_data."""
    cd = analysis.get("custom_data") or {}
    name = flow_arg or cd.get("flow")
    offset = float(cd.get("time_offset", 0.0) or 0.0)
    if not name:
        return None, offset
    from khalasi_flow_sim import make_flow
    from khalasi_flow_sim.field import FlowError

    try:
        return make_flow(name), offset
    except (FlowError, OSError, ValueError) as e:
        print(f"analyze: cannot load flow {name!r} for the background ({e}); drawing the trajectory alone",
              file=sys.stderr)
        return None, offset


def run(path, out_dir=None, reader: str = "rosbags", flow: str | None = None, draw_flow: bool = True,
        quiet: bool = False) -> dict:
    """Analyse ``path``; write analysis.json and analysis.png into ``out_dir`` (default: the bag)."""
    path = Path(path)
    out = Path(out_dir) if out_dir else path
    out.mkdir(parents=True, exist_ok=True)
    spaces = boat_namespaces(path, reader)
    if len(spaces) > 1:                      # a fleet: each boat analysed apart, all drawn on one map
        boats = {}
        for ns in spaces:
            s = load_series(path, reader, namespace=ns)
            boats[ns] = (analyze(path, reader, s), s)
        result = {"bag": str(path), "boats": {ns: r for ns, (r, _) in boats.items()}}
        first = next(iter(boats.values()))[0]
        fl, offset = load_flow_for(first, flow) if draw_flow else (None, 0.0)
        png = plot_fleet(boats, out / "analysis.png", fl, offset)
        result["png"] = str(png)
        (out / "analysis.json").write_text(json.dumps(result, indent=2))
        if not quiet:
            for ns, (r, _) in boats.items():
                for e in r["episodes"]:
                    print(f"{ns}: " + EpisodeReport(**e).line())
            print(f"wrote {out / 'analysis.json'} and {png}")
        return result
    series = load_series(path, reader)
    result = analyze(path, reader, series)
    fl, offset = load_flow_for(result, flow) if draw_flow else (None, 0.0)
    png = plot(result, series, out / "analysis.png", fl, offset)
    result["png"] = str(png)
    (out / "analysis.json").write_text(json.dumps(result, indent=2))
    if not quiet:
        for e in result["episodes"]:
            print(EpisodeReport(**e).line())
        print(f"wrote {out / 'analysis.json'} and {png}")
    return result


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    from khalasi_msgs_py.cli import CliParser

    ap = CliParser(prog="python -m khalasi_bringup analyze", description=__doc__,
                   formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="bag directory")
    ap.add_argument("--out", default=None, help="folder for analysis.json / analysis.png (default: the bag)")
    ap.add_argument("--reader", choices=("rosbags", "mcap"), default="rosbags")
    ap.add_argument("--flow", default=None, help="flow for the background (default: the bag's custom_data)")
    ap.add_argument("--no-flow", action="store_true", help="draw the trajectory without the flow")
    args = ap.parse_args(argv[1:])
    if not (Path(args.bag).is_dir() and any(Path(args.bag).glob("*.mcap*"))):
        ap.error(f"argument bag: {args.bag} is not a bag folder (no .mcap file in it)")
    try:
        run(args.bag, args.out, args.reader, args.flow, not args.no_flow)
    except BagError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
