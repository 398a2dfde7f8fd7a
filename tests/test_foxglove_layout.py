"""docs/foxglove-layout.json: a layout Foxglove can import, whose panels name only topics a
replayed log and its map.mcap have, and only metrics map.mcap's /map/metrics carries."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from pafart_tools.replay import replay

LAYOUT = Path(__file__).parent.parent / "docs" / "foxglove-layout.json"
# What Foxglove's 3D panel draws, by schema
DRAWN = {"sensor_msgs/msg/LaserScan", "nav_msgs/msg/OccupancyGrid", "nav_msgs/msg/Odometry",
         "visualization_msgs/msg/MarkerArray", "geometry_msgs/msg/PoseStamped",
         "nav_msgs/msg/Path"}


def _panels(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
    return _panels(node["first"]) + _panels(node["second"])


def _topics(path: Path) -> dict[str, str]:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, str], set[str]]:
    from pafart_tools.record import record
    from pafart_tools.scenarios import builtin_scenarios

    out = tmp_path_factory.mktemp("foxglove")
    log = out / "goal.mcap"
    record(builtin_scenarios()["smoke-goal"], log)
    bundle = replay(log, out / "b").path
    topics = _topics(log) | _topics(bundle / "map.mcap")
    with open(bundle / "map.mcap", "rb") as f:
        schema = next(s for s, _, _ in make_reader(f).iter_messages(topics=["/map/metrics"]))
    fields = set(json.loads(schema.data)["properties"])
    return topics, fields


def test_the_layout_names_what_the_files_hold(files) -> None:
    topics, fields = files
    layout = json.loads(LAYOUT.read_text())
    panels = _panels(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])
    three_d = [p for p in panels if p.startswith("3D!")]
    plots = [p for p in panels if p.startswith("Plot!")]
    assert len(three_d) == 1 and plots
    shown = layout["configById"][three_d[0]]["topics"]
    for topic in shown:
        assert topic in topics and topics[topic] in DRAWN, topic
    for needed in ("/scan", "/map", "/map/fars", "/pafart/plan", "/pafart/partition"):
        assert shown[needed]["visible"], needed
    for plot in plots:
        for path in layout["configById"][plot]["paths"]:
            topic, field = path["value"].rsplit(".", 1)
            assert topic == "/map/metrics" and field in fields, path["value"]
