"""Session exports: each format is written from a short recorded session and read back with the
library that reads it (mcap, rosbags, imageio); the counts come from re-running the log."""

from __future__ import annotations

import json
import shutil
from collections import Counter
from pathlib import Path
from typing import TypedDict

import numpy as np
import pytest

from medagv_viz.cli import main
from medagv_viz.sessions import (
    ExportError,
    Replayer,
    SessionFormatError,
    SessionRecorder,
    export_session,
    load_session,
)
from medagv_viz.simulation import AddObstacle, AddPedestrian, SimConfig
from medagv_viz.ward import Ward, bundled_maps_dir, load_ward

STEPS = 120  # 6 s of the hospital ward at dt = 0.05


class Oracle(TypedDict):
    """What an independent replay of the recorded session counts."""

    frames: int
    replans: int
    plans: int
    events: int
    sha: str
    ward: Ward
    discovered: int


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """6 s of the hospital ward with an obstacle dropped ahead of the AGV and a visitor added."""
    directory = tmp_path_factory.mktemp("session")
    ward = load_ward(bundled_maps_dir() / "hospital_ward.toml")
    recorder = SessionRecorder.create(directory, ward, SimConfig(seed=1))
    sim = recorder.simulation
    for step in range(STEPS):
        if step == 10:
            sim.submit(AddObstacle(9.0, 5.4, 0.3))
        if step == 30:
            sim.submit(AddPedestrian(12.0, 8.0, name="visitor"))
        sim.step()
    return recorder.close(sim.outcome())


@pytest.fixture(scope="module")
def oracle(recorded: Path) -> Oracle:
    """What an independent replay sees: steps, replans, events, and when obstacles changed."""
    replayer = Replayer(load_session(recorded))
    sim = replayer.simulation
    events: list[str] = []
    sim.subscribe(lambda e: events.append(e.kind))
    results = {id(sim.result)}
    plans = 1
    while not replayer.finished:
        replayer.step()
        if id(sim.result) not in results:
            results.add(id(sim.result))
            plans += 1
    outcome = sim.outcome()
    return {
        "frames": sim.steps + 1,
        "replans": outcome.replans,
        "plans": plans,
        "events": len(events),
        "sha": outcome.trajectory_sha256,
        "ward": sim.ward,
        "discovered": len(sim.discovered),
    }


def test_mcap_has_foxglove_schemas_and_one_message_per_thing(
    recorded: Path, oracle: Oracle, tmp_path: Path
) -> None:
    from mcap.reader import make_reader

    out = tmp_path / "run.mcap"
    result = export_session(recorded, out)
    assert result.trajectory_sha256 == oracle["sha"] == result.recorded_sha256
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        schema = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        counts = Counter(ch.topic for _, ch, _ in reader.iter_messages())
        events = [json.loads(m.data) for _, ch, m in reader.iter_messages(topics=["/events"])]
    assert schema == {
        "/map": "foxglove.Grid",
        "/scene/walls": "foxglove.SceneUpdate",
        "/scene/obstacles": "foxglove.SceneUpdate",
        "/scene/pedestrians": "foxglove.SceneUpdate",
        "/scene/agv": "foxglove.SceneUpdate",
        "/scene/goal": "foxglove.SceneUpdate",
        "/plan": "foxglove.PosesInFrame",
        "/plan_smoothed": "foxglove.PosesInFrame",
        "/wavefront": "foxglove.PointCloud",
        "/agv/pose": "foxglove.PoseInFrame",
        "/tf": "foxglove.FrameTransforms",
        "/log": "foxglove.Log",
        "/events": "medagv_viz.Event",
        "/metrics": "medagv_viz.Metrics",
    }
    frames = oracle["frames"]
    assert result.frames == frames
    for topic in ("/scene/pedestrians", "/agv/pose", "/tf", "/metrics"):
        assert counts[topic] == frames, topic
    for topic in ("/map", "/scene/walls", "/scene/agv", "/scene/goal"):
        assert counts[topic] == 1, topic
    assert counts["/wavefront"] == oracle["replans"]
    assert counts["/plan"] == counts["/plan_smoothed"] == oracle["plans"]
    # the initial state, the user's obstacle, plus one per discovery
    assert counts["/scene/obstacles"] == 2 + oracle["discovered"]
    assert counts["/events"] == counts["/log"] == oracle["events"]
    kinds = Counter(e["kind"] for e in events)
    assert kinds["edit"] == 2 and kinds["replan"] == oracle["replans"] - 1
    assert {"type": "AddObstacle", "x": 9.0, "y": 5.4, "radius": 0.3}.items() <= next(
        e["data"]["edit"] for e in events if e["kind"] == "edit"
    ).items()


def test_the_shipped_foxglove_layout_shows_the_exported_topics(
    recorded: Path, tmp_path: Path
) -> None:
    from importlib import resources

    from mcap.reader import make_reader

    from medagv_viz.sessions._mcap import foxglove_layout

    shipped = (resources.files("medagv_viz.sessions") / "foxglove_layout.json").read_text()
    assert shipped == foxglove_layout(), "regenerate foxglove_layout.json from foxglove_layout()"
    layout = json.loads(shipped)
    out = tmp_path / "run.mcap"
    export_session(recorded, out)
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    topics = {c.topic for c in summary.channels.values()}
    text = json.dumps(layout)
    scene = layout["content"]["items"][0]["content"]
    assert scene["panelType"] == "ThreeDee"
    assert set(scene["config"]["topics"]) <= topics
    assert "/metrics.speed" in text and '"/log"' in text


def test_cli_exports_and_reports_the_hash(
    recorded: Path, oracle: Oracle, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cli.mcap"
    assert main(["export", str(recorded), str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["matches_recording"] is True
    assert report["trajectory_sha256"] == oracle["sha"]
    assert report["bytes"] == out.stat().st_size > 0
    assert Path(report["foxglove_layout"]).is_file()


@pytest.mark.parametrize(
    ("out", "message"),
    [
        ("run.txt", "unknown output suffix '.txt'"),
        ("missing/run.mcap", "does not exist"),
    ],
)
def test_cli_rejects_a_bad_output_in_one_line(
    recorded: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], out: str, message: str
) -> None:
    assert main(["export", str(recorded), str(tmp_path / out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not list(tmp_path.glob("run*")), "nothing is written for a refused output"


def test_cli_rejects_a_bad_session_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"type": "edit"}\n')
    assert main(["export", str(bad), str(tmp_path / "out.mcap")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:1:" in err and err.count("\n") == 1
    assert not (tmp_path / "out.mcap").exists()


def test_a_log_whose_map_changed_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    map_copy = tmp_path / "paper.toml"
    shutil.copy(bundled_maps_dir() / "paper_100.toml", map_copy)
    recorder = SessionRecorder.create(tmp_path, load_ward(map_copy), SimConfig())
    recorder.simulation.step()
    path = recorder.close(recorder.simulation.outcome())
    map_copy.write_text(map_copy.read_text() + "\n# edited\n")
    with pytest.raises(SessionFormatError, match="changed since it was recorded"):
        export_session(path, tmp_path / "x.mcap")
    assert main(["export", str(path), str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert "changed since it was recorded" in err and err.count("\n") == 1


def test_an_existing_directory_that_is_not_a_bag_is_left_alone(
    recorded: Path, tmp_path: Path
) -> None:
    keep = tmp_path / "photos"
    keep.mkdir()
    (keep / "cat.jpg").write_bytes(b"x")
    with pytest.raises(ExportError, match="not a ROS 2 bag"):
        export_session(recorded, keep)
    assert (keep / "cat.jpg").read_bytes() == b"x"


def test_frames_follow_the_replayed_trajectory(recorded: Path) -> None:
    """The frames carry the pose the replay computes, step for step."""
    from medagv_viz.sessions import SessionRun

    run = SessionRun(load_session(recorded))
    poses = np.array([(f.x, f.y, f.yaw) for f in run.frames()])
    assert np.allclose(poses, np.array(run.simulation.trajectory))


@pytest.mark.parametrize("name", ["bag", "run.db3"])
def test_ros2_bag_has_the_message_types_and_the_ward_grid(
    recorded: Path, oracle: Oracle, tmp_path: Path, name: str
) -> None:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    out = tmp_path / name
    result = export_session(recorded, out)
    assert result.trajectory_sha256 == oracle["sha"]
    assert out.is_dir() == (name == "bag")
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(out) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
        decoded: dict[str, list] = {}
        for conn, stamp, raw in reader.messages():
            if conn.topic in ("/map", "/tf_static", "/tf", "/agv/pose"):
                msg = store.deserialize_cdr(raw, conn.msgtype)
                decoded.setdefault(conn.topic, []).append((stamp, msg))
    assert types == {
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
    frames = oracle["frames"]
    assert counts["/map"] == counts["/tf_static"] == 1
    assert counts["/agv/pose"] == counts["/tf"] == counts["/pedestrians"] == frames
    assert counts["/plan"] == counts["/plan_smoothed"] == oracle["plans"]
    assert counts["/wavefront"] == oracle["replans"]
    assert counts["/obstacles"] == 2 + oracle["discovered"]
    assert counts["/events"] == oracle["events"]

    ward = oracle["ward"]
    ((_, grid),) = decoded["/map"]
    info = grid.info
    assert (info.width, info.height) == (ward.frame.cols, ward.frame.rows)
    assert info.resolution == pytest.approx(ward.frame.resolution)
    assert (info.origin.position.x, info.origin.position.y) == ward.frame.origin
    assert grid.header.frame_id == "map"
    assert set(np.unique(grid.data)) == {0, 100}
    # ROS semantics, written out: cell (i, j) of a row-major grid from the origin holds the
    # world point origin + ((j + 0.5) res, (i + 0.5) res); the ward's row 0 is its bottom.
    data = np.asarray(grid.data).reshape(info.height, info.width)
    assert np.array_equal(data == 100, ward.occupied)
    rng = np.random.default_rng(0)
    for x, y in rng.uniform((0, 0), (ward.frame.width_m, ward.frame.height_m), (200, 2)):
        i = int((y - info.origin.position.y) // info.resolution)
        j = int((x - info.origin.position.x) // info.resolution)
        row, col = ward.frame.world_to_cell(x, y)
        assert (data[i, j] == 100) == ward.occupied[row, col]

    ((_, static),) = decoded["/tf_static"]
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == [("map", "odom")]
    trajectory = np.array(Replayer(load_session(recorded)).simulation.trajectory[:1])
    stamp, tf = decoded["/tf"][0]
    (odom,) = tf.transforms
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    assert stamp == 0 and decoded["/tf"][-1][0] == round((frames - 1) * 0.05 * 1e9)
    q = odom.transform.rotation
    assert (odom.transform.translation.x, odom.transform.translation.y) == pytest.approx(
        tuple(trajectory[0, :2])
    )
    assert 2 * np.arctan2(q.z, q.w) == pytest.approx(trajectory[0, 2])


@pytest.mark.parametrize(("name", "fps"), [("run.mp4", None), ("run.gif", 10.0)])
def test_video_has_a_frame_per_step_at_the_session_rate(
    recorded: Path, oracle: Oracle, tmp_path: Path, name: str, fps: float | None
) -> None:
    import imageio.v2 as iio2
    import imageio.v3 as iio
    from imageio.plugins.ffmpeg import FfmpegFormat

    out = tmp_path / name
    result = export_session(recorded, out, fps=fps)
    assert result.trajectory_sha256 == oracle["sha"]
    duration = (oracle["frames"] - 1) * 0.05
    expected = oracle["frames"] if fps is None else int(duration * fps + 1e-9) + 1
    assert result.frames == expected
    if name.endswith(".mp4"):
        reader = iio2.get_reader(out, format="FFMPEG")
        assert isinstance(reader, FfmpegFormat.Reader)
        meta = reader.get_meta_data()
        assert meta["fps"] == pytest.approx(20.0)
        frames = np.array([reader.get_data(i) for i in (0, expected - 1)])
        assert reader.count_frames() == expected
        reader.close()
    else:
        frames = iio.imread(out, index=None)
        assert len(frames) == expected
    ward = oracle["ward"]
    height, width = frames.shape[1:3]
    from medagv_viz.sessions._video import BAND_PX

    # the longer side of the 40 m x 25 m ward is 800 px; the band above holds the text
    assert width == 800 and abs(height - BAND_PX - 800 * 25 / 40) <= 1
    # walls are dark and free floor is light where nothing moves: sample cell centres
    last = frames[-1][..., :3].astype(float).mean(axis=2)
    rows, cols = np.nonzero(ward.occupied)
    pick = np.random.default_rng(1).choice(len(rows), 100)
    scale = 800 / 40
    px = ((cols[pick] + 0.5) * 0.1 * scale).astype(int)
    py = (BAND_PX + 500 - (rows[pick] + 0.5) * 0.1 * scale).astype(int)
    assert (last[py, px] < 128).mean() > 0.9


def test_a_wavefront_lists_each_expanded_cell_once_in_first_expansion_order(recorded: Path) -> None:
    from medagv_viz.sessions import SessionRun

    run = SessionRun(load_session(recorded))
    first = next(run.frames())
    wave = run.simulation.result.wavefront
    (shown,) = first.wavefronts
    cells = run.ward.frame.cells_to_world(
        np.column_stack((wave.cells // run.ward.frame.cols, wave.cells % run.ward.frame.cols))
    )
    seen: dict[tuple[float, float], bool] = {}
    for (x, y), rose in zip(cells, wave.raised, strict=True):
        seen[(x, y)] = seen.get((x, y), False) or bool(rose)
    assert [tuple(p) for p in shown.xy] == list(seen)  # dicts keep first-insertion order
    assert shown.raised.tolist() == list(seen.values())


def test_marker_constants_are_the_message_definitions() -> None:
    from rosbags.typesys import Stores, get_typestore

    from medagv_viz.sessions import _rosbag

    marker = get_typestore(Stores.ROS2_JAZZY).types["visualization_msgs/msg/Marker"]
    for name in ("CYLINDER", "CUBE_LIST", "TEXT_VIEW_FACING", "DELETEALL"):
        assert getattr(_rosbag, name) == getattr(marker, name), name


def test_mcap_decodes_to_the_ward_grid_and_the_replayed_poses(
    recorded: Path, oracle: Oracle, tmp_path: Path
) -> None:
    """Decoded with the protobuf schemas stored in the file itself (mcap-protobuf-support)."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    out = tmp_path / "run.mcap"
    export_session(recorded, out)
    replayer = Replayer(load_session(recorded))
    replayer.run()
    trajectory = np.array(replayer.simulation.trajectory)
    ward = oracle["ward"]
    poses = []
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(
            topics=["/map", "/agv/pose"]
        ):
            if channel.topic == "/map":
                grid = decoded
            else:
                q = decoded.pose.orientation
                poses.append(
                    (decoded.pose.position.x, decoded.pose.position.y, 2 * np.arctan2(q.z, q.w))
                )
                stamp = decoded.timestamp  # google.protobuf.Timestamp
                assert message.log_time == stamp.seconds * 1_000_000_000 + stamp.nanos
    fields = {f.name: f.offset for f in grid.fields}
    assert grid.column_count == ward.frame.cols and grid.cell_size.x == ward.frame.resolution
    cells = np.frombuffer(grid.data, dtype=np.uint8).reshape(-1, grid.row_stride)
    occupancy = cells[:, fields["occupancy"] :: grid.cell_stride]
    # Grid data is row-major from the pose's corner: row i lies at y = i * cell_size
    assert occupancy.shape == ward.frame.shape
    assert np.array_equal(occupancy == 100, ward.occupied)
    assert (grid.pose.position.x, grid.pose.position.y) == ward.frame.origin
    yaw = np.angle(np.exp(1j * trajectory[:, 2]))
    assert np.allclose(np.array(poses)[:, :2], trajectory[:, :2])
    assert np.allclose(np.angle(np.exp(1j * np.array(poses)[:, 2])), yaw)
