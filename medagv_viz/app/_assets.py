"""The AGV model: a small hospital tube carrier built with trimesh and shipped as a GLB.

The geometry lives here (not only in the GLB) so that an installed package without the repo's
`assets/agv.glb` still draws the same AGV, and so that `tools/make_agv.py` has one source.
Model frame: x forward (the heading), y left, z up, metres, origin at the floor centre.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import trimesh
from trimesh.visual import TextureVisuals
from trimesh.visual.material import PBRMaterial

AGV_GLB_PATH = Path(__file__).resolve().parent / "assets" / "agv.glb"
"""Where `tools/make_agv.py` writes the model (package data beside this module)."""

BODY_LENGTH = 0.6
BODY_WIDTH = 0.5
BODY_TOP = 0.3
FOOTPRINT_RADIUS = math.hypot(BODY_LENGTH / 2, BODY_WIDTH / 2)
"""Circumscribed radius of the model's footprint: scale the model by r / this."""

_RGBA = tuple[int, int, int, int]
_BODY: _RGBA = (38, 110, 190, 255)
_BUMPER: _RGBA = (40, 44, 52, 255)
_RACK: _RGBA = (200, 205, 212, 255)
_TUBE: _RGBA = (235, 240, 245, 255)
_CAPS: tuple[_RGBA, ...] = ((214, 48, 49, 255), (142, 68, 173, 255), (241, 196, 15, 255))
_ARROW: _RGBA = (255, 176, 0, 255)


def _box(
    extents: tuple[float, float, float], centre: tuple[float, float, float]
) -> trimesh.Trimesh:
    return trimesh.creation.box(
        extents=extents, transform=trimesh.transformations.translation_matrix(centre)
    )


def _upright_cylinder(
    radius: float, height: float, x: float, y: float, z0: float
) -> trimesh.Trimesh:
    """A z-axis cylinder standing on z0 (trimesh centres cylinders on the origin)."""
    return trimesh.creation.cylinder(
        radius=radius,
        height=height,
        sections=16,
        transform=trimesh.transformations.translation_matrix((x, y, z0 + height / 2)),
    )


def _wheel(x: float, y: float, radius: float) -> trimesh.Trimesh:
    """A y-axis wheel touching the floor."""
    turn = trimesh.transformations.rotation_matrix(math.pi / 2, (1.0, 0.0, 0.0))
    move = trimesh.transformations.translation_matrix((x, y, radius))
    return trimesh.creation.cylinder(radius=radius, height=0.05, sections=20, transform=move @ turn)


def _wedge(x0: float, x1: float, half_width: float, z0: float, height: float) -> trimesh.Trimesh:
    """A flat triangular prism pointing at +x: the heading arrow on the deck."""
    base = np.array([[x0, -half_width], [x1, 0.0], [x0, half_width]])
    vertices = np.vstack([np.column_stack([base, np.full(3, z)]) for z in (z0, z0 + height)])
    faces = np.array(
        [[0, 2, 1], [3, 4, 5], [0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [2, 0, 3], [2, 3, 5]]
    )
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def _linear(rgba: _RGBA) -> list[float]:
    """sRGB 0-255 to the linear 0-1 factors glTF expects (else colours render washed out)."""
    c = np.asarray(rgba[:3], dtype=np.float64) / 255.0
    rgb = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return [*map(float, rgb), rgba[3] / 255.0]


def _coloured(parts: list[trimesh.Trimesh], rgba: _RGBA, name: str) -> trimesh.Trimesh:
    mesh = trimesh.util.concatenate(parts)
    assert isinstance(mesh, trimesh.Trimesh), "concatenating meshes gives a mesh"
    mesh.visual = TextureVisuals(
        material=PBRMaterial(
            name=name,
            baseColorFactor=_linear(rgba),
            metallicFactor=0.0,
            roughnessFactor=0.7,
        )
    )
    return mesh


def build_agv_scene() -> trimesh.Scene:
    """The tube carrier: a box body on four wheels, a tube rack at the back, an arrow in front."""
    wheel_r = 0.06
    deck = BODY_TOP
    body = _box((BODY_LENGTH, BODY_WIDTH, deck - wheel_r), (0.0, 0.0, (deck + wheel_r) / 2))
    bumper = _box((0.04, BODY_WIDTH * 0.9, 0.08), (BODY_LENGTH / 2 - 0.02, 0.0, wheel_r + 0.06))
    wheels = [
        _wheel(x, y, wheel_r)
        for x in (-0.2, 0.2)
        for y in (-(BODY_WIDTH / 2 - 0.04), BODY_WIDTH / 2 - 0.04)
    ]
    tray_len, tray_w, tray_h = 0.26, 0.40, 0.05
    tray_x = -BODY_LENGTH / 2 + 0.03 + tray_len / 2
    tray = _box((tray_len, tray_w, tray_h), (tray_x, 0.0, deck + tray_h / 2))
    tube_r, tube_h, cap_h = 0.022, 0.11, 0.025
    tube_xs = tray_x + np.linspace(-0.08, 0.08, 3)
    tube_ys = np.linspace(-0.14, 0.14, 4)
    tubes: list[trimesh.Trimesh] = []
    caps: list[list[trimesh.Trimesh]] = [[] for _ in _CAPS]
    for i, x in enumerate(tube_xs):
        for j, y in enumerate(tube_ys):
            z0 = deck + tray_h
            tubes.append(_upright_cylinder(tube_r, tube_h, float(x), float(y), z0))
            caps[(i + j) % len(_CAPS)].append(
                _upright_cylinder(tube_r * 1.15, cap_h, float(x), float(y), z0 + tube_h)
            )
    arrow = _wedge(0.0, BODY_LENGTH / 2 - 0.03, 0.17, deck, 0.03)
    scene = trimesh.Scene()
    parts = [
        ("body", [body], _BODY),
        ("bumper", [bumper, *wheels], _BUMPER),
        ("rack", [tray], _RACK),
        ("tubes", tubes, _TUBE),
        ("arrow", [arrow], _ARROW),
    ] + [(f"caps{k}", group, rgba) for k, (group, rgba) in enumerate(zip(caps, _CAPS, strict=True))]
    for name, meshes, rgba in parts:
        scene.add_geometry(_coloured(meshes, rgba, name), geom_name=name)
    return scene


def agv_glb_bytes(path: Path = AGV_GLB_PATH) -> bytes:
    """The AGV as GLB: the generated file if present, else built on the fly (same geometry)."""
    if path.is_file():
        return path.read_bytes()
    with io.BytesIO() as buffer:
        build_agv_scene().export(buffer, file_type="glb")
        return buffer.getvalue()
