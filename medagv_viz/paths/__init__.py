"""Paths: what happens to a planned path after the search: smoothing, metrics and export."""

from medagv_viz.paths._export import (
    path_to_ros_json,
    quaternion_from_yaw,
    write_path,
    yaw_from_quaternion,
)
from medagv_viz.paths._metrics import PathMetrics, RunMetrics, path_metrics
from medagv_viz.paths._smoothing import SmoothedPath, smooth_path

__all__ = [
    "PathMetrics",
    "RunMetrics",
    "SmoothedPath",
    "path_metrics",
    "path_to_ros_json",
    "quaternion_from_yaw",
    "smooth_path",
    "write_path",
    "yaw_from_quaternion",
]
