"""Path export: ROS quaternions, nav_msgs/Path JSON, CSV, atomic writes."""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from medagv_viz.paths._export import (
    path_to_ros_json,
    quaternion_from_yaw,
    write_path,
    yaw_from_quaternion,
)

XY = np.array([[0.5, 0.5], [1.25, 0.75], [2.0, 1.5]])
YAW = np.array([0.0, math.pi / 4, -2.5])


@pytest.mark.parametrize("yaw", np.linspace(-math.pi + 1e-9, math.pi - 1e-9, 37))
def test_yaw_quaternion_round_trip(yaw: float) -> None:
    q = quaternion_from_yaw(yaw)
    assert q[0] == 0.0 and q[1] == 0.0
    assert math.hypot(*q) == pytest.approx(1.0)
    assert yaw_from_quaternion(*q) == pytest.approx(yaw, abs=1e-12)


def test_quaternion_is_in_ros_order() -> None:
    x, y, z, w = quaternion_from_yaw(math.pi / 2)
    assert (x, y) == (0.0, 0.0)
    assert z == pytest.approx(math.sqrt(0.5)) and w == pytest.approx(math.sqrt(0.5))
    assert quaternion_from_yaw(0.0) == (0.0, 0.0, 0.0, 1.0)
    # a general quaternion (roll and pitch too): only the yaw is read
    half = math.radians(30) / 2
    assert yaw_from_quaternion(math.sin(half), 0.0, 0.0, math.cos(half)) == pytest.approx(0.0)


def test_ros_json_has_the_nav_msgs_path_shape() -> None:
    msg = path_to_ros_json(XY, YAW, frame_id="ward")
    assert msg["header"] == {"frame_id": "ward"}
    assert len(msg["poses"]) == 3
    pose = msg["poses"][1]
    assert pose["header"] == {"frame_id": "ward"}
    assert pose["pose"]["position"] == {"x": 1.25, "y": 0.75, "z": 0.0}
    orientation = pose["pose"]["orientation"]
    assert list(orientation) == ["x", "y", "z", "w"]
    assert orientation["z"] == pytest.approx(math.sin(math.pi / 8))
    assert orientation["w"] == pytest.approx(math.cos(math.pi / 8))
    for p, psi in zip(msg["poses"], YAW, strict=True):
        assert yaw_from_quaternion(**p["pose"]["orientation"]) == pytest.approx(psi)
    json.dumps(msg)  # plain Python types only
    assert path_to_ros_json(XY, YAW)["header"]["frame_id"] == "map"


def test_write_json(tmp_path: Path) -> None:
    out = tmp_path / "path.json"
    write_path(out, XY, YAW)
    assert json.loads(out.read_text()) == path_to_ros_json(XY, YAW)


def test_write_csv(tmp_path: Path) -> None:
    out = tmp_path / "path.CSV"
    write_path(out, XY, YAW)
    rows = list(csv.reader(out.read_text().splitlines()))
    assert rows[0] == ["x", "y", "yaw", "qx", "qy", "qz", "qw"]
    assert len(rows) == 4
    values = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(values[:, :2], XY)  # full precision survives
    np.testing.assert_array_equal(values[:, 2], YAW)
    np.testing.assert_allclose(values[:, 5], np.sin(YAW / 2))
    np.testing.assert_allclose(values[:, 6], np.cos(YAW / 2))


def test_unknown_suffix_is_a_one_line_error(tmp_path: Path) -> None:
    out = tmp_path / "path.yaml"
    with pytest.raises(ValueError) as err:
        write_path(out, XY, YAW)
    message = str(err.value)
    assert "\n" not in message
    assert str(out) in message and ".json" in message and ".csv" in message
    assert not out.exists()
    with pytest.raises(ValueError, match="without a suffix"):
        write_path(tmp_path / "path", XY, YAW)


def test_atomic_write_leaves_no_temporary_file(tmp_path: Path) -> None:
    out = tmp_path / "path.json"
    out.write_text("old")
    os.chmod(out, 0o640)
    write_path(out, XY, YAW)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["path.json"]
    assert out.stat().st_mode & 0o777 == 0o640  # the replaced file's mode is kept
    fresh = tmp_path / "fresh.csv"
    write_path(fresh, XY, YAW)
    assert fresh.stat().st_mode & 0o777 == 0o644


def test_failed_write_keeps_the_old_file_and_cleans_up(tmp_path: Path) -> None:
    out = tmp_path / "path.json"
    out.write_text("old")
    with pytest.raises(ValueError, match="finite"):
        write_path(out, XY, [0.0, math.nan, 0.0])
    with pytest.raises(ValueError, match=r"yaw must have shape \(3,\)"):
        write_path(out, XY, [0.0])
    assert out.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["path.json"]


def test_interrupted_write_removes_its_temporary_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def fail(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write_path(tmp_path / "path.csv", XY, YAW)
    assert list(tmp_path.iterdir()) == []
