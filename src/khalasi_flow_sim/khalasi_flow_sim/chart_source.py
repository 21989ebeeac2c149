"""Charts from what a boat has: a ROS map_server map, or the land mask of a current product.

``load_chart(source, resolution)`` -> :class:`~khalasi_flow_sim.field.Chart` (navigable water, rows y ascending),
the raster the ``map`` topic carries and a chart-aware or routed policy reads:

* a **map_server YAML** (``*.yaml`` / ``*.yml``; the nav2 / ROS 1 map format): ``image`` (PGM / PNG / any image
  Pillow reads, relative to the YAML's folder), ``resolution`` (m per pixel), ``origin`` ``[x, y, yaw]`` (the
  lower-left pixel's corner, m; yaw must be 0: the chart is world-aligned), ``negate``, ``occupied_thresh``,
  ``free_thresh`` and ``mode`` (``trinary``, ``scale`` or ``raw``), read as map_server reads them: in
  trinary / scale mode a pixel p (0-255, after ``negate``) has occupancy (255 - p) / 255, above
  ``occupied_thresh`` land, below ``free_thresh`` water, between them unknown; in raw mode p is the occupancy
  in percent.  Unknown counts as water (the ``map`` contract's rule: a chart removes only water it knows is
  not there).  The image's top row is the map's north edge.
* anything :func:`~khalasi_flow_sim.flows.make_flow` takes (a NetCDF / Zarr current product, a shipped flow,
  ``family:SEED``): that flow's land mask over its bounds at ``resolution`` m (the flow sim node's own map).

:func:`chart_within_limit` keeps a flow's chart under the contract's cell limit (coarser cells where a domain
is too large), for both the flow sim node and the chart node.  Errors are :class:`ChartSourceError`, one line
naming the file and what is wrong.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .field import Chart, FlowError

MAP_MODES = ("trinary", "scale", "raw")


class ChartSourceError(ValueError):
    """A chart source that cannot be read (the message names it and says why)."""


def load_map_yaml(path) -> Chart:
    """A map_server YAML map as a chart (module docstring)."""
    import yaml
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    try:
        meta = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ChartSourceError(f"map {path}: cannot read: {e}") from None
    if not isinstance(meta, dict):
        raise ChartSourceError(f"map {path}: expected a YAML mapping with image, resolution and origin")
    missing = [k for k in ("image", "resolution", "origin") if k not in meta]
    if missing:
        raise ChartSourceError(f"map {path}: missing {', '.join(missing)}")
    try:
        res = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"]]
        negate = bool(int(meta.get("negate", 0)))
        occ_t = float(meta.get("occupied_thresh", 0.65))
        free_t = float(meta.get("free_thresh", 0.196))
    except (TypeError, ValueError) as e:
        raise ChartSourceError(f"map {path}: bad value: {e}") from None
    mode = str(meta.get("mode", "trinary"))
    if not (math.isfinite(res) and res > 0):
        raise ChartSourceError(f"map {path}: resolution must be a positive number of metres, got {res}")
    if len(origin) != 3 or not all(math.isfinite(v) for v in origin):
        raise ChartSourceError(f"map {path}: origin must be [x, y, yaw], got {meta['origin']}")
    if abs(origin[2]) > 1e-9:
        raise ChartSourceError(f"map {path}: origin yaw {origin[2]} rad; the chart must be world-aligned (yaw 0)")
    if not 0.0 <= free_t <= occ_t <= 1.0:
        raise ChartSourceError(f"map {path}: need 0 <= free_thresh <= occupied_thresh <= 1, got {free_t}, {occ_t}")
    if mode not in MAP_MODES:
        raise ChartSourceError(f"map {path}: mode {mode!r}; expected one of {MAP_MODES}")
    image = (path.parent / str(meta["image"])).resolve()
    try:
        with Image.open(image) as im:
            p = np.asarray(im.convert("L"), dtype=np.float64)
    except (OSError, UnidentifiedImageError) as e:
        raise ChartSourceError(f"map {path}: cannot read its image {image}: {e}") from None
    if negate:
        p = 255.0 - p
    if mode == "raw":
        land = p > 100.0 * occ_t
    else:
        occ = (255.0 - p) / 255.0
        land = occ > occ_t                       # unknown (free_t <= occ <= occ_t) counts as water
    return Chart(np.ascontiguousarray(~land[::-1]), (origin[0], origin[1]), res)


def chart_within_limit(flow, resolution: float, max_cells: int) -> tuple[Chart, float]:
    """(the flow's chart, the cell size used): ``resolution`` m, coarser where the domain would need more than
    ``max_cells`` (90 % of it, so rounding never crosses the limit)."""
    x0, x1, y0, y1 = (float(b) for b in flow.bounds)
    coarsest = math.sqrt((x1 - x0) * (y1 - y0) / (0.9 * max_cells))
    res = max(float(resolution), coarsest)
    return Chart.of_flow(flow, res), res


def load_chart(source: str, resolution: float = 1.0, max_cells: int | None = None) -> Chart:
    """A chart from a map_server YAML or a flow's land mask (module docstring); ChartSourceError if unreadable."""
    spec = str(source)
    if spec.lower().endswith((".yaml", ".yml")):
        return load_map_yaml(spec)
    from .flows import make_flow

    try:
        flow = make_flow(spec)
    except (FlowError, ValueError, OSError) as e:
        raise ChartSourceError(f"chart {spec!r}: neither a map_server YAML nor a flow: {e}") from None
    if max_cells is None:
        return Chart.of_flow(flow, float(resolution))
    return chart_within_limit(flow, resolution, max_cells)[0]


__all__ = ["ChartSourceError", "MAP_MODES", "chart_within_limit", "load_chart", "load_map_yaml"]
