"""A ROS 2 bag (rosbag2 format 9, sqlite3 storage, ROS 2 Jazzy message definitions) written
with rosbags: no ROS installation needed, `ros2 bag play` + RViz read it.

Frames follow REP-103 (x east, y north, z up, metres, yaw counter-clockwise) and REP-105:
`map` -> `odom` -> `base_link`. The simulated odometry does not drift, so map -> odom is the
identity, sent once on `/tf_static`; odom -> base_link is the AGV's pose on `/tf` every step.
Keeping `odom` lets nav2-style tools and RViz configs that expect it work unchanged.
Timestamps are sim time (s from the session's start), as `ros2 bag play --clock` republishes.

Topics: `/map` OccupancyGrid (once, latched), `/plan` and `/plan_smoothed` Path (per replan),
`/agv/pose` PoseStamped and `/tf` every step, `/obstacles` (on change), `/pedestrians` (every
step) and `/wavefront` (per replan) MarkerArray, `/events` std_msgs/String JSON.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

from medagv_viz.paths import quaternion_from_yaw
from medagv_viz.sessions._frames import COLORS, Frame, Progress, SessionRun
from medagv_viz.ward import Ward

STORE = Stores.ROS2_JAZZY
TYPES = {
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/plan": "nav_msgs/msg/Path",
    "/plan_smoothed": "nav_msgs/msg/Path",
    "/agv/pose": "geometry_msgs/msg/PoseStamped",
    "/obstacles": "visualization_msgs/msg/MarkerArray",
    "/pedestrians": "visualization_msgs/msg/MarkerArray",
    "/wavefront": "visualization_msgs/msg/MarkerArray",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/events": "std_msgs/msg/String",
}
# visualization_msgs/msg/Marker constants, from the message definition
CYLINDER, CUBE_LIST, TEXT_VIEW_FACING = 3, 6, 9
DELETEALL = 3
_LATCHED = {"/map", "/tf_static"}  # transient-local, as map_server and static tf publish
_HEIGHT = {"obstacles": 1.0, "pedestrians": 1.7}


def occupancy_data(ward: Ward) -> NDArray[np.int8]:
    """The grid in ROS order: row-major from the origin cell (row 0 at the bottom), 100 for
    occupied and 0 for free; the ward keeps no unknown cells (a map's unknown loads as
    occupied), so -1 never occurs."""
    return np.where(ward.occupied, 100, 0).astype(np.int8).ravel()


def _qos(latched: bool) -> Qos:
    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        1 if latched else 10,
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


class _Messages:
    """Builders for the message types of one typestore."""

    def __init__(self) -> None:
        self.store = get_typestore(STORE)
        self.t: dict[str, Any] = self.store.types  # message classes by name (rosbags' store)

    def stamp(self, t: float) -> Any:
        ns = int(round(t * 1e9))
        return self.t["builtin_interfaces/msg/Time"](
            sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
        )

    def header(self, t: float, frame_id: str = "map") -> Any:
        return self.t["std_msgs/msg/Header"](stamp=self.stamp(t), frame_id=frame_id)

    def point(self, x: float, y: float, z: float = 0.0) -> Any:
        return self.t["geometry_msgs/msg/Point"](x=x, y=y, z=z)

    def quaternion(self, yaw: float) -> Any:
        x, y, z, w = quaternion_from_yaw(yaw)
        return self.t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)

    def pose(self, x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> Any:
        return self.t["geometry_msgs/msg/Pose"](
            position=self.point(x, y, z), orientation=self.quaternion(yaw)
        )

    def color(self, kind: str) -> Any:
        r, g, b, a = COLORS[kind]
        return self.t["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=a)

    def occupancy_grid(self, ward: Ward) -> Any:
        frame = ward.frame
        info = self.t["nav_msgs/msg/MapMetaData"](
            map_load_time=self.stamp(0.0),
            resolution=frame.resolution,
            width=frame.cols,
            height=frame.rows,
            origin=self.pose(frame.origin[0], frame.origin[1]),
        )
        return self.t["nav_msgs/msg/OccupancyGrid"](
            header=self.header(0.0), info=info, data=occupancy_data(ward)
        )

    def path(self, t: float, xy: NDArray[np.float64], yaw: NDArray[np.float64]) -> Any:
        header = self.header(t)
        stamped = self.t["geometry_msgs/msg/PoseStamped"]
        poses = [
            stamped(header=header, pose=self.pose(float(x), float(y), 0.0, float(a)))
            for (x, y), a in zip(xy, yaw, strict=True)
        ]
        return self.t["nav_msgs/msg/Path"](header=header, poses=poses)

    def transform(self, t: float, parent: str, child: str, x: float, y: float, yaw: float) -> Any:
        tf = self.t["geometry_msgs/msg/Transform"](
            translation=self.t["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
            rotation=self.quaternion(yaw),
        )
        return self.t["geometry_msgs/msg/TransformStamped"](
            header=self.header(t, parent), child_frame_id=child, transform=tf
        )

    def tf(self, transforms: list[Any]) -> Any:
        return self.t["tf2_msgs/msg/TFMessage"](transforms=transforms)

    def marker(
        self,
        t: float,
        ns: str,
        id: int,
        kind: int,
        color: str,
        *,
        action: int = 0,
        pose: Any = None,
        scale: tuple[float, float, float] = (1.0, 1.0, 1.0),
        points: list[Any] | None = None,
        colors: list[Any] | None = None,
        text: str = "",
    ) -> Any:
        t_ = self.t
        return t_["visualization_msgs/msg/Marker"](
            header=self.header(t),
            ns=ns,
            id=id,
            type=kind,
            action=action,
            pose=pose if pose is not None else self.pose(0.0, 0.0),
            scale=t_["geometry_msgs/msg/Vector3"](x=scale[0], y=scale[1], z=scale[2]),
            color=self.color(color),
            lifetime=t_["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
            frame_locked=False,
            points=points or [],
            colors=colors or [],
            texture_resource="",
            texture=t_["sensor_msgs/msg/CompressedImage"](
                header=self.header(t), format="", data=np.zeros(0, dtype=np.uint8)
            ),
            uv_coordinates=[],
            text=text,
            mesh_resource="",
            mesh_file=t_["visualization_msgs/msg/MeshFile"](
                filename="", data=np.zeros(0, dtype=np.uint8)
            ),
            mesh_use_embedded_materials=False,
        )

    def markers(self, markers: list[Any]) -> Any:
        return self.t["visualization_msgs/msg/MarkerArray"](markers=markers)


def _obstacles(m: _Messages, f: Frame) -> Any:
    out = [m.marker(f.time, "", 0, CYLINDER, "wall", action=DELETEALL)]
    h = _HEIGHT["obstacles"]
    for kind, circles in f.obstacles.items():
        for i, c in enumerate(circles):
            d = 2 * c.radius
            out.append(
                m.marker(
                    f.time,
                    kind,
                    i,
                    CYLINDER,
                    kind,
                    pose=m.pose(c.x, c.y, h / 2),
                    scale=(d, d, h),
                )
            )
    return m.markers(out)


def _pedestrians(m: _Messages, f: Frame) -> Any:
    out = [m.marker(f.time, "", 0, CYLINDER, "pedestrian", action=DELETEALL)]
    h = _HEIGHT["pedestrians"]
    for i, p in enumerate(f.pedestrians):
        d = 2 * p.radius
        pose = m.pose(p.x, p.y, h / 2)
        out.append(
            m.marker(f.time, "pedestrians", i, CYLINDER, "pedestrian", pose=pose, scale=(d, d, h))
        )
        out.append(
            m.marker(
                f.time,
                "names",
                i,
                TEXT_VIEW_FACING,
                "pedestrian",
                pose=m.pose(p.x, p.y, h + 0.3),
                scale=(0.0, 0.0, 0.3),
                text=p.name,
            )
        )
    return m.markers(out)


def _wavefront(
    m: _Messages, t: float, xy: NDArray[np.float64], raised: NDArray[np.bool_], res: float
) -> Any:
    """Two CUBE_LISTs of the expanded cells: those whose cost fell (id 0), and rose (id 1)."""
    return m.markers(
        [
            m.marker(
                t, "wavefront", i, CUBE_LIST, kind,
                scale=(res, res, 0.02),
                points=[m.point(float(x), float(y), 0.01) for x, y in xy[mask]],
            )
            for i, (kind, mask) in enumerate((("lowered", ~raised), ("raised", raised)))
        ]
    )  # fmt: skip


def write_rosbag(run: SessionRun, path: Path, progress: Progress | None = None) -> int:
    """Write the run as a bag directory at `path`, or, for `path` ending in .db3, as that one
    sqlite3 storage file without metadata.yaml (rosbags' Reader opens it as is)."""
    bag_dir = path.with_suffix("") if path.suffix == ".db3" else path
    m = _Messages()
    frames = 0
    res = run.ward.frame.resolution
    with Writer(bag_dir, version=9) as writer:
        conns = {
            topic: writer.add_connection(
                topic, msgtype, typestore=m.store, offered_qos_profiles=[_qos(topic in _LATCHED)]
            )
            for topic, msgtype in TYPES.items()
        }

        def write(topic: str, t: float, msg: Any) -> None:
            data = m.store.serialize_cdr(msg, TYPES[topic])
            writer.write(conns[topic], int(round(t * 1e9)), data)

        for f in run.frames(progress):
            if frames == 0:
                write("/map", f.time, m.occupancy_grid(run.ward))
                write("/tf_static", f.time, m.tf([m.transform(0.0, "map", "odom", 0, 0, 0)]))
            if f.obstacles_changed:
                write("/obstacles", f.time, _obstacles(m, f))
            write("/pedestrians", f.time, _pedestrians(m, f))
            if f.plan is not None:
                write("/plan", f.time, m.path(f.time, f.plan.raw_xy, f.plan.raw_yaw))
                write("/plan_smoothed", f.time, m.path(f.time, f.plan.smooth_xy, f.plan.smooth_yaw))
            for w in f.wavefronts:
                write("/wavefront", f.time, _wavefront(m, f.time, w.xy, w.raised, res))
            pose = m.t["geometry_msgs/msg/PoseStamped"](
                header=m.header(f.time), pose=m.pose(f.x, f.y, 0.0, f.yaw)
            )
            write("/agv/pose", f.time, pose)
            odom = m.transform(f.time, "odom", "base_link", f.x, f.y, f.yaw)
            write("/tf", f.time, m.tf([odom]))
            for e in f.events:
                write("/events", f.time, m.t["std_msgs/msg/String"](data=json.dumps(e)))
            frames += 1
    if bag_dir != path:
        (bag_dir / f"{bag_dir.name}.db3").rename(path)
        for leftover in bag_dir.iterdir():
            leftover.unlink()
        bag_dir.rmdir()
    return frames
