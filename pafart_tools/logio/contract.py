"""The log contract (``docs/log-contract.md``): topics, types, frames, metadata keys."""

from __future__ import annotations

from typing import NamedTuple

FORMAT_VERSION = 1
METADATA_NAME = "pafart"

SCAN = "/scan"
IR = "/ir"
ODOM = "/odom"
TF = "/tf"
TF_STATIC = "/tf_static"
TRUTH_POSE = "/ground_truth/pose"
TRUTH_WORLD = "/ground_truth/world"
EVENTS = "/pafart/events"
PLAN = "/pafart/plan"
PARTITION = "/pafart/partition"

TOPIC_TYPES = {
    SCAN: "sensor_msgs/msg/LaserScan",
    IR: "sensor_msgs/msg/LaserScan",
    ODOM: "nav_msgs/msg/Odometry",
    TF: "tf2_msgs/msg/TFMessage",
    TF_STATIC: "tf2_msgs/msg/TFMessage",
    TRUTH_POSE: "geometry_msgs/msg/PoseStamped",
    TRUTH_WORLD: "visualization_msgs/msg/MarkerArray",
    EVENTS: "std_msgs/msg/String",
    PLAN: "nav_msgs/msg/Path",
    PARTITION: "visualization_msgs/msg/MarkerArray",
}



class Frames(NamedTuple):
    """The tf frame names of a log: the simulator's are these; an import keeps the bag's."""

    map: str = "map"
    odom: str = "odom"
    base: str = "base_link"
    laser: str = "laser"


# Obstacle markers: ns = obstacle id (the string the scenario names), id = 0, height 0.5 m,
# text = JSON {"id", "rect"} with the exact rectangle (CUBE centre and scale round it).
OBSTACLE_HEIGHT_M = 0.5
