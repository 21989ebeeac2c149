"""What standard viewers get: the speed image, the shipped Foxglove layout, the bag's ros_distro."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import khalasi_bringup
from khalasi_bringup.bag import BagWriter, bag_info
from khalasi_msgs_py import contract as c

LAYOUT = Path(khalasi_bringup.__file__).parent / "config" / "foxglove_layout.json"


def test_speed_image_is_rgb8_north_up_on_a_fixed_scale():
    mean = np.zeros((4, 3, 2))
    mean[0, :, 0] = 2.0            # the southern row runs fast (beyond the scale: clipped)
    mean[3, 1] = (0.3, 0.4)        # 0.5 m/s in the northern row
    mean[2, 2] = np.nan
    img = c.speed_image_msg(c.time_from_ns(7), mean, vmax=1.0)
    assert (img.encoding, img.height, img.width, img.step) == ("rgb8", 4, 3, 9)
    assert c.stamp_ns(img) == 7 and img.header.frame_id == c.MAP_FRAME
    rgb = np.frombuffer(bytes(img.data), dtype=np.uint8).reshape(4, 3, 3)
    from matplotlib import colormaps

    def colour(f):
        return (np.array(colormaps["viridis"](f)[:3]) * 255).round()

    assert np.allclose(rgb[3, 0], colour(1.0), atol=1)          # south is the bottom row, top of the scale
    assert np.allclose(rgb[0, 0], colour(0.0), atol=1)          # calm water at the bottom of the scale
    assert np.allclose(rgb[0, 1], colour(0.5), atol=2)          # north is the top row
    assert rgb[1, 2].tolist() == [0, 0, 0]                      # no estimate: black
    with pytest.raises(ValueError):
        c.speed_image_msg(c.time_from_ns(0), mean, vmax=0.0)
    with pytest.raises(ValueError):
        c.speed_image_msg(c.time_from_ns(0), mean[..., 0], vmax=1.0)


def _field(obj, path: str):
    """Follow a Foxglove message path (``vector.x``, ``position[0]``, ``status[0].values``) on a message."""
    for part in filter(None, path.split(".")):
        m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", part)
        assert m, part
        obj = getattr(obj, m.group(1))
        if m.group(2) is not None:
            assert isinstance(obj, (list, tuple)) or hasattr(obj, "__len__"), part
            obj = obj[int(m.group(2))] if len(obj) else None
    return obj


def test_the_shipped_foxglove_layout_shows_contract_topics_only():
    layout = json.loads(LAYOUT.read_text())
    panels = layout["configById"]
    assert {p.split("!")[0] for p in panels} >= {"3D", "Image", "Plot", "RawMessages"}
    used = set(panels["3D!khalasi"]["topics"]) | {panels["Image!speed"]["imageMode"]["imageTopic"]}
    paths = [p["value"] for k, v in panels.items() if k.startswith("Plot") for p in v["paths"]]
    paths.append(panels["RawMessages!status"]["topicPath"])
    for path in paths:
        topic, _, fields = path.partition(".")
        used.add(topic)
        spec = c.topic_spec(topic.lstrip("/"))
        msg = spec.msg_type()
        if spec.msg_type.__name__ == "JointState":
            msg.position = [0.0, 0.0]
        if spec.msg_type.__name__ == "DiagnosticArray":
            from diagnostic_msgs.msg import DiagnosticStatus
            msg.status = [DiagnosticStatus()]
        _field(msg, fields)
    for topic in used:
        c.topic_spec(topic.lstrip("/"))                       # every topic is in the contract
    assert panels["Image!speed"]["imageMode"]["imageTopic"] == "/" + c.FLOW_SPEED_IMAGE
    # every panel in the configuration is placed in the layout tree, and nothing else is
    placed, stack = set(), [layout["layout"]]
    while stack:
        node = stack.pop()
        if isinstance(node, str):
            placed.add(node)
        else:
            stack += [node["first"], node["second"]]
    assert placed == set(panels)


def test_bags_say_they_are_jazzy_bags(tmp_path):
    with BagWriter(tmp_path / "bag") as w:
        del w
    text = (tmp_path / "bag" / "metadata.yaml").read_text()
    assert re.search(r"(?m)^\s*ros_distro: jazzy$", text)
    bag_info(tmp_path / "bag")                                  # still a valid bag
