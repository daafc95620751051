"""Paths out to files a ROS user can take onwards: nav_msgs/Path-shaped JSON, or CSV.

Quaternions are in ROS order and named (x, y, z, w); a planar yaw psi is
(0, 0, sin(psi / 2), cos(psi / 2)). Files are written atomically, so a viewer polling the
file never reads half of one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

PATH_SUFFIXES = (".json", ".csv")
CSV_HEADER = ("x", "y", "yaw", "qx", "qy", "qz", "qw")


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """The ROS-order quaternion (x, y, z, w) of a rotation by `yaw` about +z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (radians, in [-pi, pi]) of a ROS-order quaternion: atan2(2(wz+xy), 1-2(y²+z²))."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def path_to_ros_json(xy: ArrayLike, yaw: ArrayLike, frame_id: str = "map") -> dict[str, Any]:
    """A nav_msgs/Path as a plain dict: header.frame_id and one PoseStamped per point."""
    pts, yaws = _checked(xy, yaw)
    poses = []
    for (x, y), psi in zip(pts.tolist(), yaws.tolist(), strict=True):
        qx, qy, qz, qw = quaternion_from_yaw(psi)
        poses.append(
            {
                "header": {"frame_id": frame_id},
                "pose": {
                    "position": {"x": x, "y": y, "z": 0.0},
                    "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
                },
            }
        )
    return {"header": {"frame_id": frame_id}, "poses": poses}


def write_path(path: Path, xy: ArrayLike, yaw: ArrayLike, frame_id: str = "map") -> None:
    """Write a path as `.json` (nav_msgs/Path shape) or `.csv` (x,y,yaw,qx,qy,qz,qw rows).

    The file is written next to its destination and moved into place with `os.replace`.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in PATH_SUFFIXES:
        raise ValueError(
            f"{path}: cannot write a path as {suffix or 'a file without a suffix'!r}; "
            f"use {' or '.join(PATH_SUFFIXES)}"
        )
    if suffix == ".json":
        text = json.dumps(path_to_ros_json(xy, yaw, frame_id), indent=1) + "\n"
    else:
        text = _csv_text(*_checked(xy, yaw))
    _write_atomically(path, text)


def _checked(xy: ArrayLike, yaw: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    pts = np.asarray(xy, dtype=np.float64)
    yaws = np.asarray(yaw, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"xy must have shape (N, 2), got {pts.shape}")
    if yaws.shape != (len(pts),):
        raise ValueError(f"yaw must have shape ({len(pts)},) to match xy, got {yaws.shape}")
    if not (np.isfinite(pts).all() and np.isfinite(yaws).all()):
        raise ValueError("xy and yaw must be finite (JSON has no inf or NaN)")
    return pts, yaws


def _csv_text(pts: NDArray[np.float64], yaws: NDArray[np.float64]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_HEADER)
    for (x, y), psi in zip(pts.tolist(), yaws.tolist(), strict=True):
        writer.writerow((x, y, psi, *quaternion_from_yaw(psi)))
    return buffer.getvalue()


def _write_atomically(path: Path, text: str) -> None:
    """Write to a temporary file in the same folder, then rename it over `path`.

    The temporary file is private (0600); the result gets the mode of the file it replaces,
    or 0644.
    """
    mode = path.stat().st_mode & 0o777 if path.exists() else 0o644
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
