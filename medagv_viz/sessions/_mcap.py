"""MCAP for Foxglove, written with the official foxglove-sdk (typed channels, protobuf schemas).

Topics (all in the REP-103 `map` frame unless said otherwise, stamped with sim time):
`/map` Grid (once), `/scene/walls` (once), `/scene/obstacles` (on change), `/scene/pedestrians`
(every step), `/scene/agv` (once, locked to `base_link`), `/scene/goal` (on change) as
SceneUpdate; `/plan` and `/plan_smoothed` PosesInFrame and `/wavefront` PointCloud (per
replan); `/agv/pose` PoseInFrame and `/tf` FrameTransforms (map -> odom -> base_link) every
step; `/events`, `/metrics` as JSON with a JSON Schema; `/log` Log lines for the events.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove import channels as ch
from foxglove import messages as fm
from numpy.typing import NDArray

from medagv_viz.paths import quaternion_from_yaw
from medagv_viz.sessions._frames import (
    COLORS,
    Frame,
    FrameBuilder,
    Progress,
    SessionRun,
    wall_boxes,
)
from medagv_viz.simulation import Simulation
from medagv_viz.ward import Circle, Ward

OBSTACLE_HEIGHT = 1.0  # m, how tall circles and walls are drawn
PERSON_HEIGHT = 1.7
AGV_HEIGHT = 0.5

EVENT_SCHEMA: dict[str, Any] = {
    "title": "medagv_viz.Event",
    "description": "Something that happened in the simulation (edit, replan, e-stop, ...)",
    "type": "object",
    "properties": {
        "time": {"type": "number", "description": "sim time, s"},
        "step": {"type": "integer"},
        "batch": {"type": "integer", "description": "edit batch within the step"},
        "kind": {"type": "string"},
        "data": {"type": "object"},
    },
    "required": ["time", "step", "batch", "kind", "data"],
}
METRICS_SCHEMA: dict[str, Any] = {
    "title": "medagv_viz.Metrics",
    "description": "The run's metrics after each step (SI units)",
    "type": "object",
    "properties": {
        "time": {"type": "number"},
        "step": {"type": "integer"},
        "mode": {"type": "string"},
        "speed": {"type": "number"},
        "distance_m": {"type": "number"},
        "replans": {"type": "integer"},
        "last_replan_ms": {"type": "number"},
        "last_expanded": {"type": "integer"},
        "path_length_m": {"type": ["number", "null"]},
        "e_stops": {"type": "integer"},
        "collisions": {"type": "integer"},
        "no_path_waits": {"type": "integer"},
        "min_separation_pedestrians_m": {"type": ["number", "null"]},
        "min_separation_obstacles_m": {"type": ["number", "null"]},
        "stops_reached": {"type": "integer"},
    },
}
_WARN = {"e-stop", "no-path", "refused", "collision"}


def _json_schema(schema: dict[str, Any]) -> foxglove.Schema:
    return foxglove.Schema(
        name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode()
    )


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _stamp(t: float) -> fm.Timestamp:
    ns = _ns(t)
    return fm.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _color(kind: str) -> fm.Color:
    r, g, b, a = COLORS[kind]
    return fm.Color(r=r, g=g, b=b, a=a)


def _pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> fm.Pose:
    qx, qy, qz, qw = quaternion_from_yaw(yaw)
    return fm.Pose(
        position=fm.Vector3(x=x, y=y, z=z), orientation=fm.Quaternion(x=qx, y=qy, z=qz, w=qw)
    )


def _cylinder(c: Circle, height: float, kind: str) -> fm.CylinderPrimitive:
    d = 2.0 * c.radius
    return fm.CylinderPrimitive(
        pose=_pose(c.x, c.y, height / 2),
        size=fm.Vector3(x=d, y=d, z=height),
        bottom_scale=1.0,
        top_scale=1.0,
        color=_color(kind),
    )


def _replace_all(t: float, entities: list[fm.SceneEntity]) -> fm.SceneUpdate:
    """A scene update that clears the topic's old entities and draws these."""
    return fm.SceneUpdate(
        deletions=[
            fm.SceneEntityDeletion(timestamp=_stamp(t), type=fm.SceneEntityDeletionType.All)
        ],
        entities=entities,
    )


def map_grid(ward: Ward, t: float = 0.0) -> fm.Grid:
    """The occupancy grid, row-major from the origin (row 0 at the bottom), as Foxglove's Grid:
    an RGBA colour per cell plus an `occupancy` field (0 free, 100 occupied, as in ROS)."""
    frame = ward.frame
    occ = ward.occupied
    wall = (np.array(COLORS["wall"]) * 255).astype(np.uint8)
    cells = np.empty(occ.shape + (5,), dtype=np.uint8)
    cells[...] = (235, 235, 232, 255, 0)
    cells[occ, :4] = wall
    cells[occ, 4] = 100
    u8 = fm.PackedElementFieldNumericType.Uint8
    fields = [
        fm.PackedElementField(name=name, offset=i, type=u8)
        for i, name in enumerate(("red", "green", "blue", "alpha", "occupancy"))
    ]
    return fm.Grid(
        timestamp=_stamp(t),
        frame_id="map",
        pose=_pose(frame.origin[0], frame.origin[1], -0.01),
        column_count=frame.cols,
        cell_size=fm.Vector2(x=frame.resolution, y=frame.resolution),
        row_stride=frame.cols * 5,
        cell_stride=5,
        fields=fields,
        data=cells.tobytes(),
    )


def _walls(ward: Ward, t: float) -> list[fm.SceneEntity]:
    frame = ward.frame
    res = frame.resolution
    cubes = [
        fm.CubePrimitive(
            pose=_pose(
                frame.origin[0] + (c0 + nc / 2) * res,
                frame.origin[1] + (r0 + nr / 2) * res,
                OBSTACLE_HEIGHT / 2,
            ),
            size=fm.Vector3(x=nc * res, y=nr * res, z=OBSTACLE_HEIGHT),
            color=_color("wall"),
        )
        for r0, c0, nr, nc in wall_boxes(ward.occupied)
    ]
    return [fm.SceneEntity(timestamp=_stamp(t), frame_id="map", id="walls", cubes=cubes)]


def _obstacles(f: Frame) -> list[fm.SceneEntity]:
    return [
        fm.SceneEntity(
            timestamp=_stamp(f.time),
            frame_id="map",
            id=f"{kind}/{i}",
            metadata=[fm.KeyValuePair(key="kind", value=kind)],
            cylinders=[_cylinder(c, OBSTACLE_HEIGHT, kind)],
        )
        for kind, circles in f.obstacles.items()
        for i, c in enumerate(circles)
    ]


def _pedestrians(f: Frame) -> list[fm.SceneEntity]:
    return [
        fm.SceneEntity(
            timestamp=_stamp(f.time),
            frame_id="map",
            id=f"pedestrian/{p.name}",
            cylinders=[_cylinder(Circle(p.x, p.y, p.radius), PERSON_HEIGHT, "pedestrian")],
            texts=[
                fm.TextPrimitive(
                    pose=_pose(p.x, p.y, PERSON_HEIGHT + 0.2),
                    billboard=True,
                    font_size=14.0,
                    scale_invariant=True,
                    color=_color("pedestrian"),
                    text=p.name,
                )
            ],
        )
        for p in f.pedestrians
    ]


def _agv(ward: Ward, t: float) -> list[fm.SceneEntity]:
    r = ward.agv.radius
    return [
        fm.SceneEntity(
            timestamp=_stamp(t),
            frame_id="base_link",
            id="agv",
            frame_locked=True,
            cylinders=[_cylinder(Circle(0.0, 0.0, r), AGV_HEIGHT, "agv")],
            arrows=[
                fm.ArrowPrimitive(
                    pose=_pose(0.0, 0.0, AGV_HEIGHT + 0.05),
                    shaft_length=r,
                    shaft_diameter=0.06,
                    head_length=0.25,
                    head_diameter=0.18,
                    color=_color("goal"),
                )
            ],
        )
    ]


def _goal(f: Frame) -> list[fm.SceneEntity]:
    x, y = f.goal
    return [
        fm.SceneEntity(
            timestamp=_stamp(f.time),
            frame_id="map",
            id="goal",
            spheres=[
                fm.SpherePrimitive(
                    pose=_pose(x, y, 0.15),
                    size=fm.Vector3(x=0.3, y=0.3, z=0.3),
                    color=_color("goal"),
                )
            ],
        )
    ]


def _poses(t: float, xy: NDArray[np.float64], yaw: NDArray[np.float64]) -> fm.PosesInFrame:
    return fm.PosesInFrame(
        timestamp=_stamp(t),
        frame_id="map",
        poses=[
            _pose(float(x), float(y), 0.02, float(a)) for (x, y), a in zip(xy, yaw, strict=True)
        ],
    )


def _wavefront_cloud(t: float, xy: NDArray[np.float64], raised: NDArray[np.bool_]) -> fm.PointCloud:
    """Expanded cells as points with `order` (0 first .. 1 last expanded) and `raised` (0/1)."""
    n = len(xy)
    data = np.zeros((n, 5), dtype=np.float32)
    data[:, :2] = xy
    data[:, 2] = 0.03
    data[:, 3] = np.arange(n) / max(n - 1, 1)
    data[:, 4] = raised
    f32 = fm.PackedElementFieldNumericType.Float32
    fields = [
        fm.PackedElementField(name=name, offset=4 * i, type=f32)
        for i, name in enumerate(("x", "y", "z", "order", "raised"))
    ]
    return fm.PointCloud(
        timestamp=_stamp(t),
        frame_id="map",
        pose=_pose(0.0, 0.0),
        point_stride=20,
        fields=fields,
        data=data.tobytes(),
    )


def _transforms(f: Frame) -> fm.FrameTransforms:
    """REP-105: map -> odom is identity (the simulated odometry does not drift), odom ->
    base_link is the AGV's pose."""
    qx, qy, qz, qw = quaternion_from_yaw(f.yaw)
    return fm.FrameTransforms(
        transforms=[
            fm.FrameTransform(
                timestamp=_stamp(f.time),
                parent_frame_id="map",
                child_frame_id="odom",
                translation=fm.Vector3(),
                rotation=fm.Quaternion(w=1.0),
            ),
            fm.FrameTransform(
                timestamp=_stamp(f.time),
                parent_frame_id="odom",
                child_frame_id="base_link",
                translation=fm.Vector3(x=f.x, y=f.y),
                rotation=fm.Quaternion(x=qx, y=qy, z=qz, w=qw),
            ),
        ]
    )


class FoxgloveScene:
    """Publishes frames on every topic above, on the channels of one foxglove `Context`:
    an MCAP file's (export) or a live WebSocket server's (`serve --foxglove`).

    Things that change rarely (map, walls, AGV body, obstacles, goal) are sent when they
    change, and again with `refresh=True` so that a viewer who joins a live run late gets them.
    `offset_s` is added to every stamp (a live run is stamped from the wall clock).
    """

    # What the current run has sent, (re)set by `reset` (from __init__ and for each new run).
    ward: Ward
    offset_s: float
    _started: bool
    _goal: tuple[float, float] | None
    _obstacles: fm.SceneUpdate | None

    def __init__(self, context: foxglove.Context, ward: Ward, offset_s: float = 0.0) -> None:
        kw: dict[str, Any] = {"context": context}
        self.reset(ward, offset_s)
        self.map = ch.GridChannel("/map", **kw)
        self.walls = ch.SceneUpdateChannel("/scene/walls", **kw)
        self.obstacles = ch.SceneUpdateChannel("/scene/obstacles", **kw)
        self.pedestrians = ch.SceneUpdateChannel("/scene/pedestrians", **kw)
        self.agv = ch.SceneUpdateChannel("/scene/agv", **kw)
        self.goal = ch.SceneUpdateChannel("/scene/goal", **kw)
        self.plan = ch.PosesInFrameChannel("/plan", **kw)
        self.plan_smoothed = ch.PosesInFrameChannel("/plan_smoothed", **kw)
        self.wavefront = ch.PointCloudChannel("/wavefront", **kw)
        self.pose = ch.PoseInFrameChannel("/agv/pose", **kw)
        self.tf = ch.FrameTransformsChannel("/tf", **kw)
        self.log = ch.LogChannel("/log", **kw)
        self.events = foxglove.Channel(
            "/events", schema=_json_schema(EVENT_SCHEMA), message_encoding="json", **kw
        )
        self.metrics = foxglove.Channel(
            "/metrics", schema=_json_schema(METRICS_SCHEMA), message_encoding="json", **kw
        )

    def reset(self, ward: Ward, offset_s: float = 0.0) -> None:
        """Start over with a new simulation (of this or another ward) on the same channels."""
        self.ward = ward
        self.offset_s = offset_s
        self._started = False
        self._goal = None
        self._obstacles = None

    def publish(self, f: Frame, refresh: bool = False) -> None:
        if self.offset_s:
            f = dataclasses.replace(f, time=f.time + self.offset_s)
        t = _ns(f.time)
        if not self._started or refresh:
            self._started = True
            self.map.log(map_grid(self.ward, f.time), log_time=t)
            self.walls.log(fm.SceneUpdate(entities=_walls(self.ward, f.time)), log_time=t)
            self.agv.log(fm.SceneUpdate(entities=_agv(self.ward, f.time)), log_time=t)
        if f.obstacles_changed or self._obstacles is None:
            self._obstacles = _replace_all(f.time, _obstacles(f))
            self.obstacles.log(self._obstacles, log_time=t)
        elif refresh:
            self.obstacles.log(self._obstacles, log_time=t)
        if f.goal != self._goal or refresh:
            self._goal = f.goal
            self.goal.log(_replace_all(f.time, _goal(f)), log_time=t)
        self.pedestrians.log(_replace_all(f.time, _pedestrians(f)), log_time=t)
        if f.plan is not None:
            self.plan.log(_poses(f.time, f.plan.raw_xy, f.plan.raw_yaw), log_time=t)
            self.plan_smoothed.log(_poses(f.time, f.plan.smooth_xy, f.plan.smooth_yaw), log_time=t)
        for w in f.wavefronts:
            self.wavefront.log(_wavefront_cloud(f.time, w.xy, w.raised), log_time=t)
        pose = fm.PoseInFrame(
            timestamp=_stamp(f.time), frame_id="map", pose=_pose(f.x, f.y, 0.0, f.yaw)
        )
        self.pose.log(pose, log_time=t)
        self.tf.log(_transforms(f), log_time=t)
        for e in f.events:
            self.events.log(json.dumps(e).encode(), log_time=t)
            level = fm.LogLevel.Warning if e["kind"] in _WARN else fm.LogLevel.Info
            line = fm.Log(
                timestamp=_stamp(f.time),
                level=level,
                message=f"{e['kind']} {json.dumps(e['data'])}",
                name="medagv_viz",
            )
            self.log.log(line, log_time=t)
        self.metrics.log(json.dumps(f.metrics).encode(), log_time=t)


class FoxgloveLive:
    """A Foxglove WebSocket server showing a live simulation (`serve --foxglove PORT`).

    `attach()` each new simulation, `publish()` after each step (on the stepping thread).
    Stamps are the wall-clock time of the attach plus sim time, so they never run backwards
    when the run is reset.
    """

    REFRESH_S = 2.0  # how often the rarely changing topics are re-sent for late viewers

    def __init__(self, port: int, host: str = "127.0.0.1") -> None:
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name="medagv-viz", host=host, port=port, context=self.context
            )
        except RuntimeError as exc:
            raise OSError(f"Foxglove port {port} on {host}: {exc}") from None
        self._builder: FrameBuilder | None = None
        self._scene: FoxgloveScene | None = None
        self._refreshed = 0.0

    @property
    def port(self) -> int:
        return self.server.port

    def attach(self, simulation: Simulation) -> None:
        if self._builder is not None:
            self._builder.close()
        self._builder = FrameBuilder(simulation)
        offset = time.time() - simulation.time
        if self._scene is None:
            self._scene = FoxgloveScene(self.context, simulation.ward, offset)
        else:
            self._scene.reset(simulation.ward, offset)
        self.publish()

    def publish(self, only_if_events: bool = False) -> None:
        """Send the current frame; with `only_if_events`, only if something happened (a
        paused run whose user edits the world)."""
        if self._builder is None or self._scene is None:
            return
        if only_if_events and not self._builder.pending:
            return
        now = time.monotonic()
        refresh = now - self._refreshed >= self.REFRESH_S
        if refresh:
            self._refreshed = now
        self._scene.publish(self._builder.frame(), refresh=refresh)

    def stop(self) -> None:
        if self._builder is not None:
            self._builder.close()
        self.server.stop()


def write_mcap(run: SessionRun, path: Path, progress: Progress | None = None) -> int:
    """Write the run to `path` (overwriting it); returns the number of frames written."""
    context = foxglove.Context()  # a private context: a live server never sees the export
    scene = FoxgloveScene(context, run.ward)
    frames = 0
    writer = foxglove.open_mcap(path, allow_overwrite=True, context=context)
    try:
        for f in run.frames(progress):
            scene.publish(f)
            frames += 1
    finally:
        writer.close()
    return frames


def foxglove_layout() -> str:
    """The Foxglove layout shipped with the package: a top-down 3D view of every topic, plots
    of the metrics and the event log. Import it in Foxglove (Layouts -> Import from file)."""
    import foxglove.layouts as fl

    width_m = 40.0  # the hospital ward; pan and zoom for other maps

    def plot(title: str, *fields: str) -> fl.PlotPanel:
        series = [fl.PlotSeries(value=f"/metrics.{name}", label=name) for name in fields]
        return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=series, show_legend=True))

    topics: dict[str, Any] = {
        "/map": fl.BaseRendererGridTopicSettings(visible=True, color_mode="rgba-fields"),
        "/scene/walls": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        "/scene/obstacles": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        "/scene/pedestrians": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        "/scene/agv": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        "/scene/goal": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        "/plan": fl.BaseRendererPosesTopicSettings(
            visible=True, type="line", line_width=0.05, gradient=("#e63333", "#e63333")
        ),
        "/plan_smoothed": fl.BaseRendererPosesTopicSettings(
            visible=True, type="line", line_width=0.08, gradient=("#1a99ff", "#1a99ff")
        ),
        "/wavefront": fl.BaseRendererPointCloudTopicSettings(
            visible=True,
            point_size=4.0,
            color_mode="gradient",
            color_field="order",
            gradient=("#33ccdd99", "#ff9a1a99"),
        ),
        "/agv/pose": fl.BaseRendererPoseTopicSettings(visible=False),
    }
    scene = fl.ThreeDeePanel(
        title="Ward (top-down)",
        config=fl.ThreeDeeConfig(
            follow_tf="map",
            fixed_frame="map",
            follow_mode="follow-none",
            camera_state=fl.ThreeDeeCameraState(
                perspective=False,
                distance=1.2 * width_m,
                phi=0.0,
                theta_offset=0.0,
                target_offset=(width_m / 2, width_m / 3, 0.0),
            ),
            topics=topics,
        ),
    )
    side = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(
                content=plot(
                    "Speed and separations (m/s, m)", "speed", "min_separation_pedestrians_m"
                )
            ),
            fl.SplitItem(content=plot("Replans", "last_replan_ms", "replans")),
            fl.SplitItem(content=fl.LogPanel(config=fl.LogConfig(topic_to_render="/log"))),
        ],
    )
    layout = fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[fl.SplitItem(proportion=2, content=scene), fl.SplitItem(content=side)],
        )
    )
    return json.dumps(json.loads(layout.to_json()), indent=2) + "\n"
