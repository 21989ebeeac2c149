"""The chart on the ``map`` topic: navigable water as a nav_msgs/OccupancyGrid.

The map-server convention: ``data`` row-major with rows y ascending and columns
x ascending from ``info.origin`` (the lower-left corner of cell (0, 0), identity
orientation, frame ``map``); 0 = free (navigable water), 100 = occupied (land,
an obstacle: no water), -1 = unknown.  Unknown cells count as water: a chart
only removes water it knows is not there (and without any map, all is water).
Outside the grid is not water: the grid's extent is the chart's domain, as a
flow's ``bounds`` are in the simulator.

The conversions take and give ``(water, origin, resolution)``: ``water`` (H, W)
bool, ``origin`` (x, y) m, ``resolution`` m (``khalasi_flow_sim.Chart`` holds
them and is what the env and the policy read); the flow sim node publishes its
flow's chart, and any map source on a real boat can publish the same message.
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Pose
from nav_msgs.msg import OccupancyGrid

from .stamps import Stamp, as_time
from .topics import MAP_FRAME, ContractError

FREE, OCCUPIED, UNKNOWN = 0, 100, -1
#: The largest chart accepted (cells): 4 km x 4 km at 2 m, or a 2 km square at 1 m.
MAX_CHART_CELLS = 4_000_000


def chart_to_msg(stamp: Stamp, water, origin, resolution: float) -> OccupancyGrid:
    water = np.asarray(water, dtype=bool)
    if water.ndim != 2 or water.size == 0 or water.size > MAX_CHART_CELLS:
        raise ContractError(f"chart must be a 2-D grid of 1..{MAX_CHART_CELLS} cells, got shape {water.shape}")
    if not (np.isfinite(resolution) and resolution > 0):
        raise ContractError(f"chart resolution must be finite and > 0 m, got {resolution}")
    msg = OccupancyGrid()
    msg.header.stamp = as_time(stamp)
    msg.header.frame_id = MAP_FRAME
    msg.info.map_load_time = msg.header.stamp
    msg.info.resolution = float(resolution)
    msg.info.height, msg.info.width = (int(n) for n in water.shape)
    pose = Pose()
    pose.position.x, pose.position.y = float(origin[0]), float(origin[1])
    pose.orientation.w = 1.0
    msg.info.origin = pose
    msg.data = np.where(water, FREE, OCCUPIED).astype(np.int8).ravel().tolist()
    return msg


def msg_to_chart(msg: OccupancyGrid) -> tuple[np.ndarray, tuple, float]:
    """(water, origin, resolution) of a ``map`` message; ContractError on a frame, geometry or size it cannot use."""
    if msg.header.frame_id != MAP_FRAME:
        raise ContractError(f"map frame_id must be {MAP_FRAME!r}, got {msg.header.frame_id!r}")
    info = msg.info
    h, w, res = int(info.height), int(info.width), float(info.resolution)
    if h <= 0 or w <= 0 or h * w > MAX_CHART_CELLS:
        raise ContractError(f"map must have 1..{MAX_CHART_CELLS} cells, got {h} x {w}")
    if not (np.isfinite(res) and res > 0):
        raise ContractError(f"map resolution must be finite and > 0 m, got {res}")
    q = info.origin.orientation
    if abs(q.x) > 1e-6 or abs(q.y) > 1e-6 or abs(q.z) > 1e-6:
        raise ContractError("map origin must have identity orientation (a rotated chart is not supported)")
    ox, oy = float(info.origin.position.x), float(info.origin.position.y)
    if not (np.isfinite(ox) and np.isfinite(oy)):
        raise ContractError(f"map origin must be finite, got ({ox}, {oy})")
    data = np.asarray(msg.data, dtype=np.int16)
    if data.size != h * w:
        raise ContractError(f"map data has {data.size} cells, its info says {h} x {w} = {h * w}")
    if np.any((data < -1) | (data > 100)):
        raise ContractError("map cell values must lie in -1..100")
    # occupancy >= 50 is an obstacle (map_server's occupied threshold is 0.65; any confident mark of
    # "no water" must stop the boat, so the chart takes the midpoint); unknown counts as water
    return data.reshape(h, w) < 50, (ox, oy), res


__all__ = ["FREE", "MAX_CHART_CELLS", "OCCUPIED", "UNKNOWN", "chart_to_msg", "msg_to_chart"]
