"""Charts from what a boat has (map_server YAML maps, a product's land mask) and the chart node publishing them."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from khalasi_flow_sim import Chart, make_flow
from khalasi_flow_sim.chart_source import ChartSourceError, load_chart
from khalasi_msgs_py import contract as c
from khalasi_msgs_py.testing import spawn_node, wait_for_publishers

ORIGIN, RES = (5.0, -3.0), 0.5


def _map(tmp_path, pixels, **meta) -> str:
    """A map_server map: ``pixels`` (rows from the top) as a PGM beside its YAML."""
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(tmp_path / "harbour.pgm")
    fields = dict(image="harbour.pgm", resolution=RES, origin=[*ORIGIN, 0.0], negate=0, occupied_thresh=0.65,
                  free_thresh=0.196) | meta
    text = "".join(f"{k}: {v}\n" for k, v in fields.items())
    (tmp_path / "harbour.yaml").write_text(text)
    return str(tmp_path / "harbour.yaml")


def _pixels():
    px = np.full((10, 20), 254)          # free
    px[0:3, 0:4] = 0                     # land in the north-west corner (the image's top rows)
    px[5, 10] = 205                      # unknown: water by the map contract
    return px


def test_a_map_server_map_is_read_north_up_with_unknown_as_water(tmp_path):
    chart = load_chart(_map(tmp_path, _pixels()))
    assert chart.water.shape == (10, 20) and chart.resolution == RES and chart.origin == ORIGIN
    assert not chart.water[9, 0] and not chart.water[7, 3] and chart.water[6, 0]     # image row 0 is the north
    assert chart.water.sum() == 200 - 12                                           # the unknown pixel is water
    x_nw, y_nw = ORIGIN[0] + 0.25, ORIGIN[1] + 10 * RES - 0.25
    assert not chart.water_at(x_nw, y_nw) and chart.water_at(x_nw, ORIGIN[1] + 0.25)


def test_negate_and_raw_modes_read_as_map_server_reads_them(tmp_path):
    negated = load_chart(_map(tmp_path, 255 - _pixels(), negate=1))
    np.testing.assert_array_equal(negated.water, load_chart(_map(tmp_path, _pixels())).water)
    raw = np.zeros((10, 20))
    raw[9, 19] = 100                     # raw: the pixel is the occupancy in percent (south-east corner)
    chart = load_chart(_map(tmp_path, raw, mode="raw"))
    assert chart.water.sum() == 199 and not chart.water[0, 19]


@pytest.mark.parametrize("meta, says", [
    ({"origin": [5.0, -3.0, 0.3]}, "world-aligned"),
    ({"mode": "fancy"}, "mode 'fancy'"),
    ({"image": "missing.pgm"}, "cannot read its image"),
    ({"resolution": -1}, "resolution must be a positive"),
    ({"free_thresh": 0.9}, "free_thresh <= occupied_thresh"),
])
def test_a_bad_map_is_a_one_line_error_naming_it(tmp_path, meta, says):
    with pytest.raises(ChartSourceError, match=says) as err:
        load_chart(_map(tmp_path, _pixels(), **meta))
    assert "harbour.yaml" in str(err.value) and "\n" not in str(err.value)


def test_a_current_products_land_mask_is_the_flow_sims_chart():
    chart = load_chart("family:11", 2.0)
    ref = Chart.of_flow(make_flow("family:11"), 2.0)
    np.testing.assert_array_equal(chart.water, ref.water)
    assert not chart.water.all()
    with pytest.raises(ChartSourceError, match="neither a map_server YAML nor a flow"):
        load_chart("no_such_flow")


@pytest.mark.ros
def test_the_chart_node_latches_the_map_and_refuses_a_bad_one(ros_session, tmp_path):
    path = _map(tmp_path, _pixels())
    got = []
    sub = c.make_subscription(ros_session.node, c.MAP, got.append)
    with spawn_node("khalasi_bringup.chart_node", params={"chart": path}) as node:
        assert wait_for_publishers(sub, 1, timeout=30), node.log_text()
        assert ros_session.spin_until(lambda: got, timeout=30), node.log_text()
    water, origin, res = c.msg_to_chart(got[0])
    np.testing.assert_array_equal(water, load_chart(path).water)
    assert (tuple(origin), res) == (ORIGIN, RES)
    bad = spawn_node("khalasi_bringup.chart_node", params={"chart": str(tmp_path / "nope.yaml")})
    with bad:
        code = bad.wait(60)
    assert code == 2 and "cannot read" in bad.log_text() and "Traceback" not in bad.log_text()
