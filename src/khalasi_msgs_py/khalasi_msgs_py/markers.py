"""RViz / Foxglove views: the goal disc, the trajectory, flow arrows, the reconstruction as a colour image."""
from __future__ import annotations

import functools
import math
from typing import Iterable, Sequence

import numpy as np
from geometry_msgs.msg import Point
from sensor_msgs.msg import Image
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from .conversions import _finite
from .stamps import Stamp, as_time
from .topics import MAP_FRAME

MARKER_NS_GOAL = "goal"
MARKER_NS_TRAJECTORY = "trajectory"
MARKER_NS_FLOW = "flow"

GOAL_COLOR = (1.0, 0.55, 0.0, 0.8)        # orange, as the paper's figures
TRAJECTORY_COLOR = (0.9, 0.1, 0.1, 1.0)   # red agent


def _color(rgba: Sequence[float]) -> ColorRGBA:
    """ColorRGBA with float32-rounded channels (their wire type), so local == received."""
    r, g, b, a = (float(np.float32(c)) for c in rgba)
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _marker(stamp: Stamp, ns: str, mtype: int, marker_id: int = 0) -> Marker:
    m = Marker()
    m.header.stamp = as_time(stamp)
    m.header.frame_id = MAP_FRAME
    m.ns = ns
    m.id = int(marker_id)
    m.type = mtype
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    return m


def goal_marker(stamp: Stamp, x: float, y: float, radius: float, color=GOAL_COLOR) -> Marker:
    """Flat cylinder of the goal radius at the goal."""
    _finite("goal marker", float(x), float(y), float(radius))
    m = _marker(stamp, MARKER_NS_GOAL, Marker.CYLINDER)
    m.pose.position.x = float(x)
    m.pose.position.y = float(y)
    m.scale.x = m.scale.y = 2.0 * float(radius)
    m.scale.z = 0.2
    m.color = _color(color)
    return m


def trajectory_marker(stamp: Stamp, xs: Iterable[float], ys: Iterable[float], width: float = 0.5,
                      color=TRAJECTORY_COLOR, marker_id: int = 0) -> Marker:
    """Line strip through the visited positions (m)."""
    m = _marker(stamp, MARKER_NS_TRAJECTORY, Marker.LINE_STRIP, marker_id)
    m.scale.x = float(width)
    m.color = _color(color)
    m.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in zip(xs, ys)]
    return m


def flow_arrows_marker(stamp: Stamp, x, y, u, v, seconds_per_metre: float = 10.0, head: float = 0.3,
                       peak_speed: float | None = None) -> Marker:
    """Flow arrows as one coloured LINE_LIST: shaft plus two head barbs each.

    An arrow starts at (x, y) and is ``seconds_per_metre * (u, v)`` long; the
    colour runs blue (still) to red (``peak_speed``).  NaN samples are skipped.
    """
    x, y, u, v = (np.asarray(a, dtype=np.float64).ravel() for a in (x, y, u, v))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(u) & np.isfinite(v)
    x, y, u, v = x[ok], y[ok], u[ok], v[ok]
    m = _marker(stamp, MARKER_NS_FLOW, Marker.LINE_LIST)
    m.scale.x = 0.3
    m.color = _color((1.0, 1.0, 1.0, 1.0))
    speed = np.hypot(u, v)
    top = peak_speed if peak_speed else (float(speed.max()) if speed.size else 1.0)
    frac = np.clip(speed / (top if top > 0 else 1.0), 0.0, 1.0)
    dx, dy = seconds_per_metre * u, seconds_per_metre * v
    tx, ty = x + dx, y + dy
    pts, cols = [], []
    for i in range(x.size):
        c = _color((frac[i], 0.2, 1.0 - frac[i], 1.0))
        segs = [(x[i], y[i], tx[i], ty[i])]
        for sgn in (1.0, -1.0):  # barbs at +-150 degrees from the shaft
            ca, sa = math.cos(sgn * 2.618), math.sin(sgn * 2.618)
            segs.append((tx[i], ty[i], tx[i] + head * (ca * dx[i] - sa * dy[i]),
                         ty[i] + head * (sa * dx[i] + ca * dy[i])))
        for x0, y0, x1, y1 in segs:
            pts += [Point(x=float(x0), y=float(y0), z=0.0), Point(x=float(x1), y=float(y1), z=0.0)]
            cols += [c, c]
    m.points = pts
    m.colors = cols
    return m


def markers_msg(markers: Iterable[Marker]) -> MarkerArray:
    return MarkerArray(markers=list(markers))


SPEED_IMAGE_ENCODING = "rgb8"
SPEED_IMAGE_COLORMAP = "viridis"


@functools.lru_cache(maxsize=4)
def _colormap_lut(name: str) -> np.ndarray:
    """(256, 3) uint8 colours of a matplotlib colormap."""
    from matplotlib import colormaps

    return (colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255.0 + 0.5).astype(np.uint8)


def speed_image_msg(stamp: Stamp, mean: np.ndarray, vmax: float) -> Image:
    """The reconstructed mean speed as an image every viewer shows (the 32FC4 grid is data, not a picture).

    ``mean``: (H, W, 2) m/s, rows y ascending as on ``flow/reconstruction``.  Colour: viridis over
    0 .. ``vmax`` m/s (clipped), NaN black; ``rgb8``, rows flipped so that north is up, as an image
    viewer draws row 0 at the top.  Same stamp as the grid.
    """
    mean = np.asarray(mean, dtype=np.float64)
    if mean.ndim != 3 or mean.shape[2] != 2:
        raise ValueError(f"speed_image_msg: mean must be (H, W, 2), got {mean.shape}")
    if not (math.isfinite(vmax) and vmax > 0):
        raise ValueError(f"speed_image_msg: vmax must be finite and > 0, got {vmax}")
    speed = np.hypot(mean[..., 0], mean[..., 1])[::-1]
    idx = np.clip(np.nan_to_num(speed / vmax, nan=0.0) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    rgb = _colormap_lut(SPEED_IMAGE_COLORMAP)[idx]
    rgb[~np.isfinite(speed)] = 0
    img = Image()
    img.header.stamp = as_time(stamp)
    img.header.frame_id = MAP_FRAME
    img.height, img.width = int(rgb.shape[0]), int(rgb.shape[1])
    img.encoding = SPEED_IMAGE_ENCODING
    img.is_bigendian = 0
    img.step = 3 * img.width
    img.data = np.ascontiguousarray(rgb).tobytes()
    return img
